"""The paper, reproduced: its simulations (Sec. 3: Table 2, Fig. 3, Table 3, Fig. 5), its prototype
(Sec. 4: Table 4, Fig. 7-8) and its method comparison (Sec. 4.3: Fig. 9, Tables 5-6) with our sim
core (hlrf_sim.paper / world / noise) and estimators (hlrf_perception.estimators), and the
Cramér-Rao bound of each sweep geometry.

    make reproduce                          # full run: writes docs/results.md, docs/results.json,
                                            # docs/results_prototype.json, docs/figures/*.png
    make reproduce REPRODUCE_ARGS=--quick   # fewer trials and cells (CI)
    scripts/run.sh python bench/reproduce.py [--quick] [--seed N] [--out DIR] [--compare OLD.json]

Every Monte Carlo cell is ``trials`` sweeps drawn in one vectorised call (LrfModel.measure with
trials) in chunks of CHUNK, fitted by estimators.fit_planes_batch: pca and range_ml batched across
trials (one batched 3x3 eigenproblem / batched Gauss-Newton), ransac, msac and hough trial by
trial on the first trials of the same clouds (fewer of them: TRIALS_LOOP). Seeds: chunk j of a
cell uses [seed, geometry, noise, step, variant-free, j], the same for every plate angle and every
sim option (common random numbers: curves are smooth and effects are compared on equal noise).

``--compare OLD.json`` compares this run's cells with an earlier results.json and prints how many
agree within 3 Monte Carlo standard errors (the rerun check of docs/results.md).
"""

from __future__ import annotations

import os

# Small matrix products in a loop: one BLAS thread is faster than two fighting for two cores.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from hlrf_alignment.calibration import (  # noqa: E402
    METRICS,
    CalibrationError,
    ErrorCurve,
    tilt_errors,
)
from hlrf_geometry.geometry import plane_angle  # noqa: E402
from hlrf_perception.estimators import fit_plane, fit_planes_batch  # noqa: E402
from hlrf_perception.range_fit import plane_crlb  # noqa: E402
from hlrf_sim.manipulator import ManipulatorModel  # noqa: E402
from hlrf_sim.noise import IncidenceModel  # noqa: E402
from hlrf_sim.paper import (  # noqa: E402
    GEOMETRIES,
    NOISE_READINGS,
    PROTOTYPE_MODEL,
    noise_sigma,
    paper_sweeps,
)
from hlrf_sim.world import MixedPixels, Plate  # noqa: E402

HALF_WIDTH = 0.010  # the paper's "±10 mm"
CHUNK = 128
EM = math.radians(3.0)  # the paper's mechanical error of the manipulator
READINGS = tuple(NOISE_READINGS)  # uniform, gauss3sigma, gauss
GAUSSIAN = ("gauss3sigma", "gauss")
LOOP_METHODS = ("ransac", "msac", "hough")
METHODS = ("pca", "ransac", "hough", "msac", "range_ml")
COARSE = (0.0, 10.0, 20.0, 30.0)  # the paper's θp

# The paper's numbers (its tables are not in the text; these are the ones the text quotes).
PAPER = {
    "table2_max_mean_deg": 0.1167,  # Sec. 3.1: Eθ < 0.1167° for θp 0-30° at Δθw = 10°
    "sim_theta_ref": {30.0: 7.782, 180.0: 3.976},  # Fig. 3 / Fig. 5 at ET = 0.04°
    "sim_et_deg": 0.04,
    "sim_worst_aligned_deg": 3.2637,  # Sec. 3.3: θp = 30°, Δθw = 180°, Em = 3°
    "proto_et_deg": 1.5,
    "proto_theta_ref": {
        ("pca", 30.0): 7.21,
        ("pca", 180.0): 4.316,
        ("ransac", 30.0): 5.98,
        ("hough", 30.0): 1.47,
    },
    # Sec. 4.2, Δθw = 180°: plane angles after one alignment (3° + the error at θp = 10, 20, 30°)
    # and their own maximum errors.
    "proto_aligned_180": (4.9123, 6.2316, 7.3030),
    "proto_aligned_err_180": (1.5435, 1.6391, 1.7168),
    "proto_ransac_worst_aligned_30": 5.6159,
    "times_s": {"hough": 95.5318, "ransac": 0.4129, "pca": 0.0570},
}


def paper_proto_curve_180():
    """The prototype's |Eθ| + σθ at θp = 0, 10, 20, 30° for PCA at Δθw = 180° (Table 4), read
    back from the text: after one alignment the plane angle is Em + the error at θp (so the
    error at 10, 20, 30° is 1.9123, 3.2316, 4.3030°); the three aligned angles and their errors
    lie on the Fig. 8 line between θp = 0 and 10°, whose slope then gives the error at 0°."""
    a, e = PAPER["proto_aligned_180"], PAPER["proto_aligned_err_180"]
    slope = (e[2] - e[0]) / (a[2] - a[0])
    e10 = a[0] - math.degrees(EM)
    return {0.0: e10 - 10.0 * slope, 10.0: e10, 20.0: a[1] - 3.0, 30.0: a[2] - 3.0}, slope


@dataclass
class Config:
    trials: int = 1000  # per cell, pca and range_ml (batched)
    trials_loop: dict = field(default_factory=lambda: {"ransac": 300, "msac": 300, "hough": 100})
    steps: tuple = (30.0, 60.0, 90.0, 120.0, 180.0)  # Table 3 / 4
    fine: tuple = tuple(float(t) for t in range(0, 13)) + (15.0, 20.0, 25.0, 30.0)
    effect_tilts: tuple = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
    seed: int = 0
    quick: bool = False


QUICK = Config(
    trials=300,
    trials_loop={"ransac": 100, "msac": 60, "hough": 20},
    steps=(30.0, 90.0, 180.0),
    fine=(0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 15.0, 20.0, 25.0, 30.0),
    effect_tilts=(0.0, 10.0, 20.0, 30.0),
    quick=True,
)


@dataclass(frozen=True)
class Variant:
    """A set of sim options (hlrf_sim.paper.paper_sweeps keywords) on top of a noise reading."""

    name: str
    label: str
    options: tuple = ()  # (key, value) pairs

    def kwargs(self) -> dict:
        return dict(self.options)


PLAIN = Variant("plain", "no real-LRF effect")


def _index(seq, v):
    return list(seq).index(v)


def draw(geometry, noise, step, tilt_deg, trials, seed, variant=PLAIN, chunk=CHUNK):
    """The sweeps of one cell, chunk by chunk (generator of SweepBatch)."""
    key = [seed, _index(GEOMETRIES, geometry), _index(READINGS, noise), int(round(step * 100))]
    options = {"noise": HALF_WIDTH, **variant.kwargs()}
    for j, start in enumerate(range(0, trials, chunk)):
        yield paper_sweeps(
            math.radians(tilt_deg),
            step,
            min(chunk, trials - start),
            noise_model=noise,
            seed=key + [j],
            geometry=geometry,
            **options,
        )


def fit_options(method, noise):
    """The robust methods' threshold from the noise (2σ, as the paper's RANSAC); a fixed rng."""
    if method in LOOP_METHODS:
        return {"sigma": noise_sigma(noise, HALF_WIDTH), "rng": np.random.default_rng(7)}
    return {}


@dataclass
class CellResult:
    """One Monte Carlo cell: the normals of every method on the same clouds."""

    geometry: str
    noise: str
    variant: Variant
    step: float
    tilt: float
    plane_normal: np.ndarray
    normals: dict  # method -> (T, 3)
    seconds: dict  # method -> fit time per trial (s)
    sweep0: object = None  # one Sweep of the cell, for timing the per-sweep calls

    def errors(self, method, metric):
        """The errors (rad) of the trials whose fit succeeded."""
        n = self.normals[method]
        n = n[np.isfinite(n).all(axis=1)]
        return tilt_errors(n, self.plane_normal, metric)

    def failures(self, method):
        return int((~np.isfinite(self.normals[method]).all(axis=1)).sum())

    def stats(self, method, metric):
        e = np.degrees(self.errors(method, metric))
        m, s = float(e.mean()), float(e.std(ddof=1))
        return {"trials": int(e.size), "mean_deg": m, "sd_deg": s, "max_deg": abs(m) + s}

    def rms(self, method):
        e = np.degrees(self.errors(method, "normal"))
        return float(np.sqrt(np.mean(e * e)))


def run_cell(geometry, noise, step, tilt, cfg: Config, methods=("pca",), variant=PLAIN):
    normals = {m: [] for m in methods}
    seconds = {m: 0.0 for m in methods}
    counts = {m: 0 for m in methods}
    plane, sweep0 = None, None
    for b in draw(geometry, noise, step, tilt, cfg.trials, cfg.seed, variant):
        plane = b.plane
        if sweep0 is None:
            sweep0 = b.sweep(0)
        for m in methods:
            limit = cfg.trials_loop.get(m, cfg.trials)
            take = min(b.trials, limit - counts[m])
            if take <= 0:
                continue
            t0 = time.perf_counter()
            n, _ = fit_planes_batch(
                b.origins,
                b.directions,
                b.ranges[:take],
                m,
                on_error="nan",
                **fit_options(m, noise),
            )
            seconds[m] += time.perf_counter() - t0
            normals[m].append(n)
            counts[m] += take
    return CellResult(
        geometry,
        noise,
        variant,
        step,
        tilt,
        plane.normal,
        {m: np.concatenate(v) for m, v in normals.items()},
        {m: seconds[m] / max(counts[m], 1) for m in methods},
        sweep0,
    )


def aligned_angles(cell: CellResult, method="pca", em=EM, seed=11):
    """The plate angle after one alignment with each trial's measured normal (the manipulator
    model of hlrf_sim: the tool turned onto the normal, missing it by exactly Em in a random
    direction), degrees."""
    plate = Plate.paper(math.radians(cell.tilt), GEOMETRIES[cell.geometry]["distance"])
    arm = ManipulatorModel(plate, em=em, em_mode="fixed", seed=seed)
    out = np.empty(len(cell.normals[method]))
    for t, n in enumerate(cell.normals[method]):
        arm.plate = plate
        res = arm.align(n)
        out[t] = math.degrees(plane_angle(arm.plate.normal)) if res.success else np.nan
    return out


def theta_ref(cells_by_tilt, method, metric, tolerance_deg):
    """θref (deg) from the cells of one curve (dict tilt -> CellResult): the angle where
    |Eθ| + σθ reaches ET (calibration.ErrorCurve.reference_angle, linear between the tilts);
    None if the error at θp = 0 is already above ET; the last tilt if it never reaches it."""
    tilts = sorted(cells_by_tilt)
    st = [cells_by_tilt[t].stats(method, metric) for t in tilts]
    curve = ErrorCurve(
        method,
        math.radians(cells_by_tilt[tilts[0]].step),
        np.radians(tilts),
        np.radians([abs(s["mean_deg"]) for s in st]),
        np.radians([s["sd_deg"] for s in st]),
        st[0]["trials"],
        metric,
    )
    try:
        return math.degrees(curve.reference_angle(math.radians(tolerance_deg)))
    except CalibrationError:
        return None


def theta_ref_se(cells_by_tilt, method, metric, tolerance_deg, resamples=200, seed=5):
    """The Monte Carlo standard error of theta_ref: the spread of θref over bootstrap
    resamples of each tilt's trials (None when most resamples give no θref)."""
    tilts = sorted(cells_by_tilt)
    errs = [np.degrees(cells_by_tilt[t].errors(method, metric)) for t in tilts]
    rng = np.random.default_rng(seed)
    got = []
    for _ in range(resamples):
        mean, sd = [], []
        for e in errs:
            x = e[rng.integers(0, e.size, e.size)]
            mean.append(abs(x.mean()))
            sd.append(x.std(ddof=1))
        curve = ErrorCurve(method, 1.0, np.radians(tilts), np.radians(mean), np.radians(sd), 2)
        try:
            got.append(math.degrees(curve.reference_angle(math.radians(tolerance_deg))))
        except CalibrationError:
            pass
    if len(got) < resamples / 2:
        return None
    return float(np.std(got, ddof=1))


def crlb_deg(geometry, step, tilt, sigma):
    b = paper_sweeps(math.radians(tilt), step, 1, noise=0.0, geometry=geometry)
    cov, _, _ = plane_crlb(b.origins, b.directions, b.plane, sigma)
    return math.degrees(math.sqrt(cov[0, 0] + cov[1, 1]))


# ------------------------------------------------------------------------------------------
# The runs.


class Run:
    """Runs the cells of one reproduction and keeps them (key -> CellResult)."""

    def __init__(self, cfg: Config, progress=None):
        self.cfg = cfg
        self.cells = {}
        self.progress = progress

    def cell(self, geometry, noise, step, tilt, methods=("pca",), variant=PLAIN, trials=None):
        key = (geometry, noise, variant.name, float(step), float(tilt))
        have = self.cells.get(key)
        if have is not None and all(m in have.normals for m in methods):
            return have
        cfg = self.cfg if trials is None else Config(**{**self.cfg.__dict__, "trials": trials})
        res = run_cell(geometry, noise, step, tilt, cfg, methods, variant)
        if have is not None:  # add the new methods to the cell already run (same clouds)
            have.normals.update(res.normals)
            have.seconds.update(res.seconds)
            res = have
        self.cells[key] = res
        if self.progress is not None:
            self.progress.update(1)
        return res

    def curve(self, geometry, noise, step, tilts, methods=("pca",), variant=PLAIN):
        return {t: self.cell(geometry, noise, step, t, methods, variant) for t in tilts}

    def prefetch(self, specs, jobs: int = 2):
        """Runs the cells ``specs`` ((geometry, noise, step, tilt, methods, variant) each) in a
        pool of ``jobs`` processes (one BLAS thread each), largest first, and keeps them."""
        todo = []
        for g, n, s, t, m, v in specs:
            have = self.cells.get((g, n, v.name, float(s), float(t)))
            if have is None or not all(x in have.normals for x in m):
                todo.append((g, n, float(s), float(t), tuple(m), v, self.cfg))
        # Largest first (points per sweep x trials, loops weigh more) for an even finish.
        todo.sort(key=lambda x: -(360.0 / x[2]) * (1 + 5 * sum(m in LOOP_METHODS for m in x[4])))
        if jobs <= 1 or len(todo) <= 1:
            results = map(_compute, todo)
        else:
            import multiprocessing

            pool = multiprocessing.get_context("fork").Pool(jobs)
            results = pool.imap_unordered(_compute, todo, chunksize=1)
        try:
            for res in results:
                key = (res.geometry, res.noise, res.variant.name, res.step, res.tilt)
                have = self.cells.get(key)
                if have is not None:
                    have.normals.update(res.normals)
                    have.seconds.update(res.seconds)
                else:
                    self.cells[key] = res
                if self.progress is not None:
                    self.progress.update(1)
        finally:
            if jobs > 1 and len(todo) > 1:
                pool.close()
                pool.join()


def _compute(spec):
    g, n, s, t, m, v, cfg = spec
    return run_cell(g, n, s, t, cfg, m, v)


def sim_tilts(cfg, step):
    """Coarse tilts for every step, the fine grid too for the curves the paper draws."""
    t = set(COARSE)
    if step in (30.0, 180.0):
        t |= set(cfg.fine)
    return sorted(t)


def effect_variants(quick=False):
    r = math.radians
    mp = MixedPixels(r(1.0), 0.2)
    out = [
        PLAIN,
        Variant("pitch_0.5", "mounting pitch 0.5°", (("mounting_error_rpy", (0.0, r(0.5), 0.0)),)),
        Variant("pitch_1", "mounting pitch 1°", (("mounting_error_rpy", (0.0, r(1.0), 0.0)),)),
        Variant("yaw_2", "mounting yaw 2°", (("mounting_error_rpy", (0.0, 0.0, r(2.0))),)),
        Variant("roll_2", "mounting roll 2°", (("mounting_error_rpy", (r(2.0), 0.0, 0.0)),)),
        Variant(
            "offset_5mm",
            "mounting offset d + 5 mm",
            (("mounting_error_translation", (0.0, 0.005, 0.0)),),
        ),
        Variant(
            "incidence_noise_1",
            "noise × 1/cos γ",
            (("incidence", IncidenceModel(1.0, 0.0)),),
        ),
        Variant(
            "incidence_bias_20mm",
            "range bias 20 mm·(1/cos γ − 1)",
            (("incidence", IncidenceModel(0.0, 0.02)),),
        ),
        Variant(
            "mixed_0.6m",
            "mixed pixels, 0.6 m plate",
            (("plate_size", (0.6, 0.6)), ("mixed_pixels", mp)),
        ),
        Variant(
            "mixed_0.5m",
            "mixed pixels, 0.5 m plate",
            (("plate_size", (0.5, 0.5)), ("mixed_pixels", mp)),
        ),
    ]
    if quick:
        keep = ("plain", "pitch_1", "yaw_2", "incidence_bias_20mm", "mixed_0.5m")
        out = [v for v in out if v.name in keep]
    return out


def model_variant(sigma_scale, pitch_deg, bias_m):
    """The prototype model: Gaussian noise scaled, a mounting pitch, an incidence bias."""
    return Variant(
        "model",
        f"σ = {10 * sigma_scale:.1f} mm, pitch {pitch_deg:.2f}°, "
        f"bias {bias_m * 1000:.0f} mm·(1/cos γ − 1)",
        (
            ("noise", HALF_WIDTH * sigma_scale),
            ("mounting_error_rpy", (0.0, math.radians(pitch_deg), 0.0)),
            ("incidence", IncidenceModel(0.0, bias_m)),
        ),
    )


def fit_prototype(run: Run, trials: int, log=print, jobs: int = 2):
    """The sizes of the prototype model, fitted to the paper's numbers in its own metric
    (θn - θp, "paper"): the Gaussian σ from the error at θp = 0, Δθw = 180° (linear in σ; no
    mounting or incidence error moves it); then the mounting pitch and the incidence bias
    together (they interact: a pitch tilts the two fans of Δθw = 180° to different incidences)
    by Nelder-Mead on the squared misfit of |Eθ| + σθ at θp = 10, 20, 30°, Δθw = 180°
    (Table 4 read back from the text) and of the Fig. 7 line at θref = 7.21°, Δθw = 30°
    (its value there must be ET = 1.5°, weighted 3: it is the only number of that curve). The
    same seeds for every evaluation (common random numbers) keep the misfit smooth."""
    from scipy.optimize import minimize

    target, _ = paper_proto_curve_180()
    metric = "paper"
    tref = PAPER["proto_theta_ref"][("pca", 30.0)]
    et = PAPER["proto_et_deg"]

    base = run.cell("prototype", "gauss", 180.0, 0.0, trials=trials).stats("pca", metric)
    scale = target[0.0] / base["max_deg"]
    log(f"  fit: σ = 10 mm × {scale:.3f} (error at θp = 0, Δθw = 180°: {base['max_deg']:.3f}°)")
    cells = [(180.0, t) for t in (10.0, 20.0, 30.0)] + [(30.0, 0.0), (30.0, 10.0)]
    evaluations = []

    def misfit(x):
        pitch, bias = float(x[0]), float(x[1]) / 1000.0
        v = model_variant(scale, pitch, bias)
        v = Variant(f"fit_{pitch:.5f}_{bias:.6f}", v.label, v.options)
        sub = Run(Config(**{**run.cfg.__dict__, "trials": trials}), run.progress)
        sub.prefetch([("prototype", "gauss", s, t, ("pca",), v) for s, t in cells], jobs)
        e = {
            (s, t): sub.cells[("prototype", "gauss", v.name, s, t)].stats("pca", metric)["max_deg"]
            for s, t in cells
        }
        at_tref = e[(30.0, 0.0)] + tref / 10.0 * (e[(30.0, 10.0)] - e[(30.0, 0.0)])
        r = [e[(180.0, t)] - target[t] for t in (10.0, 20.0, 30.0)] + [3.0 * (at_tref - et)]
        f = float(sum(x * x for x in r))
        evaluations.append((f, pitch, bias))
        return f

    res = minimize(
        misfit,
        x0=[1.0, 50.0],  # pitch (deg), bias (mm)
        method="Nelder-Mead",
        options={
            "xatol": 0.01,
            "fatol": 1e-4,
            "maxfev": 40,
            "initial_simplex": [[0.8, 30.0], [1.3, 30.0], [0.8, 120.0]],
        },
    )
    pitch, bias = round(float(res.x[0]), 3), round(float(res.x[1]) / 1000.0, 4)
    log(
        f"  fit: mounting pitch {pitch:.3f}°, incidence bias {bias * 1000:.1f} mm "
        f"({len(evaluations)} evaluations, rms misfit {math.sqrt(res.fun / 4):.3f}°)"
    )
    return scale, pitch, bias


def json_cells(run: Run, geometry_filter=None, variant="plain", methods=None):
    """The results.json "cells" rows (schema of issue 12) of the plain cells of a run."""
    rows = []
    for (geo, noise, vname, step, tilt), c in sorted(run.cells.items()):
        if vname != variant or (geometry_filter and geo not in geometry_filter):
            continue
        for m in c.normals:
            if methods and m not in methods:
                continue
            for metric in METRICS:
                st = c.stats(m, metric)
                rows.append(
                    {
                        "geometry": geo,
                        "noise": noise,
                        "noise_mm": 10,
                        "metric": metric,
                        "method": m,
                        "step_deg": step,
                        "tilt_deg": tilt,
                        "trials": st["trials"],
                        "mean_deg": round(st["mean_deg"], 6),
                        "sd_deg": round(st["sd_deg"], 6),
                        "max_deg": round(st["max_deg"], 6),
                    }
                )
    return rows


def curves_of(run: Run, geometry, noise, step, variant="plain"):
    return {
        t: c
        for (g, n, v, s, t), c in run.cells.items()
        if g == geometry and n == noise and v == variant and s == step
    }


def theta_ref_rows(run: Run, tolerances, methods=("pca",), variant="plain", grid=None):
    rows = []
    for geo in GEOMETRIES:
        for noise in READINGS:
            for step in (30.0, 180.0):
                cells = curves_of(run, geo, noise, step, variant)
                if grid is not None:
                    cells = {t: c for t, c in cells.items() if t in grid}
                if len(cells) < 2:
                    continue
                for m in methods:
                    if not all(m in c.normals for c in cells.values()):
                        continue
                    for metric in METRICS:
                        for et in tolerances:
                            tr = theta_ref(cells, m, metric, et)
                            rows.append(
                                {
                                    "geometry": geo,
                                    "noise": noise,
                                    "metric": metric,
                                    "method": m,
                                    "step_deg": step,
                                    "tolerance_deg": et,
                                    "theta_ref_deg": None if tr is None else round(tr, 4),
                                }
                            )
    return rows


def crlb_rows(run: Run, variant="plain"):
    rows, cache = [], {}
    for (geo, noise, vname, step, tilt), c in sorted(run.cells.items()):
        if vname != variant or noise not in GAUSSIAN or tilt not in COARSE:
            continue
        sigma = noise_sigma(noise, HALF_WIDTH)
        key = (geo, step, tilt, sigma)
        if key not in cache:
            cache[key] = crlb_deg(geo, step, tilt, sigma)
        for m in c.normals:
            rows.append(
                {
                    "geometry": geo,
                    "step_deg": step,
                    "tilt_deg": tilt,
                    "sigma_mm": round(sigma * 1000, 4),
                    "bound_deg": round(cache[key], 6),
                    "method": m,
                    "rms_deg": round(c.rms(m), 6),
                }
            )
    return rows


def time_methods(cell: CellResult, methods, noise, repeat=20):
    """Median wall time (s) of one fit_plane call on one sweep of the cell."""
    out = {}
    for m in methods:
        opts = fit_options(m, noise)
        ts = []
        for _ in range(repeat if m != "hough" else max(3, repeat // 4)):
            t0 = time.perf_counter()
            fit_plane(cell.sweep0, m, **opts)
            ts.append(time.perf_counter() - t0)
        out[m] = float(np.median(ts))
    return out


def compare(new_cells, old_path: Path, k: float = 3.0):
    """How many cells of this run agree with an earlier results.json within k Monte Carlo
    standard errors (of the mean: sd/√T; of the sd: sd/√(2(T-1)); combined for both runs)."""
    old = json.loads(old_path.read_text())["cells"]
    key = ("geometry", "noise", "metric", "method", "step_deg", "tilt_deg")
    idx = {tuple(c[f] for f in key): c for c in old}
    n = ok_m = ok_s = 0
    worst = (0.0, None)
    for c in new_cells:
        o = idx.get(tuple(c[f] for f in key))
        if o is None:
            continue
        n += 1
        se_m = math.hypot(
            c["sd_deg"] / math.sqrt(c["trials"]), o["sd_deg"] / math.sqrt(o["trials"])
        )
        se_s = math.hypot(
            c["sd_deg"] / math.sqrt(2 * (c["trials"] - 1)),
            o["sd_deg"] / math.sqrt(2 * (o["trials"] - 1)),
        )
        zm = abs(c["mean_deg"] - o["mean_deg"]) / max(se_m, 1e-12)
        zs = abs(c["sd_deg"] - o["sd_deg"]) / max(se_s, 1e-12)
        ok_m += zm <= k
        ok_s += zs <= k
        if max(zm, zs) > worst[0]:
            worst = (max(zm, zs), c)
    return n, ok_m, ok_s, worst


def sim_scorecard(run: Run):
    """Each noise reading x metric against the numbers the paper quotes for its simulation:
    (quantity, ours, paper) rows, θref on the paper's 10° grid (its own procedure)."""
    out = []
    et = PAPER["sim_et_deg"]
    for noise in READINGS:
        for metric in METRICS:
            t2 = [curves_of(run, "paper", noise, 10.0)[t].stats("pca", metric) for t in COARSE]
            c30 = curves_of(run, "paper", noise, 30.0)
            c180 = curves_of(run, "paper", noise, 180.0)
            coarse = lambda cs: {t: cs[t] for t in COARSE}  # noqa: E731
            rows = {
                "table2_max_mean": max(abs(s["mean_deg"]) for s in t2),
                "table2_grows": t2[-1]["mean_deg"] > t2[0]["mean_deg"],
                "theta_ref_30": theta_ref(coarse(c30), "pca", metric, et),
                "theta_ref_180": theta_ref(coarse(c180), "pca", metric, et),
                "theta_ref_30_fine": theta_ref(c30, "pca", metric, et),
                "theta_ref_180_fine": theta_ref(c180, "pca", metric, et),
                "theta_ref_30_se": theta_ref_se(coarse(c30), "pca", metric, et),
                "theta_ref_180_se": theta_ref_se(coarse(c180), "pca", metric, et),
                "theta_ref_30_fine_se": theta_ref_se(c30, "pca", metric, et),
                "theta_ref_180_fine_se": theta_ref_se(c180, "pca", metric, et),
                "e_30_180": c180[30.0].stats("pca", metric)["max_deg"],
                "e_30_180_se": _max_se(c180[30.0].stats("pca", metric)),
                "e_0_180": c180[0.0].stats("pca", metric)["max_deg"],
                "e_0_30": c30[0.0].stats("pca", metric)["max_deg"],
                "e_10_30": c30[10.0].stats("pca", metric)["max_deg"],
                "grows_180": c180[30.0].stats("pca", metric)["max_deg"]
                > c180[0.0].stats("pca", metric)["max_deg"],
            }
            paper = {
                "theta_ref_30": PAPER["sim_theta_ref"][30.0],
                "theta_ref_180": PAPER["sim_theta_ref"][180.0],
                "e_30_180": PAPER["sim_worst_aligned_deg"] - math.degrees(EM),
            }
            ratios = {k: None if rows[k] is None else rows[k] / v for k, v in paper.items()}
            out.append({"noise": noise, "metric": metric, **rows, "ratios": ratios})
    return out


def _max_se(st):
    """Monte Carlo standard error of |Eθ| + σθ: of the mean σ/√T, of σ about σ/√(2(T-1))."""
    t, sd = st["trials"], st["sd_deg"]
    return math.sqrt(sd * sd / t + sd * sd / (2 * (t - 1)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials and cells (CI)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where results go (default docs/; with --quick bench/out/quick/, so a quick run "
        "never overwrites the committed results)",
    )
    ap.add_argument("--compare", type=Path, help="an earlier results.json to check against")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2 cores)")
    ap.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite results.md and the figures from the last run's numbers (DATA)",
    )
    ap.add_argument(
        "--data",
        type=Path,
        default=HERE / "out" / "reproduce_data.json",
        help="where every number of the run is kept for --report-only (bench/out/, ignored)",
    )
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = HERE / "out" / "quick" if args.quick else ROOT / "docs"
    if args.report_only:
        import reproduce_report

        data = json.loads(args.data.read_text())
        figs = (
            [] if args.no_figures else reproduce_report.write_figures(data, args.out / "figures")
        )
        reproduce_report.write_markdown(data, args.out / "results.md", figs)
        print(reproduce_report.summary(data))
        print(f"rewrote {args.out / 'results.md'} and {len(figs)} figures from {args.data}")
        return 0
    import reproduce_report
    from tqdm import tqdm

    cfg = QUICK if args.quick else Config()
    cfg = Config(**{**cfg.__dict__, "seed": args.seed})
    t_start = time.perf_counter()
    sim_steps = (10.0,) + tuple(cfg.steps)
    plan = sum(len(sim_tilts(cfg, s)) for s in sim_steps) * len(READINGS)
    plan += sum(len(sim_tilts(cfg, s)) for s in cfg.steps) * len(READINGS)
    variants = effect_variants(cfg.quick)
    plan += len(variants) * 2 * len(cfg.effect_tilts)
    plan += sum(len(sim_tilts(cfg, s)) for s in cfg.steps) + 40  # the model; the fit ~40
    bar = tqdm(total=plan, unit="cell", desc="reproduce", file=sys.stderr, smoothing=0.05)
    run = Run(cfg, bar)
    log = bar.write

    # 1-2. The paper's simulation and the prototype's geometry, every noise reading; pca on
    # all, range_ml too where the noise is Gaussian (for the bound). The paper's method
    # comparison on the plain prototype clouds (Gaussian σ = 10 mm). 3. What each real-LRF
    # effect does (on Gaussian σ = 10 mm, the prototype geometry).
    specs = []
    for geo, steps in (("paper", sim_steps), ("prototype", cfg.steps)):
        for noise in READINGS:
            for step in steps:
                for tilt in sim_tilts(cfg, step):
                    gaussian = noise in GAUSSIAN and tilt in COARSE
                    methods = ("pca", "range_ml") if gaussian else ("pca",)
                    if geo == "prototype" and noise == "gauss" and tilt in COARSE:
                        methods = METHODS
                    specs.append((geo, noise, step, tilt, methods, PLAIN))
    for v in variants:
        if v is PLAIN:
            continue
        for step in (30.0, 180.0):
            for tilt in cfg.effect_tilts:
                specs.append(("prototype", "gauss", step, tilt, ("pca",), v))
    run.prefetch(specs, args.jobs)
    t_sim = time.perf_counter() - t_start

    # 4-5. The prototype model fitted to the paper's numbers, then all methods on its clouds.
    log("fitting the prototype model to the paper's Sec. 4 numbers")
    scale, pitch, bias = fit_prototype(run, max(200, cfg.trials // 3), log, args.jobs)
    model = model_variant(scale, pitch, bias)
    shipped = PROTOTYPE_MODEL
    if (
        abs(10 * scale - 1000 * shipped["noise"]) > 0.5
        or abs(pitch - math.degrees(shipped["mounting_error_rpy"][1])) > 0.05
        or abs(1000 * bias - 1000 * shipped["incidence"].bias) > 10
    ):
        log(
            "  note: the fit moved away from hlrf_sim.paper.PROTOTYPE_MODEL "
            f"(σ {1000 * shipped['noise']:g} mm, pitch "
            f"{math.degrees(shipped['mounting_error_rpy'][1]):g}°, bias "
            f"{1000 * shipped['incidence'].bias:g} mm); update it and calibrate's REAL_LRF"
        )
    run.prefetch(
        [
            ("prototype", "gauss", step, tilt, METHODS if tilt in COARSE else ("pca",), model)
            for step in cfg.steps
            for tilt in sim_tilts(cfg, step)
        ],
        args.jobs,
    )
    bar.close()
    t_all = time.perf_counter() - t_start

    # Aligned angles after one alignment (Fig. 3 / 5 / 7 / 8: ①②③).
    aligned = []
    for geo, noise, vname in [("paper", n, "plain") for n in READINGS] + [
        ("prototype", "gauss", "model")
    ]:
        for step in (30.0, 180.0):
            for tilt in (10.0, 20.0, 30.0):
                c = run.cells[(geo, noise, vname, step, tilt)]
                a = aligned_angles(c)
                aligned.append(
                    {
                        "geometry": geo,
                        "noise": noise,
                        "variant": vname,
                        "step_deg": step,
                        "tilt_deg": tilt,
                        "aligned_mean_deg": float(np.nanmean(a)),
                        "aligned_max_deg": float(np.nanmax(a)),
                        "paper_bound": {
                            m: math.degrees(EM) + c.stats("pca", m)["max_deg"] for m in METRICS
                        },
                    }
                )

    results = {
        "cells": json_cells(run),
        "theta_ref": theta_ref_rows(run, (PAPER["sim_et_deg"], PAPER["proto_et_deg"]))
        + theta_ref_rows(run, (PAPER["proto_et_deg"],), METHODS[1:], grid=COARSE),
        "crlb": crlb_rows(run),
    }
    proto_cells = []
    for v in variants + [model]:
        for row in json_cells(run, ("prototype",), v.name):
            if row["noise"] == "gauss":  # the effects sit on Gaussian noise
                proto_cells.append({"variant": v.name, "variant_label": v.label, **row})
    timing_cell = run.cells[("prototype", "gauss", "model", 30.0, 20.0)]
    data = {
        "config": {
            "quick": cfg.quick,
            "seed": cfg.seed,
            "trials": cfg.trials,
            "trials_loop": cfg.trials_loop,
            "steps": list(cfg.steps),
            "fine_tilts": list(cfg.fine),
            "effect_tilts": list(cfg.effect_tilts),
        },
        "seconds": {"sim": t_sim, "total": t_all},
        "load": list(os.getloadavg()),
        "results": results,
        "scorecard": sim_scorecard(run),
        "aligned": aligned,
        "prototype": {
            "fit": {"sigma_mm": 10 * scale, "pitch_deg": pitch, "bias_mm": 1000 * bias},
            "model": model.label,
            "variants": [{"name": v.name, "label": v.label} for v in variants],
            "cells": proto_cells,
            "paper_curve_180": paper_proto_curve_180()[0],
            "theta_ref": [
                {"variant": v.name, **r}
                for v in variants + [model]
                for r in _proto_theta_refs(run, v)
            ],
            "times_s": time_methods(timing_cell, METHODS, "gauss"),
            "batch_s_per_trial": {m: timing_cell.seconds.get(m) for m in METHODS},
            "timing_points": len(timing_cell.sweep0),
        },
        "paper": {
            k: (v if not isinstance(v, dict) else {str(a): b for a, b in v.items()})
            for k, v in PAPER.items()
        },
    }
    data["seconds"]["total"] = time.perf_counter() - t_start  # cells, fits and statistics
    data["seconds"]["cpu"] = _cpu_seconds()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / "results_prototype.json").write_text(
        json.dumps(
            {k: data["prototype"][k] for k in ("fit", "model", "variants", "cells", "theta_ref")},
            indent=1,
        )
        + "\n"
    )
    args.data.parent.mkdir(parents=True, exist_ok=True)
    args.data.write_text(json.dumps(data, default=_json_default) + "\n")
    data = json.loads(args.data.read_text())  # the report sees exactly what --report-only would
    figs = [] if args.no_figures else reproduce_report.write_figures(data, out / "figures")
    reproduce_report.write_markdown(data, out / "results.md", figs)
    print(reproduce_report.summary(data))
    print(
        f"\nwrote {out / 'results.md'}, {out / 'results.json'}, {out / 'results_prototype.json'}"
        f" and {len(figs)} figures; {time.perf_counter() - t_start:.0f} s in all "
        f"(cells {t_all:.0f} s; load average {os.getloadavg()[0]:.1f}); CPU time "
        f"{_cpu_seconds():.0f} s, i.e. {_cpu_seconds() / max(args.jobs, 1):.0f} s on {args.jobs} "
        "free cores"
    )
    if args.compare:
        n, ok_m, ok_s, worst = compare(results["cells"], args.compare)
        print(
            f"rerun check against {args.compare}: {n} cells; means within 3 standard errors: "
            f"{ok_m}/{n}, standard deviations: {ok_s}/{n}; worst z = {worst[0]:.2f}"
        )
    return 0


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(f"not JSON: {type(v)}")


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished workers (s)."""
    import resource

    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _proto_theta_refs(run: Run, v: Variant):
    rows = []
    for step in (30.0, 180.0):
        cells = curves_of(run, "prototype", "gauss", step, v.name)
        if len(cells) < 2:
            continue
        for metric in METRICS:
            for m in METHODS:
                sub = {t: c for t, c in cells.items() if m in c.normals}
                if len(sub) < 2:
                    continue
                for grid, cs in (
                    ("fine", sub),
                    ("paper", {t: c for t, c in sub.items() if t in COARSE}),
                ):
                    rows.append(
                        {
                            "metric": metric,
                            "method": m,
                            "step_deg": step,
                            "grid": grid,
                            "tolerance_deg": PAPER["proto_et_deg"],
                            "theta_ref_deg": theta_ref(cs, m, metric, PAPER["proto_et_deg"]),
                        }
                    )
    return rows


if __name__ == "__main__":
    sys.exit(main())
