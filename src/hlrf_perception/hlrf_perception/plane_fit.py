"""The plane estimate every estimator returns, input checks, and the paper's PCA fit (Sec. 3.1).

Pure numpy, no rclpy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hlrf_geometry.geometry import (
    CoincidentPointsError,
    CollinearPointsError,
    InsufficientPointsError,
    NonFiniteInputError,
    tilt_from_z,
)

# The two smallest eigenvalues count as separable when lambda_2 >= SEPARATION_RATIO * lambda_1 and
# lambda_2 is not round-off next to lambda_3. For a real plate sweep lambda_2 / lambda_1 is in
# the hundreds (d^2 against the noise variance); for noisy points on a line it is about 1.
SEPARATION_RATIO = 4.0
_ROUNDOFF = 1e-12


@dataclass
class PlaneEstimate:
    """A fitted plane ``normal . x = offset`` in the frame of the points.

    ``normal`` is a unit vector pointing from the plate toward the sensor. ``normal_covariance``
    is the first-order covariance of the unit normal (3x3, rad^2 in the tangent plane).
    """

    point: np.ndarray
    normal: np.ndarray
    offset: float
    eigenvalues: np.ndarray
    normal_covariance: np.ndarray
    plane_angle: float
    rms_residual: float
    num_points: int
    num_inliers: int
    method: str
    compute_time: float = 0.0
    inliers: np.ndarray | None = field(default=None, repr=False)


def check_points(points) -> np.ndarray:
    """Returns the points as a float (n, 3) array or raises the typed error that says what is
    wrong."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InsufficientPointsError(f"points must have shape (n, 3), got {p.shape}")
    if p.shape[0] < 3:
        raise InsufficientPointsError(f"a plane needs at least 3 points, got {p.shape[0]}")
    if not np.isfinite(p).all():
        bad = int(np.count_nonzero(~np.isfinite(p).all(axis=1)))
        raise NonFiniteInputError(
            f"{bad} of {p.shape[0]} points contain NaN or inf; drop them before fitting"
        )
    return p


def orient_toward(normal: np.ndarray, point: np.ndarray, viewpoint) -> np.ndarray:
    """Flips ``normal`` so that it points from ``point`` toward ``viewpoint``."""
    if viewpoint is None:
        viewpoint = np.zeros(3)
    return (
        -normal if float(normal @ (np.asarray(viewpoint, dtype=float) - point)) < 0.0 else normal
    )


def check_spectrum(eigenvalues, n: int, scale: float = 1.0) -> None:
    """Raises CoincidentPointsError / CollinearPointsError when the points do not span a plane.
    ``scale`` is the squared distance of the points from the origin the moments were taken
    about: variances below round-off of it count as zero."""
    l1, l2, l3 = eigenvalues
    if not l3 > _ROUNDOFF * max(1.0, scale):
        raise CoincidentPointsError(f"all {n} points coincide (largest variance {l3:.3g} m^2)")
    if l2 <= _ROUNDOFF * l3 or l2 < SEPARATION_RATIO * max(l1, 0.0):
        raise CollinearPointsError(
            f"the {n} points lie on a line: the two smallest eigenvalues "
            f"({l1:.3g}, {l2:.3g} m^2) cannot be separated "
            f"(need lambda_2 >= {SEPARATION_RATIO:g} lambda_1); sweep the wrist over more angles"
        )


# Raw second moments lose about eps * |x|^2 / variance of precision; shift the points first
# when they are farther than this from the origin (m). A sweep in {W} is well within it.
_SHIFT_BEYOND = 4.0


def _moments(p: np.ndarray):
    """Mean and Bessel-corrected covariance (Eq. 5-14) of (n, 3) points, as Python floats.

    One matrix product gives every sum: the points, transposed into a (4, n) buffer whose last
    row is ones, times their (n, 3) view: rows x, y, z of the 4 x 3 result are the raw second
    moments, row 4 the sums. About twice as fast as the three matrix-vector products and a sum
    over a (3, n) copy it replaces, and three times as fast as ``centred.T @ centred``
    (bench/bench_pca.py).
    """
    n = p.shape[0]
    c = np.empty((4, n))
    c[:3] = p.T
    x0, y0, z0 = p[0].tolist()
    if max(abs(x0), abs(y0), abs(z0)) > _SHIFT_BEYOND:
        c[:3] -= np.array([[x0], [y0], [z0]])
    else:
        x0 = y0 = z0 = 0.0
    c[3] = 1.0
    (xx, xy, xz), (_, yy, yz), (_, _, zz), (sx, sy, sz) = (c @ c[:3].T).tolist()
    f = 1.0 / (n - 1)
    cov = (
        (xx - sx * sx / n) * f,
        (xy - sx * sy / n) * f,
        (xz - sx * sz / n) * f,
        (yy - sy * sy / n) * f,
        (yz - sy * sz / n) * f,
        (zz - sz * sz / n) * f,
    )
    return (x0 + sx / n, y0 + sy / n, z0 + sz / n), cov


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _lapack_eigh(a00, a01, a02, a11, a12, a22):
    w, v = np.linalg.eigh(np.array([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]]))
    return tuple(w.tolist()), tuple(tuple(col) for col in v.T.tolist())


def sym3_eigh(a):
    """Eigenvalues (ascending) and unit eigenvectors of a symmetric 3x3 matrix, given as a 3x3
    array or as its upper triangle ``(a00, a01, a02, a11, a12, a22)``. Returns
    ``((l1, l2, l3), (v1, v2, v3))`` as plain floats, ``v_i`` the eigenvector of ``l_i``.

    Closed form in plain floats (about 10x faster than LAPACK on one 3x3): the smallest
    eigenvalue from the trigonometric solution of the characteristic cubic, its eigenvector from
    the null space of ``a - lambda_1 I`` (the largest cross product of two rows), and the other
    two from the remaining 2x2 problem. Falls back to LAPACK when the two smallest eigenvalues
    are too close for the null space to be accurate.
    """
    if isinstance(a, np.ndarray):
        a00, a01, a02, a11, a12, a22 = a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2]
        a00, a01, a02, a11, a12, a22 = (
            float(a00),
            float(a01),
            float(a02),
            float(a11),
            float(a12),
            float(a22),
        )
    else:
        a00, a01, a02, a11, a12, a22 = a

    q = (a00 + a11 + a22) / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    d0, d1, d2 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1) / 6.0)
    if not p > 0.0:
        return _lapack_eigh(a00, a01, a02, a11, a12, a22)
    b00, b11, b22 = d0 / p, d1 / p, d2 / p
    b01, b02, b12 = a01 / p, a02 / p, a12 / p
    r = 0.5 * (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    # acos of the clipped invariant r (not an angle between vectors): its poor conditioning at
    # r = +-1 (two equal eigenvalues) moves l1 only to second order, and the eigenvectors and
    # the returned eigenvalues (Rayleigh quotients) do not come from phi at all.
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    l3 = q + 2.0 * p * math.cos(phi)
    l1 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    l2 = 3.0 * q - l3 - l1
    if not (l2 - l1) >= 1e-3 * (l3 - l1):
        return _lapack_eigh(a00, a01, a02, a11, a12, a22)
    r0, r1, r2 = (a00 - l1, a01, a02), (a01, a11 - l1, a12), (a02, a12, a22 - l1)
    best, best_n = None, -1.0
    for c in (_cross(r0, r1), _cross(r0, r2), _cross(r1, r2)):
        nc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        if nc > best_n:
            best, best_n = c, nc
    if not best_n > 0.0:
        return _lapack_eigh(a00, a01, a02, a11, a12, a22)
    inv = 1.0 / math.sqrt(best_n)
    v1 = (best[0] * inv, best[1] * inv, best[2] * inv)
    # The other two: the 2x2 problem in an orthonormal basis (e1, e2) of the plane normal to v1.
    ux, uy, uz = abs(v1[0]), abs(v1[1]), abs(v1[2])
    e1 = _cross(
        v1,
        (1.0, 0.0, 0.0)
        if ux <= uy and ux <= uz
        else ((0.0, 1.0, 0.0) if uy <= uz else (0.0, 0.0, 1.0)),
    )
    inv = 1.0 / math.sqrt(_dot(e1, e1))
    e1 = (e1[0] * inv, e1[1] * inv, e1[2] * inv)
    e2 = _cross(v1, e1)

    ae1 = (
        a00 * e1[0] + a01 * e1[1] + a02 * e1[2],
        a01 * e1[0] + a11 * e1[1] + a12 * e1[2],
        a02 * e1[0] + a12 * e1[1] + a22 * e1[2],
    )
    ae2 = (
        a00 * e2[0] + a01 * e2[1] + a02 * e2[2],
        a01 * e2[0] + a11 * e2[1] + a12 * e2[2],
        a02 * e2[0] + a12 * e2[1] + a22 * e2[2],
    )
    av1 = (
        a00 * v1[0] + a01 * v1[1] + a02 * v1[2],
        a01 * v1[0] + a11 * v1[1] + a12 * v1[2],
        a02 * v1[0] + a12 * v1[1] + a22 * v1[2],
    )
    m11, m12, m22 = _dot(e1, ae1), _dot(e1, ae2), _dot(e2, ae2)
    theta = 0.5 * math.atan2(2.0 * m12, m11 - m22)
    ct, st = math.cos(theta), math.sin(theta)
    v3 = (ct * e1[0] + st * e2[0], ct * e1[1] + st * e2[1], ct * e1[2] + st * e2[2])
    v2 = _cross(v3, v1)
    half = math.hypot(0.5 * (m11 - m22), m12)
    mid = 0.5 * (m11 + m22)
    return (_dot(v1, av1), mid - half, mid + half), (v1, v2, v3)  # Rayleigh quotients


def pca_normal_covariance(evals, vecs, n: int) -> np.ndarray:
    """First-order covariance of the smallest eigenvector of a sample covariance of n points:
    sum over j = 2, 3 of lambda_1 lambda_j / (n (lambda_j - lambda_1)^2) v_j v_j^T."""
    l1, l2, l3 = evals
    w2 = l1 * l2 / (n * (l2 - l1) ** 2)
    w3 = l1 * l3 / (n * (l3 - l1) ** 2)
    (a0, a1, a2), (b0, b1, b2) = vecs[1], vecs[2]
    xy = w2 * a0 * a1 + w3 * b0 * b1
    xz = w2 * a0 * a2 + w3 * b0 * b2
    yz = w2 * a1 * a2 + w3 * b1 * b2
    xx = w2 * a0 * a0 + w3 * b0 * b0
    yy = w2 * a1 * a1 + w3 * b1 * b1
    zz = w2 * a2 * a2 + w3 * b2 * b2
    return np.array(((xx, xy, xz), (xy, yy, yz), (xz, yz, zz)))


def pca_fit(points, viewpoint=None) -> PlaneEstimate:
    """The paper's PCA plane (Eq. 4-15): the mean point, the Bessel-corrected covariance, and the
    eigenvector of its smallest eigenvalue as the normal, turned toward ``viewpoint`` (default:
    the frame origin, i.e. the wrist).

    Raises InsufficientPointsError, NonFiniteInputError, CoincidentPointsError or
    CollinearPointsError for input that does not define a plane.
    """
    t0 = time.perf_counter()
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
        check_points(p)  # raises the typed error
    n = p.shape[0]
    mean, cov = _moments(p)
    if not math.isfinite(sum(cov) + sum(mean)):
        check_points(p)  # a NaN or inf anywhere reaches the moments; name the bad points
    evals, vecs = sym3_eigh(cov)  # ascending (Eq. 15)
    check_spectrum(evals, n, mean[0] ** 2 + mean[1] ** 2 + mean[2] ** 2)
    v = vecs[0]
    vx, vy, vz = (0.0, 0.0, 0.0) if viewpoint is None else viewpoint
    if v[0] * (vx - mean[0]) + v[1] * (vy - mean[1]) + v[2] * (vz - mean[2]) < 0.0:
        v = (-v[0], -v[1], -v[2])
    elapsed = time.perf_counter() - t0
    return PlaneEstimate(
        point=np.array(mean),
        normal=np.array(v),
        offset=v[0] * mean[0] + v[1] * mean[1] + v[2] * mean[2],
        eigenvalues=np.array(evals),
        normal_covariance=pca_normal_covariance(evals, vecs, n),
        plane_angle=tilt_from_z(*v),
        rms_residual=math.sqrt(max(evals[0], 0.0) * (n - 1) / n),
        num_points=n,
        num_inliers=n,
        method="pca",
        compute_time=elapsed,
    )


def beams_batch(origins, directions, ranges, valid=None):
    """Checks a batch of T sweeps over the same n beams: ``origins`` and ``directions`` (n, 3),
    ``ranges`` (T, n), ``valid`` (T, n) (default: the finite ranges). Returns (o, u, r, w,
    counts, ref): the beams relative to ``ref`` (the centroid of the beams' mean hit points, so
    that the second moments below lose no precision), ranges with 0 where not valid, the weights
    (T, n) as floats and the valid counts (T,)."""
    o = np.asarray(origins, dtype=float)
    u = np.asarray(directions, dtype=float)
    r = np.asarray(ranges, dtype=float)
    if o.ndim != 2 or o.shape[1] != 3 or u.shape != o.shape:
        raise InsufficientPointsError(
            f"origins and directions must both be (n, 3), got {o.shape} and {u.shape}"
        )
    if r.ndim != 2 or r.shape[1] != o.shape[0]:
        raise InsufficientPointsError(f"ranges must be (T, {o.shape[0]}), got {r.shape}")
    if not (np.isfinite(o).all() and np.isfinite(u).all()):
        raise NonFiniteInputError("beam origins or directions contain NaN or inf")
    w = np.isfinite(r) if valid is None else np.asarray(valid, dtype=bool) & np.isfinite(r)
    if w.shape != r.shape:
        raise InsufficientPointsError(f"valid mask {w.shape} does not match ranges {r.shape}")
    counts = w.sum(axis=1)
    if (counts < 3).any():
        raise InsufficientPointsError(
            f"a plane needs at least 3 points; {int((counts < 3).sum())} of {r.shape[0]} trials "
            f"have fewer (smallest: {int(counts.min())})"
        )
    r = np.where(w, r, 0.0)
    per_beam = w.sum(axis=0)
    seen = per_beam > 0
    mean_r = r.sum(axis=0)[seen] / per_beam[seen]
    ref = (o[seen] + mean_r[:, None] * u[seen]).mean(axis=0)
    return o - ref, u, r, w.astype(float), counts, ref


def pca_fit_batch(origins, directions, ranges, valid=None, viewpoint=None):
    """The paper's PCA plane (as pca_fit) for T sweeps over the same n beams at once (trial t's
    points are ``origins + ranges[t, :, None] * directions`` where ``valid[t]``; see
    beams_batch). The covariances come from three matrix products of the (T, n) ranges with
    fixed (n, 9) beam tensors, the normals from one batched 3x3 eigenproblem (np.linalg.eigh on
    (T, 3, 3)): no loop over trials or points. Normals point toward ``viewpoint`` ((3,) or
    (T, 3); default: the mean beam origin, as pca_estimate on a Sweep).

    Returns (normals (T, 3), offsets (T,), means (T, 3), eigenvalues (T, 3) ascending).
    Raises InsufficientPointsError if a trial has fewer than 3 valid points; a trial whose
    points do not span a plane gives whatever eigenvector LAPACK returns (check the
    eigenvalues, as check_spectrum does for one set)."""
    o, u, r, w, counts, ref = beams_batch(origins, directions, ranges, valid)
    oo = (o[:, :, None] * o[:, None, :]).reshape(-1, 9)
    ou = (o[:, :, None] * u[:, None, :]).reshape(-1, 9)
    uu = (u[:, :, None] * u[:, None, :]).reshape(-1, 9)
    total = w @ o + r @ u
    second = w @ oo + r @ (ou + ou.reshape(-1, 3, 3).transpose(0, 2, 1).reshape(-1, 9))
    second += (r * r) @ uu
    mean = total / counts[:, None]
    cov = second.reshape(-1, 3, 3) - counts[:, None, None] * mean[:, :, None] * mean[:, None, :]
    cov /= (counts - 1)[:, None, None]
    evals, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    vp = (w @ o) / counts[:, None] if viewpoint is None else np.asarray(viewpoint) - ref
    flip = np.einsum("tk,tk->t", normals, vp - mean) < 0.0
    normals = np.where(flip[:, None], -normals, normals)
    mean = mean + ref
    return normals, np.einsum("tk,tk->t", normals, mean), mean, evals
