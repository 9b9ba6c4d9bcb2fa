"""Time and angular error of every plane estimator (hlrf_perception.estimators) on the paper's
simulated 4104-point sweeps, beside the paper's times and beside Open3D's
PointCloud.segment_plane and pyransac3d's Plane().fit run in the same process.

Clouds: the paper's Sec. 3.1 set-up (114 beams in 40 deg at 360/1024, d = 115 mm, plate 800 mm
away tilted by theta_p = 0, 10, 20, 30 deg about x_w, Delta theta_w = 10 deg: 36 x 114 = 4104
points), range noise uniform in +-10 mm; and the same with 10 % of the ranges replaced by values
50-300 mm in front of or behind the plate. Every method sees the same seeded clouds (trial t of
tilt theta_p and variant v is drawn from default_rng([seed, v, theta_p, t])), and the methods of
one group run on each cloud in turn (the order rotating from cloud to cloud), so that a change of
the machine's load hits them alike and their times pair up call by call.

Resources: one core each: Open3D runs with OMP_NUM_THREADS=1 unless --peer-threads says
otherwise (with OpenMP's default it ran 4x slower on the shared 2-core machine, 4.9 vs 1.3 ms).

Input: the peers get the points only. So does "msac (points only)" (an (n, 3) array: its refit
takes each point's beam as the ray from the frame origin, the wrist, and fits in range space, as
an LRF's noise lies along its beams; until 2026-12-22 it was orthogonal least squares, 0.015°
less accurate than Open3D's regression refit on clean sweeps), the like-for-like row that the
Open3D targets use. Our estimators
that are given the Sweep also use each point's beam (origin, direction): the range-space refits
(range_ml, msac's default) use the sensor model, which Open3D cannot; they are reported as their
own rows, not as the comparison.

Error, as in the paper: E_theta = mean of theta_n - theta_p over the trials, sigma_theta its
standard deviation, reported as |E_theta| + sigma_theta in degrees, and its mean over the four
theta_p. Intervals (95 %): for accuracy a bootstrap over the trials (2000 resamples of the trials
of each theta_p, the same resamples for the two methods of a comparison, percentile interval of
the difference of their mean |E_theta| + sigma_theta); for time the distribution-free interval of
a median (order statistics), for a comparison of the median of the call-by-call time ratio.
Verdicts: "met", "not met", or "tie within noise" when the interval contains the boundary.

Each peer runs with the threshold its docs suggest (both use 0.01 m in their examples) and with
the best threshold of a sweep over a grid (THRESHOLDS_MM), chosen per variant on clouds of other
seeds than the table's (so the choice is not fitted to the table); the best must lie strictly
inside the grid, or the benchmark fails. Our msac keeps its default threshold (2 sigma of the
sensor's noise): it is not tuned on the clouds.

The peers are benchmark-only (requirements-bench.txt, `make bench-deps`, installed under
.venv/bench); without them their rows say "not installed". Exit status 1 when a target is not
met.

Run: make bench BENCH=estimators   (HLRF_BENCH_QUICK=1 for --quick; ~6 min by default)
  or scripts/run.sh python bench/bench_estimators.py [--quick] [--trials N] [--no-peers]
"""

from __future__ import annotations

import argparse
import math
import os
import random
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import (  # noqa: E402
    MET,
    NOT_MET,
    TIE,
    add_bench_site,
    exit_status,
    limit_verdict,
    median_ci,
    print_table,
    target,
)
from hlrf_geometry.geometry import (  # noqa: E402
    Mounting,
    PlaneModel,
    Sweep,
    beam_angles,
    beam_rays,
    paper_beam_count,
    plane_angle,
    ray_plane_ranges,
    scans_to_sweep,
    wrist_angles,
)
from hlrf_perception.estimators import fit_plane  # noqa: E402

PAPER_TIME_S = {"hough": 95.5318, "ransac": 0.4129, "pca": 0.0570}  # Sec. 4.3, 3.3 GHz quad core
TILTS_DEG = (0.0, 10.0, 20.0, 30.0)
VARIANTS = ("uniform ±10 mm", "uniform ±10 mm + 10% outliers")
DOC_THRESHOLD = 0.01  # m: Open3D's plane-segmentation tutorial and pyransac3d's README
# Open3D's grid reaches far past the noise (+-10 mm): with few outliers its best is wide.
# pyransac3d's (0.2 s a fit) stops at 50 mm, far above its best (7.5-10 mm).
THRESHOLDS_MM = {
    "open3d": (3.0, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 30.0, 50.0, 75.0, 100.0, 150.0, 200.0),
    "pyransac3d": (3.0, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 30.0, 50.0),
}
BOOT = 2000  # bootstrap resamples
BENCH = "bench_estimators"


class Clouds:
    """The seeded paper clouds."""

    def __init__(self, seed: int):
        self.seed = seed
        self.a = beam_angles(paper_beam_count(math.radians(40.0)))
        self.psi = wrist_angles(math.radians(10.0))
        self.mounting = Mounting()
        self.o, self.u = beam_rays(self.a, self.psi, self.mounting)
        self.r0 = {
            t: ray_plane_ranges(self.o, self.u, PlaneModel.paper(math.radians(t)))
            for t in TILTS_DEG
        }

    def get(self, variant: int, tilt_deg: float, trial: int) -> Sweep:
        rng = np.random.default_rng([self.seed, variant, int(round(tilt_deg * 100)), trial])
        r0 = self.r0[tilt_deg]
        r = r0 + rng.uniform(-0.010, 0.010, r0.shape)
        if variant == 1:
            flat = r.reshape(-1)
            k = flat.size
            bad = rng.choice(k, int(round(0.10 * k)), replace=False)
            flat[bad] = r0.reshape(-1)[bad] + rng.choice([-1.0, 1.0], bad.size) * rng.uniform(
                0.05, 0.30, bad.size
            )
        return scans_to_sweep(r, self.a, self.psi, self.mounting)


# ------------------------------------------------------------------------------------------
# The methods: each is fn(sweep, trial) -> unit normal (any sign).


def ours(method, points_only=False, **options):
    seeded = method in ("ransac", "msac")

    def run(sweep, trial):
        extra = {"seed": trial} if seeded else {}
        data = sweep.points if points_only else sweep
        return fit_plane(data, method, **options, **extra).normal

    return run


def open3d_fn(threshold):
    import open3d as o3d

    def run(sweep, trial):
        o3d.utility.random.seed(trial)
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sweep.points))
        model, _ = pc.segment_plane(distance_threshold=threshold, ransac_n=3, num_iterations=1000)
        return np.asarray(model[:3], dtype=float)

    return run


def pyransac3d_fn(threshold):
    import pyransac3d

    def run(sweep, trial):
        random.seed(trial)  # pyransac3d samples with the random module
        eq, _ = pyransac3d.Plane().fit(sweep.points, thresh=threshold, maxIteration=1000)
        return np.asarray(eq[:3], dtype=float)

    return run


# ------------------------------------------------------------------------------------------
# Running and scoring


def evaluate(clouds, fns, variant, trials, trial0=0):
    """Runs every method of ``fns`` ({label: fn}) on the same clouds, in turn per cloud with the
    order rotating. Returns {label: (errors, times)}, both (len(TILTS_DEG), trials): the signed
    error theta_n - theta_p in degrees and the call's wall time in s."""
    labels = list(fns)
    shape = (len(TILTS_DEG), trials)
    err = {k: np.empty(shape) for k in labels}
    tim = {k: np.empty(shape) for k in labels}
    for ti, tilt in enumerate(TILTS_DEG):
        for i in range(trials):
            sweep = clouds.get(variant, tilt, trial0 + i)
            r = (ti * trials + i) % len(labels)
            for k in labels[r:] + labels[:r]:
                t0 = time.perf_counter()
                n = fns[k](sweep, trial0 + i)
                tim[k][ti, i] = time.perf_counter() - t0
                err[k][ti, i] = math.degrees(plane_angle(n / np.linalg.norm(n))) - tilt
    return {k: (err[k], tim[k]) for k in labels}


def per_tilt_score(e):
    """|E_theta| + sigma_theta per theta_p (deg), e of shape (tilts, trials)."""
    sd = e.std(axis=-1, ddof=1) if e.shape[-1] > 1 else np.zeros(e.shape[:-1])
    return np.abs(e.mean(axis=-1)) + sd


def boot_scores(errs, rng, boot=BOOT):
    """Bootstrap of the mean over theta_p of |E_theta| + sigma_theta for each array of
    ``errs`` (same shape (tilts, trials)), with the same resamples for all: (boot, len(errs))."""
    tilts, n = errs[0].shape
    out = np.zeros((boot, len(errs)))
    for t in range(tilts):
        idx = rng.integers(0, n, (boot, n))
        for j, e in enumerate(errs):
            x = e[t][idx]
            out[:, j] += np.abs(x.mean(axis=1)) + x.std(axis=1, ddof=1)
    return out / tilts


def score_ci(e, rng):
    b = boot_scores([e], rng)[:, 0]
    return float(per_tilt_score(e).mean()), *np.percentile(b, [2.5, 97.5]).tolist()


def compare(a, b, rng):
    """Method a against method b on the same clouds: (accuracy difference a - b of mean
    |E_theta| + sigma_theta with its bootstrap interval, median time ratio a/b call by call with
    its interval)."""
    (ea, ta), (eb, tb) = a, b
    d = boot_scores([ea, eb], rng)
    diff = float(per_tilt_score(ea).mean() - per_tilt_score(eb).mean())
    acc = (diff, *np.percentile(d[:, 0] - d[:, 1], [2.5, 97.5]).tolist())
    return acc, median_ci(ta / tb)


def faster_at_equal_or_better_accuracy(acc, ratio):
    """The verdict of "a is faster than b at equal or better accuracy"."""
    worse, faster, slower = acc[1] > 0, ratio[2] < 1, ratio[1] > 1
    if worse or slower:
        return NOT_MET
    return MET if faster else TIE


def fmt_ci(v, lo, hi, digits=4, scale=1.0, signed=False):
    f = f"{{:{'+' if signed else ''}.{digits}f}}"
    return f"{f.format(v * scale)} [{f.format(lo * scale)}, {f.format(hi * scale)}]"


def best_threshold(clouds, make, variant, trials, grid):
    """The threshold of ``grid`` (mm) with the smallest mean |E|+sigma over the tilts, on trials
    1_000_000.. (other clouds than the table's)."""
    scores = {}
    for mm in grid:
        res = evaluate(clouds, {mm: make(mm / 1000.0)}, variant, trials, trial0=1_000_000)
        scores[mm] = float(per_tilt_score(res[mm][0]).mean())
    best = min(scores, key=scores.get)
    return best / 1000.0, scores


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--quick", action="store_true", help="small Monte Carlo (~1.5 min): 100/30/5 trials"
    )
    ap.add_argument(
        "--trials",
        type=int,
        default=None,
        help="trials per tilt for the fast methods (default 1000)",
    )
    ap.add_argument(
        "--slow-trials",
        type=int,
        default=None,
        help="trials per tilt for hough/minimax (default 300)",
    )
    ap.add_argument(
        "--pyransac3d-trials",
        type=int,
        default=None,
        help="trials per tilt for pyransac3d (default 20: ~0.2 s a fit)",
    )
    ap.add_argument(
        "--sweep-trials",
        type=int,
        default=None,
        help="trials per tilt per threshold in the peers' sweep (default 40; pyransac3d a tenth)",
    )
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--no-peers", action="store_true", help="skip Open3D and pyransac3d")
    ap.add_argument(
        "--peer-threads",
        type=int,
        default=1,
        help="OpenMP threads for Open3D (default 1: one core each, like our estimators; 0: "
        "OpenMP's default, one per core, which on a shared machine made it 4x slower)",
    )
    args, extra = ap.parse_known_args(argv)
    if any(a.startswith("-") for a in extra):
        ap.error(f"unrecognized arguments: {' '.join(extra)}")
    fast = args.trials or (100 if args.quick else 1000)
    slow = args.slow_trials or (30 if args.quick else 300)
    pyr = args.pyransac3d_trials or (5 if args.quick else 20)
    sweep_trials = args.sweep_trials or (10 if args.quick else 40)

    if args.peer_threads > 0:
        os.environ["OMP_NUM_THREADS"] = str(args.peer_threads)  # read when Open3D loads
    add_bench_site()
    peers = {}
    if not args.no_peers:
        for name in ("open3d", "pyransac3d"):
            try:
                __import__(name)
            except ImportError:
                continue
            from importlib import metadata

            peers[name] = "?"
            for dist in ({"open3d": "open3d-cpu"}.get(name, name), name):
                try:
                    peers[name] = metadata.version(dist)
                    break
                except metadata.PackageNotFoundError:
                    pass

    clouds = Clouds(args.seed)
    rng = np.random.default_rng([args.seed, 99])  # the bootstrap's
    load = os.getloadavg()
    print(
        f"4104-point paper clouds (θp = 0/10/20/30°, Δθw = 10°), seed {args.seed}; "
        f"trials per θp: {fast} fast / {slow} hough, minimax / {pyr} pyransac3d; "
        f"load average {load[0]:.2f} on {os.cpu_count()} cores"
    )
    print(
        "peers: "
        + (", ".join(f"{k} {v}" for k, v in peers.items()) or "none installed (make bench-deps)")
        + f"; Open3D threads: {os.environ.get('OMP_NUM_THREADS', 'OpenMP default (one per core)')}"
    )

    MSAC_PTS = "msac (points only, ray refit)"
    MSAC_ML = "msac (Sweep: range_ml refit, sensor model)"
    RANGE_ML = "range_ml (Sweep: sensor model)"
    HOUGH = "hough (0.01° final, refit)"
    # label -> (fn, trial group, input, threshold)
    methods = {
        "pca (paper's method)": (ours("pca"), "fast", "points", "—"),
        "ransac (paper: N=4, 2σ, no refit)": (ours("ransac"), "fast", "points", "2σ=11.5 mm"),
        MSAC_PTS: (ours("msac", points_only=True), "fast", "points", "2σ=11.5 mm"),
        MSAC_ML: (ours("msac"), "fast", "Sweep", "2σ=11.5 mm"),
        RANGE_ML: (ours("range_ml"), "fast", "Sweep", "—"),
        HOUGH: (ours("hough"), "slow", "points", "2σ=11.5 mm"),
        "hough (accumulator peak only)": (ours("hough", refit=False), "slow", "points", "—"),
        "minimax": (ours("minimax"), "slow", "points", "—"),
    }
    trials_of = {"fast": fast, "slow": slow, "pyr": pyr}
    ok_grid = {}
    for v, vname in enumerate(VARIANTS):
        ms = dict(methods)
        for peer, make, group, tr in (
            ("open3d", open3d_fn, "fast", sweep_trials),
            ("pyransac3d", pyransac3d_fn, "pyr", max(2, sweep_trials // 10)),
        ):
            if peer not in peers:
                continue
            grid = THRESHOLDS_MM[peer]
            best, scores = best_threshold(clouds, make, v, tr, grid)
            mm = best * 1000.0
            inside = grid[0] < mm < grid[-1]
            ok_grid[(peer, v)] = (mm, inside, grid)
            print(
                f"[{vname}] {peer} threshold sweep ({tr} trials per θp), mean |Eθ|+σθ [°]: "
                + ", ".join(f"{k:g} mm {sc:.4f}" for k, sc in scores.items())
                + f"; best {mm:g} mm{'' if inside else ' (AT THE EDGE OF THE GRID)'}"
            )
            name = {"open3d": "Open3D segment_plane", "pyransac3d": "pyransac3d Plane.fit"}[peer]
            for tag, thr in (("docs", DOC_THRESHOLD), ("best of sweep", best)):
                ms[f"{name} ({tag})"] = (make(thr), group, "points", f"{thr * 1000:g} mm")
        res = {}
        for group in ("fast", "slow", "pyr"):
            fns = {k: m[0] for k, m in ms.items() if m[1] == group}
            if fns:
                res.update(evaluate(clouds, fns, v, trials_of[group]))
        table = []
        for label, (_, group, inp, thr) in ms.items():
            e, t = res[label]
            med, lo, hi = median_ci(t)
            sc = score_ci(e, rng)
            table.append(
                [
                    label,
                    inp,
                    thr,
                    trials_of[group],
                    f"{med * 1e3:.3f} [{lo * 1e3:.3f}, {hi * 1e3:.3f}]",
                ]
                + [f"{x:.4f}" for x in per_tilt_score(e)]
                + [fmt_ci(*sc)]
            )
        for name, t in PAPER_TIME_S.items():
            table.append(
                [f"paper Sec. 4.3: {name} (prototype data)", "", "", "", f"{t * 1e3:.0f}"]
                + [""] * 5
            )
        print_table(
            f"{vname}: time of one fit [ms] and |Eθ|+σθ [°] per θp; [95 % intervals]",
            [
                "method",
                "input",
                "threshold",
                "trials",
                "median [ms]",
                "θp=0°",
                "10°",
                "20°",
                "30°",
                "mean [°]",
            ],
            table,
        )
        print(f"\nTargets [{vname}]:")
        for label, limit in ((HOUGH, 0.020), (RANGE_ML, 0.001)):
            ci = median_ci(res[label][1])
            target(
                BENCH,
                f"[{vname}] {label.split(' (')[0]} ≤ {limit * 1e3:g} ms: median "
                f"{fmt_ci(*ci, digits=3, scale=1e3)} ms",
                limit_verdict(ci, limit),
            )
        for peer in ("open3d", "pyransac3d"):
            if (peer, v) in ok_grid:
                mm, inside, grid = ok_grid[(peer, v)]
                target(
                    BENCH,
                    f"[{vname}] {peer}'s best threshold ({mm:g} mm) strictly inside the sweep's "
                    f"grid {grid[0]:g}..{grid[-1]:g} mm",
                    MET if inside else NOT_MET,
                )
        if "open3d" not in peers:
            print("  (skipped) msac vs Open3D: Open3D not installed (make bench-deps)")
            continue
        for tag in ("docs", "best of sweep"):
            key = f"Open3D segment_plane ({tag})"
            thr = ms[key][3]
            for label, is_target in ((MSAC_PTS, True), (MSAC_ML, False)):
                acc, ratio = compare(res[label], res[key], rng)
                text = (
                    f"[{vname}] {label} faster than Open3D ({tag}, {thr}) at equal or better "
                    f"accuracy: time ratio {fmt_ci(*ratio, digits=2)}, mean |Eθ|+σθ "
                    f"{per_tilt_score(res[label][0]).mean():.4f} vs "
                    f"{per_tilt_score(res[key][0]).mean():.4f}°, difference "
                    f"{fmt_ci(*acc, signed=True)}°"
                )
                verdict = faster_at_equal_or_better_accuracy(acc, ratio)
                if is_target:
                    target(BENCH, text, verdict)
                else:
                    print(
                        f"  {'(for reference)':<16}  {text}: {verdict}; uses the sensor model, "
                        "which Open3D cannot (not a like-for-like target)"
                    )
    end = os.getloadavg()[0]
    if max(load[0], end) > 0.5 * (os.cpu_count() or 1):
        print(
            f"\nNote: load average {load[0]:.2f} at the start, {end:.2f} at the end, on "
            f"{os.cpu_count()} cores: other work shared the machine, so the times and the time "
            "verdicts (not the accuracies) are those of a loaded machine"
        )
    return exit_status(BENCH)


if __name__ == "__main__":
    # bench/run_all.py (make bench) leaves its own arguments (benchmark names) in sys.argv:
    # they are ignored; HLRF_BENCH_QUICK=1 adds --quick.
    argv = sys.argv[1:] + (["--quick"] if os.environ.get("HLRF_BENCH_QUICK") else [])
    sys.exit(main(argv))
