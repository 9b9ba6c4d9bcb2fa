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


def _residuals_jacobian(n, c, pt, ut):
    """Range residuals e (k,) and their Jacobian J (3, k) with respect to (a, b, c), for
    n = normalise(n + a e1 + b e2), at a = b = 0. ``pt``/``ut``: points/directions as (3, k)."""
    e1, e2 = tangent_basis(n)
    basis = np.array([n, e1, e2])
    bp = basis @ pt
    bu = basis @ ut
    s = bu[0]
    inv = 1.0 / s
    e = (bp[0] - c) * inv
    jac = np.empty((3, pt.shape[1]))
    np.multiply(bp[1] - e * bu[1], inv, out=jac[0])
    np.multiply(bp[2] - e * bu[2], inv, out=jac[1])
    np.negative(inv, out=jac[2])
    return e, jac, e1, e2


def _step(n, c, e1, e2, delta):
    """(n, c) after the tangent step delta = (a, b, dc), renormalised jointly (e is invariant
    under scaling n and c together)."""
    m = n + delta[0] * e1 + delta[1] * e2
    norm = math.sqrt(float(m @ m))
    return m / norm, (c + delta[2]) / norm


def _away(n, c, ut):
    """Orients (n, c) so that n points along the beams (n . u > 0), where e = ... / (n . u) is
    positive-denominator."""
    if float(n @ ut.sum(axis=1)) < 0.0:
        return -n, -c
    return n, c


def _start(p, start):
    if start is None:
        est = pca_fit(p)
        return est.normal.copy(), float(est.offset)
    n = np.asarray(start[0], dtype=float)
    nn = np.linalg.norm(n)
    return n / nn, float(start[1]) / nn


def range_ml_core(p, u, start=None, max_iterations: int = 20, tol: float = 1e-13):
    """Gauss-Newton for the range-space least-squares plane. Returns (n, c, e, jac, e1, e2,
    iterations) with n along the beams; ``start`` (normal, offset) defaults to PCA on p."""
    pt = np.ascontiguousarray(p.T)
    ut = np.ascontiguousarray(u.T)
    n, c = _away(*_start(p, start), ut)
    it = 0
    for it in range(1, max_iterations + 1):
        e, jac, e1, e2 = _residuals_jacobian(n, c, pt, ut)
        jtj = jac @ jac.T
        delta = -np.linalg.solve(jtj, jac @ e)
        n, c = _step(n, c, e1, e2, delta)
        if abs(delta[0]) + abs(delta[1]) < tol and abs(delta[2]) < tol * max(1.0, abs(c)):
            break
    e, jac, e1, e2 = _residuals_jacobian(n, c, pt, ut)
    return n, c, e, jac, e1, e2, it


def _covariance(e, jac, e1, e2, dof_sub=3):
    k = e.shape[0]
    s2 = float(e @ e) / max(k - dof_sub, 1)
    try:
        cov = s2 * np.linalg.inv(jac @ jac.T)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    basis = np.stack([e1, e2], axis=1)
    return basis @ cov[:2, :2] @ basis.T


def range_ml_fit(data, start=None, max_iterations: int = 20, tol: float = 1e-13, viewpoint=None):
    """The maximum-likelihood plane under Gaussian noise along each beam (see the module doc).

    ``data`` must be a Sweep (bare points raise BeamsRequiredError). ``start`` (normal, offset)
    defaults to the PCA plane. ``normal_covariance`` is (J^T J)^-1 sigma_hat^2 mapped to 3x3;
    ``rms_residual`` is the rms orthogonal distance (like every method); not robust to outliers.
    """
    t0 = time.perf_counter()
    _, sweep, viewpoint = split_input(data, viewpoint)
    p, _, u = check_sweep(sweep, "range_ml")
    n, c, e, jac, e1, e2, _ = range_ml_core(p, u, start, max_iterations, tol)
    return finish(n, c, p, None, "range_ml", t0, viewpoint, normal_covariance=_covariance(e, jac, e1, e2))


def minimax_fit(
    data,
    start=None,
    iterations: int = 3,
    trust_angle: float = 0.02,
    trust_offset: float = 0.02,
    tol: float = 1e-12,
    viewpoint=None,
):
    """The Chebyshev (L-infinity) plane in range space: min over (n, c) of max_i |e_i|.

    From the range_ml plane (or ``start``), each iteration linearises e(a, b, c) = e + J^T delta
    and solves the LP  min t  s.t.  -t <= e_i + J_i . delta <= t  with |a|, |b| <= trust_angle
    (rad) and |dc| <= trust_offset (m), with scipy.optimize.linprog(method="highs"); at most
    ``iterations`` times, fewer once the step is below ``tol``.

    Choose it only when the range noise is bounded and there are no outliers (e.g. a uniform or
    quantisation error); ``normal_covariance`` is the range_ml one at the minimax plane (a
    conservative bound: the minimax spread is far smaller under bounded noise).
    """
    from scipy.optimize import linprog

    t0 = time.perf_counter()
    _, sweep, viewpoint = split_input(data, viewpoint)
    p, _, u = check_sweep(sweep, "minimax")
    if start is None:
        n, c, e, jac, e1, e2, _ = range_ml_core(p, u)
    else:
        n, c = _start(p, start)
    pt = np.ascontiguousarray(p.T)
    ut = np.ascontiguousarray(u.T)
    n, c = _away(n, c, ut)
    k = p.shape[0]
    cost = np.array([0.0, 0.0, 0.0, 1.0])
    bounds = [(-trust_angle, trust_angle), (-trust_angle, trust_angle), (-trust_offset, trust_offset), (0.0, None)]
    ones = -np.ones((k, 1))
    for _ in range(max(1, iterations)):
        e, jac, e1, e2 = _residuals_jacobian(n, c, pt, ut)
        # Scale residuals to millimetres for the LP tolerances (1e-7 absolute in HiGHS).
        jt = jac.T * 1e3
        a_ub = np.block([[jt, ones], [-jt, ones]])
        b_ub = np.concatenate([-e, e]) * 1e3
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
        if res.status != 0:
            break
        delta = res.x[:3]
        n, c = _step(n, c, e1, e2, delta)
        if abs(delta[0]) + abs(delta[1]) < tol and abs(delta[2]) < tol * max(1.0, abs(c)):
            break
    e, jac, e1, e2 = _residuals_jacobian(n, c, pt, ut)
    return finish(n, c, p, None, "minimax", t0, viewpoint, normal_covariance=_covariance(e, jac, e1, e2))
