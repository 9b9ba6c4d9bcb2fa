"""What a pose set can observe of the LRF mounting, before measuring (hlrf_perception.handeye
.observability): the tables of docs/handeye.md and docs/figures/handeye_observability.png.

Everything here is the Jacobian at the nominal mounting (the paper's: d = 115 mm along y_w,
central axis along z_w) and a plate 0.8 m in front of the reference wrist pose, with range noise
sigma = 10 mm / sqrt(3) (uniform +-10 mm); a direction is unobservable when the noise alone
moves it by more than the resolution (0.5 mm, 0.05 deg). No measurement, no randomness.

Run: scripts/run.sh python scripts/handeye_observability.py [--no-plot]   (~1 minute)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from hlrf_geometry.geometry import (
    UBG_ANGLE_INCREMENT,
    PlaneModel,
    beam_angles,
    rot_z,
    wrist_angles,
)
from hlrf_perception import handeye as he

ROOT = Path(__file__).resolve().parents[1]
P300 = wrist_angles(math.radians(10.0), 0.0, math.radians(300.0))
P360 = wrist_angles(math.radians(10.0))
FAN40 = beam_angles(114)
FAN120 = beam_angles(int(round(math.radians(120.0) / UBG_ANGLE_INCREMENT)))


def fmt_std(v: float, unit: str) -> str:
    if not np.isfinite(v) or v > 1e6:
        return "inf"
    return f"{v * 1e3:.3g}" if unit == "mm" else f"{math.degrees(v):.3g}"


def table(title, header, rows):
    widths = [max(len(h), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))


def single_sweeps():
    rows = []
    for tilt in (0, 10, 20, 30):
        plate = PlaneModel.paper(math.radians(tilt), 0.8)
        for name, psi in (("full turn, 36 scans", P360), ("0-300 deg, 31 scans", P300)):
            o = he.observability([np.eye(4)], plate, wrist_angles=psi, beam_angles=FAN40)
            exact = int(np.sum(o.singular_values <= 1e-9 * o.singular_values.max()))
            finite = [f"{v:.3g}" for v in o.std[::-1] if v < 1e6]
            rows.append([tilt, name, exact, " ".join(finite), ", ".join(o.unobservable)])
    table(
        "One sweep (one pose), 40 deg fan: exact null directions, the std of the others "
        "(resolution units; > 1 = unobservable), and what is reported",
        ["θp [deg]", "sweep", "exact", "std of the other directions", "unobservable"],
        rows,
    )


def special_sets():
    plate0 = PlaneModel.paper(0.0, 0.8)
    plate20 = PlaneModel.paper(math.radians(20.0), 0.8)
    along_z = []
    for dz in (0.0, 0.2, -0.2):
        t = np.eye(4)
        t[2, 3] = dz
        along_z.append(t)
    about_z = []
    for a in (0.0, 1.0, 2.0):
        t = np.eye(4)
        t[:3, :3] = rot_z(a)
        about_z.append(t)
    ref = np.eye(4)
    rad = math.radians
    sets = [
        ("3 poses along z_w only, θp = 20", along_z, plate20),
        ("3 poses turned about z_w only, θp = 20", about_z, plate20),
        (
            "tilts ±20 about x_w only, 0.8 m",
            he.propose_pose_set(ref, plate0, rad(20), (0.0, math.pi), [0.8]),
            plate0,
        ),
        (
            "tilts ±20 about x_w and y_w, 0.8 m",
            he.propose_pose_set(ref, plate0, rad(20), standoffs=[0.8]),
            plate0,
        ),
        (
            "tilts ±40 about x_w only, 0.8 m",
            he.propose_pose_set(ref, plate0, rad(40), (0.0, math.pi), [0.8]),
            plate0,
        ),
        (
            "tilts ±40 about x_w and y_w, 0.8 m",
            he.propose_pose_set(ref, plate0, rad(40), standoffs=[0.8]),
            plate0,
        ),
        (
            "tilts ±40 about x_w and y_w, 0.5 + 1.1 m",
            he.propose_pose_set(ref, plate0, rad(40), standoffs=[0.5, 1.1]),
            plate0,
        ),
    ]
    rows = []
    for label, poses, plate in sets:
        o = he.observability(poses, plate, wrist_angles=P300, beam_angles=FAN40)
        ps = o.parameter_std
        rows.append(
            [label, len(poses)]
            + [fmt_std(v, "mm") for v in ps[:3]]
            + [fmt_std(v, "deg") for v in ps[3:]]
            + [", ".join(o.unobservable) or "-"]
        )
    table(
        "Pose sets, 40 deg fan, 0-300 deg every 10 deg: 1-sigma of each parameter (mm, deg; "
        "inf: an exact null direction touches it)",
        ["pose set", "J", "x", "y", "z", "rx", "ry", "rz", "unobservable"],
        rows,
    )


FAMILIES = [
    ("40° fan, one stand-off (0.8 m)", FAN40, [0.8]),
    ("40° fan, stand-offs 0.5 + 1.1 m", FAN40, [0.5, 1.1]),
    ("120° fan, stand-offs 0.5 + 1.1 m", FAN120, [0.5, 1.1]),
]
TILTS = (10, 15, 20, 25, 30, 35, 40, 45)


def tilt_survey():
    from hlrf_sim.world import Plate  # a 2 m x 2 m plate: beams that miss it do not count

    plate = Plate.paper(0.0, 0.8, size=(2.0, 2.0))
    out = {}
    rows = []
    for label, fan, standoffs in FAMILIES:
        stds = []
        for tilt in TILTS:
            poses = he.propose_pose_set(
                np.eye(4), plate.plane, math.radians(tilt), standoffs=standoffs
            )
            o = he.observability(poses, plate, wrist_angles=P300, beam_angles=fan)
            stds.append(o.parameter_std)
            ps = o.parameter_std
            rows.append(
                [label, tilt, len(poses), o.num_beams]
                + [fmt_std(v, "mm") for v in ps[:3]]
                + [fmt_std(v, "deg") for v in ps[3:]]
                + ["yes" if o.observable else ", ".join(o.unobservable)]
            )
        out[label] = np.array(stds)
    table(
        "propose_pose_set(tilt, standoffs): aligned + 4 tilts (±x_w, ±y_w) per stand-off, "
        "0-300 deg every 10 deg, 2 m plate; 1-sigma per parameter (mm, deg)",
        ["family", "tilt", "J", "beams", "x", "y", "z", "rx", "ry", "rz", "observable"],
        rows,
    )
    return out


def plot(stds, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    styles = ["-", "--", ":"]
    colors = {"x": "C0", "y": "C1", "z": "C2", "rx": "C0", "ry": "C1", "rz": "C2"}
    for (label, _, _), ls in zip(FAMILIES, styles, strict=True):
        s = stds[label]
        for i, n in enumerate(("x", "y", "z")):
            axes[0].semilogy(TILTS, s[:, i] * 1e3, ls, color=colors[n], label=f"{n}, {label}")
        for i, n in enumerate(("rx", "ry", "rz")):
            axes[1].semilogy(
                TILTS, np.degrees(s[:, 3 + i]), ls, color=colors[n], label=f"{n}, {label}"
            )
    axes[0].axhline(0.5, color="k", lw=0.8)
    axes[0].axhline(0.5 / 3, color="k", lw=0.8, ls="--")
    axes[1].axhline(0.05, color="k", lw=0.8)
    axes[1].axhline(0.05 / 3, color="k", lw=0.8, ls="--")
    axes[0].set(xlabel="tool tilt [deg]", ylabel="1σ [mm]", title="translation")
    axes[1].set(
        xlabel="tool tilt [deg]", ylabel="1σ [deg]", title="rotation: rx blue, ry orange, rz green"
    )
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=6.5, ncol=1, loc="upper right")
    fig.suptitle(
        "Predicted 1σ of the mounting (observability check, ±10 mm uniform noise); "
        "solid black: the target, dashed: target / 3",
        fontsize=9,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"\nwrote {path.relative_to(ROOT)}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args()
    single_sweeps()
    special_sets()
    stds = tilt_survey()
    if not args.no_plot:
        plot(stds, ROOT / "docs" / "figures" / "handeye_observability.png")


if __name__ == "__main__":
    main()
