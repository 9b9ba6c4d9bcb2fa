"""Hand-eye calibration of the LRF mounting {W}->{S} from sweeps of one fixed plate.

Pure numpy + scipy, no rclpy. The full derivation and the measured numbers are in
``docs/handeye.md``; this is the short version.

Problem
-------
The robot puts the wrist at J known poses ``B_W T_j`` (its forward kinematics). At each pose the
wrist turns the LRF through wrist angles psi_jl and the LRF measures one plate that stays fixed in
{B}. Unknown: the mounting ``W_S T`` (translation t, roll/pitch/yaw as ``geometry.Mounting``:
R = Rz(yaw) Ry(pitch) Rx(roll)) and the plate ``n . x = c`` in {B}: 6 + 3 parameters. Beam i of
scan (j, l) leaves ``o = B_W T_j Rz(psi_jl) t`` along ``u = R_j Rz(psi_jl) R (cos a_i, sin a_i,
0)`` (``geometry.beam_rays``, then the pose) and reads ``r = (c - n . o) / (n . u)``
(``geometry.ray_plane_ranges``). :func:`calibrate_mounting` minimises the range residuals
``r_predicted - r_measured`` over all valid beams of all sweeps jointly (scipy's
``least_squares``, trust region, analytic Jacobian, see :func:`residuals_and_jacobian`).

Robustness: first a ``soft_l1`` solve with the scale ``f_scale = noise_sigma`` on an even
subsample of ~5000 beams (it gets the estimate close while an outlier pulls with a bounded
force), then *trimming*: beams whose residual exceeds ``trim`` times the robust scale (1.4826
MAD) of the residuals are dropped and the rest solved by plain least squares, again while the
inlier set changes (at most 3 rounds). Trimming rather than a robust loss to the end, because an
LRF's gross errors are one-sided (multipath reads long): under soft_l1 each still pulls with a
constant force, all in the same direction, a bias that grows with their number; dropped, they
pull with none, and the final fit is the ordinary least-squares fit on the inliers, whose
covariance ``sigma_hat^2 (J^T J)^-1`` (sigma_hat^2 = SSR / (N - p)) is the textbook one.

Parametrisation: (x, y, z) in {W} and a rotation vector r with R = exp([r]x) R_nominal, not
roll/pitch/yaw: the default mounting (pitch = -90 deg) is exactly the gimbal lock of Rz Ry Rx,
where roll and yaw turn about the same axis. The result is a Mounting (rpy by
geometry.rpy_from_matrix); the covariance is over (x, y, z, rx, ry, rz).

Observability (what one sweep can and cannot see; numbers in docs/handeye.md)
------------------------------------------------------------------------------
Any rigid motion G of {W} that commutes with every Rz(psi) -- a screw about the wrist axis: a
rotation phi about z_w and a translation delta along z_w -- applied to both the mounting and the
plate leaves every ray-plane distance of a sweep unchanged. So one sweep (one pose) can never
observe, however long:

* ``z``: the LRF's position along z_w, which trades with the plate's offset;
* ``rotation_about_z_w``: the LRF turned about the wrist axis (the rotation with the translation
  carried round, dt = z_w x t), which trades with the plate's azimuth about z_w.

A plate square to the wrist axis (theta_p = 0) hides three more exactly: the translation
parallel to the plate (``x``, ``y``: n . Rz(psi) t is the same for every psi) and ``rx``. And one
more direction is always weak: a turn of the fan about its own footprint line on the plate
(about x_w, through a point on the plate: ``0.81*y+0.58*rx`` in resolution units at 0.8 m)
leaves every range of that scan EXACTLY unchanged -- each beam pivots about its own hit point --
and only the change of the footprint with psi (a tilted plate) or with the stand-off breaks it.
A 0-300 deg sweep sees the same directions as a full turn, 10-15 % less well; two scans 180 deg
apart lose ``ry`` too.

A second pose breaks the screw only if it moves the wrist axis: the screw of pose j acts on the
plate in {B} as B_W T_j G B_W T_j^-1, and the plate can absorb one motion, not several different
ones. Poses that only translate along z_w (stand-off changes) or turn about z_w leave the same
line, hence both directions unobservable. Tilting the tool breaks them, but ``z`` is seen only
through the spread of n . z_w = cos(tilt) over the poses (1 - cos 15 deg = 3.4 %), so it needs
large tilts; tilts about two axes (x_w and y_w) are needed for the rotation; tilted poses at two
stand-offs break the footprint-line turn. :func:`propose_pose_set`'s default (aligned + 4 tilts
of 40 deg at stand-offs 0.5 and 1.1 m) observes all six to 0.16 mm / 0.005 deg (1 sigma) with a
120 deg fan, 0.31 mm / 0.017 deg with the paper's 40 deg fan.

The solver reports instead of returning noise: it eliminates the plate from the Jacobian of the
stacked residuals (projection onto the complement of the plate's columns), scales the mounting
columns by ``resolution`` (default 0.5 mm and 0.05 deg, the targets of the issue), and takes the
SVD. A direction v (unit in those units) with singular value s has a standard deviation
sigma / s (resolution units) under range noise sigma; it counts as **unobservable when
sigma / s > 1**, i.e. when the noise alone moves it by more than the resolution. Exact gauge
directions have s ~ 1e-12 s_max and fall far below the threshold whatever the noise. The result
names the directions (``z``, ``rotation_about_z_w``, ``x``, ... or a combination) and holds them at
their nominal values: the mounting moves only in the observable subspace (in the scaled metric).
A result object rather than an exception, because a partial calibration (e.g. roll and pitch from
one sweep) is still useful and the node needs the reason to refuse; ``result.require_observable()``
raises :class:`UnobservableError` for callers that want the exception.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hlrf_common.safe_yaml import short

from .fit_common import tangent_basis
from .geometry import (
    GeometryError,
    Mounting,
    PlaneModel,
    Sweep,
    beam_angles,
    beam_rays,
    paper_beam_count,
    quaternion_matrix,
    quaternion_z_to,
    ray_plane_ranges,
    rot_x,
    rot_z,
    rot_z_batch,
    rpy_from_matrix,
    scans_to_sweep,
    wrist_angles,
)

# The estimated parameters: the translation (m) and the rotation vector of the correction to the
# nominal rotation (rad, about axes parallel to x_w, y_w, z_w through the LRF origin).
MOUNTING_PARAMETERS = ("x", "y", "z", "rx", "ry", "rz")
PLATE_PARAMETERS = ("plate_a", "plate_b", "plate_offset")
PARAMETERS = MOUNTING_PARAMETERS + PLATE_PARAMETERS

# Uniform +-10 mm (the paper's Table 1 accuracy) has sigma = 10 mm / sqrt(3).
DEFAULT_NOISE_SIGMA = 0.010 / math.sqrt(3.0)
DEFAULT_TRANSLATION_RESOLUTION = 0.0005  # m
DEFAULT_ANGLE_RESOLUTION = math.radians(0.05)  # rad
# The robust first stage runs on an even subsample of about this many beams: 5000 lands where
# 20000 or all do (bench_handeye's set C: the same estimate to 1e-4 mm, 1.4 s instead of 3.3 s
# per calibration).
STAGE1_BEAMS = 5000
# ftol = xtol = gtol of the final least squares: scipy's 1e-8 stops z, the worst-conditioned
# direction, ~1e-8 m short of the optimum on exact data.
FINAL_TOL = 1e-12

# What the unobservable directions are called (:func:`name_directions`).
DIRECTION_DESCRIPTIONS = {
    "z": "translation along z_w: trades with the plate's offset",
    "rotation_about_z_w": "rotation of the LRF about the wrist axis z_w: trades with the plate's "
    "azimuth about z_w (or nothing, for a plate square to z_w)",
    "x": "translation along x_w",
    "y": "translation along y_w",
    "rx": "rotation about an axis parallel to x_w through the LRF origin",
    "ry": "rotation about an axis parallel to y_w through the LRF origin",
    "rz": "rotation about an axis parallel to z_w through the LRF origin",
}


def advice(unobservable) -> list[str]:
    """What pose set would observe these directions (the reasoning is in the module doc)."""
    names = set(unobservable)
    out = []
    if "rotation_about_z_w" in names:
        out.append("tilt the wrist axis about two different axes in the plate (x_w and y_w)")
    if "z" in names:
        out.append("larger tilts (z is seen only through 1 - cos(tilt); 40 deg recommended)")
    if names & {"x", "y", "rx"}:
        out.append("tilt the tool against the plate (a plate square to z_w hides x, y and rx)")
    if any("y" in n and "rx" in n for n in names):
        out.append(
            "tilted poses at two stand-offs, or a wider fan (the fan turning about its "
            "own footprint line on the plate reads the same ranges)"
        )
    out.append("or more beams (more scans, more poses, a wider fan)")
    return out


class HandEyeError(GeometryError):
    """Base class of the hand-eye calibration's typed errors."""


class HandEyeInputError(HandEyeError):
    """A sweep, pose or option given to the calibration is malformed (the message says which)."""


class TooFewPosesError(HandEyeInputError):
    """Fewer than two poses: one sweep can never observe z and the rotation about z_w."""


class UnobservableError(HandEyeError):
    """The pose set cannot observe every mounting parameter (``unobservable`` names what)."""

    def __init__(self, message: str, unobservable: Sequence[str] = ()):
        super().__init__(message)
        self.unobservable = list(unobservable)


class MountingFileError(HandEyeError):
    """A mounting YAML file is missing, unreadable or has a bad field (the message names it)."""


@dataclass(frozen=True)
class Resolution:
    """The largest standard deviation of a mounting direction that still counts as observed:
    ``translation`` (m) for x, y, z and ``angle`` (rad) for rx, ry, rz. Also the unit in
    which directions are compared and normalised."""

    translation: float = DEFAULT_TRANSLATION_RESOLUTION
    angle: float = DEFAULT_ANGLE_RESOLUTION

    def __post_init__(self):
        for k in ("translation", "angle"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise HandEyeInputError(f"resolution {k} must be a finite number > 0, got {v!r}")

    @property
    def mounting_scale(self) -> np.ndarray:
        return np.array([self.translation] * 3 + [self.angle] * 3)

    @property
    def scale(self) -> np.ndarray:
        """Scale of all nine parameters (the plate's two tangent angles and its offset)."""
        return np.concatenate([self.mounting_scale, [self.angle, self.angle, self.translation]])


# ---------------------------------------------------------------------------------------------
# Input


@dataclass(frozen=True)
class HandEyeSweep:
    """One sweep at one wrist pose: ``ranges`` (m, k) in metres (NaN/inf for invalid beams, REP
    117), ``beam_angles`` in {S} (k,) or (m, k), ``wrist_angles`` psi_j (m,), and ``pose``
    B_W T (4x4) of the wrist (at wrist angle 0) in {B} while the sweep was taken."""

    ranges: np.ndarray
    beam_angles: np.ndarray
    wrist_angles: np.ndarray
    pose: np.ndarray

    def __post_init__(self):
        r = np.asarray(self.ranges, dtype=float)
        psi = np.asarray(self.wrist_angles, dtype=float)
        a = np.asarray(self.beam_angles, dtype=float)
        if r.ndim != 2 or r.shape[0] == 0 or r.shape[1] == 0:
            raise HandEyeInputError(f"ranges must have shape (m, k), got {r.shape}")
        if psi.shape != (r.shape[0],):
            raise HandEyeInputError(
                f"wrist_angles must have shape ({r.shape[0]},) for ranges of shape {r.shape}, "
                f"got {psi.shape}"
            )
        if not np.isfinite(psi).all():
            raise HandEyeInputError("wrist_angles contain NaN or inf")
        if a.shape not in ((r.shape[1],), r.shape):
            raise HandEyeInputError(
                f"beam_angles must have shape ({r.shape[1]},) or {r.shape}, got {a.shape}"
            )
        if not np.isfinite(a).all():
            raise HandEyeInputError("beam_angles contain NaN or inf")
        object.__setattr__(self, "ranges", r)
        object.__setattr__(self, "wrist_angles", psi)
        object.__setattr__(self, "beam_angles", a)
        object.__setattr__(self, "pose", check_pose(self.pose))


def check_pose(pose, name: str = "pose") -> np.ndarray:
    """A 4x4 rigid transform as a float array, or HandEyeInputError saying what is wrong."""
    try:
        t = np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        raise HandEyeInputError(f"{name} must be a 4x4 matrix of numbers") from None
    if t.shape != (4, 4):
        raise HandEyeInputError(f"{name} must be a 4x4 homogeneous matrix, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise HandEyeInputError(f"{name} contains NaN or inf")
    r = t[:3, :3]
    ortho = float(np.max(np.abs(r.T @ r - np.eye(3))))
    if ortho > 1e-6 or np.linalg.det(r) < 0:
        raise HandEyeInputError(
            f"{name}'s rotation is not a proper rotation (|R^T R - I| = {ortho:.2e}, "
            f"det = {np.linalg.det(r):.6f})"
        )
    if np.max(np.abs(t[3] - [0.0, 0.0, 0.0, 1.0])) > 1e-12:
        raise HandEyeInputError(f"{name}'s last row must be [0 0 0 1], got {t[3].tolist()}")
    return t


def _check_noise_sigma(noise_sigma) -> float:
    if not (isinstance(noise_sigma, (int, float)) and math.isfinite(noise_sigma)):
        raise HandEyeInputError(f"noise_sigma must be a finite length (m), got {noise_sigma!r}")
    if noise_sigma <= 0:
        raise HandEyeInputError(f"noise_sigma must be > 0 m, got {noise_sigma!r}")
    return float(noise_sigma)


@dataclass(frozen=True)
class _Part:
    """One sweep as the model evaluates it: beam angles (m, k), wrist angles (m,), the pose, the
    measured ranges (m, k) and the mask of the beams in use."""

    angles: np.ndarray
    psi: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    ranges: np.ndarray
    mask: np.ndarray

    def replace(self, **kw) -> "_Part":
        d = dict(self.__dict__)
        d.update(kw)
        return _Part(**d)


@dataclass(frozen=True)
class _Beams:
    """Every beam in use of every sweep, flattened sweep by sweep in row-major (scan, beam)
    order: one row per beam, so the model is array operations over all beams."""

    parts: tuple
    ranges: np.ndarray  # (N,) measured range (m)
    angle: np.ndarray  # (N,) beam angle in {S}
    scan: np.ndarray  # (N,) index into q_scan
    q_scan: np.ndarray  # (S, 3, 3) R_j Rz(psi) of every scan: its {W} axes in {B}

    @property
    def size(self) -> int:
        return int(self.ranges.shape[0])


def _beams_from_parts(parts) -> _Beams:
    angle, scan, ranges, q = [], [], [], []
    first = 0
    for part in parts:
        m = part.psi.shape[0]
        angle.append(part.angles[part.mask])
        scan.append(
            (first + np.arange(m)[:, None] + np.zeros(part.mask.shape, np.intp))[part.mask]
        )
        ranges.append(part.ranges[part.mask])
        q.append(part.rotation @ rot_z_batch(part.psi))
        first += m
    return _Beams(
        parts=tuple(parts),
        ranges=np.concatenate(ranges),
        angle=np.concatenate(angle),
        scan=np.concatenate(scan),
        q_scan=np.concatenate(q),
    )


def _stack(sweeps: Sequence[HandEyeSweep], range_min: float, range_max: float) -> _Beams:
    parts = []
    for s in sweeps:  # a loop over sweeps (poses), not over beams
        with np.errstate(invalid="ignore"):
            keep = np.isfinite(s.ranges) & (s.ranges >= range_min) & (s.ranges <= range_max)
        parts.append(
            _Part(
                angles=np.broadcast_to(s.beam_angles, s.ranges.shape),
                psi=s.wrist_angles,
                rotation=s.pose[:3, :3],
                translation=s.pose[:3, 3],
                ranges=s.ranges,
                mask=keep,
            )
        )
    return _beams_from_parts(parts)


def _thinned(beams: _Beams, target: int) -> _Beams:
    """A rectangular subsample of about ``target`` beams: every s-th scan (keeping at least 4
    scans of each sweep) and every b-th beam; the rays of a subsample cost only its beams."""
    factor = beams.size / max(target, 1)
    if factor <= 1.5:
        return beams
    parts = []
    for p in beams.parts:
        m, k = p.mask.shape
        ss = max(1, min(int(round(math.sqrt(factor))), m // 4))
        sb = max(1, min(int(round(factor / ss)), k // 8))
        parts.append(
            p.replace(
                angles=p.angles[::ss, ::sb],
                psi=p.psi[::ss],
                ranges=p.ranges[::ss, ::sb],
                mask=p.mask[::ss, ::sb],
            )
        )
    return _beams_from_parts(parts)


def _subset(beams: _Beams, keep) -> _Beams:
    """The beams with ``keep`` (N,) true."""
    if keep is None:
        return beams
    keep = np.asarray(keep, dtype=bool)
    parts, start = [], 0
    for part in beams.parts:
        n = int(part.mask.sum())
        mask = part.mask.copy()
        mask[part.mask] = keep[start : start + n]
        parts.append(part.replace(mask=mask))
        start += n
    return _Beams(
        parts=tuple(parts),
        ranges=beams.ranges[keep],
        angle=beams.angle[keep],
        scan=beams.scan[keep],
        q_scan=beams.q_scan,
    )


# ---------------------------------------------------------------------------------------------
# The model: predicted ranges and their Jacobian
#
# The mounting is estimated as (x, y, z, rx, ry, rz): the translation in {W} and a rotation vector
# r applied on the left of the nominal rotation, R = exp([r]x) R_nominal (a turn of |r| about
# r/|r|, an axis through the LRF origin parallel to {W}'s axes). Not roll/pitch/yaw: the default
# mounting (pitch = -90 deg) is exactly the gimbal lock of Rz Ry Rx, where roll and yaw turn about
# the same axis z_w and the rpy Jacobian loses a rank. The result is given as a Mounting (rpy,
# from geometry.rpy_from_matrix) and its covariance over (x, y, z, rx, ry, rz).


@dataclass(frozen=True)
class _Rigid:
    """The two attributes of a Mounting that geometry.beam_rays reads (rotation, offset), for a
    rotation that is not rebuilt from roll/pitch/yaw on every evaluation."""

    rotation: np.ndarray
    offset: np.ndarray


def _hat(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def so3_exp(r) -> np.ndarray:
    """exp([r]x): the rotation by |r| about r/|r| (Rodrigues), exact to round-off near 0."""
    r = np.asarray(r, dtype=float)
    th2 = float(r @ r)
    k = _hat(r)
    if th2 < 1e-12:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    return np.eye(3) + a * k + b * (k @ k)


def so3_left_jacobian(r) -> np.ndarray:
    """J_l(r): d exp([r]x) = [J_l(r) dr]x exp([r]x), so the columns are the axes (in {W}) about
    which a change of r_x, r_y, r_z turns the LRF."""
    r = np.asarray(r, dtype=float)
    th2 = float(r @ r)
    k = _hat(r)
    if th2 < 1e-12:
        a, b = 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    else:
        th = math.sqrt(th2)
        a, b = (1.0 - math.cos(th)) / th2, (th - math.sin(th)) / (th2 * th)
    return np.eye(3) + a * k + b * (k @ k)


def _mounting_rotation(params, nominal_rotation) -> np.ndarray:
    return so3_exp(np.asarray(params, dtype=float)[3:6]) @ nominal_rotation


def mounting_from_params(params, nominal: Mounting) -> Mounting:
    """The Mounting of (x, y, z, rx, ry, rz) around ``nominal`` (rpy by geometry.rpy_from_matrix,
    the nominal yaw kept at the gimbal lock)."""
    v = np.asarray(params, dtype=float)
    roll, pitch, yaw = rpy_from_matrix(_mounting_rotation(v, nominal.rotation), nominal.yaw)
    return Mounting(
        translation=(float(v[0]), float(v[1]), float(v[2])), roll=roll, pitch=pitch, yaw=yaw
    )


def params_from_mounting(m: Mounting, nominal: Mounting) -> np.ndarray:
    """(x, y, z, rx, ry, rz) of ``m`` around ``nominal``: r = log(R_m R_nominal^T)."""
    return np.concatenate([m.offset, so3_log(m.rotation @ nominal.rotation.T)])


def so3_log(rot) -> np.ndarray:
    """The rotation vector of a rotation matrix (|r| < pi), atan2 of its sine and cosine parts."""
    rot = np.asarray(rot, dtype=float)
    w = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]]) / 2.0
    s = float(np.linalg.norm(w))
    c = (float(np.trace(rot)) - 1.0) / 2.0
    th = math.atan2(s, c)
    if s < 1e-12:
        return w  # sin(th)/th -> 1
    if th > math.pi - 1e-6:
        raise HandEyeInputError(
            "rotation too far from the nominal (about pi) for a rotation vector"
        )
    return w * (th / s)


def rotation_error(m: Mounting, reference: Mounting) -> np.ndarray:
    """The rotation vector (rad, in {W}) taking ``reference``'s LRF orientation to ``m``'s: the
    orientation error as turns about axes parallel to x_w, y_w, z_w."""
    return so3_log(m.rotation @ reference.rotation.T)


def _plate_normal(n0, e1, e2, a: float, b: float):
    """n = normalise(n0 + a e1 + b e2) and dn/da, dn/db."""
    m = n0 + a * e1 + b * e2
    norm = float(np.linalg.norm(m))
    n = m / norm
    dna = (e1 - n * (n @ e1)) / norm
    dnb = (e2 - n * (n @ e2)) / norm
    return n, dna, dnb


def _rays_in_base(beams: _Beams, mounting):
    """Origins and unit directions in {B} of the beams in use: geometry.beam_rays for each sweep
    (one rotation per scan, broadcast over its beams), then the sweep's pose (Eq. 3)."""
    origins, directions = [], []
    for part in beams.parts:  # a loop over sweeps (poses), not over beams
        o_w, u_w = beam_rays(part.angles, part.psi, mounting)  # (m, 1, 3), (m, k, 3)
        o_b = o_w @ part.rotation.T + part.translation
        origins.append(np.broadcast_to(o_b, u_w.shape)[part.mask])
        directions.append((u_w @ part.rotation.T)[part.mask])
    return np.concatenate(origins), np.concatenate(directions)


def _model(beams: _Beams, params, nominal_rotation, plate: PlaneModel):
    """Predicted ranges (geometry.ray_plane_ranges of geometry.beam_rays taken to {B}) and the
    rays they came from."""
    v = np.asarray(params, dtype=float)
    rigid = _Rigid(_mounting_rotation(v, nominal_rotation), v[:3])
    o_b, u_b = _rays_in_base(beams, rigid)
    return ray_plane_ranges(o_b, u_b, plate), o_b, u_b, rigid


def _jacobian(beams: _Beams, params, plate: PlaneModel, pred, o_b, u_b, rigid) -> np.ndarray:
    n = plate.normal
    inv = 1.0 / (u_b @ n)
    n_s = (n @ beams.q_scan)[beams.scan]  # (N, 3): row s of n @ Q_s is Q_s^T n
    u_s = beam_rays(beams.angle[None, :], np.zeros(1), rigid)[1][0]  # (N, 3) at psi = 0
    jac = np.empty((beams.size, 9))
    jac[:, 0:3] = -n_s * inv[:, None]
    rl = so3_left_jacobian(np.asarray(params, dtype=float)[3:6])
    jac[:, 3:6] = -(pred * inv)[:, None] * (np.cross(u_s, n_s) @ rl)
    e1, e2 = tangent_basis(n)
    p = o_b + pred[:, None] * u_b
    jac[:, 6] = -(p @ e1) * inv
    jac[:, 7] = -(p @ e2) * inv
    jac[:, 8] = inv
    return jac


def residuals_and_jacobian(
    beams: _Beams, params, nominal_rotation, plate: PlaneModel, want_jacobian: bool = True
):
    """Range residuals e = r_predicted - r_measured (N,) and their Jacobian (N, 9) with respect to
    (x, y, z, rx, ry, rz, plate_a, plate_b, plate_offset), where R = exp([r]x) R_nominal and the
    plate's normal is moved as normalise(n + a e1 + b e2) with (e1, e2) =
    fit_common.tangent_basis(n), at a = b = 0. The ranges are geometry.ray_plane_ranges of
    geometry.beam_rays taken to {B}.

    With D = n . u, p = o + r u the predicted hit point, Q = R_j Rz(psi) the scan's {W} axes in
    {B}, n_s = Q^T n the plate normal and u_s = Q^T u = R (cos a, sin a, 0) the beam in the scan's
    frame: dr/dc = 1/D; dr/dn = -p/D; dr/dt = -n_s / D; dr/dr_q = -(r/D) w_q . (u_s x n_s) for
    the axes w_q, the columns of so3_left_jacobian(r) (a turn dr_q turns the LRF by w_q dr_q).
    """
    pred, o_b, u_b, rigid = _model(beams, params, nominal_rotation, plate)
    e = pred - beams.ranges
    if not want_jacobian:
        return e, None
    return e, _jacobian(beams, params, plate, pred, o_b, u_b, rigid)


# ---------------------------------------------------------------------------------------------
# Observability


@dataclass(frozen=True)
class Observability:
    """What a pose set (with its sweeps) can observe of the mounting.

    ``singular_values``: of the plate-eliminated, resolution-scaled mounting Jacobian (range
    metres per resolution unit), ascending, with their ``directions`` (rows, unit vectors in
    resolution units over x, y, z, rx, ry, rz). ``std``: the standard deviation of each
    direction, sigma / s, in resolution units; a direction is unobservable when it exceeds 1.
    ``parameter_std``: the 1-sigma of each mounting parameter (m, rad) with every direction
    free (inf where a direction is not determined at all). ``unobservable``: names of the
    unobservable directions (see DIRECTION_DESCRIPTIONS), ``null_space``: their basis (rows).
    """

    observable: bool
    unobservable: tuple
    singular_values: np.ndarray
    directions: np.ndarray
    std: np.ndarray
    parameter_std: np.ndarray
    null_space: np.ndarray
    noise_sigma: float
    resolution: Resolution
    num_beams: int
    num_poses: int

    @property
    def reason(self) -> str:
        if self.observable:
            return (
                f"all six mounting parameters observable from {self.num_poses} pose(s), "
                f"{self.num_beams} beams (worst direction at {float(np.max(self.std)):.3g} "
                "of the resolution)"
            )
        what = "; ".join(
            f"{u} ({DIRECTION_DESCRIPTIONS.get(u, 'a combination')})" for u in self.unobservable
        )
        return (
            f"{self.num_poses} pose(s), {self.num_beams} beams cannot observe {what}: the range "
            f"noise (sigma {self.noise_sigma * 1e3:.2g} mm) would move each by more than the "
            f"resolution ({self.resolution.translation * 1e3:.3g} mm, "
            f"{math.degrees(self.resolution.angle):.3g} deg). To see them: "
            + "; ".join(advice(self.unobservable))
        )


def _candidates(mounting_params) -> list[tuple[str, np.ndarray]]:
    t = np.asarray(mounting_params, dtype=float)[:3]
    rot = np.array([-t[1], t[0], 0.0, 0.0, 0.0, 1.0])  # R -> Rz(phi) R, t -> Rz(phi) t: dt = z x t
    eye = np.eye(6)
    return [
        ("z", eye[2]),
        ("rotation_about_z_w", rot),
        ("x", eye[0]),
        ("y", eye[1]),
        ("rx", eye[3]),
        ("ry", eye[4]),
        ("rz", eye[5]),
    ]


def name_directions(null_space: np.ndarray, mounting_params, resolution: Resolution) -> list[str]:
    """Names for the subspace spanned by the rows of ``null_space`` (unit rows, resolution units):
    each known direction (``z``, ``rotation_about_z_w``, then the single parameters) that lies in
    it (|projection| > 0.99) and is independent of those already named; what is left over is
    written as a combination of parameters in resolution units, e.g. ``0.81*y+0.58*rx``."""
    u = np.asarray(null_space, dtype=float).reshape(-1, 6)
    dim = u.shape[0]
    names: list[str] = []
    chosen: list[np.ndarray] = []
    scale = resolution.mounting_scale
    for name, g in _candidates(mounting_params):
        if len(names) == dim:
            break
        gs = g / scale
        gs = gs / np.linalg.norm(gs)
        if np.linalg.norm(u @ gs) < 0.99:
            continue
        inside = u.T @ (u @ gs)  # its part in the subspace
        if chosen:
            c = np.array(chosen)
            q, _ = np.linalg.qr(c.T)
            rest = inside - q @ (q.T @ inside)
            if np.linalg.norm(rest) < 0.1:
                continue
        names.append(name)
        chosen.append(inside / np.linalg.norm(inside))
    if len(names) < dim:
        # The part of the subspace no name covers, as combinations.
        if chosen:
            q, _ = np.linalg.qr(np.array(chosen).T)
            rest = u - (u @ q) @ q.T
        else:
            rest = u
        uu, s, vt = np.linalg.svd(rest, full_matrices=False)
        for row in vt[: dim - len(names)]:
            row = row * np.sign(row[np.argmax(np.abs(row))])
            terms = [
                f"{c:+.2f}*{p}"
                for c, p in sorted(
                    zip(row, MOUNTING_PARAMETERS, strict=True), key=lambda cp: -abs(cp[0])
                )
                if abs(c) >= 0.05
            ]
            names.append("".join(terms).lstrip("+"))
    return names


def _reduce(jac: np.ndarray, resolution: Resolution):
    """The resolution-scaled mounting Jacobian with the plate eliminated (its columns projected
    out): J_r = (I - Q Q^T) J_m S. Returns J_r and whether the plate block has full rank."""
    jm = jac[:, :6] * resolution.mounting_scale
    jp = jac[:, 6:] * resolution.scale[6:]
    q, r = np.linalg.qr(jp)
    d = np.abs(np.diag(r))
    plate_ok = bool(d.min() > 1e-10 * max(d.max(), 1e-300))
    return jm - q @ (q.T @ jm), plate_ok


def observability_from_jacobian(
    jac: np.ndarray,
    mounting_params,
    noise_sigma: float,
    resolution: Resolution = Resolution(),
    num_poses: int = 0,
) -> Observability:
    """The observability of the mounting from the (N, 9) Jacobian of the stacked residuals (see
    the module doc for the threshold)."""
    jr, plate_ok = _reduce(jac, resolution)
    _, s, vt = np.linalg.svd(jr, full_matrices=False)
    order = np.argsort(s)
    s, vt = s[order], vt[order]
    with np.errstate(divide="ignore"):
        std = np.where(s > 0, noise_sigma / s, np.inf)
    smax = float(s.max()) if s.size else 0.0
    gauge = s <= 1e-9 * smax  # numerically zero: not determined at all
    weak = std > 1.0
    null = vt[weak]
    names = name_directions(null, mounting_params, resolution) if null.size else []
    if not plate_ok:
        names.append("plate")
    # Per-parameter std with every direction free: sqrt(diag(V^T diag(std^2) V)) * scale; inf
    # for a parameter with any part in an exact null direction.
    w2 = vt**2
    var = w2[~gauge].T @ (std[~gauge] ** 2)
    var = np.where((w2[gauge] > 1e-12).any(axis=0), np.inf, var)
    pstd = np.sqrt(var) * resolution.mounting_scale
    return Observability(
        observable=not names,
        unobservable=tuple(names),
        singular_values=s,
        directions=vt,
        std=std,
        parameter_std=pstd,
        null_space=null,
        noise_sigma=float(noise_sigma),
        resolution=resolution,
        num_beams=int(jac.shape[0]),
        num_poses=int(num_poses),
    )


def default_beam_angles(scan_angle: float = math.radians(40.0)) -> np.ndarray:
    """The paper's fan: 114 beams at 360/1024 around the central axis."""
    return beam_angles(paper_beam_count(scan_angle))


def default_wrist_angles() -> np.ndarray:
    """0..300 deg in steps of 10 deg (the prototype's joint range; 31 scans)."""
    return wrist_angles(math.radians(10.0), 0.0, math.radians(300.0))


def _plane_of(plate) -> PlaneModel:
    if isinstance(plate, PlaneModel):
        return plate
    plane = getattr(plate, "plane", None)
    if isinstance(plane, PlaneModel) and callable(getattr(plate, "ranges", None)):
        return plane
    raise HandEyeInputError(
        "plate must be a geometry.PlaneModel or a finite plate with .plane and .ranges(origins, "
        f"directions) (e.g. hlrf_sim.world.Plate), got {type(plate).__name__}"
    )


def predicted_sweeps(
    poses,
    plate,
    mounting: Mounting = Mounting(),
    beam_angles=None,
    wrist_angles=None,
    range_max: float = 5.6,
) -> list[HandEyeSweep]:
    """The noise-free sweeps the model predicts at each pose, for the plate in {B}: a PlaneModel
    (unbounded), or a finite plate with ``.plane`` and ``.ranges(origins, directions)`` such as
    hlrf_sim.world.Plate (beams that miss it are dropped). Beams that miss or read beyond
    ``range_max`` are NaN. What :func:`observability` checks before anything is measured."""
    plane = _plane_of(plate)
    hits = plate.ranges if not isinstance(plate, PlaneModel) else None
    a = default_beam_angles() if beam_angles is None else np.asarray(beam_angles, dtype=float)
    psi = default_wrist_angles() if wrist_angles is None else np.asarray(wrist_angles, float)
    out = []
    for k, pose in enumerate(poses):
        t = check_pose(pose, f"pose {k}")
        o_w, u_w = beam_rays(a, psi, mounting)
        o_b = np.broadcast_to(o_w, u_w.shape) @ t[:3, :3].T + t[:3, 3]
        u_b = u_w @ t[:3, :3].T
        r = ray_plane_ranges(o_b, u_b, plane) if hits is None else hits(o_b, u_b)
        r = np.where(np.isfinite(r) & (r <= range_max), r, np.nan)
        out.append(HandEyeSweep(r, a, psi, t))
    return out


def observability(
    poses,
    plate,
    mounting: Mounting = Mounting(),
    beam_angles=None,
    wrist_angles=None,
    noise_sigma: float = DEFAULT_NOISE_SIGMA,
    resolution: Resolution = Resolution(),
    range_max: float = 5.6,
) -> Observability:
    """Can this pose set observe the mounting? Checked BEFORE measuring, from the Jacobian at the
    nominal ``mounting`` and the expected ``plate`` (in {B}, e.g. from a first detection; a
    PlaneModel, or a finite plate as in :func:`predicted_sweeps`), with
    the sweep each pose will take (``beam_angles`` in {S}, ``wrist_angles``; defaults: the
    paper's 114-beam fan, 0..300 deg every 10 deg). One pose is allowed here (the answer is no).
    ``.observable``, ``.unobservable`` and ``.reason`` say what a node should do."""
    noise_sigma = _check_noise_sigma(noise_sigma)
    poses = list(poses)
    if not poses:
        raise TooFewPosesError("observability needs at least one pose")
    sweeps = predicted_sweeps(poses, plate, mounting, beam_angles, wrist_angles, range_max)
    beams = _stack(sweeps, 0.0, np.inf)
    if beams.size < 9:
        raise HandEyeInputError(
            f"only {beams.size} beams of the pose set would hit the plate; need at least 9"
        )
    zero = np.concatenate([mounting.offset, np.zeros(3)])
    _, jac = residuals_and_jacobian(beams, zero, mounting.rotation, _plane_of(plate))
    return observability_from_jacobian(jac, zero, noise_sigma, resolution, len(poses))


# ---------------------------------------------------------------------------------------------
# Pose sets


def propose_pose_set(
    reference_pose,
    plate,
    tilt: float = math.radians(40.0),
    azimuths=(0.0, math.pi / 2.0, math.pi, 1.5 * math.pi),
    standoffs=None,
) -> list[np.ndarray]:
    """A pose set (list of B_W T) that observes the mounting, around the point where the
    reference wrist axis meets the plate (a PlaneModel in {B}, or a finite plate as in
    :func:`predicted_sweeps`): the aim point. For each stand-off in ``standoffs``
    (m, along the wrist axis from the aim point; default: the reference stand-off -+ 0.3 m, at
    least 0.2 m): the reference orientation, then the tool tilted by ``tilt`` about the axes in its
    x_w-y_w plane at each of ``azimuths`` (about x_w, y_w, -x_w, -y_w by default), pivoting about
    the aim point so the stand-off along the wrist axis is kept.

    Why this shape (docs/handeye.md has the numbers): tilts about two different axes break the
    rotation about z_w; z is seen only through 1 - cos(tilt) and wants large tilts (40 deg: z
    sigma ~0.16 mm with a 120 deg fan); the weakest direction, a turn of the fan about its own
    footprint line on the plate (y with rx), is broken by tilted poses at two stand-offs."""
    t0 = check_pose(reference_pose, "reference_pose")
    plate = _plane_of(plate)
    if not (
        isinstance(tilt, (int, float)) and math.isfinite(tilt) and 0 < abs(tilt) < math.pi / 2
    ):
        raise HandEyeInputError(f"tilt must be a finite angle in (0, 90 deg), got {tilt!r}")
    r0, origin = t0[:3, :3], t0[:3, 3]
    z = r0[:, 2]
    denom = float(plate.normal @ z)
    if abs(denom) < 1e-6:
        raise HandEyeInputError("the reference wrist axis is parallel to the plate")
    dist = (plate.offset - plate.normal @ origin) / denom
    if dist <= 0:
        raise HandEyeInputError("the plate is behind the reference wrist (along -z_w)")
    aim = origin + dist * z
    if standoffs is None:
        standoffs = [max(dist - 0.3, 0.2), dist + 0.3]

    def pose(rot, d):
        t = np.eye(4)
        t[:3, :3] = rot
        t[:3, 3] = aim - d * rot[:, 2]
        return t

    out = []
    for d in standoffs:
        if not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
            raise HandEyeInputError(f"standoffs must be positive distances (m), got {d!r}")
        out.append(pose(r0, float(d)))
        for phi in azimuths:
            out.append(pose(r0 @ rot_z(phi) @ rot_x(tilt) @ rot_z(-phi), float(d)))
    if not out:
        raise HandEyeInputError("standoffs is empty: no poses")
    return out


def aligned_pose(plate: PlaneModel, aim_point, standoff: float) -> np.ndarray:
    """B_W T of a wrist square to the plate: z_w along -normal (toward the plate), the origin
    ``standoff`` from ``aim_point`` (on the plate) along the normal."""
    n = plate.normal
    r = quaternion_matrix(quaternion_z_to(-n))
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = np.asarray(aim_point, dtype=float) + standoff * n
    return t


# ---------------------------------------------------------------------------------------------
# The solver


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
    from .estimators import fit_plane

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


# ---------------------------------------------------------------------------------------------
# The mounting file (YAML)

MOUNTING_FILE_FORMAT = "hlrf_mounting/1"


@dataclass(frozen=True)
class MountingCalibration:
    """What a mounting file holds: the mounting, its 6x6 covariance over (x, y, z [m], rx, ry, rz
    [rad]; the rotation as a small turn about axes parallel to x_w, y_w, z_w, not rpy, which is
    singular at the default mounting's pitch of -90 deg), when and from what it was made, and
    what it rests on."""

    mounting: Mounting
    covariance: np.ndarray
    date: str
    source: str
    num_poses: int
    rms_residual: float
    num_beams: int = 0
    unobservable: tuple = ()

    @classmethod
    def from_result(
        cls, result: HandEyeResult, source: str, date: str | None = None, allow_partial=False
    ) -> "MountingCalibration":
        """From a calibration result; raises UnobservableError unless every direction was
        observed (or ``allow_partial``: the file then lists the directions held at nominal)."""
        if not result.observable and not allow_partial:
            result.require_observable()
        return cls(
            mounting=result.mounting,
            covariance=np.array(result.mounting_covariance),
            date=date or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            source=str(source),
            num_poses=result.num_poses,
            rms_residual=float(result.rms_residual),
            num_beams=result.num_inliers,
            unobservable=tuple(result.unobservable),
        )


def mounting_to_dict(cal: MountingCalibration) -> dict:
    m = cal.mounting
    cov = np.asarray(cal.covariance, dtype=float)
    return {
        "format": MOUNTING_FILE_FORMAT,
        "frame_id": "wrist_link",
        "child_frame_id": "laser",
        "translation": [float(v) for v in m.offset],
        "rpy": [float(m.roll), float(m.pitch), float(m.yaw)],
        "covariance_parameters": list(MOUNTING_PARAMETERS),
        "covariance": [[float(v) for v in row] for row in cov],
        "date": str(cal.date),
        "source": str(cal.source),
        "poses": int(cal.num_poses),
        "beams": int(cal.num_beams),
        "rms_residual": float(cal.rms_residual),
        "unobservable": [str(u) for u in cal.unobservable],
    }


def _field(d: dict, key: str, path):
    if key not in d:
        raise MountingFileError(f"{path}: missing field {key!r}")
    return d[key]


def _floats(value, shape, key: str, path) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MountingFileError(
            f"{path}: {key!r} must be numbers, got {short(repr(value), 60)}"
        ) from None
    if a.shape != shape:
        raise MountingFileError(f"{path}: {key!r} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise MountingFileError(f"{path}: {key!r} contains NaN or inf")
    return a


def mounting_from_dict(d, path="<dict>") -> MountingCalibration:
    if not isinstance(d, dict):
        raise MountingFileError(f"{path}: a mounting file holds a mapping, got {type(d).__name__}")
    fmt = _field(d, "format", path)
    if fmt != MOUNTING_FILE_FORMAT:
        raise MountingFileError(
            f"{path}: format {short(repr(fmt), 60)} is not {MOUNTING_FILE_FORMAT!r}"
        )
    t = _floats(_field(d, "translation", path), (3,), "translation", path)
    rpy = _floats(_field(d, "rpy", path), (3,), "rpy", path)
    cov = _floats(_field(d, "covariance", path), (6, 6), "covariance", path)
    if np.max(np.abs(cov - cov.T)) > 1e-12 * max(float(np.max(np.abs(cov))), 1e-300):
        raise MountingFileError(f"{path}: 'covariance' is not symmetric")
    try:
        poses = int(_field(d, "poses", path))
        beams = int(d.get("beams", 0))
        rms = float(_field(d, "rms_residual", path))
    except (TypeError, ValueError) as e:
        raise MountingFileError(f"{path}: bad number: {short(e, 80)}") from None
    unobs = d.get("unobservable", []) or []
    if not isinstance(unobs, list):
        raise MountingFileError(f"{path}: 'unobservable' must be a list of names")
    return MountingCalibration(
        mounting=Mounting(
            translation=tuple(float(v) for v in t),
            roll=float(rpy[0]),
            pitch=float(rpy[1]),
            yaw=float(rpy[2]),
        ),
        covariance=cov,
        date=str(_field(d, "date", path)),
        source=str(_field(d, "source", path)),
        num_poses=poses,
        rms_residual=rms,
        num_beams=beams,
        unobservable=tuple(str(u) for u in unobs),
    )


def write_mounting_file(path, cal: MountingCalibration) -> None:
    """Writes ``cal`` as YAML (schema in docs/handeye.md); floats round-trip exactly."""
    import yaml

    text = (
        "# LRF mounting {W} (wrist_link) -> {S} (laser): translation [m], rpy [rad] with\n"
        "# R = Rz(yaw) Ry(pitch) Rx(roll). covariance: 6x6 over x y z [m] and rx ry rz [rad],\n"
        "# small turns about axes parallel to x_w, y_w, z_w (rpy is singular at pitch -90 deg).\n"
        "# Written by hlrf_perception.handeye (docs/handeye.md); read with read_mounting_file().\n"
        + yaml.safe_dump(mounting_to_dict(cal), sort_keys=False, default_flow_style=None)
    )
    Path(path).write_text(text)


MOUNTING_FILE_MAX_BYTES = 64 * 1024  # a mounting file is ~1 KB


def read_mounting_file(path) -> MountingCalibration:
    """Reads a mounting file (untrusted: at most 64 KiB, UTF-8, YAML without aliases);
    MountingFileError names in one line what is missing or wrong."""
    from hlrf_common.safe_yaml import YamlInputError, load, read_bounded

    try:
        d = load(read_bounded(path, MOUNTING_FILE_MAX_BYTES), str(path))
    except YamlInputError as e:
        raise MountingFileError(str(e)) from None
    return mounting_from_dict(d, path)
