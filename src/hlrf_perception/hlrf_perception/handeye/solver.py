"""The solver: the mounting and the plate jointly from the sweeps, robust, with covariance.

Part of :mod:`hlrf_perception.handeye` (the package docstring has the derivation)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hlrf_geometry.geometry import (
    Mounting,
    PlaneModel,
    Sweep,
    scans_to_sweep,
)

from ..fit_common import tangent_basis
from .common import (
    DEFAULT_NOISE_SIGMA,
    FINAL_TOL,
    STAGE1_BEAMS,
    HandEyeInputError,
    HandEyeSweep,
    Resolution,
    TooFewPosesError,
    UnobservableError,
    _check_noise_sigma,
    _stack,
    _subset,
    _thinned,
)
from .model import (
    _jacobian,
    _model,
    _plate_normal,
    mounting_from_params,
    residuals_and_jacobian,
)
from .observe import (
    Observability,
    name_directions,
    observability_from_jacobian,
)


@dataclass(frozen=True)
class HandEyeResult:
    """The calibrated mounting and plate, with what they are worth.

    ``mounting``: {W}->{S} (rpy from geometry.rpy_from_matrix); ``plate``: the plate in {B}
    (normal toward the sensor side). ``params``: (x, y, z, rx, ry, rz) around ``nominal``, the
    rotation as R = exp([r]x) R_nominal. ``covariance``: 9x9 over PARAMETERS (x, y, z [m], rx, ry,
    rz [rad], then the plate's normal tilted along e1, e2 = fit_common.tangent_basis(plate.normal)
    [rad] and its offset [m]), sigma_hat^2 (J^T J)^-1 on the inliers; ``mounting_covariance`` its
    6x6 block. Directions in ``unobservable`` were held at their nominal values and have zero
    variance here (they were not estimated). ``std``: the 1-sigma of the six. ``rms_residual``: of
    the inlier ranges (m); ``noise_sigma_hat``: sqrt(SSR / (N - p)) (m).
    """

    mounting: Mounting
    nominal: Mounting
    params: np.ndarray
    plate: PlaneModel
    covariance: np.ndarray
    observable: bool
    unobservable: list
    observability: Observability
    rms_residual: float
    noise_sigma_hat: float
    num_beams: int
    num_inliers: int
    num_poses: int
    nfev: int
    solve_time: float
    success: bool
    message: str
    inliers: np.ndarray = field(repr=False)

    @property
    def mounting_covariance(self) -> np.ndarray:
        return self.covariance[:6, :6]

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.covariance)[:6], 0.0, None))

    def require_observable(self) -> "HandEyeResult":
        if not self.observable:
            raise UnobservableError(self.observability.reason, self.unobservable)
        return self


def initial_plate(sweeps: Sequence[HandEyeSweep], mounting: Mounting = Mounting()) -> PlaneModel:
    """A start for the plate in {B}: every sweep's points with the ``mounting`` (geometry
    .scans_to_sweep), taken to {B} with its pose and fitted together by the robust MSAC plane
    (threshold 50 mm: the nominal mounting's own error must stay inside it)."""
    from ..estimators import fit_plane

    parts = [
        scans_to_sweep(s.ranges, s.beam_angles, s.wrist_angles, mounting).transformed(s.pose)
        for s in sweeps
    ]
    whole = Sweep(
        points=np.concatenate([p.points for p in parts]),
        origins=np.concatenate([p.origins for p in parts]),
        directions=np.concatenate([p.directions for p in parts]),
        ranges=np.concatenate([p.ranges for p in parts]),
        scan_index=np.concatenate([p.scan_index for p in parts]),
        wrist_angles=np.concatenate([p.wrist_angles for p in parts]),
        frame_id="base_link",
    )
    est = fit_plane(whole, "msac", threshold=0.05, refit="pca", seed=0)
    return PlaneModel(normal=est.normal, offset=float(est.offset))


class _Problem:
    """The least-squares problem over (xi, plate) for one set of beams: the mounting moves only
    in the rows of ``basis`` (resolution units), theta = theta0 + S basis^T xi, and the plate in
    tangent coordinates around ``plate_c``; all variables in resolution units."""

    def __init__(self, beams, theta0, nominal_rotation, basis, plate_c, scale):
        self.beams, self.theta0, self.r0 = beams, theta0, nominal_rotation
        self.basis, self.plate_c, self.scale = basis, plate_c, scale
        self.k = basis.shape[0]
        self.tmat = basis.T * scale[:6, None]  # (6, k)
        self.e1, self.e2 = tangent_basis(plate_c.normal)
        self._cache = None

    def unpack(self, x):
        k, sc = self.k, self.scale
        theta = self.theta0 + self.tmat @ x[:k]
        n, dna, dnb = _plate_normal(
            self.plate_c.normal, self.e1, self.e2, x[k] * sc[6], x[k + 1] * sc[7]
        )
        c = self.plate_c.offset + x[k + 2] * sc[8]
        return theta, PlaneModel(normal=n, offset=float(c)), dna, dnb

    def _eval(self, x):
        """The model at x, kept for the jac call scipy makes at the same x."""
        if self._cache is None or not np.array_equal(self._cache[0], x):
            theta, pl, dna, dnb = self.unpack(x)
            model = _model(self.beams, theta, self.r0, pl)
            self._cache = (np.array(x), theta, pl, dna, dnb, model)
        return self._cache[1:]

    def fun(self, x):
        _, _, _, _, model = self._eval(x)
        return model[0] - self.beams.ranges

    def jac(self, x):
        k, sc = self.k, self.scale
        theta, pl, dna, dnb, model = self._eval(x)
        j = _jacobian(self.beams, theta, pl, *model)
        # The plate columns of j are in the tangent basis of pl.normal; chain them to x's.
        e1p, e2p = tangent_basis(pl.normal)
        dn = j[:, 6:7] * e1p + j[:, 7:8] * e2p  # dr/dn in the tangent plane
        out = np.empty((self.beams.size, k + 3))
        out[:, :k] = j[:, :6] @ self.tmat
        out[:, k] = (dn @ dna) * sc[6]
        out[:, k + 1] = (dn @ dnb) * sc[7]
        out[:, k + 2] = j[:, 8] * sc[8]
        return out

    def solve(self, loss, f_scale, max_nfev, x0=None, tol=1e-8):
        from scipy.optimize import least_squares

        x0 = np.zeros(self.k + 3) if x0 is None else x0
        res = least_squares(
            self.fun,
            x0,
            jac=self.jac,
            method="trf",
            loss=loss,
            f_scale=f_scale,
            max_nfev=max_nfev,
            x_scale=1.0,
            ftol=tol,
            xtol=tol,
            gtol=tol,
        )
        theta, pl, _, _ = self.unpack(res.x)
        return theta, pl, res


def _span(rows: np.ndarray) -> np.ndarray:
    """An orthonormal basis (rows) of the span of ``rows`` (6-vectors)."""
    rows = np.asarray(rows, dtype=float).reshape(-1, 6)
    if rows.shape[0] == 0:
        return rows
    _, s, vt = np.linalg.svd(rows, full_matrices=False)
    return vt[s > 1e-6 * max(float(s.max()), 1e-300)]


def _complement(held: np.ndarray) -> np.ndarray:
    """An orthonormal basis (rows) of the directions orthogonal to the rows of ``held``."""
    held = _span(held)
    if held.shape[0] == 0:
        return np.eye(6)
    _, _, vt = np.linalg.svd(np.vstack([held, np.zeros((6 - held.shape[0], 6))]))
    return vt[held.shape[0] :]


def _robust_solve(beams, theta0, r0, basis, plate0, scale, noise_sigma, trim, max_nfev):
    """Stage 1, robust (soft_l1 with f_scale = noise_sigma), on an even subsample of about
    STAGE1_BEAMS beams spread over every sweep and scan: it only has to get close and tell the
    outliers apart. Stage 2: drop the beams beyond ``trim`` robust sigmas (1.4826 MAD), plain
    least squares on the rest; again while the inlier set changes (at most 3 rounds)."""
    prob = _Problem(_thinned(beams, STAGE1_BEAMS), theta0, r0, basis, plate0, scale)
    theta, pl, res = prob.solve("soft_l1", noise_sigma, max_nfev)
    nfev = int(res.nfev)
    mask = None
    for _ in range(3):
        e_all, _ = residuals_and_jacobian(beams, theta, r0, pl, want_jacobian=False)
        ref = e_all if mask is None else e_all[mask]
        med = float(np.median(ref))
        mad = float(np.median(np.abs(ref - med)))
        new_mask = np.abs(e_all - med) <= trim * max(1.4826 * mad, 1e-9)
        if mask is not None and np.array_equal(new_mask, mask):
            break
        mask = new_mask
        x0 = np.concatenate([basis @ ((theta - theta0) / scale[:6]), np.zeros(3)])
        prob = _Problem(_subset(beams, mask), theta0, r0, basis, pl, scale)
        theta, pl, res = prob.solve("linear", 1.0, max_nfev, x0, tol=FINAL_TOL)
        nfev += int(res.nfev)
    return theta, pl, mask, res, nfev


def calibrate_mounting(
    sweeps: Sequence[HandEyeSweep],
    nominal: Mounting = Mounting(),
    plate: PlaneModel | None = None,
    noise_sigma: float = DEFAULT_NOISE_SIGMA,
    resolution: Resolution = Resolution(),
    trim: float = 4.0,
    range_min: float = 0.02,
    range_max: float = 5.6,
    max_nfev: int = 100,
) -> HandEyeResult:
    """Estimates the mounting {W}->{S} and the plate in {B} from sweeps of one fixed plate at
    known poses (see the module doc). ``nominal``: the starting point, and where unobservable
    directions are held. ``plate``: a start for the plate in {B} (default :func:`initial_plate`).
    ``noise_sigma`` (m): the expected range noise, the scale of the soft_l1 stage and of the
    observability check before solving. ``trim``: beams beyond ``trim`` robust sigmas (1.4826
    MAD) are dropped before the final least squares. ``range_min``/``range_max``: readings
    outside are invalid (UBG: 20 mm, 5.6 m). Raises TooFewPosesError (< 2 sweeps) and
    HandEyeInputError (malformed input, or a start that does not explain the data)."""
    import time

    t_start = time.perf_counter()
    sweeps = list(sweeps)
    for k, s in enumerate(sweeps):
        if not isinstance(s, HandEyeSweep):
            raise HandEyeInputError(f"sweep {k} must be a HandEyeSweep, got {type(s).__name__}")
    if len(sweeps) < 2:
        raise TooFewPosesError(
            f"the mounting needs sweeps at >= 2 poses, got {len(sweeps)}: one sweep can never "
            "observe z and the rotation about z_w (see observability())"
        )
    noise_sigma = _check_noise_sigma(noise_sigma)
    if not (isinstance(trim, (int, float)) and math.isfinite(trim) and trim > 1.0):
        raise HandEyeInputError(f"trim must be a finite number of sigmas > 1, got {trim!r}")
    if not isinstance(nominal, Mounting):
        raise HandEyeInputError(f"nominal must be a Mounting, got {type(nominal).__name__}")
    beams = _stack(sweeps, range_min, range_max)
    if beams.size < 20:
        raise HandEyeInputError(f"only {beams.size} valid beams in all sweeps; need at least 20")
    theta0 = np.concatenate([nominal.offset, np.zeros(3)])
    r0 = nominal.rotation
    plate0 = initial_plate(sweeps, nominal) if plate is None else plate
    scale = resolution.scale

    e0, jac0 = residuals_and_jacobian(beams, theta0, r0, plate0)
    if not np.isfinite(e0).all():
        bad = int(np.count_nonzero(~np.isfinite(e0)))
        raise HandEyeInputError(
            f"{bad} valid beams miss the start plate with the nominal mounting: the start is too "
            "far from the measurements (give a better plate or nominal mounting)"
        )
    obs = observability_from_jacobian(jac0, theta0, noise_sigma, resolution, len(sweeps))
    held = obs.null_space
    nfev = 0
    for _ in range(2):
        # The mounting moves only in the complement of the held directions (rows, resolution
        # units); held directions stay at the nominal values.
        basis = _complement(held)
        theta, pl, mask, res, n_ev = _robust_solve(
            beams, theta0, r0, basis, plate0, scale, noise_sigma, trim, max_nfev
        )
        nfev += n_ev
        # Covariance and observability at the solution, the plate in its own tangent basis.
        sub = _subset(beams, mask)
        e, j = residuals_and_jacobian(sub, theta, r0, pl)
        k = basis.shape[0]
        sigma_hat = math.sqrt(float(e @ e) / max(sub.size - (k + 3), 1))
        obs_final = observability_from_jacobian(j, theta, sigma_hat, resolution, len(sweeps))
        # Re-checked with sigma_hat only when nothing was held: then sigma_hat is the noise;
        # otherwise it also holds the misfit of the held directions and would flag more.
        if held.shape[0] or obs_final.observable:
            break
        held = obs_final.null_space  # noisier than noise_sigma said: hold those, solve again
    tmat = np.zeros((9, k + 3))
    tmat[:6, :k] = basis.T * scale[:6, None]
    tmat[6:, k:] = np.diag(scale[6:])
    cov = _covariance(j @ tmat, tmat, sigma_hat**2)
    unobs = name_directions(held, theta0, resolution) if held.size else []
    final = obs if not obs.observable else obs_final
    return HandEyeResult(
        mounting=mounting_from_params(theta, nominal),
        nominal=nominal,
        params=theta,
        plate=pl,
        covariance=cov,
        observable=not unobs,
        unobservable=unobs,
        observability=final,
        rms_residual=math.sqrt(float(e @ e) / sub.size),
        noise_sigma_hat=sigma_hat,
        num_beams=beams.size,
        num_inliers=int(mask.sum()),
        num_poses=len(sweeps),
        nfev=nfev,
        solve_time=time.perf_counter() - t_start,
        success=bool(res.success),
        message=str(res.message),
        inliers=mask,
    )


def _covariance(js: np.ndarray, tmat: np.ndarray, sigma2: float) -> np.ndarray:
    """sigma2 T (Js^T Js)^-1 T^T, guarded: eigen-directions of Js^T Js below 1e-12 of the largest
    are not determined, and every parameter they touch gets an infinite variance and no
    covariances (never a huge number from round-off, never inf * 0 = NaN)."""
    w, v = np.linalg.eigh(js.T @ js)
    ok = w > 1e-12 * max(float(w.max()) if w.size else 0.0, 1e-300)
    tv = tmat @ v
    cov = (tv[:, ok] / w[ok]) @ tv[:, ok].T * sigma2
    cov = (cov + cov.T) / 2.0  # exactly symmetric
    if not ok.all():
        hit = (tv[:, ~ok] ** 2).sum(axis=1) > 1e-24
        cov[hit, :] = 0.0
        cov[:, hit] = 0.0
        cov[hit, hit] = np.inf
    return cov
