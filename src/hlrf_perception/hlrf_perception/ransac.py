"""RANSAC planes: the paper's (Sec. 4.3) and a robust modern variant (MSAC scoring, adaptive
number of hypotheses, batched evaluation, local optimisation by least-squares refits).

Pure numpy, no rclpy. Loops run over batches of hypotheses, never over points.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hlrf_geometry.geometry import CollinearPointsError, GeometryError

from .fit_common import (
    DEFAULT_SIGMA,
    check_sweep,
    finish,
    ls_normal_covariance,
    make_rng,
    select,
    split_input,
)
from .plane_fit import check_points, pca_fit

# The paper's RANSAC parameters (Table 5): inlier ratio, success probability, sample size.
PAPER_INLIER_RATIO = 0.955
PAPER_PROBABILITY = 0.999
SAMPLE_SIZE = 3

# A sample is degenerate (collinear) when |(b - a) x (c - a)| <= this * |b - a| |c - a|.
_DEGENERATE_SINE = 1e-9


def ransac_iterations(
    inlier_ratio: float, probability: float, sample_size: int = SAMPLE_SIZE
) -> int:
    """The N of P = 1 - (1 - alpha^m)^N: the number of samples that draw at least one all-inlier
    sample with probability P (the paper: alpha = 0.955, P = 0.999, m = 3 -> N = 4)."""
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability!r}")
    if not 0.0 < inlier_ratio <= 1.0:
        raise ValueError(f"inlier ratio must be in (0, 1], got {inlier_ratio!r}")
    good = inlier_ratio**sample_size
    if good >= 1.0:
        return 1
    return max(1, int(math.ceil(math.log(1.0 - probability) / math.log(1.0 - good))))


def sample_planes(p: np.ndarray, rng: np.random.Generator, count: int, with_samples: bool = False):
    """``count`` planes through 3 random points each: unit normals (k, 3), offsets (k,), with the
    degenerate (collinear or repeated-point) samples dropped, so k <= count; ``with_samples``
    also returns the (k, 3, 3) sample points (sample, vertex, coordinate)."""
    idx = rng.integers(0, p.shape[0], size=3 * count)
    s = p[idx].reshape(count, 3, 3)  # sample, vertex, coordinate
    ab = s[:, 1] - s[:, 0]
    ac = s[:, 2] - s[:, 0]
    # The cross product column by column (np.cross costs more than the arithmetic here).
    nrm = np.empty((count, 3))
    nrm[:, 0] = ab[:, 1] * ac[:, 2] - ab[:, 2] * ac[:, 1]
    nrm[:, 1] = ab[:, 2] * ac[:, 0] - ab[:, 0] * ac[:, 2]
    nrm[:, 2] = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    size2 = np.einsum("ij,ij->i", nrm, nrm)
    ok = size2 > (_DEGENERATE_SINE**2) * np.einsum("ij,ij->i", ab, ab) * np.einsum(
        "ij,ij->i", ac, ac
    )
    if not ok.all():
        nrm, size2, s = nrm[ok], size2[ok], s[ok]
    nrm /= np.sqrt(size2)[:, None]
    offsets = np.einsum("ij,ij->i", nrm, s[:, 0])
    return (nrm, offsets, s) if with_samples else (nrm, offsets)


def _planes_or_raise(p, rng, count, max_draws=50):
    for _ in range(max_draws):
        normals, offsets, samples = sample_planes(p, rng, count, with_samples=True)
        if len(normals):
            return normals, offsets, samples
    raise CollinearPointsError(
        f"{max_draws * count} random samples of 3 of the {len(p)} points were all collinear"
    )


def ransac_fit(
    data,
    sigma: float = DEFAULT_SIGMA,
    threshold: float | None = None,
    inlier_ratio: float = PAPER_INLIER_RATIO,
    probability: float = PAPER_PROBABILITY,
    iterations: int | None = None,
    refit: bool = False,
    seed=None,
    rng: np.random.Generator | None = None,
    viewpoint=None,
):
    """The paper's RANSAC (Sec. 4.3): N planes through 3 random points, N from
    P = 1 - (1 - alpha^3)^N (alpha = 0.955, P = 0.999: N = 4), inliers within ``threshold``
    (default 2 sigma; sigma defaults to the paper's uniform +-10 mm, 10/sqrt(3) mm) of the plane;
    the plane with the most inliers wins and is returned as it is (``refit=True`` adds a
    least-squares refit on its inliers, which the paper does not do).
    ``seed`` or ``rng`` make the draw reproducible."""
    t0 = time.perf_counter()
    points, _, viewpoint = split_input(data, viewpoint)
    p = check_points(points)
    pca_fit(p)  # the typed errors for coincident or collinear input
    thr = 2.0 * sigma if threshold is None else float(threshold)
    n_iter = (
        ransac_iterations(inlier_ratio, probability) if iterations is None else int(iterations)
    )
    g = make_rng(seed, rng)
    normals, offsets, samples = _planes_or_raise(p, g, n_iter)
    counts = (np.abs(normals @ p.T - offsets[:, None]) < thr).sum(axis=1)
    best = int(np.argmax(counts))
    n, d = normals[best], float(offsets[best])
    inl = np.abs(p @ n - d) < thr
    if refit:
        est = pca_fit(select(p, inl))
        n, d = est.normal, est.offset
        inl = np.abs(p @ n - d) < thr
        return finish(n, d, p, inl, "ransac", t0, viewpoint)
    # The 3-point plane's covariance: its own 3 points carry the inliers' residual variance.
    pin = select(p, inl)
    res = pin @ n - d
    s2 = float(res @ res) / max(len(pin) - 3, 1)
    return finish(
        n,
        d,
        p,
        inl,
        "ransac",
        t0,
        viewpoint,
        normal_covariance=ls_normal_covariance(samples[best], n, s2),
    )


def view_beams(p: np.ndarray, viewpoint=None) -> np.ndarray:
    """Points with unit directions from ``viewpoint`` (default the frame origin) to each: the
    beams of points that came without them (msac's "ray" refit), as range_fit.stack_beams
    lays them out ((6, k): the points, then the directions), built row by row."""
    v = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float).reshape(3)
    x6 = np.empty((6, p.shape[0]))
    x6[:3] = p.T
    d = x6[3:]
    np.subtract(x6[:3], v[:, None], out=d)
    norm = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if not np.all(norm > 1e-9):
        raise ValueError("msac refit='ray': a point coincides with the viewpoint")
    d /= norm
    return x6


def msac_fit(
    data,
    sigma: float = DEFAULT_SIGMA,
    threshold: float | None = None,
    probability: float = 0.9999,
    batch: int = 32,
    max_iterations: int = 2000,
    eval_points: int = 256,
    local_iterations: int = 4,
    lo_scale: float = 2.0,
    refit_scale: float = 1.0,
    refit: str = "auto",
    seed=None,
    rng: np.random.Generator | None = None,
    viewpoint=None,
    mixed: bool = False,
):
    """MSAC: planes through 3 random points, drawn and scored ``batch`` at a time; each scored by
    the truncated quadratic sum(min(r^2, t^2)) on a fixed, evenly strided subset of about
    ``eval_points`` points;
    the number of hypotheses adapts to the best inlier ratio w seen so far
    (N = log(1 - P) / log(1 - w^3), at most ``max_iterations``); the PCA plane of all points is
    scored first, for free (it is computed anyway for the degeneracy checks). Then local
    optimisation: a least-squares refit on the inliers of all points (the first within
    ``lo_scale`` t of the winner, then within t) and a new inlier set, repeated until the set
    stops changing (at most ``local_iterations`` refits). The refits keep the points within
    ``refit_scale`` t of their plane (default 1: t). A wider band trades robustness for
    efficiency: on clean 4104-point sweeps with Gaussian noise (paper and prototype geometry,
    θp 0-30°, 300 trials) the refits within 2 sigma were 2-3 % less accurate than Open3D's refit
    of all points and 1.5 times (3 sigma) matched it, but then a second surface 14-22 mm behind
    the plate (2.4-3.8 sigma) is let in and tilts the plane by 0.4-0.6° (test_estimators: the
    near-surface case); a cell's jigs and the other plate of a joint are such surfaces.

    ``mixed``: the points are not one plane with outliers but several surfaces (the seam
    detector's sequential search): the PCA plane of all points may then be degenerate, and is
    skipped as a hypothesis instead of refusing the input.

    ``refit``: "pca" (orthogonal least squares), "range_ml" (then the range-space ML plane on
    the PCA-stable inlier set: Gauss-Newton from its PCA plane, one step per round while the set
    changes; needs a Sweep), "ray" (the same Gauss-Newton for bare points, each point's beam
    taken as the ray from ``viewpoint``, default the frame origin: the wrist, within the
    mounting offset of the sensor) or "auto" (default: range_ml for a Sweep, ray for bare
    points). Why "ray" for points: an LRF's noise is along its beams, and orthogonal least
    squares (PCA) treats it as isotropic; Open3D's refit (a regression of the coordinate with
    the largest determinant) is right for beams along that axis only. ``threshold`` t defaults
    to 2 sigma.
    """
    t0 = time.perf_counter()
    points, sweep, viewpoint = split_input(data, viewpoint)
    p = check_points(points)
    if refit not in ("auto", "pca", "range_ml", "ray"):
        raise ValueError(f"refit must be 'auto', 'pca', 'range_ml' or 'ray', got {refit!r}")
    if refit == "auto":
        refit = "range_ml" if sweep is not None else "ray"
    use_ml = refit in ("range_ml", "ray")
    if refit == "range_ml":
        check_sweep(sweep, "msac with refit='range_ml'", points_checked=True)
        u = sweep.directions
    elif refit == "ray":
        x6 = view_beams(p, viewpoint)
    # PCA on all points: the typed errors for coincident or collinear input, and a free first
    # hypothesis (the right one when there are no outliers).
    try:
        first = pca_fit(p)
    except GeometryError:
        if not mixed or p.shape[0] < SAMPLE_SIZE:
            raise
        first = None
    thr = 2.0 * sigma if threshold is None else float(threshold)
    t2 = thr * thr
    g = None  # made on the first draw: a clean sweep needs none (seeding costs ~30 us)
    n_all = p.shape[0]
    # Hypotheses are scored on every (n // eval_points)-th point: spread over all scans and
    # beams of a sweep, and the same subset for every hypothesis.
    sub = p if n_all <= eval_points else p[:: n_all // eval_points]
    sub_t = np.ascontiguousarray(sub.T)
    log1p = math.log(1.0 - probability)

    def score(normals, offsets):
        r = normals @ sub_t
        r -= offsets[:, None]
        r *= r
        np.minimum(r, t2, out=r)
        return r, r.sum(axis=1)

    def needed(w):
        good = w**SAMPLE_SIZE
        if good >= 1.0:
            return 0
        if good <= 0.0:
            return max_iterations
        return min(max_iterations, int(math.ceil(log1p / math.log(1.0 - good))))

    if first is not None:
        r, sc = score(first.normal[None, :], np.array([first.offset]))
        best_score, best_n, best_d = float(sc[0]), first.normal, float(first.offset)
        need = needed(float(np.count_nonzero(r[0] < t2)) / sub.shape[0])
    else:
        best_score, best_n, best_d, need = math.inf, None, 0.0, max_iterations
    drawn = 0
    while drawn < need:
        if g is None:
            g = make_rng(seed, rng)
        normals, offsets = sample_planes(p, g, batch)
        drawn += batch
        if not len(normals):
            continue
        r, sc = score(normals, offsets)
        k = int(np.argmin(sc))
        if sc[k] < best_score:
            best_score, best_n, best_d = float(sc[k]), normals[k], float(offsets[k])
            need = needed(float(np.count_nonzero(r[k] < t2)) / sub.shape[0])
    # Local optimisation: least-squares (PCA) refits on the inliers of all points and a new
    # inlier set, until the set stops changing (at most local_iterations refits); then (use_ml)
    # Gauss-Newton steps of the range-space ML plane on that set from its PCA plane, one per
    # round, while the inlier set keeps changing. One step takes PCA's error (~5e-4 rad, its
    # bias) to ~1e-7 rad (second order), so a stable set ends it.
    # The first set is taken in a band lo_scale times wider: a 3-point plane is tilted by up to
    # a degree, which would cut off the far ends of the plate; the refit on the wide set is then
    # close enough that the set at the threshold is usually final at once (Chum et al.'s LO
    # with a shrinking threshold).
    res = np.abs(p @ best_n - best_d)
    inl = res < lo_scale * thr
    if best_n is None:
        raise GeometryError("msac: no plane through any 3 of the points")
    if first is not None and best_n is first.normal and inl.all():
        # PCA on all points already is the least-squares fit of an all-inlier set.
        est, prev = first, res
    else:
        est, prev = pca_fit(select(p, inl)), None
    converged = False
    band = refit_scale * thr
    for _ in range(max(1, local_iterations) - 1):
        new = (prev if prev is not None else np.abs(p @ est.normal - est.offset)) < band
        prev = None
        if np.array_equal(new, inl):
            converged = True
            break
        inl = new
        est = pca_fit(select(p, inl))
    n, c, cov = est.normal, est.offset, est.normal_covariance
    if use_ml:
        from .range_fit import range_ml_arrays, stack_beams

        if refit == "range_ml":
            x6 = stack_beams(p, u)
        for _ in range(max(1, local_iterations)):
            sub = x6 if inl.all() else np.compress(inl, x6, axis=1)
            n, c, cov = range_ml_arrays(sub, (n, c), max_iterations=1)
            last = p @ n - c
            new = np.abs(last) < band
            converged = np.array_equal(new, inl)
            if converged:
                break
            inl = new
    elif not converged:
        inl = np.abs(p @ n - c) < band
        converged = est.num_points == np.count_nonzero(inl)
    if not converged:
        # The last plane with the spread of its own inliers (recomputed in finish).
        return finish(n, c, p, inl, "msac", t0, viewpoint)
    evals = est.eigenvalues if est.num_points == np.count_nonzero(inl) else None
    return finish(
        n,
        c,
        p,
        inl,
        "msac",
        t0,
        viewpoint,
        eigenvalues=evals,
        normal_covariance=cov,
        residuals=last if use_ml else None,
    )
