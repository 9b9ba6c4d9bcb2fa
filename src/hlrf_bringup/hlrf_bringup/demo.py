"""The main job until the node graph exists: the paper's Sec. 3.1 simulated sweep and its PCA plane.

θs = 40° (k = 114 beams at 360°/1024), d = 115 mm, plate 800 mm along z_w tilted by θp about x_w,
range noise uniform in ±10 mm, Δθw = 10° (m = 36 scans, n = 4104 points).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from hlrf_perception.geometry import (
    Mounting,
    PlaneModel,
    angle_between_normals,
    beam_angles,
    beam_rays,
    paper_beam_count,
    ray_plane_ranges,
    scans_to_sweep,
    wrist_angles,
)
from hlrf_perception.plane_fit import pca_fit


def paper_sweep(tilt, step_deg=10.0, noise=0.010, seed=0, distance=0.8, offset=0.115, scan_angle_deg=40.0):
    mounting = Mounting.with_offset(offset)
    a = beam_angles(paper_beam_count(np.radians(scan_angle_deg)))
    psi = wrist_angles(np.radians(step_deg))
    plane = PlaneModel.paper(tilt, distance)
    o, u = beam_rays(a, psi, mounting)
    r = ray_plane_ranges(o, u, plane)
    rng = np.random.default_rng(seed)
    r = r + rng.uniform(-noise, noise, size=r.shape)
    return plane, scans_to_sweep(r, a, psi, mounting)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--step", type=float, default=10.0, help="wrist step Δθw in degrees (default 10)")
    ap.add_argument("--noise", type=float, default=10.0, help="uniform range noise half-width in mm (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--tilts", type=float, nargs="+", default=[0.0, 10.0, 20.0, 30.0], help="plate tilts θp in degrees")
    args = ap.parse_args(argv)
    if not 0.0 < args.step <= 360.0:
        ap.error(f"--step must be in (0, 360] degrees, got {args.step}")
    if args.noise < 0.0:
        ap.error(f"--noise must be >= 0 mm, got {args.noise}")
    print(f"hlrf demo: paper Sec. 3.1 sweep, PCA plane (Δθw = {args.step:g}°, noise ±{args.noise:g} mm, seed {args.seed})")
    print(f"{'θp [deg]':>9} {'points':>7} {'θn [deg]':>9} {'error [deg]':>12} {'offset [mm]':>12} {'rms [mm]':>9} {'time [µs]':>10}")
    worst = 0.0
    for tilt_deg in args.tilts:
        plane, sweep = paper_sweep(np.radians(tilt_deg), args.step, args.noise / 1000.0, args.seed)
        est = pca_fit(sweep.points, viewpoint=sweep.origins.mean(axis=0))
        err = np.degrees(abs(est.plane_angle - np.radians(tilt_deg)))
        worst = max(worst, float(np.degrees(angle_between_normals(est.normal, plane.normal))))
        print(f"{tilt_deg:9.2f} {len(sweep):7d} {np.degrees(est.plane_angle):9.4f} {err:12.4f} "
              f"{est.offset * 1000:12.2f} {est.rms_residual * 1000:9.3f} {est.compute_time * 1e6:10.1f}")
    print(f"largest angle between fitted and true normal: {worst:.4f}°")
    return 0


if __name__ == "__main__":
    sys.exit(main())
