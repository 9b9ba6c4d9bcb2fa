"""The continuous sweep offline, through the pure core only (no graph): what sim_node would
publish (hlrf_sim.recording: scans at 40 Hz stamped at their first beam, joint states at 50 Hz)
assembled by hlrf_perception.continuous. The offline half of `make bench BENCH=continuous`.

(1) interpolation of the joint stream against the sim's analytic trapezoid (2 rad/s, 8 rad/s²);
(2) what 1 ms of scan-to-joint latency does to the normal at 2 rad/s, noise-free;
(3) continuous 0..300° at 2 rad/s against stop-and-go at Δθw = 10° (31 stops), 20 seeds,
    ±10 mm uniform noise, 40° fan, 25 ms scans;
(4) the latency estimator (forth and back) for an injected latency of 0, 1, 5 ms;
(5) the cost of assembling a continuous sweep.

Run: make bench BENCH=continuous_core   (or scripts/run.sh python bench/bench_continuous_core.py)
Options: --seeds N (default 20).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import median_time, print_table  # noqa: E402
from hlrf_geometry.geometry import angle_between_normals, plane_angle  # noqa: E402
from hlrf_perception.continuous import (  # noqa: E402
    HERMITE_JUMP_CONSTANT,
    ContinuousSweepAssembler,
    JointStream,
    LatencyUnobservableError,
    estimate_latency,
    normal_azimuth,
)
from hlrf_perception.estimators import fit_plane  # noqa: E402
from hlrf_perception.sweep import SweepAssembler  # noqa: E402
from hlrf_sim.recording import record_motion, record_stops  # noqa: E402
from hlrf_sim.sim import SimConfig, Simulation  # noqa: E402
from hlrf_sim.wrist import WristModel  # noqa: E402

END = math.radians(300.0)
TILTS = (0.0, 10.0, 20.0, 30.0)
JOINT_PHASE = 0.0037  # the joint timer's phase against the scan timer (s)
DXL_VEL_UNIT = 0.229 * 2.0 * math.pi / 60.0  # Dynamixel present-velocity unit (rad/s)
DXL_TICK = 2.0 * math.pi / 4096.0  # Dynamixel X position resolution (rad)


def sim_for(tilt_deg, noise="uniform", seed=0, **kw):
    cfg = SimConfig(plate_tilt=math.radians(tilt_deg), noise=noise, seed=seed, **kw)
    return cfg, Simulation(cfg)


def assembler(cfg, scans, **kw):
    asm = ContinuousSweepAssembler(mounting=cfg.mounting(), **kw)
    for s in scans:
        asm.add_scan(
            s["ranges"],
            s["angle_min"],
            s["angle_increment"],
            s["stamp"],
            s["time_increment"],
            s["range_min"],
            s["range_max"],
        )
    return asm


def deg(x):
    return math.degrees(x)


# -- (1) ------------------------------------------------------------------------------------


def bench_interpolation():
    rows = []
    h, amax = 0.02, 8.0
    err = {"hermite": [], "linear": [], "hermite, velocity in Dynamixel units": []}
    for phase in np.linspace(0.0, h, 40, endpoint=False):
        w = WristModel(2.0, amax, 0.05, 0.0, END)
        w.command(END, 1.0)
        ts = 0.5 + phase + h * np.arange(int((w.motion_end + 0.5) / h))
        p, v = w.positions(ts), w.velocities(ts)
        t = np.linspace(1.0, w.motion_end + 0.1, 100001)
        truth = w.positions(t)
        js = JointStream(ts, p, v)
        jq = JointStream(ts, p, np.round(v / DXL_VEL_UNIT) * DXL_VEL_UNIT)
        err["hermite"].append(np.abs(js.angles_at(t, "hermite").angles - truth).max())
        err["linear"].append(np.abs(js.angles_at(t, "linear").angles - truth).max())
        err["hermite, velocity in Dynamixel units"].append(
            np.abs(jq.angles_at(t).angles - truth).max()
        )
    bounds = {
        "hermite": HERMITE_JUMP_CONSTANT * amax * h * h,
        "linear": amax * h * h / 8.0,
        "hermite, velocity in Dynamixel units": math.nan,
    }
    for k, e in err.items():
        e = np.array(e)
        b = bounds[k]
        rows.append(
            [
                k,
                f"{e.max() * 1e3:.4f}",
                f"{np.median(e) * 1e3:.4f}",
                "-" if math.isnan(b) else f"{b * 1e3:.4f}",
            ]
        )
    print_table(
        "(1) wrist angle from 50 Hz joint states against the analytic trapezoid "
        "(0..300°, 2 rad/s, 8 rad/s², 40 sample phases)",
        ["interpolation", "max error [mrad]", "median of max [mrad]", "bound [mrad]"],
        rows,
    )


# -- (2) ------------------------------------------------------------------------------------


def bench_latency_effect(latency=1e-3):
    rows = []
    for tilt in TILTS:
        cfg, sim = sim_for(tilt, noise="none", joint_stamp_offset=latency)
        rec = record_motion(sim, END, 1.0, joint_phase=JOINT_PHASE)
        asm = assembler(cfg, rec.scans)
        js = JointStream(*rec.joints())
        right, _ = asm.sweep(js, latency=latency)
        wrong, rep = asm.sweep(js, latency=0.0)
        n_ok, n_bad = fit_plane(right, "pca").normal, fit_plane(wrong, "pca").normal
        truth = sim.plate.normal
        d_az = normal_azimuth(n_bad)[0] - normal_azimuth(n_ok)[0]
        rows.append(
            [
                f"{tilt:.0f}",
                "undefined" if tilt == 0 else f"{deg(d_az):+.4f}",
                f"{deg(-rep.mean_velocity * latency):+.4f}",
                f"{deg(angle_between_normals(n_ok, truth)):.2e}",
                f"{deg(angle_between_normals(n_bad, truth)):.4f}",
                f"{deg(rep.mean_velocity * latency * math.sin(math.radians(tilt))):.4f}",
                f"{deg(plane_angle(n_bad) - plane_angle(n_ok)):+.2e}",
            ]
        )
    print_table(
        f"(2) {latency * 1e3:g} ms of latency at 2 rad/s (0..300°, noise-free, 115 scans): "
        "the normal turns about z_w",
        [
            "θp [deg]",
            "Δazimuth [deg]",
            "-ω̄·L [deg]",
            "error, right latency [deg]",
            "error, 1 ms off [deg]",
            "ω̄·L·sin θp [deg]",
            "Δθn [deg]",
        ],
        rows,
    )
    print("  ω̄: the mean wrist velocity over the kept beams (1.82 rad/s: the ramps lower it);")
    print("  error: angle between fitted and true normal.")


# -- (3) ------------------------------------------------------------------------------------


def stats(x):
    x = np.asarray(x)
    e, s = float(np.mean(x)), float(np.std(x, ddof=1))
    return e, s, abs(e) + s


def bench_accuracy(seeds):
    stops = np.radians(np.arange(0.0, 301.0, 10.0))
    rows_a, rows_b = [], []
    times = {}
    for tilt in TILTS:
        names = ("continuous", "continuous (linear)", "continuous (Dynamixel units)")
        res = {k: [] for k in (*names, "stop-and-go")}
        dth = {k: [] for k in res}
        info = {}
        for seed in range(seeds):
            cfg, sim = sim_for(tilt, seed=seed)
            rec = record_motion(sim, END, 1.0, joint_phase=JOINT_PHASE)
            truth = sim.plate.normal
            asm = assembler(cfg, rec.scans)
            t, p, v = rec.joints()
            js = JointStream(t, p, v)
            # as wrist_node reports a Dynamixel X: 4096 ticks per turn, 0.229 rpm units
            jq = JointStream(
                t, np.round(p / DXL_TICK) * DXL_TICK, np.round(v / DXL_VEL_UNIT) * DXL_VEL_UNIT
            )
            for name, interp, stream in zip(
                names, ("hermite", "linear", "hermite"), (js, js, jq), strict=True
            ):
                sw, rep = asm.sweep(stream, interpolation=interp)
                est = fit_plane(sw, "pca")
                res[name].append(angle_between_normals(est.normal, truth))
                dth[name].append(est.plane_angle - math.radians(tilt))
            info["continuous"] = (rep.scans_used, rep.beams_kept)
            times["continuous"] = rec.duration
            cfg, sim = sim_for(tilt, seed=seed)
            rs = record_stops(
                sim, stops, 1.0, joint_phase=JOINT_PHASE, hold_for_joint_sample=False
            )
            old = SweepAssembler(mounting=cfg.mounting())
            for s in rs.scans:
                old.add_scan(
                    s["ranges"],
                    s["angle_min"],
                    s["angle_increment"],
                    s["wrist_angle"],
                    s["range_min"],
                    s["range_max"],
                )
            sw = old.sweep()
            est = fit_plane(sw, "pca")
            res["stop-and-go"].append(angle_between_normals(est.normal, truth))
            dth["stop-and-go"].append(est.plane_angle - math.radians(tilt))
            info["stop-and-go"] = (len(rs.scans), len(sw))
            times["stop-and-go"] = rs.duration
        for name in res:
            e, s, m = stats(res[name])
            e2, s2, m2 = stats(dth[name])
            scans, pts = info.get(name, info["continuous"])
            rows_a.append(
                [
                    f"{tilt:.0f}",
                    name,
                    scans,
                    pts,
                    f"{deg(e):.4f}",
                    f"{deg(s):.4f}",
                    f"{deg(m):.4f}",
                ]
            )
            rows_b.append(
                [f"{tilt:.0f}", name, f"{deg(e2):+.4f}", f"{deg(s2):.4f}", f"{deg(m2):.4f}"]
            )
    print_table(
        f"(3a) accuracy, {seeds} seeds, ±10 mm uniform, 40° fan, 25 ms scans, 0..300°: "
        "error = angle between fitted and true normal (pca)",
        ["θp [deg]", "sweep", "scans", "points", "Eθ [deg]", "σθ [deg]", "|Eθ|+σθ [deg]"],
        rows_a,
    )
    print_table(
        "(3b) the same sweeps, the paper's error θn − θp (folded at θp = 0)",
        ["θp [deg]", "sweep", "Eθ [deg]", "σθ [deg]", "|Eθ|+σθ [deg]"],
        rows_b,
    )
    print(
        f"  modelled sweep time (command to motion end / to the last stop's scan and joint "
        f"sample): continuous 2 rad/s {times['continuous']:.2f} s, stop-and-go 31 stops "
        f"{times['stop-and-go']:.2f} s (the wrist model, no graph latencies)"
    )


# -- (4) ------------------------------------------------------------------------------------


def forth_and_back(cfg, sim):
    r = record_motion(sim, END, 1.0, joint_phase=JOINT_PHASE)
    n = len(r.scans)
    r = record_motion(sim, 0.0, r.t_end + 0.2, joint_phase=JOINT_PHASE, recording=r)
    return assembler(cfg, r.scans[:n]), assembler(cfg, r.scans[n:]), JointStream(*r.joints())


def bench_latency_estimator(seeds):
    rows = []
    # Each row its own seeds: the estimate is shift-equivariant, so the same seeds would give
    # the same error for every injected latency.
    for row, (tilt, lat) in enumerate(
        [(20.0, 0.0), (20.0, 1e-3), (20.0, 5e-3), (10.0, 1e-3), (30.0, 1e-3)]
    ):
        err, sig, its = [], [], []
        for seed in range(1000 * row, 1000 * row + seeds):
            cfg, sim = sim_for(tilt, seed=seed, joint_stamp_offset=lat)
            est = estimate_latency(*forth_and_back(cfg, sim))
            err.append(est.latency - lat)
            sig.append(est.sigma)
            its.append(est.iterations)
        err, sig = np.array(err), np.array(sig)
        z = err / sig
        rows.append(
            [
                f"{tilt:.0f}",
                f"{lat * 1e3:g}",
                f"{err.mean() * 1e3:+.3f}",
                f"{err.std(ddof=1) * 1e3:.3f}",
                f"{np.abs(err).max() * 1e3:.3f}",
                f"{sig.mean() * 1e3:.3f}",
                f"{z.std(ddof=1):.2f}",
                f"{np.mean(its):.1f}",
            ]
        )
    refused = 0
    for seed in range(seeds):
        cfg, sim = sim_for(0.0, seed=seed, joint_stamp_offset=1e-3)
        try:
            estimate_latency(*forth_and_back(cfg, sim))
        except LatencyUnobservableError:
            refused += 1
    print_table(
        f"(4) latency estimator, one sweep 0..300° and back at 2 rad/s, {seeds} seeds, "
        "±10 mm uniform (pca)",
        [
            "θp [deg]",
            "injected [ms]",
            "mean error [ms]",
            "std [ms]",
            "max |error| [ms]",
            "stated σ [ms]",
            "std(error/σ)",
            "iterations",
        ],
        rows,
    )
    print(f"  θp = 0: refused (LatencyUnobservableError) in {refused} of {seeds} seeds")
    cfg, sim = sim_for(20.0, noise="none", joint_stamp_offset=1e-3)
    est = estimate_latency(*forth_and_back(cfg, sim))
    print(
        f"  noise-free, θp = 20°, 1 ms injected: error {(est.latency - 1e-3) * 1e9:+.1f} ns "
        f"after {est.iterations} iterations"
    )


# -- (5) ------------------------------------------------------------------------------------


def bench_cost():
    cfg, sim = sim_for(20.0, seed=0)
    rec = record_motion(sim, END, 1.0, joint_phase=JOINT_PHASE)
    asm = assembler(cfg, rec.scans)
    js = JointStream(*rec.joints())
    cfg2, sim2 = sim_for(20.0, seed=0)
    rs = record_stops(sim2, np.radians(np.arange(0.0, 301.0, 10.0)), 1.0)
    old = SweepAssembler(mounting=cfg2.mounting())
    for s in rs.scans:
        old.add_scan(s["ranges"], s["angle_min"], s["angle_increment"], s["wrist_angle"])
    t_c = median_time(lambda: asm.sweep(js), repeat=200, warmup=10)
    t_s = median_time(old.sweep, repeat=200, warmup=10)
    sw, _ = asm.sweep(js)
    t_fit = median_time(lambda: fit_plane(sw, "pca"), repeat=200, warmup=10)
    print_table(
        "(5) cost, median of 200 (shared 2-core machine)",
        ["step", "beams", "time [ms]", "per beam [µs]"],
        [
            [
                "ContinuousSweepAssembler.sweep (115 scans)",
                len(sw),
                f"{t_c * 1e3:.2f}",
                f"{t_c / len(sw) * 1e6:.3f}",
            ],
            [
                "SweepAssembler.sweep (31 stops), baseline",
                len(old.sweep()),
                f"{t_s * 1e3:.2f}",
                f"{t_s / len(old.sweep()) * 1e6:.3f}",
            ],
            ["pca fit of the continuous sweep", len(sw), f"{t_fit * 1e3:.2f}", "-"],
        ],
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    args, _ = ap.parse_known_args(argv)  # run_all.py passes its own arguments through
    t0 = time.perf_counter()
    bench_interpolation()
    bench_latency_effect()
    bench_accuracy(args.seeds)
    bench_latency_estimator(args.seeds)
    bench_cost()
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
