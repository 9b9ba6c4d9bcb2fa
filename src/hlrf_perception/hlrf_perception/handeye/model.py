"""The model: the ranges predicted for a mounting and a plate, and their Jacobian.

Part of :mod:`hlrf_perception.handeye` (the package docstring has the derivation)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hlrf_geometry.geometry import (
    Mounting,
    PlaneModel,
    beam_rays,
    ray_plane_ranges,
    rpy_from_matrix,
)

from ..fit_common import tangent_basis
from .common import (
    HandEyeInputError,
    _Beams,
)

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
