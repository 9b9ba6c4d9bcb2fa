"""The spread of PCA's plane error on the sim's pure core: mean, sd and max of the angle between
the fitted and the true normal, per sweep geometry and plate angle (uniform +-10 mm, 300 seeds).
The graph tests take their bounds from these means (test/graph_helpers.py).

    scripts/run.sh python bench/error_spread.py
"""

import math

import numpy as np

from hlrf_geometry.geometry import angle_between_normals
from hlrf_perception.estimators import fit_plane
from hlrf_sim.paper import paper_sweep

CASES = [
    ("30deg 0..300, d 115 mm, 800 mm", dict(step_deg=30, end_deg=300)),
    ("10deg full turn", dict(step_deg=10)),
    (
        "30deg 0..300, d 68.7 mm, 580 mm",
        dict(step_deg=30, end_deg=300, offset=0.0687, distance=0.58),
    ),
    ("180deg 0..180", dict(step_deg=180, end_deg=180)),
    ("100deg 0..300", dict(step_deg=100, end_deg=300)),
]


def main(trials: int = 300) -> int:
    print(f"{'sweep':34} {'θp':>4} {'mean [deg]':>11} {'sd [deg]':>9} {'max [deg]':>10}")
    for label, kw in CASES:
        for tilt in (0, 10, 20, 30):
            e = np.array(
                [
                    math.degrees(angle_between_normals(fit_plane(sw, "pca").normal, pl.normal))
                    for pl, sw in (
                        paper_sweep(math.radians(tilt), seed=s, **kw) for s in range(trials)
                    )
                ]
            )
            print(f"{label:34} {tilt:4d} {e.mean():11.4f} {e.std(ddof=1):9.4f} {e.max():10.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
