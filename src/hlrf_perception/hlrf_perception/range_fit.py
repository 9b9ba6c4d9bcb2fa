"""Planes fitted in range space, from each beam's origin o_i and unit direction u_i.

For the plane n . x = c, beam i reads r_hat_i = (c - n . o_i) / (n . u_i), so the range residual is

    e_i = r_i - r_hat_i = (n . p_i - c) / (n . u_i),      p_i = o_i + r_i u_i,

the orthogonal residual divided by the cosine of the beam's incidence. The noise of an LRF is
along the beam; PCA (orthogonal least squares with equal weights) is the maximum-likelihood plane
only for isotropic point noise, and with range noise on beams of different incidence it is biased
(errors in variables). Here the rays are known exactly and only r_i is noisy, so:

* ``range_ml``: least squares in range space, sum e_i^2, by Gauss-Newton on (a, b, c) with
  n = normalise(n0 + a e1 + b e2) (a 2-parameter normal on the sphere and the offset), from the
  PCA start. The ML plane for Gaussian range noise; unbiased to first order for any zero-mean
  range noise. Covariance (J^T J)^-1 sigma_hat^2.
* ``minimax``: the Chebyshev fit, min max |e_i|, linearised around the range_ml plane and solved
  as a 4-variable linear program (scipy's HiGHS), re-linearised a few times. For bounded noise
  (uniform +-h) the extreme residuals pin the plane and its error falls as 1/n instead of
  1/sqrt(n); for Gaussian noise or any outlier it is worse than range_ml.

Pure numpy (+ scipy.optimize.linprog for minimax), no rclpy; no loop over points.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .fit_common import check_sweep, finish, split_input, tangent_basis
from .plane_fit import pca_fit


def _residuals_jacobian(n, c, x6):
    """Range residuals e (k,) and their Jacobian J (3, k) with respect to (a, b, c), for
    n = normalise(n + a e1 + b e2), at a = b = 0. ``x6``: the points (rows 0-2) and the
    directions (rows 3-5) as one (6, k) array, projected on (n, e1, e2) in one matrix product."""
    e1, e2 = tangent_basis(n)
    k = x6.shape[1]
    basis = np.zeros((6, 6))
    basis[0, :3] = basis[3, 3:] = n
    basis[1, :3] = basis[4, 3:] = e1
    basis[2, :3] = basis[5, 3:] = e2
    b = basis @ x6
    bp, bu = b[:3], b[3:]
    inv = 1.0 / bu[0]
    # Rows 0-2: J; row 3: e (so that J [J; e]^T gives J J^T and J e in one product).
    j4 = np.empty((4, k))
    e = j4[3]
    np.subtract(bp[0], c, out=e)
    e *= inv
    np.multiply(bu[1], e, out=j4[0])
    np.subtract(bp[1], j4[0], out=j4[0])
    j4[0] *= inv
    np.multiply(bu[2], e, out=j4[1])
    np.subtract(bp[2], j4[1], out=j4[1])
    j4[1] *= inv
    np.negative(inv, out=j4[2])
    return e, j4[:3], e1, e2


def _step(n, c, e1, e2, delta):
    """(n, c) after the tangent step delta = (a, b, dc), renormalised jointly (e is invariant
    under scaling n and c together)."""
    m = n + delta[0] * e1 + delta[1] * e2
    norm = math.sqrt(float(m @ m))
    return m / norm, (c + delta[2]) / norm


def _away(n, c, x6):
    """Orients (n, c) so that n points along the beams (n . u > 0): the denominators of e are then
    positive."""
    if float(n @ x6[3:].sum(axis=1)) < 0.0:
        return -n, -c
    return n, c


def _start(p, start):
    if start is None:
        est = pca_fit(p)
        return est.normal.copy(), float(est.offset), est.eigenvalues
    n = np.asarray(start[0], dtype=float)
    nn = np.linalg.norm(n)
    return n / nn, float(start[1]) / nn, None


def stack_beams(p, u):
    """Points and beam directions as one (6, k) array: the layout the Gauss-Newton steps use
    (select beams with np.compress(mask, x6, axis=1))."""
    x6 = np.empty((6, p.shape[0]))
    x6[:3] = p.T
    x6[3:] = u.T
    return x6


def _normal_equations(e, jac):
    """J J^T (3x3) and J e (3,) in one matrix product (jac and e are rows of one (4, k) array
    when they come from _residuals_jacobian)."""
    base = jac.base if jac.base is not None and jac.base.shape == (4, jac.shape[1]) else None
    if base is not None and np.may_share_memory(base[3], e):
        m = jac @ base.T
    else:
        m = jac @ np.vstack([jac, e[None, :]]).T
    return m[:, :3], m[:, 3]


def _solve3(a, b):
    """x = a^-1 b for a symmetric positive definite 3x3 a (Cramer's rule in plain floats: the
    LAPACK call costs more than the rest of a Gauss-Newton step)."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = a.tolist()
    b0, b1, b2 = b.tolist()
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not det > 0.0:
        raise np.linalg.LinAlgError("singular normal equations")
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    inv = 1.0 / det
    return (
        (c00 * b0 + c01 * b1 + c02 * b2) * inv,
        (c01 * b0 + c11 * b1 + c12 * b2) * inv,
        (c02 * b0 + c12 * b1 + c22 * b2) * inv,
    )


def _converged(delta, c, tol):
    return abs(delta[0]) + abs(delta[1]) < tol and abs(delta[2]) < tol * max(1.0, abs(c))


def range_ml_core(x6, start, max_iterations: int = 20, tol: float = 1e-6):
    """Gauss-Newton for the range-space least-squares plane on x6 (stack_beams) from ``start``
    (unit normal, offset). Returns (n, c, e, jac, e1, e2, J J^T); e is invariant under
    (n, c) -> (-n, -c), so the sign of the normal is left as given (finish orients it).

    Stops once the step is below ``tol`` (rad, and m relative to c). On a plate sweep from the
    PCA plane the steps go 5e-4 -> 5e-8 -> 7e-12 rad, so the plane returned is far closer than
    tol to the fixed point. e and J are those of the last linearisation (one step before the
    returned plane)."""
    n, c = np.asarray(start[0], dtype=float), float(start[1])
    for _ in range(max(1, max_iterations)):
        e, jac, e1, e2 = _residuals_jacobian(n, c, x6)
        jtj, jte = _normal_equations(e, jac)
        delta = _solve3(jtj, -jte)
        n, c = _step(n, c, e1, e2, delta)
        if _converged(delta, c, tol):
            break
    return n, c, e, jac, e1, e2, jtj


def _covariance(e, jac, e1, e2, dof_sub=3, jtj=None):
    """sigma_hat^2 (J J^T)^-1, its (a, b) block mapped to the 3x3 covariance of the normal."""
    k = e.shape[0]
    if jtj is None:
        jtj, _ = _normal_equations(e, jac)
    s2 = float(e @ e) / max(k - dof_sub, 1)
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = jtj.tolist()
    # The (a, b) block of the inverse: cofactors over the determinant.
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c11 = a00 * a22 - a02 * a02
    det = a00 * c00 + a01 * c01 + a02 * (a01 * a12 - a02 * a11)
    if not det > 0.0:
        return np.full((3, 3), np.inf)
    f = s2 / det
    basis = np.stack([e1, e2], axis=1)
    return basis @ np.array([[c00 * f, c01 * f], [c01 * f, c11 * f]]) @ basis.T


def range_ml_arrays(x6, start, max_iterations: int = 20, tol: float = 1e-6):
    """range_ml on x6 (stack_beams of checked arrays) from ``start`` (normal, offset):
    (normal, offset, 3x3 normal covariance). For callers that already hold a close plane
    (msac's refit)."""
    n, c, e, jac, e1, e2, jtj = range_ml_core(x6, start, max_iterations, tol)
    return n, c, _covariance(e, jac, e1, e2, jtj=jtj)


def range_ml_fit(data, start=None, max_iterations: int = 20, tol: float = 1e-6, viewpoint=None):
    """The maximum-likelihood plane under Gaussian noise along each beam (see the module doc).

    ``data`` must be a Sweep (bare points raise BeamsRequiredError). ``start`` (normal, offset)
    defaults to the PCA plane. ``normal_covariance`` is (J^T J)^-1 sigma_hat^2 mapped to 3x3;
    ``rms_residual`` is the rms orthogonal distance (like every method); not robust to outliers.
    """
    t0 = time.perf_counter()
    _, sweep, viewpoint = split_input(data, viewpoint)
    p, _, u = check_sweep(sweep, "range_ml")
    n0, c0, evals = _start(p, start)
    n, c, e, jac, e1, e2, jtj = range_ml_core(stack_beams(p, u), (n0, c0), max_iterations, tol)
    cov = _covariance(e, jac, e1, e2, jtj=jtj)
    return finish(
        n, c, p, None, "range_ml", t0, viewpoint, eigenvalues=evals, normal_covariance=cov
    )


def _chebyshev_step(linprog, e, jac, bounds, active_size: int, max_rounds: int = 50):
    """The step delta (3,) minimising max_i |e_i + J_i . delta| within ``bounds``, or None if the
    LP fails. Residuals are scaled to millimetres for the LP tolerances (HiGHS: 1e-7 absolute)."""
    jt = jac.T * 1e3
    es = e * 1e3
    k = es.shape[0]
    cost = np.array([0.0, 0.0, 0.0, 1.0])
    if k <= active_size:
        act = np.arange(k)
    else:
        act = np.argpartition(-np.abs(es), active_size)[:active_size]
    for _ in range(max_rounds):
        m = act.shape[0]
        a_ub = np.empty((2 * m, 4))
        a_ub[:m, :3] = jt[act]
        np.negative(a_ub[:m, :3], out=a_ub[m:, :3])
        a_ub[:, 3] = -1.0
        b_ub = np.concatenate([-es[act], es[act]])
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
        if res.status != 0:
            return None
        delta, t = res.x[:3], res.x[3]
        r = np.abs(es + jt @ delta)
        viol = np.flatnonzero(r > t + 1e-7 * max(1.0, t))
        if viol.shape[0] == 0:
            return delta
        if viol.shape[0] > active_size:
            viol = viol[np.argpartition(-r[viol], active_size)[:active_size]]
        act = np.union1d(act, viol)
    return delta


def minimax_fit(
    data,
    start=None,
    iterations: int = 3,
    trust_angle: float = 0.02,
    trust_offset: float = 0.02,
    tol: float = 1e-9,
    active_size: int = 48,
    viewpoint=None,
):
    """The Chebyshev (L-infinity) plane in range space: min over (n, c) of max_i |e_i|.

    From the range_ml plane (or ``start``), each iteration linearises e(a, b, c) = e + J^T delta
    and solves the LP  min t  s.t.  -t <= e_i + J_i . delta <= t  with |a|, |b| <= trust_angle
    (rad) and |dc| <= trust_offset (m), with scipy.optimize.linprog(method="highs"); at most
    ``iterations`` times, fewer once the step is below ``tol``. Each LP is solved on an active
    set: the ``active_size`` largest |e_i|, grown by the worst violators until no point violates
    the bound (the same optimum as the LP on all points, at a fraction of its size).

    Choose it only when the range noise is bounded and there are no outliers (e.g. a uniform or
    quantisation error); ``normal_covariance`` is the range_ml one at the minimax plane (a
    conservative bound: the minimax spread is far smaller under bounded noise).
    """
    from scipy.optimize import linprog

    t0 = time.perf_counter()
    _, sweep, viewpoint = split_input(data, viewpoint)
    p, _, u = check_sweep(sweep, "minimax")
    xt = stack_beams(p, u)
    n, c, evals = _start(p, start)
    if start is None:
        n, c, *_ = range_ml_core(xt, (n, c))
    n, c = _away(n, c, xt)
    bounds = [
        (-trust_angle, trust_angle),
        (-trust_angle, trust_angle),
        (-trust_offset, trust_offset),
        (0.0, None),
    ]
    for _ in range(max(1, iterations)):
        e, jac, e1, e2 = _residuals_jacobian(n, c, xt)
        delta = _chebyshev_step(linprog, e, jac, bounds, active_size)
        if delta is None:
            break
        n, c = _step(n, c, e1, e2, delta)
        if _converged(delta, c, tol):
            break
    e, jac, e1, e2 = _residuals_jacobian(n, c, xt)
    cov = _covariance(e, jac, e1, e2)
    return finish(
        n, c, p, None, "minimax", t0, viewpoint, eigenvalues=evals, normal_covariance=cov
    )


def _tangent_basis_batch(n):
    """tangent_basis for (T, 3) unit vectors: (e1, e2), each (T, 3)."""
    a = np.abs(n)
    pick = np.where(
        (a[:, 0] <= a[:, 1]) & (a[:, 0] <= a[:, 2]), 0, np.where(a[:, 1] <= a[:, 2], 1, 2)
    )
    axis = np.zeros_like(n)
    axis[np.arange(n.shape[0]), pick] = 1.0
    e1 = np.cross(n, axis)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(n, e1)


def range_ml_batch(
    origins,
    directions,
    ranges,
    valid=None,
    start=None,
    viewpoint=None,
    max_iterations: int = 20,
    tol: float = 1e-7,
):
    """range_ml (the range-space least-squares plane, see range_ml_fit) for T sweeps over the
    same n beams at once (the layout of plane_fit.pca_fit_batch): Gauss-Newton steps on all
    trials together, every projection a (T, 3) x (3, n) matrix product and the normal equations
    batched 3x3 solves, until every step is below ``tol`` (rad, and m relative to the offset),
    at most ``max_iterations``. ``start``: (normals (T, 3), offsets (T,)), default the batched
    PCA plane. Normals point toward ``viewpoint`` (default: the mean beam origin).

    Returns (normals (T, 3), offsets (T,)). A trial whose normal equations are singular (a
    collinear sample) gets NaN."""
    from .plane_fit import beams_batch, pca_fit_batch

    o, u, r, w, counts, ref = beams_batch(origins, directions, ranges, valid)
    if start is None:
        n, c, _, _ = pca_fit_batch(origins, directions, ranges, w > 0)
    else:
        n, c = (np.array(v, dtype=float) for v in start)
    norm = np.linalg.norm(n, axis=1)
    n, c = n / norm[:, None], c / norm
    c = c - n @ ref  # the offset relative to ref, where o is expressed
    beams = np.ascontiguousarray(np.concatenate([o, u], axis=0).T)  # (3, 2n): origins | directions
    k = o.shape[0]
    full = bool((w > 0).all())
    bad = np.zeros(n.shape[0], dtype=bool)
    for _ in range(max(1, max_iterations)):
        e1, e2 = _tangent_basis_batch(n)
        # Every projection in one product: rows n, e1, e2 (T each) times origins | directions.
        proj = np.concatenate([n, e1, e2], axis=0) @ beams  # (3T, 2n)
        t = n.shape[0]
        n_o, n_u = proj[:t, :k], proj[:t, k:]
        e1_o, e1_u = proj[t : 2 * t, :k], proj[t : 2 * t, k:]
        e2_o, e2_u = proj[2 * t :, :k], proj[2 * t :, k:]
        if full:
            inv = 1.0 / n_u
        else:
            inv = w / np.where(w > 0, n_u, 1.0)
        # e = (n . p - c) / (n . u) with p = o + r u: (n . o - c) / (n . u) + r.
        e = (n_o - c[:, None]) * inv + r
        if not full:
            e *= w
        re = r - e
        j = np.empty((t, 3, k))
        np.multiply(re, e1_u, out=j[:, 0])
        j[:, 0] += e1_o
        j[:, 0] *= inv
        np.multiply(re, e2_u, out=j[:, 1])
        j[:, 1] += e2_o
        j[:, 1] *= inv
        np.negative(inv, out=j[:, 2])
        jtj = np.matmul(j, j.transpose(0, 2, 1))
        jte = np.matmul(j, e[:, :, None])[..., 0]
        det = np.linalg.det(jtj)
        ok = np.isfinite(det) & (det > 0.0)
        bad |= ~ok
        jtj = np.where(ok[:, None, None], jtj, np.eye(3))
        delta = -np.linalg.solve(jtj, np.where(ok[:, None], jte, 0.0)[..., None])[..., 0]
        m = n + delta[:, :1] * e1 + delta[:, 1:2] * e2
        norm = np.linalg.norm(m, axis=1)
        n, c = m / norm[:, None], (c + delta[:, 2]) / norm
        if np.all(
            (np.abs(delta[:, 0]) + np.abs(delta[:, 1]) < tol)
            & (np.abs(delta[:, 2]) < tol * np.maximum(1.0, np.abs(c)))
        ):
            break
    vp = (w @ o) / counts[:, None] if viewpoint is None else np.asarray(viewpoint) - ref
    flip = np.einsum("tk,tk->t", n, vp) - c < 0.0
    n = np.where(flip[:, None], -n, n)
    c = np.where(flip, -c, c) + n @ ref
    n[bad] = np.nan
    c[bad] = np.nan
    return n, c


def plane_crlb(origins, directions, plane, sigma: float):
    """The Cramér–Rao bound of a plane measured by beams (o_i, u_i) under Gaussian range noise:
    r_i = (c - n . o_i) / (n . u_i) + N(0, sigma^2), with n = normalise(n0 + a e1 + b e2) near
    the true normal n0 and c the offset. The Fisher information is J^T J / sigma^2 with the rows
    of J the derivatives at the truth (p_i = o_i + r_i u_i the true hit points):

        dr_i/da = -(e1 . p_i) / (n0 . u_i),  dr_i/db = -(e2 . p_i) / (n0 . u_i),
        dr_i/dc = 1 / (n0 . u_i),

    and no unbiased estimator of (a, b, c) has a covariance below its inverse. Beams that miss
    the plane (behind, or parallel) carry no information and are left out.

    Returns (cov, e1, e2): the 3x3 bound on the covariance of (a, b, c) (rad^2, rad m, m^2) and
    the tangent basis. The bound on the mean squared angle between the estimated and the true
    normal is cov[0, 0] + cov[1, 1]; on one component along a unit tangent t it is
    [t . e1, t . e2] cov[:2, :2] [t . e1, t . e2]^T. Raises CollinearPointsError when the beams
    do not determine the plane (singular information)."""
    from hlrf_geometry.geometry import CollinearPointsError

    o = np.asarray(origins, dtype=float).reshape(-1, 3)
    u = np.asarray(directions, dtype=float).reshape(-1, 3)
    if o.shape != u.shape:
        o = np.broadcast_to(o, u.shape)
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be a finite length > 0 m, got {sigma!r}")
    n0 = np.asarray(plane.normal, dtype=float)
    c0 = float(plane.offset)
    nu = u @ n0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (c0 - o @ n0) / nu
    keep = np.isfinite(r) & (r > 0) & (np.abs(nu) > 1e-12)
    o, u, nu, r = o[keep], u[keep], nu[keep], r[keep]
    e1, e2 = tangent_basis(n0)
    p = o + r[:, None] * u
    j = np.stack([-(p @ e1) / nu, -(p @ e2) / nu, 1.0 / nu], axis=1)
    info = j.T @ j / sigma**2
    w = np.linalg.eigvalsh(info)
    if not (w[0] > 1e-12 * w[-1]):
        raise CollinearPointsError(
            f"the {len(r)} beams do not determine the plane (Fisher information singular)"
        )
    return np.linalg.inv(info), e1, e2
