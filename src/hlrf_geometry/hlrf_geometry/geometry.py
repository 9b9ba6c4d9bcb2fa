"""Hand-eye geometry of the wrist LRF: frames {B}, {W}, {S} and the paper's Eq. 1-3.

Pure numpy, no rclpy. Conventions (REP 103: metres, radians):

* {S} (``laser``) follows the ROS LaserScan convention: beam ``i`` leaves the origin along
  ``(cos a_i, sin a_i, 0)``, with ``a_i = angle_min + i * angle_increment``; the LRF's central
  axis is +x_s. The paper's beam frame, where a beam is ``[0 0 d_i]``, is {S} turned so that its
  z axis is the beam; a point on beam ``i`` is the same either way.
* {W} (``wrist_link``) is the wrist frame at wrist angle 0. The wrist turns about z_w; at angle
  psi the sensor's pose in {W} is ``Rz(psi) @ W_S T``. A whole sweep is expressed in this one
  frame, as the paper's Fig. 2 draws it.
* {B} (``base_link``) is the robot base; ``B_W T`` (the robot's forward kinematics) takes {W}
  to {B} (Eq. 1, 3).

The default mounting puts the LRF's central axis along z_w, the scan fan in the x_w-z_w plane and
the LRF origin ``d`` = 115 mm from the wrist axis along y_w, i.e. perpendicular to the fan. Two
scans 180 degrees apart are then two parallel lines 2d apart, not one line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# UBG-04LX-F01: 1024 steps per revolution (scip2.md, PP ARES).
UBG_ANGLE_INCREMENT = 2.0 * np.pi / 1024.0
PAPER_OFFSET_SIM = 0.115  # d in the paper's simulation (m)
PAPER_OFFSET_PROTOTYPE = 0.0687  # d on the paper's prototype (m)


class GeometryError(ValueError):
    """Base class of the typed input errors raised by the geometry and the estimators."""


class InsufficientPointsError(GeometryError):
    """Fewer finite points than a plane needs (at least 3)."""


class NonFiniteInputError(GeometryError):
    """A point, origin or direction given to a fit contains NaN or inf."""


class CoincidentPointsError(GeometryError):
    """All points are (numerically) the same point: no direction can be estimated."""


class CollinearPointsError(GeometryError):
    """The points lie on a line: the two smallest eigenvalues cannot be separated."""


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle(axis, angle: float) -> np.ndarray:
    """Rotation matrix (Rodrigues) about a unit axis."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rotation_between(a, b) -> np.ndarray:
    """The smallest rotation taking unit vector a onto unit vector b."""
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    c = np.cross(a, b)
    s = np.linalg.norm(c)
    ang = math.atan2(s, float(a @ b))
    if s < 1e-15:
        if a @ b > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return axis_angle(perp, math.pi)
    return axis_angle(c / s, ang)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation of fixed-axis roll (x), pitch (y), yaw (z), as in URDF and tf2: Rz @ Ry @ Rx."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def rpy_from_matrix(rotation, yaw_at_lock: float = 0.0) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with ``rpy_matrix(roll, pitch, yaw) == rotation`` to round-off, for any
    rotation, including the gimbal lock pitch = +-90 deg (the default mounting's pitch), where
    only yaw -+ roll is defined: there yaw is ``yaw_at_lock`` and roll takes the rest.

    pitch = atan2(-R20, hypot(R00, R10)), yaw = atan2(R10, R00), and roll from the yaw already
    chosen (Rz(-yaw) R = Ry(pitch) Rx(roll), whose middle column is (sp sr, cr, cp sr) and whose
    last is (sp cr, -sr, cp cr)): exact near the lock too, where the textbook
    atan2(R21, R22) divides round-off by cos(pitch)."""
    r = np.asarray(rotation, dtype=float)
    if r.shape != (3, 3) or not np.isfinite(r).all():
        raise GeometryError(f"rotation must be a finite 3x3 matrix, got shape {r.shape}")
    cp = math.hypot(r[0, 0], r[1, 0])
    pitch = math.atan2(-r[2, 0], cp)
    yaw = math.atan2(r[1, 0], r[0, 0]) if cp > 1e-10 else float(yaw_at_lock)
    cy, sy = math.cos(yaw), math.sin(yaw)
    roll = math.atan2(sy * r[0, 2] - cy * r[1, 2], cy * r[1, 1] - sy * r[0, 1])
    return roll, pitch, yaw


def rot_z_batch(psi: np.ndarray) -> np.ndarray:
    """Rz for an array of angles: shape (..., 3, 3)."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros(psi.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def homogeneous(rotation: np.ndarray, translation) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


# Default {W}->{S} rotation: x_s (central axis) -> z_w, y_s (fan) -> x_w, z_s -> y_w.
_DEFAULT_RPY = (-np.pi / 2.0, -np.pi / 2.0, 0.0)


@dataclass(frozen=True)
class Mounting:
    """Pose of the LRF frame {S} in the wrist frame {W} at wrist angle 0 (W_S T).

    ``translation`` in metres, ``roll``/``pitch``/``yaw`` in radians (Rz @ Ry @ Rx).
    The default is the paper's simulation: d = 115 mm along y_w, central axis along z_w.
    """

    translation: tuple = (0.0, PAPER_OFFSET_SIM, 0.0)
    roll: float = _DEFAULT_RPY[0]
    pitch: float = _DEFAULT_RPY[1]
    yaw: float = _DEFAULT_RPY[2]
    rotation: np.ndarray = field(init=False, repr=False, compare=False)
    offset: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        t = np.asarray(self.translation, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise GeometryError(
                f"mounting translation must be 3 finite numbers, got {self.translation!r}"
            )
        if not all(np.isfinite(v) for v in (self.roll, self.pitch, self.yaw)):
            raise GeometryError("mounting roll/pitch/yaw must be finite")
        object.__setattr__(self, "rotation", rpy_matrix(self.roll, self.pitch, self.yaw))
        object.__setattr__(self, "offset", t)

    @classmethod
    def with_offset(cls, d: float) -> "Mounting":
        """The default orientation with the LRF origin ``d`` metres from the wrist axis."""
        return cls(translation=(0.0, float(d), 0.0))

    def matrix(self) -> np.ndarray:
        """W_S T as a 4x4 homogeneous matrix."""
        return homogeneous(self.rotation, self.offset)

    @classmethod
    def from_matrix(cls, t, yaw_at_lock: float = _DEFAULT_RPY[2]) -> "Mounting":
        """The Mounting of a 4x4 W_S T (rpy by rpy_from_matrix: at the gimbal lock of the
        default orientation, yaw is ``yaw_at_lock``, the default's)."""
        t = np.asarray(t, dtype=float)
        if t.shape != (4, 4) or not np.isfinite(t).all():
            raise GeometryError(f"mounting must be a finite 4x4 matrix, got shape {t.shape}")
        roll, pitch, yaw = rpy_from_matrix(t[:3, :3], yaw_at_lock)
        return cls(tuple(float(v) for v in t[:3, 3]), roll, pitch, yaw)


# The nominal mounting (the paper's simulation: d = 115 mm along y_w, central axis along z_w):
# the one home of its numbers (parameter defaults, the sim, the tools take it from here).
NOMINAL_MOUNTING = Mounting()


def beam_angles(
    num_beams: int, angle_increment: float = UBG_ANGLE_INCREMENT, center: float = 0.0
) -> np.ndarray:
    """``num_beams`` beam angles, ``angle_increment`` apart, centred on ``center`` (rad)."""
    return center + (np.arange(num_beams) - (num_beams - 1) / 2.0) * angle_increment


def paper_beam_count(scan_angle: float, angle_increment: float = UBG_ANGLE_INCREMENT) -> int:
    """k = round(theta_s / angle_increment): 114 beams for the paper's 40 degrees at 360/1024."""
    return int(round(scan_angle / angle_increment))


def wrist_angles(
    step: float, start: float = 0.0, end: float | None = None, full_turn: bool = True
) -> np.ndarray:
    """Wrist angles psi_j of a sweep.

    With ``end`` None and ``full_turn``: the paper's simulation, m = 360 deg / step angles
    ``0, step, ..., 360 deg - step``. With ``end`` given: ``start, start + step, ...`` up to and
    including ``end`` (the prototype's 0-300 deg, m = 300/step + 1).
    """
    if not np.isfinite(step) or step <= 0:
        raise GeometryError(f"wrist step must be a positive angle, got {step!r}")
    if end is None:
        if not full_turn:
            raise GeometryError("give an end angle or full_turn=True")
        m = int(round(2.0 * np.pi / step))
        return start + step * np.arange(m)
    if end < start:
        raise GeometryError(f"wrist end {end!r} is before wrist start {start!r}")
    m = int(np.floor((end - start) / step + 1e-9)) + 1
    return start + step * np.arange(m)


@dataclass
class Sweep:
    """The points of a sweep in {W}, with the beam each came from.

    All arrays have one row per kept beam: ``points = origins + ranges[:, None] * directions``.
    ``scan_index`` says which scan (wrist stop) each row came from. ``wrist_angles`` has one
    row per scan: (m,) one angle per scan, or (m, k) one per beam of a continuous sweep.
    """

    points: np.ndarray
    origins: np.ndarray
    directions: np.ndarray
    ranges: np.ndarray
    scan_index: np.ndarray
    wrist_angles: np.ndarray
    frame_id: str = "wrist_link"

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def transformed(self, transform: np.ndarray, frame_id: str = "base_link") -> "Sweep":
        """The same sweep in another frame: ``transform`` is 4x4 (e.g. B_W T, Eq. 3)."""
        r, t = np.asarray(transform)[:3, :3], np.asarray(transform)[:3, 3]
        return Sweep(
            points=self.points @ r.T + t,
            origins=self.origins @ r.T + t,
            directions=self.directions @ r.T,
            ranges=self.ranges,
            scan_index=self.scan_index,
            wrist_angles=self.wrist_angles,
            frame_id=frame_id,
        )


def beam_rays(beam_angle, wrist_angle, mounting: Mounting = Mounting()):
    """Origins and unit directions in {W} of every beam of every scan.

    ``beam_angle``: shape (k,) shared by all scans, or (m, k). ``wrist_angle``: shape (m,), one
    angle per scan (the wrist at rest during each scan), or (m, k), one angle per beam (a wrist
    that turns during the scan: each beam at the wrist angle of its own time).
    Returns ``origins`` (m, 1, 3) for per-scan angles or (m, k, 3) for per-beam angles (both
    broadcastable to (m, k, 3)), and ``directions`` (m, k, 3).
    """
    psi = np.atleast_1d(np.asarray(wrist_angle, dtype=float))
    if psi.ndim > 2:
        raise GeometryError(f"wrist angles must be (m,) or (m, k), got shape {psi.shape}")
    m = psi.shape[0]
    a = np.asarray(beam_angle, dtype=float)
    if a.ndim == 1:
        a = np.broadcast_to(a, (m, a.shape[0]))
    if a.ndim != 2 or a.shape[0] != m:
        raise GeometryError(
            f"beam angles of shape {np.shape(beam_angle)} do not fit {m} wrist angles"
        )
    if psi.ndim == 2 and psi.shape != a.shape:
        raise GeometryError(
            f"per-beam wrist angles of shape {psi.shape} do not match beams of shape {a.shape}"
        )
    if psi.ndim == 2:
        return _per_beam_rays(a, psi, mounting)
    rz = rot_z_batch(psi)  # (m, 3, 3)
    r_ws = rz @ mounting.rotation  # (m, 3, 3): {S} axes in {W} per scan
    origins = (rz @ mounting.offset)[:, None, :]  # (m, 1, 3)
    # direction = R_WS[:, :, 0] cos a + R_WS[:, :, 1] sin a  (beam in the x_s-y_s plane)
    directions = (
        r_ws[:, None, :, 0] * np.cos(a)[..., None] + r_ws[:, None, :, 1] * np.sin(a)[..., None]
    )
    return origins, directions


def _per_beam_rays(a: np.ndarray, psi: np.ndarray, mounting: Mounting):
    """beam_rays for one wrist angle per beam (any shape, the same for ``a`` and ``psi``): the
    beam's direction and origin at wrist angle 0, turned about z_w by its own angle, one
    component at a time (no (..., 3, 3) matrices, no strided (..., 3) arithmetic)."""
    r = mounting.rotation
    ca, sa = np.cos(a), np.sin(a)
    d0x = r[0, 0] * ca + r[0, 1] * sa
    d0y = r[1, 0] * ca + r[1, 1] * sa
    d0z = r[2, 0] * ca + r[2, 1] * sa
    c, s = np.cos(psi), np.sin(psi)
    directions = np.stack((c * d0x - s * d0y, s * d0x + c * d0y, d0z), axis=-1)
    ox, oy, oz = (float(v) for v in mounting.offset)
    origins = np.stack((c * ox - s * oy, s * ox + c * oy, np.full(psi.shape, oz)), axis=-1)
    return origins, directions


def per_scan_if_constant(wrist_angle) -> np.ndarray:
    """(m, k) per-beam wrist angles whose every row is one value (a wrist at rest during each
    scan) as the (m,) per-scan angles, exactly; anything else unchanged."""
    psi = np.asarray(wrist_angle, dtype=float)
    if psi.ndim == 2 and psi.shape[1] > 0 and bool(np.all(psi == psi[:, :1])):
        return np.ascontiguousarray(psi[:, 0])
    return psi


def scans_to_sweep(
    ranges,
    beam_angle,
    wrist_angle,
    mounting: Mounting = Mounting(),
    range_min: float = 0.0,
    range_max: float = np.inf,
) -> Sweep:
    """Eq. 2 for a whole sweep at once: m scans of k ranges to points in {W}.

    ``ranges`` (m, k) in metres; ``wrist_angle`` (m,) one angle per scan (stop-and-go), or
    (m, k) one angle per beam (continuous sweep; see :func:`beam_rays`). Per-beam angles that
    are constant over every scan are the stop-and-go case and take exactly its path (the same
    numbers to the last bit). Non-finite readings (REP 117 NaN/inf) and readings outside
    [range_min, range_max] are dropped, and the rest are kept with their beam origin and
    direction. ``Sweep.wrist_angles`` is the (m,) or (m, k) array used.
    """
    r = np.asarray(ranges, dtype=float)
    psi = np.atleast_1d(np.asarray(wrist_angle, dtype=float))
    if r.ndim == 1:
        r = r[None, :]
    if r.shape[0] != psi.shape[0]:
        raise GeometryError(f"{r.shape[0]} scans of ranges but {psi.shape[0]} wrist angles")
    if psi.ndim == 2 and psi.shape != r.shape:
        raise GeometryError(
            f"per-beam wrist angles of shape {psi.shape} do not match ranges of shape {r.shape}"
        )
    psi = per_scan_if_constant(psi)
    with np.errstate(invalid="ignore"):
        keep = np.isfinite(r) & (r >= range_min) & (r <= range_max)
    scan_idx = np.broadcast_to(np.arange(r.shape[0])[:, None], r.shape)
    if psi.ndim == 2:
        # Per-beam angles: rays of the kept beams only, as flat arrays.
        a = np.asarray(beam_angle, dtype=float)
        a = np.broadcast_to(a, r.shape) if a.ndim == 1 and a.shape[0] == r.shape[1] else a
        if a.shape != r.shape:
            raise GeometryError(
                f"beam angles of shape {np.shape(beam_angle)} do not match ranges of shape "
                f"{r.shape}"
            )
        o, u = _per_beam_rays(a[keep], psi[keep], mounting)
        rk = r[keep]
        return Sweep(
            points=o + rk[:, None] * u,
            origins=o,
            directions=u,
            ranges=rk,
            scan_index=scan_idx[keep],
            wrist_angles=psi,
        )
    origins, directions = beam_rays(beam_angle, psi, mounting)
    if directions.shape[:2] != r.shape:
        raise GeometryError(
            f"ranges of shape {r.shape} do not match beams of shape {directions.shape[:2]}"
        )
    o = np.broadcast_to(origins, directions.shape)[keep]
    u = directions[keep]
    rk = r[keep]
    return Sweep(
        points=o + rk[:, None] * u,
        origins=o,
        directions=u,
        ranges=rk,
        scan_index=scan_idx[keep],
        wrist_angles=psi,
    )


def to_base(points_w: np.ndarray, base_from_wrist: np.ndarray) -> np.ndarray:
    """Eq. 1/3: points in {W} to {B} given B_W T (4x4)."""
    t = np.asarray(base_from_wrist, dtype=float)
    return np.asarray(points_w) @ t[:3, :3].T + t[:3, 3]


# ---------------------------------------------------------------------------------------------
# Planes and the inverse problem: the range a beam reads for a given plane.


@dataclass(frozen=True)
class PlaneModel:
    """A plane ``normal . x = offset`` with a unit normal (in whatever frame the caller uses)."""

    normal: np.ndarray
    offset: float

    @classmethod
    def from_point_normal(cls, point, normal) -> "PlaneModel":
        n = np.asarray(normal, dtype=float)
        norm = np.linalg.norm(n)
        if not np.isfinite(norm) or norm == 0:
            raise GeometryError(f"plane normal must be a non-zero finite vector, got {normal!r}")
        n = n / norm
        return cls(normal=n, offset=float(n @ np.asarray(point, dtype=float)))

    @classmethod
    def paper(cls, tilt: float, distance: float = 0.8) -> "PlaneModel":
        """The paper's plate: ``distance`` along z_w, tilted by theta_p about an axis parallel to
        x_w; the normal points from the plate back toward the wrist (the sensor side)."""
        away = rot_x(tilt) @ np.array([0.0, 0.0, 1.0])
        return cls.from_point_normal((0.0, 0.0, distance), -away)

    @property
    def point(self) -> np.ndarray:
        """The point of the plane closest to the origin."""
        return self.normal * self.offset


def ray_plane_ranges(
    origins, directions, plane: PlaneModel, parallel_tol: float = 1e-12
) -> np.ndarray:
    """Distance along each ray ``o + r u`` (u unit) to the plane; +inf where the ray is parallel
    to the plane or the plane is behind the origin (no return, REP 117)."""
    o = np.asarray(origins, dtype=float)
    u = np.asarray(directions, dtype=float)
    denom = u @ plane.normal
    num = plane.offset - o @ plane.normal
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r = num / denom
    miss = (np.abs(denom) <= parallel_tol) | ~(r > 0)
    return np.where(miss, np.inf, r)


def tilt_from_z(x: float, y: float, z: float) -> float:
    """theta_n of one normal given as three floats: the angle between (x, y, z) and the z axis,
    folded into [0, pi/2] (the sign of the normal does not matter). atan2 of the two components,
    never acos of a dot product: exact near 0, where acos(1 - eps) is already 1.5e-8 rad."""
    return math.atan2(math.hypot(x, y), abs(z))


def plane_angle(normal, axis=(0.0, 0.0, 1.0)) -> float | np.ndarray:
    """theta_n: the angle between the plane normal and the wrist z axis, in [0, pi/2] (rad);
    the sign of the normal does not matter. Works on (3,) or (..., 3); atan2 of the cross and
    dot products, as :func:`angle_between_normals`."""
    return angle_between_normals(
        normal, np.broadcast_to(np.asarray(axis, dtype=float), np.shape(normal))
    )


def angle_between_normals(n1, n2) -> float | np.ndarray:
    """Unsigned angle between two plane normals (rad), robust near 0 (atan2 of cross and dot)."""
    a = np.asarray(n1, dtype=float)
    b = np.asarray(n2, dtype=float)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.abs(np.sum(a * b, axis=-1))
    return np.arctan2(cross, dot)


def quaternion_z_to(v) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the shortest rotation taking +z to the direction ``v``:
    the orientation of a pose whose z axis is the plane normal."""
    u = np.asarray(v, dtype=float)
    u = u / np.linalg.norm(u)
    w = 1.0 + u[2]
    if w < 1e-12:  # v = -z: any half turn about an axis in the x-y plane
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = np.array([-u[1], u[0], 0.0, w])  # axis z x u, angle acos(u_z)
    return q / np.linalg.norm(q)


def quaternion_from_matrix(rotation) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix, w >= 0 (Shepperd's method: the
    largest of the four squared components first, so no division by a small number)."""
    m = np.asarray(rotation, dtype=float)
    t = float(np.trace(m))
    d = (t, float(m[0, 0]), float(m[1, 1]), float(m[2, 2]))
    k = int(np.argmax(d))
    if k == 0:
        w = 0.5 * math.sqrt(max(1.0 + t, 0.0))
        q = (
            (m[2, 1] - m[1, 2]) / (4 * w),
            (m[0, 2] - m[2, 0]) / (4 * w),
            (m[1, 0] - m[0, 1]) / (4 * w),
            w,
        )
    elif k == 1:
        x = 0.5 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = (
            x,
            (m[0, 1] + m[1, 0]) / (4 * x),
            (m[0, 2] + m[2, 0]) / (4 * x),
            (m[2, 1] - m[1, 2]) / (4 * x),
        )
    elif k == 2:
        y = 0.5 * math.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0))
        q = (
            (m[0, 1] + m[1, 0]) / (4 * y),
            y,
            (m[1, 2] + m[2, 1]) / (4 * y),
            (m[0, 2] - m[2, 0]) / (4 * y),
        )
    else:
        z = 0.5 * math.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0))
        q = (
            (m[0, 2] + m[2, 0]) / (4 * z),
            (m[1, 2] + m[2, 1]) / (4 * z),
            z,
            (m[1, 0] - m[0, 1]) / (4 * z),
        )
    q = np.asarray(q, dtype=float)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def plane_in_frame(point, normal, covariance, transform):
    """A plane (point, unit normal, 3x3 normal covariance) in another frame given the 4x4
    transform taking its frame to the new one (e.g. B_W T): (point, normal, offset, covariance)
    there."""
    t = np.asarray(transform, dtype=float)
    r = t[:3, :3]
    p = r @ np.asarray(point, dtype=float) + t[:3, 3]
    n = r @ np.asarray(normal, dtype=float)
    c = r @ np.asarray(covariance, dtype=float).reshape(3, 3) @ r.T
    return p, n, float(n @ p), c


def quaternion_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=float)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
