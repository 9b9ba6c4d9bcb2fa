"""Pose sets that observe every mounting parameter.

Part of :mod:`hlrf_perception.handeye` (the package docstring has the derivation)."""

from __future__ import annotations

import math

import numpy as np

from hlrf_geometry.geometry import (
    PlaneModel,
    quaternion_matrix,
    quaternion_z_to,
    rot_x,
    rot_z,
)

from .common import (
    HandEyeInputError,
    check_pose,
)
from .observe import (
    _plane_of,
)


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
