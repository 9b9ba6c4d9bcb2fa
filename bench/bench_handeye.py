"""Hand-eye calibration of the LRF mounting (hlrf_perception.handeye) in the simulator.

The TRUE mounting is the nominal one (the paper's: d = 115 mm along y_w, central axis along z_w)
off by 1 deg in roll, pitch and yaw and 3 mm along x, y and z; range noise uniform in +-10 mm; a
2 m x 2 m plate 0.8 m in front of the reference wrist pose, fixed in {B}; 20 seeds per pose set.
Printed per pose set: what the observability check predicts before measuring, and per parameter
the recovered error (mean and max over seeds of |estimate - truth|) against the targets (each
offset within 0.5 mm, each angle within 0.05 deg), and the time of one calibrate_mounting call.
Then the paper's Sec. 3.1 sweep (36 scans x 114 beams, theta_p = 0/10/20/30 deg) measured with
the true mounting and fitted (PCA) with (a) the true, (b) each calibrated, (c) the nominal
mounting: the mean angle between fitted and true normal; (b) must be within 10 % of (a).

Angles: the orientation error is given as the rotation vector of R_est R_true^T (rx, ry, rz:
turns about axes parallel to x_w, y_w, z_w). Roll/pitch/yaw are printed too, but the default
mounting sits at the gimbal lock of Rz Ry Rx (pitch = -90 deg) and the true one 1 deg from it,
where roll and yaw each amplify a turn about x_w by 1/cos(pitch) = 57: their errors are not a
measure of the calibration (docs/handeye.md).

Exit status 1 when the recommended pose set misses a target.

Run: make bench BENCH=handeye   (or scripts/run.sh python bench/bench_handeye.py); 3-6 minutes
(2.3 CPU minutes; the wall time follows the machine's load).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import MET, NOT_MET, exit_status, print_table, target  # noqa: E402
from hlrf_geometry.geometry import (  # noqa: E402
    UBG_ANGLE_INCREMENT,
    Mounting,
    angle_between_normals,
    beam_angles,
    scans_to_sweep,
    wrist_angles,
)
from hlrf_perception import handeye as he  # noqa: E402
from hlrf_perception.estimators import fit_plane  # noqa: E402
from hlrf_sim.handeye_sim import sweeps_at_poses  # noqa: E402
from hlrf_sim.noise import UniformNoise  # noqa: E402
from hlrf_sim.world import LrfModel, Plate, paper_beam_angles  # noqa: E402

SEEDS = 20
TARGET_OFFSET = 0.0005  # m
TARGET_ANGLE = math.radians(0.05)  # rad
TARGET_NORMAL_RATIO = 1.10  # calibrated vs true mounting, mean normal error
TILTS_P = (0.0, 10.0, 20.0, 30.0)  # deg
NORMAL_TRIALS = 25  # paper sweeps per seed and theta_p

NOMINAL = Mounting()
DEG = math.radians(1.0)
TRUE = Mounting(
    translation=tuple(NOMINAL.offset + 0.003),
    roll=NOMINAL.roll + DEG,
    pitch=NOMINAL.pitch + DEG,
    yaw=NOMINAL.yaw + DEG,
)
PLATE_B = Plate.paper(0.0, 0.8, size=(2.0, 2.0))
NOISE = UniformNoise(0.010)
PSI = wrist_angles(math.radians(10.0), 0.0, math.radians(300.0))  # the prototype's 0..300 deg
FAN40 = paper_beam_angles()
FAN120 = beam_angles(int(round(math.radians(120.0) / UBG_ANGLE_INCREMENT)))
NAMES = ("x", "y", "z", "rx", "ry", "rz")


def pose_sets():
    """(label, poses, fan, recommended): the first try, the steps it took, the recommendation."""
    ref = np.eye(4)
    rad = math.radians
    return [
        (
            "A: tilts 15 deg x4 at 0.8 and 0.6 m, 40 deg fan (first try)",
            he.propose_pose_set(ref, PLATE_B.plane, tilt=rad(15.0), standoffs=[0.8, 0.6]),
            FAN40,
            False,
        ),
        (
            "B: tilts 40 deg x4 at 0.5 and 1.1 m, 40 deg fan",
            he.propose_pose_set(ref, PLATE_B.plane, tilt=rad(40.0), standoffs=[0.5, 1.1]),
            FAN40,
            False,
        ),
        (
            "C: tilts 40 deg x4 at 0.5 and 1.1 m, 120 deg fan (recommended)",
            he.propose_pose_set(ref, PLATE_B.plane, tilt=rad(40.0), standoffs=[0.5, 1.1]),
            FAN120,
            True,
        ),
    ]


def errors(m: Mounting) -> np.ndarray:
    """|x, y, z| (m) and the rotation vector of R_m R_true^T (rad), both against the truth."""
    return np.concatenate([m.offset - TRUE.offset, he.rotation_error(m, TRUE)])


def rpy_errors(m: Mounting) -> np.ndarray:
    d = np.array([m.roll - TRUE.roll, m.pitch - TRUE.pitch, m.yaw - TRUE.yaw])
    return (d + np.pi) % (2 * np.pi) - np.pi


def fmt(v, unit):
    return f"{v * 1e3:.3f}" if unit == "mm" else f"{math.degrees(v):.4f}"


def run_set(label, poses, fan):
    obs = he.observability(poses, PLATE_B, NOMINAL, beam_angles=fan, wrist_angles=PSI)
    results, cpu = [], []
    for seed in range(SEEDS):
        sweeps = sweeps_at_poses(
            PLATE_B, poses, TRUE, NOISE, seed=seed, beam_angles=fan, wrist_angles_=PSI
        )
        c0 = time.process_time()
        results.append(he.calibrate_mounting(sweeps, NOMINAL))
        cpu.append(time.process_time() - c0)
    errs = np.abs(np.array([errors(r.mounting) for r in results]))
    std = np.array([r.std for r in results]).mean(axis=0)
    times = np.array([r.solve_time for r in results])
    rows = []
    ok = True
    for i, name in enumerate(NAMES):
        unit = "mm" if i < 3 else "deg"
        target = TARGET_OFFSET if i < 3 else TARGET_ANGLE
        met = errs[:, i].max() <= target
        ok &= bool(met)
        rows.append(
            [
                f"{name} [{unit}]",
                fmt(obs.parameter_std[i], unit) if np.isfinite(obs.parameter_std[i]) else "inf",
                fmt(std[i], unit),
                fmt(errs[:, i].mean(), unit),
                fmt(errs[:, i].max(), unit),
                fmt(target, unit),
                "met" if met else "NOT met",
            ]
        )
    unobs = sorted({u for r in results for u in r.unobservable})
    print_table(
        f"{label}: {len(poses)} poses, {results[0].num_beams} beams, {SEEDS} seeds; "
        f"check before measuring: {'observable' if obs.observable else 'NOT observable'}"
        f"{'' if obs.observable else ' ' + str(list(obs.unobservable))}",
        ["parameter", "predicted σ", "reported σ", "mean |err|", "max |err|", "target", ""],
        rows,
    )
    print(
        f"  held at nominal (unobservable) in some seed: {unobs or 'none'}; calibrate_mounting "
        f"time median {np.median(times):.2f} s, max {times.max():.2f} s wall, "
        f"{np.median(cpu):.2f} s CPU (all threads) "
        f"(rms residual {np.mean([r.rms_residual for r in results]) * 1e3:.2f} mm)"
    )
    return ok, results


def normal_errors(calibrated):
    """Mean angle (rad) between the PCA normal and the truth per theta_p for the true, the
    calibrated (one per seed) and the nominal mounting, on the same ranges (paired)."""
    psi = wrist_angles(math.radians(10.0))  # the paper's simulation: a full turn, 36 scans
    a = paper_beam_angles()
    out = []
    for tilt in TILTS_P:
        plate = Plate.paper(math.radians(tilt), 0.8, size=(0.0, 0.0))
        e = {"true": [], "calibrated": [], "nominal": []}
        for k, cal in enumerate(calibrated):
            lrf = LrfModel(plate, TRUE, noise=NOISE, seed=10_000 + k)
            for _ in range(NORMAL_TRIALS):
                r = lrf.measure(a, psi).ranges
                for key, m in (("true", TRUE), ("calibrated", cal), ("nominal", NOMINAL)):
                    est = fit_plane(scans_to_sweep(r, a, psi, m), "pca")
                    e[key].append(angle_between_normals(est.normal, plate.normal))
        out.append((tilt, {k: np.array(v) for k, v in e.items()}))
    return out


def main() -> int:
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores shared; times move with it)")
    print(
        "true mounting: nominal + 3 mm in x, y, z and 1 deg in roll, pitch, yaw; as a rotation "
        f"vector about x_w, y_w, z_w: "
        f"{np.round(np.degrees(he.rotation_error(TRUE, NOMINAL)), 4).tolist()} deg"
    )
    # Warm-up: the first call imports scipy.optimize (~1-2 s), not part of a solve.
    first = pose_sets()[0]
    he.calibrate_mounting(
        sweeps_at_poses(PLATE_B, first[1], TRUE, NOISE, beam_angles=first[2], wrist_angles_=PSI),
        NOMINAL,
    )
    ok_rec = False
    rec_results = None
    for label, poses, fan, recommended in pose_sets():
        ok, results = run_set(label, poses, fan)
        if recommended:
            ok_rec, rec_results = ok, results

    rpy = np.abs(np.array([rpy_errors(r.mounting) for r in rec_results]))
    print_table(
        "C as roll/pitch/yaw (not targets: 1 deg from the gimbal lock, roll and yaw amplify a "
        "turn about x_w 57x)",
        ["angle", "mean |err| [deg]", "max |err| [deg]"],
        [
            [n, f"{math.degrees(rpy[:, i].mean()):.4f}", f"{math.degrees(rpy[:, i].max()):.4f}"]
            for i, n in enumerate(("roll", "pitch", "yaw"))
        ],
    )

    rows = []
    ok_normal = True
    for tilt, e in normal_errors([r.mounting for r in rec_results]):
        ratio = e["calibrated"].mean() / e["true"].mean()
        met = ratio <= TARGET_NORMAL_RATIO
        ok_normal &= bool(met)
        rows.append(
            [
                f"{tilt:.0f}",
                f"{math.degrees(e['true'].mean()):.4f}",
                f"{math.degrees(e['calibrated'].mean()):.4f}",
                f"{math.degrees(e['nominal'].mean()):.4f}",
                f"{ratio:.3f}",
                f"{math.degrees(e['nominal'].max()):.3f}",
                "met" if met else "NOT met",
            ]
        )
    print_table(
        f"plane normal error, paper sweep (36 x 114, PCA), {SEEDS} calibrations x "
        f"{NORMAL_TRIALS} sweeps per θp, same ranges for each mounting; target (b)/(a) <= "
        f"{TARGET_NORMAL_RATIO:.2f}",
        [
            "θp [deg]",
            "(a) true [deg]",
            "(b) calibrated [deg]",
            "(c) nominal [deg]",
            "(b)/(a)",
            "(c) max [deg]",
            "",
        ],
        rows,
    )
    # The verdicts go to bench/common's record too, so `make bench`'s summary lists them (and
    # a miss here fails `make bench`).
    target(
        "bench_handeye",
        "recommended pose set (C): every mounting parameter within its target over the seeds",
        MET if ok_rec else NOT_MET,
    )
    target(
        "bench_handeye",
        f"the calibrated normal error within {TARGET_NORMAL_RATIO}x that with the true mounting",
        MET if ok_normal else NOT_MET,
    )
    return exit_status("bench_handeye")


if __name__ == "__main__":
    sys.exit(main())
