"""The hand-eye calibration's parameters, errors and input: the sweeps at known wrist poses and
their stacked beams.

Part of :mod:`hlrf_perception.handeye` (the package docstring has the derivation)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hlrf_geometry.geometry import (
    rot_z_batch,
)
from hlrf_geometry.handeye_data import (  # noqa: F401 - the package API (handeye/__init__)
    MOUNTING_PARAMETERS,
    PARAMETERS,
    PLATE_PARAMETERS,
    HandEyeError,
    HandEyeInputError,
    HandEyeSweep,
    MountingFileError,
    TooFewPosesError,
    check_pose,
)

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


class UnobservableError(HandEyeError):
    """The pose set cannot observe every mounting parameter (``unobservable`` names what)."""

    def __init__(self, message: str, unobservable: Sequence[str] = ()):
        super().__init__(message)
        self.unobservable = list(unobservable)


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
