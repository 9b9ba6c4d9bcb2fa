"""Helpers shared by the plane estimators (estimators.py): input handling, the noise scale, the
least-squares normal covariance and the final PlaneEstimate.

Pure numpy, no rclpy.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hlrf_geometry.geometry import (
    GeometryError,
    InsufficientPointsError,
    NonFiniteInputError,
    Sweep,
    tilt_from_z,
)

from .plane_fit import PlaneEstimate, check_points, pca_fit

# The paper's LRF noise: uniform in +-10 mm along each beam (Table 1), i.e.
# sigma = 10 mm / sqrt(3).
PAPER_NOISE_HALF_WIDTH = 0.010
DEFAULT_SIGMA = PAPER_NOISE_HALF_WIDTH / math.sqrt(3.0)


class BeamsRequiredError(GeometryError):
    """A range-space estimator (range_ml, minimax) was given bare points: it needs each point's
    beam origin and direction, i.e. a Sweep."""


def mean_point(p: np.ndarray) -> np.ndarray:
    """The mean of (n, 3) points as one matrix-vector product (ndarray.mean(axis=0) on a
    (4104, 3) array is ~10x slower)."""
    return np.full(p.shape[0], 1.0 / p.shape[0]) @ p


def select(a: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """The rows of ``a`` where ``mask`` is True (np.compress: ~4x faster than a[mask] on (n, 3));
    ``a`` itself when the mask is None or all True."""
    if mask is None or mask.all():
        return a
    return np.compress(mask, a, axis=0)


def split_input(data, viewpoint=None):
    """(points, sweep or None, viewpoint) from a Sweep or an (n, 3) array.

    The viewpoint (where the normal points to) is, in this order: the one given, the mean beam
    origin of a Sweep, the frame origin (the wrist)."""
    if isinstance(data, Sweep):
        pts = data.points
        if viewpoint is None and len(data) > 0:
            viewpoint = mean_point(np.asarray(data.origins, dtype=float))
        return np.asarray(pts, dtype=float), data, viewpoint
    return np.asarray(data, dtype=float), None, viewpoint


def check_sweep(sweep: Sweep | None, method: str, points_checked: bool = False):
    """(points, origins, directions) of a sweep as float arrays, checked; raises
    BeamsRequiredError without a sweep and the typed geometry errors for bad arrays
    (``points_checked``: the caller already ran check_points on the points)."""
    if sweep is None:
        raise BeamsRequiredError(
            f"method {method!r} fits in range space and needs each point's beam: pass a Sweep "
            "(points, origins, directions, ranges), not bare points"
        )
    p = np.asarray(sweep.points, dtype=float) if points_checked else check_points(sweep.points)
    o = np.asarray(sweep.origins, dtype=float)
    u = np.asarray(sweep.directions, dtype=float)
    if o.shape != p.shape or u.shape != p.shape:
        raise InsufficientPointsError(
            f"sweep origins {o.shape} and directions {u.shape} must match its points {p.shape}"
        )
    if not (np.isfinite(o.sum()) and np.isfinite(u.sum())):
        raise NonFiniteInputError("sweep origins or directions contain NaN or inf")
    return p, o, u


def tangent_basis(n):
    """Two unit vectors (e1, e2) completing the unit vector n to a right-handed orthonormal
    basis (plain-float arithmetic: this sits in the inner loop of the Gauss-Newton fits)."""
    x, y, z = float(n[0]), float(n[1]), float(n[2])
    ax, ay, az = abs(x), abs(y), abs(z)
    # e1 = n x (the coordinate axis least aligned with n), normalised.
    if ax <= ay and ax <= az:
        e1 = (0.0, z, -y)
    elif ay <= az:
        e1 = (-z, 0.0, x)
    else:
        e1 = (y, -x, 0.0)
    inv = 1.0 / math.sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2])
    e1 = (e1[0] * inv, e1[1] * inv, e1[2] * inv)
    e2 = (y * e1[2] - z * e1[1], z * e1[0] - x * e1[2], x * e1[1] - y * e1[0])
    return np.array(e1), np.array(e2)


# J^T J counts as singular below this reciprocal condition number: a (near-)collinear sample, whose
# normal is not determined across the line. Far above round-off (1e-16), far below any real sweep.
_RCOND_MIN = 1e-12


def ls_normal_covariance(points, normal, sigma2: float) -> np.ndarray:
    """First-order covariance (3x3, rad^2) of the normal of a least-squares plane through
    ``points`` when each point has independent noise of variance ``sigma2`` along the normal:
    sigma2 (J^T J)^-1 in the tangent plane, J the centred in-plane coordinates.

    The 2x2 inverse is taken in closed form and only when J^T J is well conditioned; for a
    collinear or coincident sample (the normal is free to turn about the line) the variance in
    the undetermined direction is +inf, never NaN, and no floating-point warning is raised."""
    p = np.asarray(points, dtype=float)
    e1, e2 = tangent_basis(normal)
    if sigma2 == 0.0:
        return np.zeros((3, 3))
    c = p - mean_point(p)
    j = np.stack([c @ e1, c @ e2], axis=1)
    a, b, d = float(j[:, 0] @ j[:, 0]), float(j[:, 0] @ j[:, 1]), float(j[:, 1] @ j[:, 1])
    # Eigen-decomposition of [[a, b], [b, d]] in closed form (atan2: no division by a - d).
    half = math.hypot(0.5 * (a - d), b)
    mid = 0.5 * (a + d)
    lo, hi = mid - half, mid + half
    th = 0.5 * math.atan2(2.0 * b, a - d)
    ct, st = math.cos(th), math.sin(th)
    v_hi = ct * e1 + st * e2  # direction of the larger in-plane spread
    v_lo = -st * e1 + ct * e2
    if not (hi > 0.0 and math.isfinite(hi)):
        return np.full((3, 3), np.inf)
    out = (sigma2 / hi) * np.outer(v_hi, v_hi)
    if lo > _RCOND_MIN * hi:
        out += (sigma2 / lo) * np.outer(v_lo, v_lo)
    else:  # the normal can turn freely toward v_lo: infinite variance there, no NaN from inf * 0
        # (components of v_lo v_lo^T below 1e-12 are round-off of the basis, not the direction)
        out = np.where(np.abs(np.outer(v_lo, v_lo)) > 1e-12, np.inf, out)
    return out


def spectrum(points) -> np.ndarray:
    """Ascending eigenvalues of the (Bessel) covariance of the points, raising the typed error
    for points that do not span a plane (via pca_fit)."""
    return pca_fit(points).eigenvalues


def finish(
    normal,
    offset: float,
    points: np.ndarray,
    inliers: np.ndarray | None,
    method: str,
    t0: float,
    viewpoint=None,
    eigenvalues=None,
    normal_covariance=None,
    residuals=None,
) -> PlaneEstimate:
    """The PlaneEstimate of the plane ``normal . x = offset`` fitted to ``points[inliers]``.

    The normal is turned toward ``viewpoint`` (default the frame origin); ``point`` is the mean of
    the inliers projected onto the plane (so that normal . point = offset); ``rms_residual`` is the
    rms orthogonal distance of the inliers; ``eigenvalues`` default to those of the inliers'
    covariance. ``residuals``: p . normal - offset of all points, if the caller has them."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    d = float(offset)
    pin = select(points, inliers)
    mean = mean_point(pin)
    vp = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float)
    if residuals is not None and len(residuals) == len(points):
        res = select(np.asarray(residuals, dtype=float), inliers)
        nn = float(np.linalg.norm(normal))
        res = res / nn if nn != 1.0 else res
    else:
        res = pin @ n - d
    if float(n @ (vp - mean)) < 0.0:
        n, d, res = -n, -d, -res
    point = mean - (float(mean @ n) - d) * n
    if eigenvalues is None:
        eigenvalues = spectrum(pin)
    if normal_covariance is None:
        normal_covariance = ls_normal_covariance(pin, n, float(res @ res) / max(len(pin) - 3, 1))
    if inliers is None:
        inliers = np.ones(len(points), dtype=bool)
    return PlaneEstimate(
        point=point,
        normal=n,
        offset=d,
        eigenvalues=np.asarray(eigenvalues, dtype=float),
        normal_covariance=np.asarray(normal_covariance, dtype=float),
        plane_angle=tilt_from_z(float(n[0]), float(n[1]), float(n[2])),
        rms_residual=math.sqrt(float(res @ res) / len(pin)),
        num_points=int(len(points)),
        num_inliers=int(np.count_nonzero(inliers)),
        method=method,
        compute_time=time.perf_counter() - t0,
        inliers=inliers,
    )


def make_rng(seed=None, rng=None) -> np.random.Generator:
    if rng is not None:
        return rng
    return np.random.default_rng(seed)
