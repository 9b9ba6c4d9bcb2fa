"""What a set of sweeps can observe of the mounting (the Jacobian's SVD, named directions).

Part of :mod:`hlrf_perception.handeye` (the package docstring has the derivation)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hlrf_geometry.geometry import (
    Mounting,
    PlaneModel,
    beam_angles,
    beam_rays,
    paper_beam_count,
    ray_plane_ranges,
    wrist_angles,
)

from .common import (
    DEFAULT_NOISE_SIGMA,
    DIRECTION_DESCRIPTIONS,
    MOUNTING_PARAMETERS,
    HandEyeInputError,
    HandEyeSweep,
    Resolution,
    TooFewPosesError,
    _check_noise_sigma,
    _stack,
    advice,
    check_pose,
)
from .model import (
    residuals_and_jacobian,
)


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
