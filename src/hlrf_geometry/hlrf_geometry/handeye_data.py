"""The data of a hand-eye calibration, which the sim makes and perception solves: a sweep taken at
a known wrist pose, the pose check, the mounting parameters' names and the calibration's errors.
Pure numpy (hlrf_perception.handeye has the solver)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import GeometryError

# The estimated mounting parameters: the translation (m) and the rotation vector of the
# correction to the nominal rotation (rad, about axes parallel to x_w, y_w, z_w through the LRF
# origin).
MOUNTING_PARAMETERS = ("x", "y", "z", "rx", "ry", "rz")
PLATE_PARAMETERS = ("plate_a", "plate_b", "plate_offset")
PARAMETERS = MOUNTING_PARAMETERS + PLATE_PARAMETERS


class HandEyeError(GeometryError):
    """Base class of the hand-eye calibration's typed errors."""


class HandEyeInputError(HandEyeError):
    """A sweep, pose or option given to the calibration is malformed (the message says which)."""


class TooFewPosesError(HandEyeInputError):
    """Fewer than two poses: one sweep can never observe z and the rotation about z_w."""


class MountingFileError(HandEyeError):
    """A mounting YAML file is missing, unreadable or has a bad field (the message names it)."""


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
