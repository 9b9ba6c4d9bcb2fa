"""Weld joints from one sweep: the plates, the seam line with its covariance, the joint type and
the torch pose (issue 19). Pure numpy, no rclpy; plane_detector's DetectSeam and
``hlrf_bag detect --seam`` call :func:`detect_seam`.

    est = detect_seam(sweep, SeamConfig(sigma=0.0058), expected="auto")
    est.joint, est.point, est.direction, est.covariance, est.torch   # SeamError if none

How (every step vectorised over points; the loops are over planes, scans are never looped):

1. **Planes.** Sequential MSAC with the range-space refit (``ransac.msac_fit`` on the beams, the
   band at t = ``band_sigmas`` sigma): the largest plane, then the largest of the rest, then a
   third look at what is left. A plane with fewer than ``min_plane_points`` points or thinner
   than ``min_plane_width`` (its in-plane spread across its long axis) is too small or too thin to
   trust: it is set aside and named in the result's notes (the backing strip seen through a butt
   joint's gap is such a plane). A third plane that is neither ends the detection.
2. **Two planes that meet** (angle between normals > ``parallel_angle``): each point within the
   band of one plane goes to it; a point within the band of both (near the corner) goes to the
   plate its ray meets first where that plate was seen (_first_visible: decided from the ray,
   not from the noisy range, which would bias both planes). Each plane is then refitted in
   range space (Gauss-Newton) on its own points; the seam is their intersection line.
3. **One plane, or two parallel ones** (a lap, a butt joint, a V-groove, or one plate): the
   sweep's scans are straight polylines across the plate, so an edge is a change point along
   each scan. A lap's step (10 mm under ±10 mm noise: invisible point by point) is the change
   point of the residuals' mean along each scan (the between-segment sum of squares, from
   cumulative sums), then the two-plane likelihood split once both plates are fitted; a butt's
   gap is where beams are missing between two hits of one plane (the beam steps from the
   directions). A 2D line through the scans' change points (RANSAC, then least squares) is the
   edge. A V-groove's flanks lie within the plates' band: the depth profile across the gap line
   tells it from a square edge, and a range-space fit of the V (half-width, flank slope,
   centre) gives its angle and root, the root gap from the beams that pass it; when every beam
   returns, a backing bar under a square gap is the other hypothesis.
4. **The seam.** Point (the middle of its extent), unit direction, extent (the stretch of the line
   both plates were seen along), the 6x6 covariance of (point, direction) propagated from both
   planes' (J^T J)^-1 sigma^2 (the point is the line's point nearest the extent's middle), the
   opening angle, the gap or the step, the joint type with a confidence, the torch pose.

Frames: everything in the sweep's frame ({W}); callers transform with the wrist pose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hlrf_geometry.geometry import GeometryError, PlaneModel, Sweep, ray_plane_ranges

from .fit_common import tangent_basis
from .range_fit import range_ml_core, stack_beams
from .ransac import msac_fit

JOINTS = ("fillet", "corner", "lap", "butt", "lug", "v_groove")
EXPECTED = ("auto",) + JOINTS
# A lap's plates each fit their points to the sensor's noise: rms at most this many sigma.
LAP_MAX_RMS = 1.5
# A V-groove whose root lets beams through (a root gap above this, m) has nothing behind it.
ROOT_OPEN = 0.0005
# A gap line's crossings must have missing beams this many binomial sd above the plate's own
# share of holes (dropouts, gross errors).
GAP_Z = 4.0


class SeamError(Exception):
    """A sweep that gives no seam; ``code`` is DetectSeam's ``error`` (``degenerate``: the input
    cannot give one, ``no_seam``: the scene has no (single) joint, ``mismatch``: not the joint
    asked for)."""

    def __init__(self, message: str, code: str = "no_seam"):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class SeamConfig:
    """The detector's knobs; ``sigma`` is the sensor's range noise (sd, m)."""

    sigma: float = 0.010 / math.sqrt(3.0)
    band_sigmas: float = 2.5  # a point is on a plane within this many sigma (orthogonal)
    min_plane_points: int = 200
    min_plane_width: float = 0.02  # m, in-plane spread (2 sd) across the plane's long axis
    parallel_angle: float = math.radians(10.0)  # planes closer than this are parallel
    min_step: float = 0.003  # m: parallel planes nearer than this are one plate
    max_step: float = 0.040  # m: a lap's step; farther: two parallel plates, no joint
    change_stat: float = 40.0  # a scan's change point counts above this (sum of squares / sigma^2)
    min_crossings: int = 8  # scans whose change point lies on the edge line
    line_tolerance: float = 0.010  # m: a scan's change point within this of the edge line
    far_margin: float = 0.020  # m beyond the seam: a plate seen there continues past it
    far_fraction: float = 0.03  # of a plate's points beyond the seam: a T-joint's flange
    lug_margin: float = 0.020  # m: the base plate seen this far past both ends of a short web
    max_lug_length: float = 0.40  # m
    extent_band: float = 0.05  # m from the line: the points that give the extent
    travel_angle: float = math.radians(10.0)  # push angle of the torch along the travel
    # What a seam must be to be reported: its type at least this sure, its line at least this
    # well known (1 sd, from its covariance).
    min_confidence: float = 0.8
    max_direction_sd: float = math.radians(1.0)
    max_position_sd: float = 0.003
    seed: int | None = 0

    def __post_init__(self):
        for k in ("sigma", "band_sigmas", "min_plane_width", "min_step", "max_step"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"seam {k} must be a finite value > 0, got {v!r}")
        if not self.max_step > self.min_step:
            raise ValueError(f"seam max_step {self.max_step} must exceed min_step {self.min_step}")
        if not (0.0 < self.parallel_angle < math.pi / 2):
            raise ValueError(
                f"seam parallel_angle must be within (0, 90°), got {self.parallel_angle}"
            )
        if not (abs(self.travel_angle) < math.radians(60.0)):
            raise ValueError(f"travel_angle must be within ±60°, got {self.travel_angle}")

    @property
    def band(self) -> float:
        return self.band_sigmas * self.sigma


@dataclass
class PlanePatch:
    """One plate of the joint: ``normal . x = offset`` (normal toward the sensor), the 3x3
    covariance of (a, b, c) in the tangent basis (e1, e2) of the normal, its points."""

    normal: np.ndarray
    offset: float
    cov: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    mask: np.ndarray
    rms: float

    @property
    def num_points(self) -> int:
        return int(np.count_nonzero(self.mask))

    @property
    def normal_covariance(self) -> np.ndarray:
        b = np.stack([self.e1, self.e2], axis=1)
        return b @ self.cov[:2, :2] @ b.T

    @property
    def offset_variance(self) -> float:
        return float(self.cov[2, 2])


@dataclass
class SeamEstimate:
    """A seam in the sweep's frame. ``covariance`` is 6x6 over (point, direction); ``torch`` the
    4x4 pose of the torch (z: its axis toward the seam, x: the travel direction). ``gap``,
    ``step`` and ``opening_angle`` are NaN where the joint type has none. ``labels``: per point,
    the index of its plate in ``planes`` or -1."""

    joint: str
    confidence: float
    point: np.ndarray
    direction: np.ndarray
    extent: tuple  # (start, end) points on the line
    covariance: np.ndarray
    opening_angle: float
    gap: float
    step: float
    planes: list
    labels: np.ndarray
    torch: np.ndarray
    scores: dict = field(default_factory=dict)  # every type considered -> its confidence
    notes: list = field(default_factory=list)
    compute_time: float = 0.0

    @property
    def direction_sd(self) -> float:
        """rms angle (rad) of the direction's error, from the covariance."""
        return math.sqrt(max(float(np.trace(self.covariance[3:, 3:])), 0.0))

    @property
    def position_sd(self) -> float:
        """rms distance (m) of the point's error perpendicular to the line, from the covariance."""
        d = self.direction
        p = np.eye(3) - np.outer(d, d)
        return math.sqrt(max(float(np.trace(p @ self.covariance[:3, :3] @ p)), 0.0))

    def transformed(self, transform) -> "SeamEstimate":
        """The same seam in another frame: ``transform`` 4x4 (x' = R x + t), e.g. B_W T."""
        t = np.asarray(transform, dtype=float)
        r, tr = t[:3, :3], t[:3, 3]
        rr = np.zeros((6, 6))
        rr[:3, :3] = rr[3:, 3:] = r
        planes = []
        for pl in self.planes:
            n = r @ pl.normal
            e1, e2 = tangent_basis(n)
            # (a, b) in the new basis: the rotated old basis read in the new one; the offset
            # c' = c + n' . t moves with the normal too: dc' = dc + (a R e1 + b R e2) . t.
            old = r @ np.stack([pl.e1, pl.e2], axis=1)
            m = np.zeros((3, 3))
            m[:2, :2] = np.stack([e1, e2], axis=1).T @ old
            m[2, :2] = tr @ old
            m[2, 2] = 1.0
            planes.append(
                PlanePatch(n, pl.offset + float(n @ tr), m @ pl.cov @ m.T, e1, e2, pl.mask, pl.rms)
            )
        return SeamEstimate(
            self.joint,
            self.confidence,
            r @ self.point + tr,
            r @ self.direction,
            tuple(r @ e + tr for e in self.extent),
            rr @ self.covariance @ rr.T,
            self.opening_angle,
            self.gap,
            self.step,
            planes,
            self.labels,
            t @ self.torch,
            dict(self.scores),
            list(self.notes),
            self.compute_time,
        )

    def message(self) -> str:
        what = size_text(self.joint, self.opening_angle, self.gap, self.step)
        length = float(np.linalg.norm(self.extent[1] - self.extent[0]))
        s = (
            f"{self.joint} seam ({self.confidence:.2f}), {what}, {length * 1000:.0f} mm seen; "
            f"direction ± {math.degrees(self.direction_sd):.3f}°, position ± "
            f"{self.position_sd * 1000:.2f} mm (1 sd); planes "
            + ", ".join(str(p.num_points) for p in self.planes)
            + " points"
        )
        return s + ("; " + "; ".join(self.notes) if self.notes else "")


def size_text(joint: str, opening_angle: float, gap: float, step: float, digits: int = 1) -> str:
    """A joint's own dimension in words: a lap's step, a butt's gap, the others' opening
    angle (a V-groove's: the groove's)."""
    if joint == "lap":
        return f"step {step * 1000:.{digits}f} mm"
    if joint == "butt":
        return f"gap {gap * 1000:.{digits}f} mm"
    return f"opening {math.degrees(opening_angle):.{digits}f}°"


# -- planes -------------------------------------------------------------------------------------


def _refit(x6, mask, n, c, iterations: int = 3) -> PlanePatch:
    """The range-space least-squares plane of the beams in ``mask`` from (n, c), with the
    covariance of its (a, b, c)."""
    sub = np.compress(mask, x6, axis=1)
    n, c, e, _, e1, e2, jtj = range_ml_core(sub, (n, c), max_iterations=iterations)
    k = e.shape[0]
    s2 = float(e @ e) / max(k - 3, 1)
    try:
        cov = s2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    # The normal toward the sensor (the beams run against it).
    if float(n @ sub[3:].sum(axis=1)) > 0.0:
        # (a, b, c) -> (a', b', c') for (-n, -c): the normal's perturbation flips sign and is
        # read in the new tangent basis, the offset's flips sign.
        old = np.stack([e1, e2], axis=1)
        n, c = -n, -c
        e1, e2 = tangent_basis(n)
        t = np.zeros((3, 3))
        t[:2, :2] = -np.stack([e1, e2], axis=1).T @ old
        t[2, 2] = -1.0
        cov = t @ cov @ t.T
    rms = math.sqrt(float(np.mean(np.square(np.compress(mask, x6[:3], axis=1).T @ n - c))))
    return PlanePatch(n, float(c), cov, e1, e2, mask.copy(), rms)


def _width(p: np.ndarray) -> float:
    """2 sd of the points' spread across their long in-plane axis."""
    q = p - p.mean(axis=0)
    w = np.linalg.eigvalsh(q.T @ q / max(len(q), 1))
    return 2.0 * math.sqrt(max(w[1], 0.0))


def _find_planes(sweep: Sweep, cfg: SeamConfig, notes: list):
    """Sequential MSAC: up to three planes [(normal, offset, mask)], the rest set aside."""
    p = sweep.points
    band = cfg.band
    rest = np.ones(len(p), dtype=bool)
    found = []
    rng = np.random.default_rng(cfg.seed)
    for _ in range(3):
        if np.count_nonzero(rest) < cfg.min_plane_points:
            break
        try:
            # The points alone, PCA refits: each plane is refitted in range space on its own
            # points afterwards, so msac only has to find it.
            est = msac_fit(
                p if rest.all() else p[rest],
                sigma=cfg.sigma,
                threshold=band,
                rng=rng,
                mixed=True,
                refit="pca",
            )
        except GeometryError:
            break
        on = rest & (np.abs(p @ est.normal - est.offset) < band)
        k = int(np.count_nonzero(on))
        if k < cfg.min_plane_points:
            if k >= 30:
                notes.append(
                    f"a patch of {k} points set aside (min_plane_points {cfg.min_plane_points})"
                )
            break
        width = _width(p[on])
        rest &= ~on
        if width < cfg.min_plane_width:
            notes.append(
                f"a plane of {k} points only {width * 1000:.0f} mm wide set aside as too thin "
                f"(min_plane_width {cfg.min_plane_width * 1000:.0f} mm)"
            )
            continue
        found.append((est.normal, float(est.offset), on))
    return found


# -- lines and change points --------------------------------------------------------------------


def _cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors in plain floats (np.cross costs ~30 us a call)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _scan_starts(scan_index: np.ndarray) -> np.ndarray:
    """Index of each scan's first point (the sweep is ordered by scan, then beam)."""
    si = np.asarray(scan_index)
    return np.flatnonzero(np.r_[True, si[1:] != si[:-1]])


def _plane_coords(points, origin, e1, e2):
    q = points - origin
    return np.stack([q @ e1, q @ e2], axis=1)


def _fit_line_2d(q: np.ndarray, tol: float, rng, min_inliers: int, near=None):
    """A robust 2D line through ``q`` (n, 2): RANSAC on 256 pairs (scored on at most 256 of
    the points), then least squares on the inliers; ``near`` (point, direction): a
    line close to the answer, whose inliers start the least squares instead. Returns (point,
    unit direction, inlier mask) or None."""
    n = len(q)
    if n < max(min_inliers, 2):
        return None
    if near is not None:
        c0, d0 = near
        inl = np.abs((q - c0) @ np.array([-d0[1], d0[0]])) < tol
        return _line_ls(q, inl, tol, min_inliers)
    i = rng.integers(0, n, size=(256, 2))
    i = i[i[:, 0] != i[:, 1]]
    d = q[i[:, 1]] - q[i[:, 0]]
    norm = np.hypot(d[:, 0], d[:, 1])
    ok = norm > 1e-6
    i, d, norm = i[ok], d[ok], norm[ok]
    if not len(i):
        return None
    nrm = np.stack([-d[:, 1], d[:, 0]], axis=1) / norm[:, None]
    sub = q if n <= 256 else q[:: n // 256]
    res = np.abs(np.einsum("hk,hnk->hn", nrm, sub[None, :, :] - q[i[:, 0]][:, None, :]))
    best = int(np.argmin(np.minimum(res, tol).sum(axis=1)))
    return _line_ls(q, np.abs((q - q[i[best, 0]]) @ nrm[best]) < tol, tol, min_inliers)


def _hough_line_2d(q: np.ndarray, tol: float, min_inliers: int, base=None, angles: int = 120):
    """The 2D line through the most of ``q`` (n, 2): a Hough vote over ``angles`` directions
    (1.5° apart) and offsets in bins of ``tol``, then least squares on the points within tol of
    the winner. Deterministic; for many outliers (a gap's holes among dropouts), where a
    RANSAC of a few hundred pairs may settle on a line a few degrees off. ``base`` (points,
    weight): where q could have been (q is a subset of them, e.g. the holes among all pairs of
    consecutive points): the vote is then q's excess over its share of base in each bin, in
    binomial sd, so that a line through a dense part of the sweep (where scans crowd) does not
    win by numbers. (point, direction, inliers) or None."""
    n = len(q)
    if n < max(min_inliers, 2):
        return None
    th = np.arange(angles) * (math.pi / angles)
    cs = np.stack([np.cos(th), np.sin(th)])  # (2, angles): the lines' normals
    rho = q @ cs  # (n, angles)
    rho_b = None if base is None else base[0] @ cs
    lo = float(rho.min() if rho_b is None else min(rho.min(), rho_b.min()))
    hi = float(rho.max() if rho_b is None else max(rho.max(), rho_b.max()))
    nb = int((hi - lo) / tol) + 3
    offs = nb * np.arange(angles, dtype=np.int32)[None, :]

    def hist(r):
        """Votes per (angle, bin), summed over two neighbouring bins: a band 2 tol wide, so a
        line on a bin edge keeps its votes together."""
        b = ((r - lo) * (1.0 / tol)).astype(np.int32) + offs
        v = np.bincount(b.ravel(), minlength=nb * angles).reshape(angles, nb)
        v[:, :-1] += v[:, 1:]
        return v.ravel()

    votes = hist(rho).astype(float)
    if rho_b is not None:
        pairs = hist(rho_b) * base[1]
        share = n / max(float(pairs.sum()) / (2.0 * angles), 1.0)
        expect = pairs * share
        score = (votes - expect) / np.sqrt(expect * (1.0 - min(share, 0.99)) + 1.0)
        score = np.where(votes >= min_inliers, score, -math.inf)
    else:
        score = votes
    k = int(np.argmax(score))
    a, r_bin = divmod(k, nb)
    r0 = (r_bin + 1.0) * tol + lo  # the middle of the two bins
    inl = np.abs(rho[:, a] - r0) < tol
    return _line_ls(q, inl, tol, min_inliers)


def _line_ls(q, inl, tol, min_inliers):
    """Least-squares line on the inliers, the inliers anew, until they stop changing."""
    for _ in range(3):
        if np.count_nonzero(inl) < min_inliers:
            return None
        c = q[inl].mean(axis=0)
        w, v = np.linalg.eigh(np.cov((q[inl] - c).T))
        direction = v[:, 1]
        normal = v[:, 0]
        new = np.abs((q - c) @ normal) < tol
        if np.array_equal(new, inl):
            break
        inl = new
    if np.count_nonzero(inl) < min_inliers:
        return None
    return c, direction, inl


def _first_at(values, best, scan_of, scans: int) -> np.ndarray:
    """Per scan, the flat index of the first point whose value equals its scan's ``best``
    (-1 for none)."""
    at = np.full(scans, -1)
    hit = np.flatnonzero(values == best[scan_of])
    s_hit = scan_of[hit]
    _, first_of = np.unique(s_hit, return_index=True)
    at[s_hit[first_of]] = hit[first_of]
    return at


def _segment_costs(values: np.ndarray, starts: np.ndarray):
    """Per scan, the best split of ``values`` (n, 2): columns are the per-point costs of the
    two hypotheses; the split k puts column 0 before k and column 1 from k on, or the other way.
    Returns (split index into the flat array or -1, gain over the better single hypothesis)."""
    n = len(values)
    ends = np.r_[starts[1:], n]
    c0 = np.cumsum(values[:, 0])
    c1 = np.cumsum(values[:, 1])
    base0 = np.r_[0.0, c0][starts]
    base1 = np.r_[0.0, c1][starts]
    scan_of = np.repeat(np.arange(len(starts)), ends - starts)
    # cost of the prefix up to (excluding) point j within its scan
    pre0 = np.r_[0.0, c0][np.arange(n)] - base0[scan_of]
    pre1 = np.r_[0.0, c1][np.arange(n)] - base1[scan_of]
    tot0 = (np.r_[0.0, c0][ends] - base0)[scan_of]
    tot1 = (np.r_[0.0, c1][ends] - base1)[scan_of]
    a = pre0 + (tot1 - pre1)  # 0 then 1
    b = pre1 + (tot0 - pre0)  # 1 then 0
    cost = np.minimum(a, b)
    first = np.r_[True, scan_of[1:] != scan_of[:-1]]
    cost = np.where(first, np.inf, cost)  # a split needs a point on each side
    best = np.minimum.reduceat(cost, starts)
    single = np.minimum(tot0, tot1)[starts]
    return _first_at(cost, best, scan_of, len(starts)), single - best


def _mean_shift_costs(e: np.ndarray, starts: np.ndarray, min_side: int = 5):
    """Per scan, the split of residuals ``e`` with the largest between-segment sum of squares
    (a step in the mean): (split index or -1, that sum of squares)."""
    n = len(e)
    ends = np.r_[starts[1:], n]
    counts = ends - starts
    scan_of = np.repeat(np.arange(len(starts)), counts)
    c = np.r_[0.0, np.cumsum(e)]
    k = np.arange(n) - starts[scan_of]  # points before j in its scan
    m = counts[scan_of]
    s_left = c[np.arange(n)] - c[starts][scan_of]
    s_tot = (c[ends] - c[starts])[scan_of]
    with np.errstate(divide="ignore", invalid="ignore"):
        stat = (s_left - k / m * s_tot) ** 2 * m / (k * (m - k))
    stat = np.where((k >= min_side) & (m - k >= min_side), stat, -np.inf)
    best = np.maximum.reduceat(stat, starts) if n else np.array([])
    return _first_at(stat, best, scan_of, len(starts)), best


def _on_plane(origins, directions, n, c):
    """Each beam's point moved along its own ray onto the plane n . x = c (beams that miss
    it: +inf)."""
    r = ray_plane_ranges(origins, directions, PlaneModel(normal=n, offset=c))
    return origins + r[:, None] * directions


# -- the seam from two planes -------------------------------------------------------------------


def intersection_line(n1, c1, n2, c2, ref):
    """The line of two planes: (point nearest ``ref``, unit direction)."""
    d = _cross3(n1, n2)
    d = d / np.linalg.norm(d)
    a = np.stack([n1, n2, d])
    b = np.array([c1, c2, float(d @ ref)])
    return np.linalg.solve(a, b), d


def _orient(d: np.ndarray) -> np.ndarray:
    """One sign for a line's direction: the larger of its x, then y component positive."""
    k = int(np.argmax(np.abs(d[:2]))) if np.abs(d[:2]).max() > 1e-9 else 2
    return d if d[k] >= 0 else -d


def _line_jacobian(planes, ref):
    """d(point, direction)/d(a1, b1, c1, a2, b2, c2) of the intersection line, to first order
    in each plane's tangent parameters (n -> n + a e1 + b e2, c -> c + dc): the direction
    d = n1 x n2 / |n1 x n2| moves by (I - d d^T) d(n1 x n2) / |n1 x n2|, and the point x of
    [n1; n2; d] x = [c1; c2; d . ref] by A^-1 (db - dA x)."""
    p1, p2 = planes
    n1, n2 = p1.normal, p2.normal
    cr = _cross3(n1, n2)
    s = float(np.linalg.norm(cr))
    d = cr / s
    a = np.stack([n1, n2, d])
    ainv = np.linalg.inv(a)
    x = ainv @ np.array([p1.offset, p2.offset, float(d @ ref)])
    proj = (np.eye(3) - np.outer(d, d)) / s
    zero = np.zeros(3)
    cols = (
        (p1.e1, zero, 0.0, 0.0),
        (p1.e2, zero, 0.0, 0.0),
        (zero, zero, 1.0, 0.0),
        (zero, p2.e1, 0.0, 0.0),
        (zero, p2.e2, 0.0, 0.0),
        (zero, zero, 0.0, 1.0),
    )
    jac = np.empty((6, 6))
    for k, (dn1, dn2, dc1, dc2) in enumerate(cols):
        dd = proj @ (_cross3(dn1, n2) + _cross3(n1, dn2))
        rhs = np.array([dc1 - dn1 @ x, dc2 - dn2 @ x, dd @ ref - dd @ x])
        jac[:3, k] = ainv @ rhs
        jac[3:, k] = dd
    return jac


def line_covariance(planes, ref, direction=None) -> np.ndarray:
    """6x6 covariance of (point nearest ``ref``, direction) of two planes' intersection, from
    the planes' (a, b, c) covariances (independent: the planes share no beam). The direction
    is n1 x n2 normalised, or ``direction`` (the same line, either sign: the point-direction
    blocks follow the sign)."""
    jac = _line_jacobian(planes, ref)
    if (
        direction is not None
        and float(_cross3(planes[0].normal, planes[1].normal) @ direction) < 0
    ):
        jac[3:] *= -1.0
    c = np.zeros((6, 6))
    c[:3, :3] = planes[0].cov
    c[3:, 3:] = planes[1].cov
    return jac @ c @ jac.T


def seam_crlb(sweep: Sweep, labels, planes_true, sigma: float, ref) -> np.ndarray:
    """The Cramér–Rao bound (6x6 over point nearest ``ref`` and direction) of the intersection
    line of two planes under Gaussian range noise ``sigma``, from the beams ``labels`` assigns
    to each (0, 1; the truth's assignment): each plane's bound (range_fit.plane_crlb) mapped
    through the line's Jacobian. ``planes_true``: two (normal, offset) toward the sensor."""
    from .range_fit import plane_crlb

    pats = []
    for i, (n, c) in enumerate(planes_true):
        m = np.asarray(labels) == i
        pm = PlaneModel(normal=np.asarray(n, dtype=float), offset=float(c))
        cov, e1, e2 = plane_crlb(sweep.origins[m], sweep.directions[m], pm, sigma)
        pats.append(PlanePatch(np.asarray(n, float), float(c), cov, e1, e2, m, 0.0))
    return line_covariance(pats, ref)


def _off_line(rel, t):
    """Distance from a line of points at ``rel`` from a point of it, ``t`` along it."""
    return np.sqrt(np.maximum(np.einsum("ij,ij->i", rel, rel) - t * t, 0.0))


def _extent(points_list, point, d, band):
    """The stretch of the line (point + t d) both plates were seen along: per plate, the range
    of t of its points within ``band`` of the line (2nd to 98th percentile); their overlap."""
    lo, hi = -np.inf, np.inf
    for q in points_list:
        rel = q - point
        t = rel @ d
        dist = _off_line(rel, t)
        t = t[dist < band]
        if len(t) < 5:
            return None
        a, b = np.percentile(t, [2.0, 98.0])
        lo, hi = max(lo, a), min(hi, b)
    if not hi > lo:
        return None
    return lo, hi


def _torch(point, axis, travel, travel_angle):
    """4x4 torch pose: z along ``axis`` (toward the seam), x the travel direction, tilted by the
    travel angle about y (push: the torch points ahead along the travel)."""
    z = axis / np.linalg.norm(axis)
    x = travel - (travel @ z) * z
    x = x / np.linalg.norm(x)
    y = _cross3(z, x)
    ca, sa = math.cos(travel_angle), math.sin(travel_angle)
    z2 = ca * z + sa * x
    x2 = ca * x - sa * z
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x2, y, z2, point
    return t


def _confidence(margin: float, scale: float) -> float:
    return float(0.5 + 0.5 * math.tanh(margin / scale))


def _first_visible(o, u, p, s1, s2, only1, only2, planes, margin):
    """For each ray (o, u) of a point near the corner: True where it meets plane 1's seen
    part before plane 2's (a point near the corner is on the plate its ray meets first). A
    plate's seen part: the stretch of the planes' line its own points span, out to the farthest
    of them from the line (so the extension of a lug's plane past its ends and above its top
    does not count). ``s1``, ``s2``: every point's signed distance to each plane, from which
    its distance to the line follows (the offset from the line lies in span(n1, n2))."""
    (n1, c1), (n2, c2) = planes
    g = float(n1 @ n2)
    try:
        pt, d = intersection_line(n1, c1, n2, c2, p[0])
    except np.linalg.LinAlgError:
        return np.ones(len(o), bool)
    inv = 1.0 / max(1.0 - g * g, 1e-12)
    tp = p @ d
    hits = []
    for (n, c), only, s_other, (n_o, c_o) in (
        ((n1, c1), only1, s2, (n2, c2)),
        ((n2, c2), only2, s1, (n1, c1)),
    ):
        if np.count_nonzero(only) < 5:
            hits.append(np.full(len(o), np.inf))
            continue
        t = tp[only]
        s_a = s1[only] if only is only1 else s2[only]
        s_b = s_other[only]
        dist2 = (s_a * s_a - 2.0 * g * s_a * s_b + s_b * s_b) * inv
        r = ray_plane_ranges(o, u, PlaneModel(normal=n, offset=c))  # +inf: behind, parallel
        q = o + np.where(np.isfinite(r), r, 0.0)[:, None] * u
        tq = q @ d
        # q is on this plane: its distance to the line is |its distance to the other| / sin.
        dq2 = np.square(q @ n_o - c_o) * inv
        seen = (
            (tq >= t.min()) & (tq <= t.max()) & (np.sqrt(dq2) <= math.sqrt(dist2.max()) + margin)
        )
        hits.append(np.where(seen, r, np.inf))
    r1, r2 = hits
    return np.where(np.isfinite(r1) | np.isfinite(r2), r1 <= r2, True)


def _two_planes(sweep, x6, found, cfg, notes):
    p = sweep.points
    band = cfg.band
    (n1, c1, _), (n2, c2, _) = found[:2]
    pats = None
    o, u = sweep.origins, sweep.directions
    for rnd in range(2):
        s1 = p @ n1 - c1
        s2 = p @ n2 - c2
        d1, d2 = np.abs(s1), np.abs(s2)
        both = (d1 < band) & (d2 < band)
        # A point within the band of both (near the corner) goes to the plane its ray meets
        # first: the visible one of a concave corner. Decided from the ray, not from the noisy
        # range, so that no plate loses the points whose noise happens to lean toward the other
        # (which would shift both planes and the seam).
        only1, only2 = (d1 < band) & ~both, (d2 < band) & ~both
        # The second plate of a concave joint stands in front of the first: a point on its
        # plane but behind the first plate cannot have been seen there (a gross range error of
        # a beam that hit the first plate; it would tilt a small web or lug, and stretch the
        # part of it the corner points are measured against).
        if np.count_nonzero(only2) and float(np.median(s1[only2])) > 0.0:
            only2 &= s1 > -band
            # Its stretch along the line, from its points clearly clear of the first plate (no
            # tail of the range noise reaches 2 bands): beyond it, points near its plane are the
            # first plate's noise tails (a lug's ends; Gaussian noise put 70-110 flange points
            # into a 150 mm lug, 8 mm off).
            clear2 = only2 & (s1 > 2.0 * band)
            if np.count_nonzero(clear2) >= 20:
                try:
                    _, dl = intersection_line(n1, c1, n2, c2, p[clear2][0])
                except np.linalg.LinAlgError:
                    dl = None
                if dl is not None:
                    tl = p @ dl
                    lo, hi = float(tl[clear2].min()), float(tl[clear2].max())
                    only2 &= (tl >= lo - band) & (tl <= hi + band)
        first1 = np.ones(len(p), bool)
        if np.any(both):
            first1[both] = _first_visible(
                o[both], u[both], p, s1, s2, only1, only2, ((n1, c1), (n2, c2)), band
            )
        m1 = only1 | (both & first1)
        m2 = only2 | (both & ~first1)
        if min(np.count_nonzero(m1), np.count_nonzero(m2)) < cfg.min_plane_points:
            raise SeamError(
                f"the two plates share too many points: {np.count_nonzero(m1)} and "
                f"{np.count_nonzero(m2)} are each on one only (min_plane_points "
                f"{cfg.min_plane_points})",
                "no_seam",
            )
        it = 3 if rnd == 0 else 1  # the second round starts at the plane it refines
        pats = [_refit(x6, m1, n1, c1, it), _refit(x6, m2, n2, c2, it)]
        (n1, c1), (n2, c2) = (pats[0].normal, pats[0].offset), (pats[1].normal, pats[1].offset)
    # Order: the base plate (more points) first.
    if pats[1].num_points > pats[0].num_points:
        pats = pats[::-1]
    a, b = pats
    angle = math.acos(max(-1.0, min(1.0, float(a.normal @ b.normal))))
    pa, pb = p[a.mask], p[b.mask]
    ref = 0.5 * (pa.mean(axis=0) + pb.mean(axis=0))
    pt, d = intersection_line(a.normal, a.offset, b.normal, b.offset, ref)
    d = _orient(d)
    ext = _extent([pa, pb], pt, d, cfg.extent_band)
    if ext is None:
        raise SeamError(
            f"two plates ({a.num_points} and {b.num_points} points, {math.degrees(angle):.1f}° "
            "apart) but they were not both seen along their intersection: no seam between them",
            "no_seam",
        )
    mid = pt + 0.5 * (ext[0] + ext[1]) * d
    pt, d2 = intersection_line(a.normal, a.offset, b.normal, b.offset, mid)
    d = _orient(d2)
    ends = (
        pt + (ext[0] - 0.5 * (ext[0] + ext[1])) * d,
        pt + (ext[1] - 0.5 * (ext[0] + ext[1])) * d,
    )
    cov = line_covariance(pats, pt, d)
    # Concave (the other plate in front of each: a trough the torch reaches into) or convex.
    front_b = float(np.mean(pb @ a.normal)) - a.offset
    front_a = float(np.mean(pa @ b.normal)) - b.offset
    concave = front_a > 0 and front_b > 0
    opening = math.pi - angle if concave else math.pi + angle
    # Type: is either plate seen beyond the line (a T-joint's flange past its web)?
    far = []
    for pl, q in ((a, pa), (b, pb)):
        m = _cross3(d, pl.normal)
        s = q @ m - float(pt @ m)
        if 2 * np.count_nonzero(s > 0) < len(s):  # the side most of its points are on
            s = -s
        far.append(float(np.count_nonzero(s < -cfg.far_margin)) / len(q))
    base_i = int(np.argmax(far))
    base, web = (a, b) if base_i == 0 else (b, a)
    scores = {}
    f = far[base_i]
    scores["corner"] = _confidence(cfg.far_fraction - f, cfg.far_fraction / 2)
    tee = 1.0 - scores["corner"]
    # A lug: the base plate is seen past both ends of the web, near the line.
    tw = (pb if web is b else pa) @ d - float(pt @ d)
    w_lo, w_hi = np.percentile(tw, [1.0, 99.0])
    qb = (pa if base is a else pb) - pt
    tb = qb @ d
    near = _off_line(qb, tb) < cfg.extent_band
    beyond_lo = int(np.count_nonzero(near & (tb < w_lo - cfg.lug_margin)))
    beyond_hi = int(np.count_nonzero(near & (tb > w_hi + cfg.lug_margin)))
    length = w_hi - w_lo
    lug_evidence = min(beyond_lo, beyond_hi)
    lug = _confidence(lug_evidence - 10.0, 5.0) * _confidence(cfg.max_lug_length - length, 0.05)
    scores["lug"] = tee * lug
    scores["fillet"] = tee * (1.0 - lug)
    if not concave:
        notes.append(f"the plates form an outside corner (opening {math.degrees(opening):.1f}°)")
    joint = max(scores, key=scores.get)
    if joint == "lug":
        ends = (pt + (w_lo - 0.0) * d, pt + w_hi * d)
        mid_t = 0.5 * (w_lo + w_hi)
        pt, d2 = intersection_line(a.normal, a.offset, b.normal, b.offset, pt + mid_t * d)
        d = _orient(d2)
        cov = line_covariance(pats, pt, d)
    bis = a.normal + b.normal
    axis = -bis if concave else bis
    torch = _torch(pt, axis, d, cfg.travel_angle)
    labels = np.full(len(p), -1)
    labels[a.mask] = 0
    labels[b.mask] = 1
    return SeamEstimate(
        joint,
        scores[joint],
        pt,
        d,
        ends,
        cov,
        opening,
        math.nan,
        math.nan,
        pats,
        labels,
        torch,
        scores,
        notes,
    )


# -- lap and butt: one plane family -------------------------------------------------------------


def _side_split(p, c2d, d2d, origin, e1, e2):
    q = _plane_coords(p, origin, e1, e2) - c2d
    return q @ np.array([-d2d[1], d2d[0]])


def _lift(c2d, d2d, origin, e1, e2):
    """A 2D line in a plane's coordinates as a 3D point and unit direction."""
    pt = origin + c2d[0] * e1 + c2d[1] * e2
    d = d2d[0] * e1 + d2d[1] * e2
    return pt, d / np.linalg.norm(d)


def _lap(sweep, x6, n0, c0, family, cfg, notes, rng):
    """A lap joint in the points ``family`` (near one plane n0 . x = c0), or None if no step."""
    p = sweep.points
    idx = np.flatnonzero(family)
    starts = _scan_starts(sweep.scan_index[idx])
    e = p[idx] @ n0 - c0
    at, stat = _mean_shift_costs(e, starts)
    # A single plane through both plates leans across the step and takes up part of it, so
    # this first look takes weaker change points; the line through them has to agree, and the
    # two-plane split below is the strong test.
    ok = (at > 0) & (stat > 0.5 * cfg.change_stat * cfg.sigma**2)
    if np.count_nonzero(ok) < cfg.min_crossings:
        return None
    e1, e2 = tangent_basis(n0)
    origin = n0 * c0
    j = at[ok]
    # The family's points along their rays onto the plane, in its coordinates; a change point
    # lies between a scan's points j - 1 and j.
    onp = _on_plane(sweep.origins[idx], sweep.directions[idx], n0, c0)
    qon = _plane_coords(onp, origin, e1, e2)
    q2 = 0.5 * (qon[j - 1] + qon[j])
    fit = _fit_line_2d(q2, 2.0 * cfg.line_tolerance, rng, cfg.min_crossings)
    if fit is None:
        return None
    c2d, d2d, _ = fit
    pats = None
    planes = ((n0, c0), (n0, c0))
    for rnd in range(2):
        s = _side_split(p[idx], c2d, d2d, origin, e1, e2)
        margin = cfg.line_tolerance
        ma = np.zeros(len(p), bool)
        mb = np.zeros(len(p), bool)
        ma[idx[s < -margin]] = True
        mb[idx[s > margin]] = True
        if min(np.count_nonzero(ma), np.count_nonzero(mb)) < cfg.min_plane_points:
            return None
        it = 3 if rnd == 0 else 1  # later rounds start at the planes they refine
        pats = [_refit(x6, ma, *planes[0], it), _refit(x6, mb, *planes[1], it)]
        planes = tuple((pl.normal, pl.offset) for pl in pats)
        # The two-plane split along each scan, from both plates' residuals.
        ea = (p[idx] @ pats[0].normal - pats[0].offset) ** 2
        eb = (p[idx] @ pats[1].normal - pats[1].offset) ** 2
        at2, gain = _segment_costs(np.stack([ea, eb], axis=1), starts)
        ok2 = (at2 > 0) & (gain > cfg.change_stat * cfg.sigma**2)
        if np.count_nonzero(ok2) < cfg.min_crossings:
            return None
        j = at2[ok2]
        q2 = 0.5 * (qon[j - 1] + qon[j])
        fit = _fit_line_2d(q2, cfg.line_tolerance, rng, cfg.min_crossings, near=(c2d, d2d))
        if fit is None:
            return None
        c2d, d2d, inl = fit
    a, b = pats
    # Each side must be one plate: its rms the sensor's noise (a side holding a plate and part
    # of a surface standing on it is not a lap's plate).
    if max(a.rms, b.rms) > LAP_MAX_RMS * cfg.sigma:
        return None
    angle = math.acos(max(-1.0, min(1.0, float(a.normal @ b.normal))))
    pt0, d = _lift(c2d, d2d, origin, e1, e2)
    sa = float(pt0 @ a.normal - a.offset)
    sb = float(pt0 @ b.normal - b.offset)
    step = abs(sa - sb) if angle < cfg.parallel_angle else math.nan
    if not (angle < cfg.parallel_angle) or not step >= cfg.min_step:
        return None
    if step > cfg.max_step:
        raise SeamError(
            f"two parallel plates {step * 1000:.0f} mm apart (max_step {cfg.max_step * 1000:.0f} "
            "mm): not a lap joint, no seam between them",
            "no_seam",
        )
    upper, lower = (a, b) if sa < sb else (b, a)  # the plate nearer the sensor: n . x - c > 0
    # The edge line on the upper plate.
    pt = pt0 - (pt0 @ upper.normal - upper.offset) * upper.normal
    d = d - (d @ upper.normal) * upper.normal
    d = _orient(d / np.linalg.norm(d))
    # Along the line: the change points on it.
    t_on = (q2[inl] - c2d) @ d2d
    t_on = t_on if (d2d[0] * e1 + d2d[1] * e2) @ d > 0 else -t_on
    lo, hi = float(t_on.min()), float(t_on.max())
    mid = pt + 0.5 * (lo + hi) * d
    ends = (pt + lo * d, pt + hi * d)
    cov = _edge_covariance(q2[inl], c2d, d2d, e1, e2, upper)
    # The weld: in the corner of the edge face and the lower plate.
    into_lower = _cross3(d, upper.normal)
    # into_lower points from the upper plate's side toward the lower one's.
    side_up = float(np.median(p[upper.mask] @ into_lower - mid @ into_lower))
    if side_up > 0:
        into_lower = -into_lower
    root = mid - step * upper.normal
    torch = _torch(root, -(lower.normal + into_lower), d, cfg.travel_angle)
    conf = _confidence(step - cfg.min_step, cfg.min_step / 2)
    labels = np.full(len(p), -1)
    labels[lower.mask] = 0 if lower is a else 1
    labels[upper.mask] = 1 if lower is a else 0
    return SeamEstimate(
        "lap",
        conf,
        mid,
        d,
        ends,
        cov,
        math.nan,
        math.nan,
        step,
        pats,
        labels,
        torch,
        {"lap": conf, "butt": 1 - conf},
        notes,
    )


def _edge_covariance(q2, c2d, d2d, e1, e2, plane):
    """6x6 covariance of an edge line fitted in a plane: across the line in the plane from the
    line fit's scatter (its offset and angle), out of the plane from the plane's covariance."""
    nrm2 = np.array([-d2d[1], d2d[0]])
    r = (q2 - c2d) @ nrm2
    t = (q2 - c2d) @ d2d
    s2 = float(r @ r) / max(len(r) - 2, 1)
    var_off = s2 / max(len(r), 1)
    var_ang = s2 / max(float(t @ t), 1e-12)
    m3 = nrm2[0] * e1 + nrm2[1] * e2
    m3 = m3 / np.linalg.norm(m3)
    cov = np.zeros((6, 6))
    cov[:3, :3] = var_off * np.outer(m3, m3) + plane.offset_variance * np.outer(
        plane.normal, plane.normal
    )
    cov[3:, 3:] = var_ang * np.outer(m3, m3) + plane.normal_covariance
    return cov


def _v_profile(across, depth, cfg):
    """The V-groove that best explains the depths behind a plate near a gap line: depth =
    b max(0, w - |s|) over the across-line coordinate s (a groove of half-width w at the top and
    flank slope b = 1 / tan(half angle)), against the flat plate (depth 0). For each w on a
    0.5 mm grid the best b is linear least squares. Returns (w, b, gain in sigma^2, its sd of b)
    or None."""
    if len(across) < 2 * cfg.min_crossings:
        return None
    a = np.abs(across)
    widths = np.arange(0.001, 0.03, 0.0005)  # a start for the range-space fit
    f = np.maximum(widths[:, None] - a[None, :], 0.0)  # (widths, points)
    ff = np.einsum("ij,ij->i", f, f)
    fy = f @ depth
    with np.errstate(divide="ignore", invalid="ignore"):
        b = np.where(ff > 0, fy / ff, 0.0)
    gain = np.where(ff > 0, fy * b, 0.0)  # SSE(flat) - SSE(V)
    k = int(np.argmax(gain))
    w, bk = float(widths[k]), float(b[k])
    if not (bk > 0 and ff[k] > 0):
        return None
    var_b = cfg.sigma**2 / float(ff[k])
    return w, bk, float(gain[k]) / cfg.sigma**2, math.sqrt(var_b)


def _v_ranges(theta, s0, z0, us, uz, gap):
    """The range along each ray (s0 + l us, z0 + l uz in the groove's cross-section: s across
    the line, z behind the plates' surface) to a V-groove theta = (w, b, c): flanks
    z = b (w - |s - c|) for gap/2 <= |s - c| <= w, the surface z = 0 outside; NaN where the ray
    meets neither (through the root gap, or away from the surface)."""
    w, b, c = theta
    sc = s0 - c
    with np.errstate(divide="ignore", invalid="ignore"):
        l_top = -z0 / uz
        l_a = (b * (w + sc) - z0) / (uz - b * us)
        l_b = (b * (w - sc) - z0) / (uz + b * us)
    out = np.full(s0.shape, np.inf)
    for lam, lo, hi in (
        (l_top, None, None),
        (l_a, -w, -gap / 2.0),
        (l_b, gap / 2.0, w),
    ):
        sh = sc + lam * us
        ok = np.isfinite(lam) & (lam > 0)
        if lo is None:
            ok &= np.abs(sh) >= w
        else:
            ok &= (sh >= lo) & (sh <= hi)
        out = np.where(ok & (lam < out), lam, out)
    return np.where(np.isfinite(out), out, np.nan)


def _backing_ranges(theta, s0, z0, us, uz, _gap=None):
    """The range along each ray to a square butt joint with a backing plate: theta =
    (g, D, c), a gap g centred at c across, the backing D behind the plates' surface."""
    g, depth, c = theta
    with np.errstate(divide="ignore", invalid="ignore"):
        l_top = -z0 / uz
        l_back = (depth - z0) / uz
    through = np.abs(s0 - c + l_top * us) < g / 2.0
    out = np.where(through, l_back, l_top)
    return np.where(np.isfinite(out) & (out > 0), out, np.nan)


def _v_fit(o, u, r, frame, theta, gap, sigma, iterations: int = 4, model=None):
    """The V-groove (w, b, c) that best explains the measured ranges ``r`` of the beams
    (o, u) near the groove: Gauss-Newton in range space from ``theta`` (the orthogonal
    profile's answer, biased by the noise across the line), residuals beyond 3 sigma left out.
    ``frame``: (origin on the surface above the groove's centre, across m, into the plate z).
    Returns (theta, covariance 3x3) or None."""
    model = _v_ranges if model is None else model
    p0, m, z = frame
    s0, z0 = (o - p0) @ m, (o - p0) @ z
    us, uz = u @ m, u @ z
    th = np.asarray(theta, dtype=float)
    steps = np.array([1e-5, 1e-3, 1e-5]) if model is _v_ranges else np.array([1e-5, 1e-5, 1e-5])
    for _ in range(iterations):
        pred = model(th, s0, z0, us, uz, gap)
        e = r - pred
        ok = np.isfinite(e) & (np.abs(e) < 3.0 * sigma)
        if np.count_nonzero(ok) < 20:
            return None
        jac = np.empty((np.count_nonzero(ok), 3))
        sk, zk, usk, uzk = s0[ok], z0[ok], us[ok], uz[ok]
        base = pred[ok]
        for k in range(3):  # forward differences: the model is piecewise smooth in theta
            dt = np.zeros(3)
            dt[k] = steps[k]
            hi = model(th + dt, sk, zk, usk, uzk, gap)
            jac[:, k] = np.nan_to_num((hi - base) / steps[k])
        jtj = jac.T @ jac
        try:
            delta = np.linalg.solve(jtj, jac.T @ e[ok])
        except np.linalg.LinAlgError:
            return None
        th = th + delta
        if not (th[1] > 0 and (th[0] > gap / 2.0 if model is _v_ranges else th[0] > 0)):
            return None
        if np.all(np.abs(delta) < 2.0 * steps):  # 0.02 mm, 0.002 in the slope
            break
    s2 = float(e[ok] @ e[ok]) / max(np.count_nonzero(ok) - 3, 1)
    try:
        cov = s2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    return th, cov


def _v_beats_backing(o, u, r, frame, theta, gap, butt_gap, cfg):
    """Whether the V-groove theta explains the ranges near the line better than a square butt
    joint with a backing plate behind its gap (gap, depth and centre fitted the same way, from
    the butt's gap, on a grid; the depth by least squares): the two hypotheses' truncated range
    sums of squares over the same beams. A backing bar under a
    butt joint puts points behind the gap that a V model would also fit. Returns (V wins, the
    backing's (gap, depth, centre) or None)."""
    p0, m, z = frame
    s0, z0 = (o - p0) @ m, (o - p0) @ z
    us, uz = u @ m, u @ z
    t2 = (3.0 * cfg.sigma) ** 2

    def sse(model, th):
        e = r - model(th, s0, z0, us, uz, gap)
        return float(np.sum(np.where(np.isfinite(e), np.minimum(e * e, t2), t2)))

    behind = z0 + r * uz > cfg.band
    if np.count_nonzero(behind) < 10:
        return True, None
    # The backing's gap and centre switch beams between two surfaces (a step, no derivative):
    # a grid, 0.25 and 0.5 mm apart; for each, the backing's depth is the least-squares one of
    # the beams through the gap (their depths weighted by uz^2: the range error is the depth's
    # / uz).
    zp = z0 + r * uz
    with np.errstate(divide="ignore", invalid="ignore"):
        s_top = s0 - z0 / uz * us  # where each ray crosses the plates' surface
    w2 = uz * uz
    best, best_th = math.inf, None
    for g in np.arange(0.0005, 0.0126, 0.00025):
        for c in np.arange(-0.003, 0.00301, 0.0005):
            through = np.abs(s_top - c) < g / 2.0
            if not np.any(through & behind):
                continue
            depth = float(np.sum((zp * w2)[through]) / np.sum(w2[through]))
            e = sse(_backing_ranges, (g, depth, c))
            if e < best:
                best, best_th = e, (float(g), depth, float(c))
    return sse(_v_ranges, theta) < best, best_th


def _gap_line(q, mids, cand, same, steps, cfg, rng):
    """The line through the holes ``cand`` (a Hough vote on their midpoints, then the midpoints of
    every pair of consecutive points that crosses it) and how far its crossings' share of holes
    stands above the rest of the plate's: (point, direction, z) or None. z is the binomial
    z-score of the crossings with a missing beam against the share elsewhere (dropouts)."""
    # every pair of consecutive points of a scan could have been a hole: one in ten of them,
    # each standing for ten (one in twenty made the expected counts too noisy: with 10 %
    # dropouts 4 of 40 gap lines came out off)
    pool = np.flatnonzero(same)[::10]
    fit = _hough_line_2d(
        mids[cand], cfg.line_tolerance, cfg.min_crossings, base=(mids[pool], 10.0)
    )
    if fit is None:
        return None
    c2d, d2d, _ = fit
    # Least squares on the holes near the line first: the crossing pairs lie on any line
    # (every scan crosses it) and would keep a line a few degrees off the gap where it is; the
    # gap's holes pull it onto the gap. Then on every crossing pair's midpoint (the pairs
    # without a missing beam bracket the gap too).
    for _round in range(3):
        fit = _fit_line_2d(mids[cand], cfg.line_tolerance, rng, 2, near=(c2d, d2d))
        if fit is None:
            break
        c2d, d2d, _ = fit
    for _round in range(2):
        nrm2 = np.array([-d2d[1], d2d[0]])
        s = (q - c2d) @ nrm2
        cross = same & (np.sign(s[1:]) != np.sign(s[:-1])) & (np.abs(s[1:] - s[:-1]) < 0.05)
        if np.count_nonzero(cross) < cfg.min_crossings:
            return None
        fit = _fit_line_2d(
            mids[cross], cfg.line_tolerance, rng, cfg.min_crossings, near=(c2d, d2d)
        )
        if fit is None:
            return None
        c2d, d2d, _ = fit
    nrm2 = np.array([-d2d[1], d2d[0]])
    s = (q - c2d) @ nrm2
    cross = same & (np.sign(s[1:]) != np.sign(s[:-1])) & (np.abs(s[1:] - s[:-1]) < 0.05)
    away = same & ~cross & (np.abs((mids - c2d) @ nrm2) > 2.0 * cfg.line_tolerance)
    n = int(np.count_nonzero(cross))
    k = int(np.count_nonzero(cross & (steps >= 2)))
    # The share a line through dropouts would see: a pair with a missing beam is longer across
    # the line, so it crosses any line more often; weighted by the pairs' extent across it.
    w = np.abs(s[1:] - s[:-1])[away]
    p0 = float(np.sum(w * (steps[away] >= 2)) / np.sum(w)) if np.sum(w) > 0 else 0.0
    p0 = min(max(p0, 1.0 / max(np.count_nonzero(away), 1)), 0.5)
    z = (k - n * p0) / math.sqrt(n * p0 * (1.0 - p0))
    return c2d, d2d, z


def _beam_steps(u, idx, same):
    """Beam steps between consecutive points ``idx`` (1: neighbours, k: k - 1 beams missing
    between them), from the angle between their directions in units of the median one over
    the pairs of one scan (``same``); None when there is no such pair."""
    ang = np.arccos(np.clip(np.sum(u[idx[1:]] * u[idx[:-1]], axis=1), -1.0, 1.0))
    inc = float(np.median(ang[same])) if np.any(same) else 0.0
    if not inc > 0:
        return None
    return np.rint(ang / inc).astype(int)


def _butt(sweep, x6, pat, cfg, notes, rng):
    """A butt joint: a line of missing beams across one plate, or None."""
    p, u = sweep.points, sweep.directions
    idx = np.flatnonzero(pat.mask)
    if len(idx) < 2 * cfg.min_plane_points:
        return None
    si = sweep.scan_index[idx]
    same = si[1:] == si[:-1]
    steps = _beam_steps(u, idx, same)
    if steps is None:
        return None
    hole = same & (steps >= 2)
    if np.count_nonzero(hole) < cfg.min_crossings:
        return None
    e1, e2 = pat.e1, pat.e2
    origin = pat.normal * pat.offset
    # Every point moved along its ray onto the plate, in the plate's coordinates (the range
    # noise leaves the ray): the plate's own points, and all of them for what stands in front.
    q_ray = _plane_coords(_on_plane(sweep.origins, u, pat.normal, pat.offset), origin, e1, e2)
    q = q_ray[idx]
    mids = 0.5 * (q[1:] + q[:-1])
    # Dropouts and gross errors leave holes all over the plate (5 % of the beams: ten times the
    # gap's): the line with the most holes by a Hough vote (a RANSAC of 256 pairs missed the gap
    # in 1 of 20 sweeps, and settled 2.6° off it in another).
    cand = hole.copy()
    for _attempt in range(4):
        found = _gap_line(q, mids, cand, same, steps, cfg, rng)
        if found is None:
            return None
        c2d, d2d, z = found
        nrm2 = np.array([-d2d[1], d2d[0]])
        if z >= GAP_Z:
            break
        # Not a gap: its crossings have no more holes than the rest of the plate (a line
        # through dropouts). Its holes out, and look again.
        cand &= ~(np.abs((mids - c2d) @ nrm2) < cfg.line_tolerance)
    else:
        return None
    s = (q - c2d) @ nrm2
    # Something standing on the plate along the line (a web seen edge-on casts a shadow that
    # looks like a gap): points in front of the plate near the line.
    res = p @ pat.normal - pat.offset
    s_all = (q_ray - c2d) @ nrm2
    # (twice the band: 5 sigma, beyond any tail of the range noise; a web stands far higher)
    front = int(np.count_nonzero((res > 2.0 * cfg.band) & (np.abs(s_all) < 2.0 * cfg.extent_band)))
    if front >= cfg.min_crossings:
        raise SeamError(
            f"a line of missing beams across one plate, but {front} points stand in front of the "
            "plate along it: a surface seen edge-on (a web under grazing beams?), too few points "
            f"to fit (min_plane_points {cfg.min_plane_points}); turn the sensor toward the joint",
            "no_seam",
        )
    cross = same & (np.sign(s[1:]) != np.sign(s[:-1])) & (np.abs(s[1:] - s[:-1]) < 0.05)
    w = np.abs(s[1:] - s[:-1])[cross]
    missing = (steps[cross] - 1).clip(min=0)
    gap = float(np.mean(w * missing / (missing + 1)))
    if not np.any(missing > 0):
        return None
    mids_c = mids[cross]
    t_on = (mids_c - c2d) @ d2d
    pt, d = _lift(c2d, d2d, origin, e1, e2)
    if d @ _orient(d) < 0:
        t_on = -t_on
    d = _orient(d)
    lo, hi = float(t_on.min()), float(t_on.max())
    mid = pt + 0.5 * (lo + hi) * d
    ends = (pt + lo * d, pt + hi * d)
    # The two plates on either side.
    side = np.zeros(len(p))
    side[idx] = s
    ma = pat.mask & (side < -cfg.line_tolerance)
    mb = pat.mask & (side > cfg.line_tolerance)
    if min(np.count_nonzero(ma), np.count_nonzero(mb)) < cfg.min_plane_points:
        return None
    pats = [_refit(x6, ma, pat.normal, pat.offset), _refit(x6, mb, pat.normal, pat.offset)]
    cov = _edge_covariance(mids_c, c2d, d2d, e1, e2, pat)
    # A V-groove: the plates' edges bevelled down to a root gap. Its flanks lie within a few
    # mm behind the plates, inside their band, so the plates took them; the depth profile
    # across the line tells a groove from a square edge.
    q_all = _plane_coords(p, origin, e1, e2) - c2d
    across = q_all @ nrm2
    depth = -res
    near = (np.abs(across) < 0.03) & (depth > -cfg.band) & (depth < cfg.max_step)
    vee = _v_profile(across[near], depth[near], cfg)
    if vee is not None:
        w, slope, gain, sd_b = vee
        half = math.atan2(1.0, slope)
        if gain > cfg.change_stat and math.radians(5.0) < half < math.radians(60.0):
            if w > gap / 2.0 + 0.002:
                m3 = nrm2[0] * e1 + nrm2[1] * e2
                frame = (mid, m3 / np.linalg.norm(m3), -pat.normal)
                sel = near & np.isfinite(sweep.ranges)
                fit = _v_fit(
                    sweep.origins[sel],
                    u[sel],
                    sweep.ranges[sel],
                    frame,
                    (w, slope, 0.0),
                    gap,
                    cfg.sigma,
                )
                if fit is not None:
                    # The root gap from the beams through it (the plates' holes include the
                    # deeper parts of the flanks), then the V again with it.
                    (wv, bv, cv), _ = fit
                    root = _root_gap(
                        sweep,
                        mid + cv * frame[1],
                        frame[1],
                        frame[2],
                        d,
                        bv * max(wv - gap / 2.0, 0.0),
                        wv,
                    )
                    o_s, u_s, r_s = sweep.origins[sel], u[sel], sweep.ranges[sel]
                    fit = _v_fit(o_s, u_s, r_s, frame, fit[0], root, cfg.sigma, iterations=2)
                # Beams that pass the root without a return prove there is nothing behind it;
                # with every beam returned, the V must explain the ranges better than a backing
                # bar under a square gap.
                if fit is not None:
                    wins, backing = (
                        (True, None)
                        if root > ROOT_OPEN
                        else _v_beats_backing(o_s, u_s, r_s, frame, fit[0], root, gap, cfg)
                    )
                    if wins:
                        return _v_groove(
                            sweep, pats, pat, mid, d, ends, cov, root, fit, frame, cfg, notes
                        )
                    if backing is not None:
                        # Its points lie within the plates' band: the holes missed the gap.
                        gap = backing[0]
                        notes.append(
                            f"a backing {backing[1] * 1000:.0f} mm behind the gap (the gap from "
                            "the beams that reach it)"
                        )
    torch = _torch(mid, -pat.normal, d, cfg.travel_angle)
    frac = float(np.count_nonzero(missing > 0)) / len(missing)
    conf = _confidence(np.count_nonzero(missing > 0) - cfg.min_crossings, cfg.min_crossings / 2)
    labels = np.full(len(p), -1)
    labels[ma], labels[mb] = 0, 1
    notes.append(f"{np.count_nonzero(cross)} scans cross the gap, {frac:.0%} with missing beams")
    return SeamEstimate(
        "butt",
        conf,
        mid,
        d,
        ends,
        cov,
        math.nan,
        gap,
        math.nan,
        pats,
        labels,
        torch,
        {"butt": conf},
        notes,
    )


def _root_gap(sweep, centre, m, z, d, depth, w):
    """A V-groove's root gap from the beams that pass through it: in each scan, two
    consecutive points near the groove on either side of its centre with k beams missing
    between them bracket the gap; moved along their rays to the root's depth (the range noise
    leaves the ray), their distance across times k / (k + 1) is, over the scans, the gap (the
    butt joint's estimator, at the root)."""
    p, o, u = sweep.points, sweep.origins, sweep.directions
    rel = p - centre
    near = (np.abs(rel @ m) < w) & (np.abs(rel @ z - depth) < 0.05)
    idx = np.flatnonzero(near)
    if len(idx) < 4:
        return 0.0
    oz, uz = (o[idx] - centre) @ z, u[idx] @ z
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (depth - oz) / uz
    s_root = (o[idx] - centre) @ m + lam * (u[idx] @ m)
    si = sweep.scan_index[idx]
    same = (si[1:] == si[:-1]) & (idx[1:] - idx[:-1] == 1)
    cross = same & (np.sign(s_root[1:]) != np.sign(s_root[:-1]))
    if not np.any(cross):
        return 0.0
    steps = _beam_steps(u, idx, same)
    if steps is None:
        return 0.0
    k = np.maximum(steps - 1, 0)[cross]
    width = np.abs(s_root[1:] - s_root[:-1])[cross]
    return float(np.mean(width * k / (k + 1)))


def _v_groove(sweep, pats, pat, mid, d, ends, cov, gap, fit, frame, cfg, notes):
    """The seam of a V-groove (fit: (w, b, c) and its covariance, _v_fit): the root line,
    b (w - gap / 2) behind the plates' surface, c across from the gap's centre line; opening
    angle 2 atan(1 / b)."""
    (w, slope, c), tcov = fit
    p0, m, z = frame
    root_depth = slope * max(w - gap / 2.0, 0.0)
    shift = c * m + root_depth * z
    point = mid + shift
    ends = (ends[0] + shift, ends[1] + shift)
    # Depth and across-shift of the root from (w, b, c).
    jd = np.array([slope, w - gap / 2.0, 0.0])
    cov = cov.copy()
    cov[:3, :3] += float(jd @ tcov @ jd) * np.outer(z, z) + float(tcov[2, 2]) * np.outer(m, m)
    torch = _torch(point, z, d, cfg.travel_angle)
    opening = 2.0 * math.atan2(1.0, slope)
    notes.append(
        f"V-groove {math.degrees(opening):.1f}°, {2 * w * 1000:.1f} mm wide at the top, root "
        f"{root_depth * 1000:.1f} mm below the plates' surface"
    )
    labels = np.full(len(sweep.points), -1)
    labels[pats[0].mask], labels[pats[1].mask] = 0, 1
    return SeamEstimate(
        "v_groove",
        1.0,
        point,
        d,
        ends,
        cov,
        opening,
        gap,
        math.nan,
        pats,
        labels,
        torch,
        {"v_groove": 1.0, "butt": 0.0},
        notes,
    )


# -- entry point --------------------------------------------------------------------------------


def detect_seam(sweep: Sweep, config: SeamConfig = SeamConfig(), expected: str = "auto"):
    """The seam of the joint a sweep shows (see the module doc); SeamError with a reason when
    it shows none, more than one, or not the ``expected`` one."""
    t0 = time.perf_counter()
    cfg = config
    if expected not in EXPECTED:
        raise SeamError(
            f"expected joint must be one of {', '.join(EXPECTED)}, got {expected!r}", "degenerate"
        )
    if not isinstance(sweep, Sweep):
        raise SeamError("detect_seam needs a Sweep (the beams, not bare points)", "degenerate")
    n = len(sweep)
    if n < 2 * cfg.min_plane_points:
        raise SeamError(
            f"only {n} points in the sweep (two plates need 2 x min_plane_points "
            f"{cfg.min_plane_points}); is the joint in range?",
            "degenerate",
        )
    if not np.isfinite(sweep.points).all():
        raise SeamError("the sweep has non-finite points", "degenerate")
    notes: list = []
    rng = np.random.default_rng(cfg.seed)
    x6 = stack_beams(sweep.points, sweep.directions)
    found = _find_planes(sweep, cfg, notes)
    if not found:
        raise SeamError("no plane of min_plane_points points in the sweep", "degenerate")
    if len(found) >= 3:
        raise SeamError(
            "three planes where a joint has two ("
            + ", ".join(f"{int(np.count_nonzero(m))}" for _, _, m in found)
            + " points): the sweep shows more than one joint or a third surface; narrow the "
            "sweep or move the sensor",
            "no_seam",
        )
    est = None
    if len(found) == 2:
        (n1, _, _), (n2, _, _) = found
        ang = math.acos(min(1.0, abs(float(n1 @ n2))))
        if ang >= cfg.parallel_angle:
            est = _two_planes(sweep, x6, found, cfg, notes)
    if est is None:
        # One plane family: the largest plane, with what lies within max_step of it.
        n0, c0, m0 = found[0]
        pat = _refit(x6, m0, n0, c0, 1)  # which points lie near it: one step is enough
        family = np.abs(sweep.points @ pat.normal - pat.offset) < cfg.max_step + cfg.band
        if len(found) == 2:
            sep = abs(float(sweep.points[found[1][2]].mean(axis=0) @ pat.normal) - pat.offset)
            if sep > cfg.max_step + cfg.band:
                raise SeamError(
                    f"two parallel plates {sep * 1000:.0f} mm apart (max_step "
                    f"{cfg.max_step * 1000:.0f} mm): no joint between them",
                    "no_seam",
                )
        est = _lap(sweep, x6, pat.normal, pat.offset, family, cfg, notes, rng)
        if est is None:
            est = _butt(sweep, x6, pat, cfg, notes, rng)
        if est is None:
            scans = int(np.unique(sweep.scan_index).size)
            raise SeamError(
                f"one plate only ({pat.num_points} points in {scans} scans, no second plane, no "
                "step and no gap along the scans): no seam in the sweep"
                + (
                    "; a lap's step or a butt's gap needs many scans across it (a continuous "
                    "sweep gives about 100)"
                    if scans < 60
                    else ""
                ),
                "no_seam",
            )
    if est.confidence < cfg.min_confidence:
        raise SeamError(
            f"no joint type is clear: the best guess is a {est.joint} with confidence "
            f"{est.confidence:.2f} (min_confidence {cfg.min_confidence:g}): {est.message()}",
            "no_seam",
        )
    if not (est.direction_sd <= cfg.max_direction_sd and est.position_sd <= cfg.max_position_sd):
        raise SeamError(
            f"the {est.joint} seam is too uncertain to weld on: direction ± "
            f"{math.degrees(est.direction_sd):.2f}° (max "
            f"{math.degrees(cfg.max_direction_sd):g}°), "
            f"position ± {est.position_sd * 1000:.2f} mm (max {cfg.max_position_sd * 1000:g} mm): "
            f"{est.message()}",
            "no_seam",
        )
    if expected != "auto" and est.joint != expected:
        raise SeamError(
            f"asked for a {expected} joint, the sweep shows a {est.joint} "
            f"(confidence {est.confidence:.2f}): {est.message()}",
            "mismatch",
        )
    est.compute_time = time.perf_counter() - t0
    return est
