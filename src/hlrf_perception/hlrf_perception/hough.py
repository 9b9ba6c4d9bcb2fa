"""The 3D Hough transform plane (the paper's Sec. 4.3 (alpha, beta, d) accumulator), vectorised
and coarse-to-fine.

The normal is n(alpha, beta) = R0 (sin b cos a, -sin a, cos a cos b) = R0 Ry(beta) Rx(alpha) z:
alpha and beta are tilts about two axes perpendicular to a reference axis R0 z (by default the
direction from the points toward the viewpoint, i.e. the sensor), so the parametrisation has no
pole anywhere near a plate the sensor can see. d is the signed distance of the plane from a
reference point (the median of the points).

Level 0 votes with a random subset of the points over the whole hemisphere (alpha, beta in
(-90, 90) deg) at ``coarse_step``; each further level votes with more points over a window of
+-``window`` previous cells around the peak at a step ``refine`` times finer, down to
``final_step`` (the last two levels 2x apart, as the last one votes with every point). Each
point votes for every (alpha, beta) cell of the level with the Epanechnikov kernel in d: on the
coarse levels into d bins (np.bincount, _vote); on the fine levels, where a grid step moves the
points by less than a bin, with each cell's best d in closed form (_score_fine), so the peak
keeps sharpening down to the final step. Loops run over the levels only.

With ``refit`` (default), the points within ``threshold`` of the peak plane get a least-squares
(PCA) refit, as Hough-then-fit pipelines do; ``refit=False`` returns the accumulator peak itself
(grid- and noise-limited, like the paper's).

Pure numpy, no rclpy.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .fit_common import DEFAULT_SIGMA, finish, make_rng, select, split_input, tangent_basis
from .plane_fit import check_points, pca_fit


def _normals(r0, alpha, beta):
    """Unit normals for the (alpha, beta) grid (flattened, alpha-major): (len(a) * len(b), 3)."""
    a, b = np.meshgrid(alpha, beta, indexing="ij")
    ca = np.cos(a).ravel()
    local = np.stack([np.sin(b).ravel() * ca, -np.sin(a).ravel(), np.cos(b).ravel() * ca], axis=1)
    return local @ r0.T


SUBBINS = 4  # histogram bins per kernel half-width on the coarse levels (see _vote)


def _vote(normals, qt, width, d_center, half_bins):
    """The coarse levels' vote: the (alpha, beta, d) accumulator for the points qt (3, k)
    (float32, relative to the reference point), for each normal and d in
    d_center +- half_bins * width. Returns the accumulator (len(normals), M) and the d of each of
    its M columns.

    Each point votes with the Epanechnikov kernel 1 - t^2 (t = (n . q - d) / width, |t| < 1):
    a soft vote whose sum over the points, sum(1 - t_i^2), is highest where the inliers'
    squared distances are smallest (a box or triangular vote leaves plateaus). It is computed as
    an unweighted histogram on bins of width / SUBBINS (one np.bincount, the hot spot)
    smoothed along d by the kernel sampled at those bins. Votes beyond the window are clipped
    into the edge bins, which are zeroed.

    float32 on purpose: it halves the memory traffic of this, the hot loop, and its 1e-7
    relative error is far below a bin (>= the inlier threshold / SUBBINS)."""
    from scipy.ndimage import convolve1d

    s = SUBBINS
    m = (2 * half_bins + 1) * s
    g = normals.shape[0]
    x = normals.astype(np.float32) @ qt
    x *= np.float32(s / width)
    x += np.float32(half_bins * s - d_center * s / width)
    # Clipped first, so that truncation is the floor and every index is in range.
    np.clip(x, 0.0, m - 0.5, out=x)
    idx = x.astype(np.int32)
    idx += (np.arange(g, dtype=np.int32) * m)[:, None]
    hist = np.bincount(idx.ravel(), minlength=g * m).reshape(g, m).astype(np.float64)
    t = (np.arange(-s + 1, s) / s).astype(np.float64)
    acc = convolve1d(hist, 1.0 - t * t, axis=1, mode="constant")
    acc[:, :s] = 0.0
    acc[:, -s:] = 0.0
    d = d_center + ((np.arange(m) + 0.5) / s - half_bins) * width
    return acc, d


def _score_fine(normals, qt, width, d_center):
    """The fine levels' vote: for each normal, the Epanechnikov score of the points qt (3, k)
    (float64) at its best d, found by one mean-shift step from d_center: d = the mean of n . q over
    the points within +-width of d_center, score = sum((1 - ((n . q - d) / width)^2)+). The same
    kernel as _vote, with the d axis of the accumulator maximised in closed form instead of on
    bins: once a grid step moves the points by far less than a bin, a binned d would trade the
    spread of the points against their distance from the nearest bin centre and bias the
    normal. Returns (scores (g,), d (g,))."""
    x = normals @ qt
    x -= d_center
    inside = np.abs(x) < width
    cnt = np.maximum(inside.sum(axis=1), 1)
    shift = np.where(inside, x, 0.0).sum(axis=1) / cnt
    x -= shift[:, None]
    x *= 1.0 / width
    np.square(x, out=x)
    np.subtract(1.0, x, out=x)
    np.maximum(x, 0.0, out=x)
    return x.sum(axis=1), d_center + shift


def _schedule(coarse_step, final_step, refine):
    """The grid steps, coarse to fine: each ``refine`` times finer than the last, ending at
    ``final_step``; the last ratio is kept at 2 (the level before the last takes up the rest),
    as the last level is the one that votes with every point."""
    steps = [coarse_step]
    while steps[-1] > final_step * (1.0 + 1e-9):
        steps.append(max(steps[-1] / refine, final_step))
    if len(steps) >= 3 and steps[-2] > 2.0 * final_step and steps[-3] > 2.0 * final_step:
        steps[-2] = 2.0 * final_step
    return steps


def hough_fit(
    data,
    sigma: float = DEFAULT_SIGMA,
    threshold: float | None = None,
    coarse_step: float = math.radians(6.0),
    final_step: float = math.radians(0.01),
    refine: int = 4,
    window: float = 1.0,
    coarse_points: int = 192,
    level_points: int = 1024,
    axis=None,
    refit: bool = True,
    seed=0,
    rng: np.random.Generator | None = None,
    viewpoint=None,
):
    """The (alpha, beta, d) Hough plane, coarse to fine (see the module doc). Angles in rad,
    ``sigma``/``threshold`` in m (threshold default 2 sigma: the inlier band of the refit and the
    smallest d bin). ``axis``: the reference direction of the parametrisation (default: from the
    points' median toward the viewpoint). ``seed`` fixes the point subsets (deterministic by
    default)."""
    t0 = time.perf_counter()
    points, _, viewpoint = split_input(data, viewpoint)
    p = check_points(points)
    pca_fit(p)  # the typed errors for coincident or collinear input
    if not (0 < final_step <= coarse_step and refine >= 2):
        raise ValueError("need 0 < final_step <= coarse_step and refine >= 2")
    thr = 2.0 * sigma if threshold is None else float(threshold)
    g = make_rng(seed, rng)
    ref = np.median(p, axis=0)
    q = p - ref
    if axis is None:
        vp = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float)
        axis = vp - ref
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    e1, e2 = tangent_basis(axis)
    r0 = np.stack([e1, e2, axis], axis=1)
    radius = float(np.percentile(np.sqrt(np.einsum("ij,ij->i", q, q)), 95))
    n_all = p.shape[0]

    q64 = np.ascontiguousarray(q.T)
    q32 = q64.astype(np.float32)

    def subset(k, exact=False):
        qq = q64 if exact else q32
        if k >= n_all:
            return qq
        return np.ascontiguousarray(qq[:, g.choice(n_all, size=k, replace=False)])

    # Level 0: the hemisphere.
    step = coarse_step
    cells = int(math.ceil(math.pi / step))
    grid = (np.arange(cells) - (cells - 1) / 2.0) * step
    width = max(thr, radius * step)
    qmax = float(np.sqrt(np.einsum("ij,ij->i", q, q)).max())
    half = int(math.ceil(qmax / width)) + 3
    normals = _normals(r0, grid, grid)
    acc, dvals = _vote(normals, subset(coarse_points), width, 0.0, half)
    gi, di = np.unravel_index(int(np.argmax(acc)), acc.shape)
    a0, b0 = grid[gi // cells], grid[gi % cells]
    d0 = float(dvals[di])
    # Finer levels: a window around the peak.
    for new in _schedule(coarse_step, final_step, refine)[1:]:
        k = int(math.ceil(window * step / new - 1e-9))
        offs = np.arange(-k, k + 1) * new
        alpha, beta = a0 + offs, b0 + offs
        normals = _normals(r0, alpha, beta)
        width_new = max(thr, radius * new)
        # d window: the old bin and the spread a tilt of the window can add.
        half = int(math.ceil((width + radius * math.sin(window * step * 1.5)) / width_new)) + 3
        step, width = new, width_new
        npts = n_all if step <= final_step * (1.0 + 1e-9) else level_points
        if radius * step < width / SUBBINS:
            score, dbest = _score_fine(normals, subset(npts, exact=True), width, d0)
            gi = int(np.argmax(score))
            d0 = float(dbest[gi])
        else:
            acc, dvals = _vote(normals, subset(npts), width, d0, half)
            gi, di = np.unravel_index(int(np.argmax(acc)), acc.shape)
            d0 = float(dvals[di])
        a0, b0 = alpha[gi // offs.size], beta[gi % offs.size]
    n = _normals(r0, np.array([a0]), np.array([b0]))[0]
    d = d0 + float(n @ ref)
    inl = np.abs(p @ n - d) < thr
    if refit:
        for _ in range(3):
            est = pca_fit(select(p, inl))
            n, d = est.normal, est.offset
            new_inl = np.abs(p @ n - d) < thr
            if np.array_equal(new_inl, inl):
                break
            inl = new_inl
    return finish(n, d, p, inl, "hough", t0, viewpoint)
