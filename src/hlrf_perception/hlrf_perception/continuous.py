"""The continuous sweep: the wrist turns without stopping and every beam is placed at the wrist
angle of its own time. Pure numpy, no rclpy.

Time model (REP 117 / sensor_msgs/LaserScan): ``header.stamp`` is the time of the first beam of
``ranges``; beam ``i`` is measured at ``stamp + i * time_increment``. ``hlrf_sim``'s sim_node
stamps the first of its 682 beams that way (``Simulation.beam_times``), and ``urg_node`` with
``calibrate_time`` stamps the first ray's acquisition time (sensor step-0 time through its clock
filter + ``first_ray_delay``); without it, its stamp is the filtered reception time, later than
the first ray by the read-out and transfer time (~17 ms, docs/driver_urg.md), which is exactly a
``latency`` here.

Clocks: the scan stamps and the joint-state stamps may disagree by a constant. ``latency`` (s)
is added to every beam time before the joint stream is interpolated, i.e. it is the offset that
takes the scan clock onto the joint-state clock: if the scans are stamped ``δs`` late and the
joint states ``δj`` late, ``latency = δj - δs`` places every beam right.

Interpolation of the joint stream (``JointStream.angles_at``): cubic Hermite on the sampled
positions and velocities (default), or linear. The sim's wrist moves on a trapezoid (piecewise
constant acceleration); cubic Hermite reproduces every quadratic exactly, so its error comes only
from the sample intervals in which the acceleration jumps by ``Δa``: at most
``0.0162 Δa h²`` (h the sample interval; the supremum of the Hermite error of
``Δa/2 (t - τ)₊²`` over t, τ in one interval). Linear interpolation errs by up to ``a h² / 8``
everywhere the wrist accelerates. At 50 Hz and 8 rad/s²: 5.2e-5 rad against 4.0e-4 rad
(measured by bench/bench_continuous_core.py); with the Dynamixel's velocity quantised to
0.229 rpm Hermite still errs by about 1e-4 rad. Without velocities (an empty
JointState.velocity) the stream falls back to linear.

Beams whose time lies before the first or after the last joint sample, or inside a gap between
two joint samples longer than ``max_gap``, are dropped and counted by reason
(:class:`SweepReport`), as are beams with no valid range.

Latency estimation (:func:`estimate_latency`): sweep a fixed plate forth and back. A residual
latency error ``e = L_true - L_used`` places each beam at ``ψ(t) - ω e`` instead of ``ψ(t)``,
i.e. turns that pass's cloud, and with it the fitted normal, by ``-ω e`` about z_w: the normal's
azimuth ``φ = atan2(n_y, n_x)`` becomes ``φ0 - ω e`` while θn does not change. Two passes with
angular velocities ``ω+`` and ``ω-`` (opposite signs) give ``φ+ - φ- = -(ω+ - ω-) e``, so

    e = -(φ+ - φ-) / (ω+ - ω-)        (= (φ- - φ+) / (2 ω) for ω± = ±ω)

and ``L_used + e`` is the estimate. Its standard deviation follows from the normals' covariances
``C±``: ``var φ = g^T C g`` with ``g = (-n_y, n_x, 0) / (n_x² + n_y²)``, and
``σ_L = sqrt(var φ+ + var φ-) / |ω+ - ω-|``. With acceleration ramps ω is not constant over a
pass; ω± is then the mean wrist velocity over the beams kept, and the estimate is refined by
re-assembling both passes at the new latency until the two azimuths agree (a fixed point that
does not depend on that approximation). At θn = 0 (the plate square to the wrist axis) the
azimuth is undefined and a turn about z_w leaves the plane unchanged: the latency cannot be
observed, and the estimator raises :class:`LatencyUnobservableError` instead of returning noise
(its σ grows as 1 / sin θn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hlrf_geometry.geometry import Mounting, Sweep, scans_to_sweep

from .sweep import SweepError, central_beams

# Why a beam was dropped (SweepReport.dropped keys), in the order they are decided.
BEFORE_JOINT_DATA = "before_joint_data"
AFTER_JOINT_DATA = "after_joint_data"
JOINT_GAP = "joint_gap"
INVALID_RANGE = "invalid_range"
DROP_REASONS = (BEFORE_JOINT_DATA, AFTER_JOINT_DATA, JOINT_GAP, INVALID_RANGE)
_OK, _BEFORE, _AFTER, _GAP = 0, 1, 2, 3

INTERPOLATIONS = ("hermite", "linear")
DEFAULT_MAX_GAP = 0.1  # s: five missed samples at 50 Hz

# sup over t, τ in [0, 1] of |e(t)| for the cubic Hermite interpolant of (t - τ)₊² / 2: the
# error bound is HERMITE_JUMP_CONSTANT * |Δa| * h² per acceleration jump Δa in an interval h.
HERMITE_JUMP_CONSTANT = 0.01616


class ContinuousSweepError(SweepError):
    """Input a continuous sweep cannot use (the base of the errors below)."""


class JointStreamError(ContinuousSweepError):
    """The joint-state stream is malformed: mismatched lengths, NaN/inf, stamps not strictly
    increasing, too few samples."""


class ScanTimingError(ContinuousSweepError):
    """A scan's stamp or time_increment cannot be used (not finite, negative increment)."""


class LatencyUnobservableError(ContinuousSweepError):
    """The two passes cannot show a latency: the plate normal is (nearly) the wrist axis, so its
    azimuth is undefined, or the passes do not turn the wrist in opposite directions."""


def _vector(name: str, values) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1:
        raise JointStreamError(f"joint {name} must be a 1-D array, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise JointStreamError(
            f"joint {name} contain {bad.size} non-finite value(s) (NaN or inf), "
            f"first at sample {int(bad[0])}: {float(a[bad[0]])!r}"
        )
    return a


@dataclass(frozen=True)
class InterpolatedAngles:
    """Wrist angles and velocities at given times. ``reason`` is 0 where the angle is valid and
    1 / 2 / 3 where the time is before / after the joint data or in a gap (angle and velocity
    are NaN there)."""

    angles: np.ndarray
    velocities: np.ndarray
    reason: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return self.reason == _OK


@dataclass(frozen=True)
class JointStream:
    """A wrist joint's samples: ``stamps`` (s, strictly increasing), ``positions`` (rad) and,
    optionally, ``velocities`` (rad/s; None or empty: interpolate linearly).

    Raises JointStreamError (naming the problem) for arrays of different lengths, fewer than two
    samples, NaN/inf, or stamps that do not strictly increase (sort and de-duplicate first).
    """

    stamps: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None

    def __post_init__(self):
        t = _vector("stamps", self.stamps)
        p = _vector("positions", self.positions)
        v = None
        if self.velocities is not None and np.size(self.velocities) > 0:
            v = _vector("velocities", self.velocities)
        if p.shape != t.shape or (v is not None and v.shape != t.shape):
            raise JointStreamError(
                f"joint stamps ({t.size}), positions ({p.size})"
                + ("" if v is None else f" and velocities ({v.size})")
                + " must have the same length"
            )
        if t.size < 2:
            raise JointStreamError(f"a joint stream needs at least 2 samples, got {t.size}")
        back = np.flatnonzero(np.diff(t) <= 0.0)
        if back.size:
            i = int(back[0]) + 1
            raise JointStreamError(
                f"joint stamps must strictly increase: sample {i} at {float(t[i])!r} s follows "
                f"{float(t[i - 1])!r} s ({back.size} such step(s)); sort and de-duplicate them"
            )
        object.__setattr__(self, "stamps", t)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "velocities", v)

    @classmethod
    def from_samples(cls, stamps, positions, velocities=None) -> "JointStream":
        """A stream from samples in any order (e.g. joint states whose stamps jitter): sorted
        by stamp (stable), samples with a stamp equal to the previous one dropped (the first
        kept). Lengths and finiteness are checked as in the constructor."""
        t = _vector("stamps", stamps)
        p = _vector("positions", positions)
        v = None if velocities is None or np.size(velocities) == 0 else velocities
        v = None if v is None else _vector("velocities", v)
        if p.shape != t.shape or (v is not None and v.shape != t.shape):
            return cls(t, p, v)  # raises the length error
        order = np.argsort(t, kind="stable")
        t = t[order]
        keep = np.concatenate([[True], np.diff(t) > 0.0])
        return cls(t[keep], p[order][keep], None if v is None else v[order][keep])

    def __len__(self) -> int:
        return int(self.stamps.size)

    @property
    def has_velocities(self) -> bool:
        return self.velocities is not None

    @property
    def start(self) -> float:
        return float(self.stamps[0])

    @property
    def end(self) -> float:
        return float(self.stamps[-1])

    def between(self, t0: float, t1: float) -> "JointStream":
        """The samples with ``t0 <= stamp <= t1``, plus one on either side if there is one (so
        times in [t0, t1] stay interpolable)."""
        i0 = max(int(np.searchsorted(self.stamps, t0, side="left")) - 1, 0)
        i1 = min(int(np.searchsorted(self.stamps, t1, side="right")) + 1, len(self))
        v = None if self.velocities is None else self.velocities[i0:i1]
        return JointStream(self.stamps[i0:i1], self.positions[i0:i1], v)

    def crossing_time(self, angle: float, after: float = -math.inf) -> float:
        """The first time at or after ``after`` at which the sampled positions reach ``angle``
        (linear between the two samples around it; a sample exactly at it gives its stamp), or
        NaN if they never do: for a passive sweep given by angles."""
        if not math.isfinite(angle):
            raise ContinuousSweepError(f"angle must be finite, got {angle!r}")
        t, p = self.stamps, self.positions
        d = p - angle
        i0 = int(np.searchsorted(t, after, side="left")) if math.isfinite(after) else 0
        if i0 > 0 and t[i0 - 1] < after:
            i0 -= 1  # the interval that contains `after`
        hit = np.flatnonzero((d[i0:-1] == 0.0) | (np.sign(d[i0:-1]) != np.sign(d[i0 + 1 :])))
        for k in hit + i0:
            if d[k] == 0.0:
                tc = float(t[k])
            else:
                tc = float(t[k] + (t[k + 1] - t[k]) * d[k] / (d[k] - d[k + 1]))
            if tc >= after:
                return tc
        if d[-1] == 0.0 and t[-1] >= after:
            return float(t[-1])
        return math.nan

    def angles_at(
        self, times, interpolation: str = "hermite", max_gap: float = DEFAULT_MAX_GAP
    ) -> InterpolatedAngles:
        """The wrist angle and velocity at each of ``times`` (any shape), vectorised.

        ``interpolation``: ``hermite`` (cubic Hermite on positions and velocities; linear when
        the stream has no velocities) or ``linear``. A time equal to a sample's stamp gives that
        sample's position exactly; so does any time between two samples of a wrist at rest.
        Times before the first / after the last sample, or between two samples more than
        ``max_gap`` s apart, are invalid (see InterpolatedAngles.reason).
        """
        if interpolation not in INTERPOLATIONS:
            raise ContinuousSweepError(
                f"unknown interpolation {interpolation!r}; choose one of {INTERPOLATIONS}"
            )
        if not (math.isfinite(max_gap) and max_gap > 0.0):
            raise ContinuousSweepError(f"max_gap must be > 0 s, got {max_gap!r}")
        t = np.asarray(times, dtype=float)
        if not np.isfinite(t).all():
            raise ScanTimingError("beam times contain NaN or inf")
        ts, ps = self.stamps, self.positions
        n = ts.size
        j = np.searchsorted(ts, t, side="right") - 1  # ts[j] <= t < ts[j + 1]
        before = j < 0
        after = (j >= n - 1) & (t > ts[-1])
        j = np.clip(j, 0, n - 2)  # t == ts[-1]: the last interval at s = 1
        t0, t1 = ts[j], ts[j + 1]
        h = t1 - t0
        gap = ~before & ~after & (h > max_gap)
        s = (t - t0) / h
        p0, dp = ps[j], ps[j + 1] - ps[j]
        if interpolation == "linear" or self.velocities is None:
            pos = p0 + dp * s
            vel = dp / h
        else:
            v0, v1 = self.velocities[j], self.velocities[j + 1]
            s2 = s * s
            # p0 + Δp h01(s) + h (v0 h10(s) + v1 h11(s)): exact p0 when Δp = v0 = v1 = 0.
            pos = (
                p0
                + dp * (s2 * (3.0 - 2.0 * s))
                + h * (v0 * (s * (1.0 - s) ** 2) + v1 * (s2 * (s - 1.0)))
            )
            vel = (
                (dp / h) * (6.0 * s * (1.0 - s))
                + v0 * (1.0 - 4.0 * s + 3.0 * s2)
                + v1 * (3.0 * s2 - 2.0 * s)
            )
        reason = np.where(before, _BEFORE, np.where(after, _AFTER, np.where(gap, _GAP, _OK)))
        ok = reason == _OK
        return InterpolatedAngles(
            angles=np.where(ok, pos, np.nan),
            velocities=np.where(ok, vel, np.nan),
            reason=reason.astype(np.int8),
        )


def beam_times(stamp, time_increment, index) -> np.ndarray:
    """Time of each beam: ``stamp + index * time_increment`` (the stamp is the first beam's
    time). ``stamp`` and ``time_increment`` scalars or (m,) per scan, ``index`` (k,) beam
    indices into ``ranges``; returns (k,) or (m, k)."""
    st = np.asarray(stamp, dtype=float)
    ti = np.asarray(time_increment, dtype=float)
    idx = np.asarray(index, dtype=float)
    if not (np.isfinite(st).all() and np.isfinite(ti).all()):
        raise ScanTimingError("scan stamp and time_increment must be finite")
    if np.any(ti < 0.0):
        raise ScanTimingError(
            f"time_increment must be >= 0 s (the stamp is the first beam's time), got {ti!r}"
        )
    if st.ndim == 0 and ti.ndim == 0:
        return float(st) + idx * float(ti)
    return st.reshape(-1, 1) + idx[None, :] * np.broadcast_to(ti, st.shape).reshape(-1, 1)


@dataclass(frozen=True)
class SweepReport:
    """What a continuous sweep used and dropped.

    ``scans_given``: scans added; ``scans_used``: scans that kept at least one beam;
    ``beams_total``: cropped beams of all scans (k per scan); ``beams_kept``: points in the
    Sweep; ``dropped``: beams dropped per reason (every key of DROP_REASONS, 0 if none; a beam
    counts once, under the first reason in that order); ``latency`` (s) and ``interpolation``
    used; ``time_span`` (first, last) kept beam time on the joint clock (s); ``wrist_span``
    (min, max) wrist angle of the kept beams (rad); ``mean_velocity`` the mean wrist velocity
    over the kept beams (rad/s, signed).
    """

    scans_given: int
    scans_used: int
    beams_total: int
    beams_kept: int
    dropped: dict
    latency: float
    interpolation: str
    time_span: tuple
    wrist_span: tuple
    mean_velocity: float

    @property
    def beams_dropped(self) -> int:
        return int(sum(self.dropped.values()))

    def summary(self) -> str:
        """One line for a log or an action result message."""
        drops = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in self.dropped.items() if v)
        return (
            f"{self.scans_used}/{self.scans_given} scans, {self.beams_kept}/{self.beams_total} "
            f"beams kept" + (f" (dropped: {drops})" if drops else "")
        )


@dataclass
class ContinuousSweepAssembler:
    """Collects LaserScans taken while the wrist moves (or not) and, given the joint stream,
    places every beam at the wrist angle of its own time: one Sweep in {W}.

    ``add_scan`` crops each scan to the ``scan_angle`` beams nearest the LRF axis, as
    SweepAssembler does; ``sweep(joints)`` interpolates the wrist angle of every beam and
    returns ``(Sweep, SweepReport)``. A scan taken with the wrist at rest (every beam at one
    angle) gives exactly the numbers SweepAssembler gives for that angle: stop-and-go is the
    special case.
    """

    mounting: Mounting = field(default_factory=Mounting)
    scan_angle: float = math.radians(40.0)
    range_min: float = 0.0
    range_max: float = math.inf
    latency: float = 0.0
    interpolation: str = "hermite"
    max_gap: float = DEFAULT_MAX_GAP
    _ranges: list = field(default_factory=list, init=False, repr=False)
    _angles: list = field(default_factory=list, init=False, repr=False)
    _times: list = field(default_factory=list, init=False, repr=False)

    def __post_init__(self):
        if self.interpolation not in INTERPOLATIONS:
            raise ContinuousSweepError(
                f"unknown interpolation {self.interpolation!r}; choose one of {INTERPOLATIONS}"
            )
        if not math.isfinite(self.latency):
            raise ContinuousSweepError(f"latency must be finite, got {self.latency!r}")
        if not (math.isfinite(self.max_gap) and self.max_gap > 0.0):
            raise ContinuousSweepError(f"max_gap must be > 0 s, got {self.max_gap!r}")

    def add_scan(
        self,
        ranges,
        angle_min: float,
        angle_increment: float,
        stamp: float,
        time_increment: float,
        range_min: float | None = None,
        range_max: float | None = None,
    ) -> int:
        """Crops one LaserScan (REP 117 fields; ``stamp`` in s on the scan clock, the first
        beam's time) and stores it. Returns its number of valid (finite, in-range) beams."""
        r = np.asarray(ranges, dtype=float)
        if r.ndim != 1 or r.size == 0:
            raise SweepError(f"a scan must be a non-empty 1-D range array, got shape {r.shape}")
        if not (math.isfinite(stamp) and math.isfinite(time_increment)):
            raise ScanTimingError(
                f"scan stamp ({stamp!r}) and time_increment ({time_increment!r}) must be finite"
            )
        idx = central_beams(r.size, angle_min, angle_increment, self.scan_angle)
        if self._angles and len(idx) != len(self._angles[0]):
            raise SweepError(
                f"scan keeps {len(idx)} beams, earlier scans kept {len(self._angles[0])}"
            )
        times = beam_times(stamp, time_increment, idx)
        lo = self.range_min if range_min is None else max(self.range_min, range_min)
        hi = self.range_max if range_max is None else min(self.range_max, range_max)
        rk = r[idx]
        with np.errstate(invalid="ignore"):
            rk = np.where((rk >= lo) & (rk <= hi), rk, np.nan)
        self._ranges.append(rk)
        self._angles.append(angle_min + angle_increment * idx)
        self._times.append(times)
        return int(np.count_nonzero(np.isfinite(rk)))

    def __len__(self) -> int:
        return len(self._ranges)

    def clear(self) -> None:
        self._ranges.clear()
        self._angles.clear()
        self._times.clear()

    def beam_times(self) -> np.ndarray:
        """(m, k) beam times of the scans so far, on the scan clock (without the latency)."""
        if not self._times:
            raise SweepError("no scans collected")
        return np.vstack(self._times)

    def sweep(
        self,
        joints: JointStream,
        latency: float | None = None,
        interpolation: str | None = None,
        max_gap: float | None = None,
    ) -> tuple[Sweep, SweepReport]:
        """All scans so far as one Sweep in {W}, each beam at the wrist angle of its own time
        (``beam time + latency`` on the joint clock), and the report. The arguments override the
        assembler's own for this call."""
        if not self._ranges:
            raise SweepError("no scans collected")
        if not isinstance(joints, JointStream):
            raise JointStreamError(f"joints must be a JointStream, got {type(joints).__name__}")
        lat = self.latency if latency is None else float(latency)
        if not math.isfinite(lat):
            raise ContinuousSweepError(f"latency must be finite, got {lat!r}")
        interp = self.interpolation if interpolation is None else interpolation
        gap = self.max_gap if max_gap is None else max_gap
        r = np.vstack(self._ranges)
        a = np.vstack(self._angles)
        t = np.vstack(self._times) + lat
        ia = joints.angles_at(t, interp, gap)
        ok = ia.valid
        finite = np.isfinite(r)
        keep = ok & finite
        # Dropped beams: no range; their angle only needs to be finite, and the row's own
        # value keeps a scan at rest a constant row (the stop-and-go path of scans_to_sweep).
        first_ok = np.argmax(ok, axis=1)
        fill = np.where(ok.any(axis=1), ia.angles[np.arange(r.shape[0]), first_ok], 0.0)
        psi = np.where(ok, ia.angles, fill[:, None])
        sweep = scans_to_sweep(np.where(keep, r, np.nan), a, psi, self.mounting)
        dropped = {
            BEFORE_JOINT_DATA: int(np.count_nonzero(ia.reason == _BEFORE)),
            AFTER_JOINT_DATA: int(np.count_nonzero(ia.reason == _AFTER)),
            JOINT_GAP: int(np.count_nonzero(ia.reason == _GAP)),
            INVALID_RANGE: int(np.count_nonzero(ok & ~finite)),
        }
        n_keep = int(np.count_nonzero(keep))
        if n_keep:
            tk, pk, vk = t[keep], ia.angles[keep], ia.velocities[keep]
            time_span = (float(tk.min()), float(tk.max()))
            wrist_span = (float(pk.min()), float(pk.max()))
            mean_v = float(vk.mean())
        else:
            time_span = wrist_span = (math.nan, math.nan)
            mean_v = math.nan
        report = SweepReport(
            scans_given=int(r.shape[0]),
            scans_used=int(np.count_nonzero(keep.any(axis=1))),
            beams_total=int(r.size),
            beams_kept=n_keep,
            dropped=dropped,
            latency=lat,
            interpolation=interp if joints.has_velocities else "linear",
            time_span=time_span,
            wrist_span=wrist_span,
            mean_velocity=mean_v,
        )
        return sweep, report


def time_origin_ns(samples) -> int:
    """The origin (ns) that joint and beam times are taken relative to: the first sample's
    stamp. It comes from the data, never from a clock: in float64 seconds a time t carries
    ulp(t) of rounding, so an origin far from the data (a node clock still at 0 with
    use_sim_time, i.e. t ~ 1.8e9 s, ulp 2.4e-7 s) moves every beam's wrist angle by up to
    velocity x 2.4e-7 s. plane_detector and ``hlrf_bag detect`` both use it, so a replay and
    the offline rebuild compute the same numbers."""
    if not len(samples):
        raise ContinuousSweepError("no joint samples to take a time origin from")
    return int(samples[0].stamp_ns)


def seconds_since(origin_ns: int):
    """``ns -> (ns - origin_ns) * 1e-9`` in float64 (the difference taken in exact integers)."""
    return lambda ns: (int(ns) - origin_ns) * 1e-9


def joint_stream_of(samples):
    """(JointStream, rel) from joint samples (objects with ``stamp_ns``, ``position``,
    ``velocity``), their times in seconds since :func:`time_origin_ns`; ``rel`` turns any
    stamp (ns) into the same seconds (a scan's, for its beams). Raises ContinuousSweepError as
    JointStream.from_samples does."""
    rel = seconds_since(time_origin_ns(samples))
    stream = JointStream.from_samples(
        [rel(j.stamp_ns) for j in samples],
        [j.position for j in samples],
        [j.velocity for j in samples],
    )
    return stream, rel


def passive_window(samples, lo: float, hi: float, tol: float):
    """The window of a passive sweep over ``lo..hi`` (rad) in the joint samples seen so far:
    ``(t_from_ns, t_to_ns)``, where the wrist leaves one end (crosses ``tol`` inside it) and,
    after that, reaches the other end (within ``tol`` of it), either way round (``lo``→``hi``
    is tried first); None while the samples do not show such a motion (or cannot be a stream).

    ``samples``: objects with ``stamp_ns``, ``position``, ``velocity`` (inputs.JointSample), in
    the order they arrived. Times are seconds since :func:`time_origin_ns` while crossing, as
    plane_detector computes them. plane_detector's passive mode and ``hlrf_bag detect`` both
    call this, so a replayed bag and the offline rebuild select the same window."""
    if len(samples) < 2:
        return None
    pos = [j.position for j in samples]
    if min(pos) > lo + tol or max(pos) < hi - tol:
        return None
    try:
        stream, _ = joint_stream_of(samples)
    except ContinuousSweepError:
        return None
    t_ref_ns = time_origin_ns(samples)
    # Leaving one end (within tol of it) and then reaching the other.
    for a, b in ((lo, hi), (hi, lo)):
        toward = 1.0 if b > a else -1.0
        ta = stream.crossing_time(a + toward * tol)
        if math.isnan(ta):
            continue
        tb = stream.crossing_time(b - toward * tol, after=ta)
        if not math.isnan(tb):
            return t_ref_ns + int(round(ta * 1e9)), t_ref_ns + int(round(tb * 1e9))
    return None


def stream_gap(stamps_ns, t_from_ns: int, t_to_ns: int) -> tuple[float, int]:
    """The longest interval without a sample over ``[t_from_ns, t_to_ns]`` (s), and where it
    began (ns): the gaps between consecutive stamps (sorted) that overlap the window, and the
    window's own edges to the first and last sample. A joint stream that stopped for longer
    than max_joint_gap fails a sweep whether or not a beam fell inside the gap (a detector that
    was itself held up lost the samples from its queue: the gap shows in the stamps)."""
    t = np.sort(np.asarray(list(stamps_ns), dtype=np.int64))
    if t.size == 0:
        return (t_to_ns - t_from_ns) * 1e-9, int(t_from_ns)
    edges = np.concatenate(([t_from_ns], t[(t > t_from_ns) & (t < t_to_ns)], [t_to_ns]))
    # the samples just outside the window bound its edge intervals
    before = t[t <= t_from_ns]
    after = t[t >= t_to_ns]
    if before.size:
        edges[0] = before[-1]
    if after.size:
        edges[-1] = after[0]
    d = np.diff(edges)
    i = int(np.argmax(d))
    return float(d[i]) * 1e-9, int(edges[i])


def scans_in_window(scans, t_from_ns: int, t_to_ns: int) -> list:
    """The scans (inputs.ScanData) whose first beam is at or after ``t_from_ns`` and whose last
    beam is at or before ``t_to_ns``, in their order (plane_detector's continuous and passive
    modes, and hlrf_bag detect)."""
    out = []
    for sc in scans:
        last = sc.stamp_ns + int(round(sc.time_increment * (sc.ranges.size - 1) * 1e9))
        if sc.stamp_ns >= t_from_ns and last <= t_to_ns:
            out.append(sc)
    return out


def assemble_continuous(
    scans,
    joints: JointStream,
    mounting: Mounting = Mounting(),
    scan_angle: float = math.radians(40.0),
    latency: float = 0.0,
    interpolation: str = "hermite",
    max_gap: float = DEFAULT_MAX_GAP,
) -> tuple[Sweep, SweepReport]:
    """One call: ``scans`` is an iterable of mappings (or objects) with the LaserScan fields
    ``ranges, angle_min, angle_increment, stamp, time_increment`` and optionally
    ``range_min, range_max``; see ContinuousSweepAssembler."""
    asm = ContinuousSweepAssembler(
        mounting=mounting,
        scan_angle=scan_angle,
        latency=latency,
        interpolation=interpolation,
        max_gap=max_gap,
    )
    for s in scans:
        get = s.get if isinstance(s, dict) else (lambda k, d=None, s=s: getattr(s, k, d))
        asm.add_scan(
            get("ranges"),
            get("angle_min"),
            get("angle_increment"),
            get("stamp"),
            get("time_increment"),
            get("range_min"),
            get("range_max"),
        )
    return asm.sweep(joints)


# ---------------------------------------------------------------------------------------------
# Latency between the scan and joint clocks, from a sweep forth and back.


def normal_azimuth(normal, covariance=None) -> tuple[float, float]:
    """Azimuth ``atan2(n_y, n_x)`` of a normal about z_w (rad) and its standard deviation from
    the normal's 3x3 covariance (NaN without one; inf when the normal is the z axis)."""
    n = np.asarray(normal, dtype=float)
    rho2 = float(n[0] * n[0] + n[1] * n[1])
    phi = math.atan2(n[1], n[0])
    if covariance is None:
        return phi, math.nan
    if not rho2 > 0.0:
        return phi, math.inf
    g = np.array([-n[1], n[0], 0.0]) / rho2
    var = float(g @ np.asarray(covariance, dtype=float) @ g)
    return phi, math.sqrt(max(var, 0.0))


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class LatencyEstimate:
    """The latency (s) that, given to the assembler, makes the forth and back passes agree;
    ``sigma`` its standard deviation (s) from the normals' covariances. ``correction`` is
    ``latency`` minus the latency the passes were first assembled with. ``azimuths`` (forth,
    back) and ``plane_angles`` (forth, back) are those of the final fits (rad),
    ``initial_azimuth_difference`` the forth minus back azimuth at the starting latency,
    ``angular_velocities`` (forth, back) the mean wrist velocities over the kept beams (rad/s),
    ``iterations`` the re-assemblies used, ``forth``/``back`` the final PlaneEstimates and
    ``reports`` their SweepReports."""

    latency: float
    sigma: float
    correction: float
    azimuths: tuple
    plane_angles: tuple
    initial_azimuth_difference: float
    angular_velocities: tuple
    iterations: int
    converged: bool
    forth: object = field(repr=False)
    back: object = field(repr=False)
    reports: tuple = field(repr=False)


def estimate_latency(
    forth: ContinuousSweepAssembler,
    back: ContinuousSweepAssembler,
    joints: JointStream,
    latency: float | None = None,
    method: str = "pca",
    max_iterations: int = 5,
    tolerance: float = 1e-7,
    min_tilt: float = math.radians(1.0),
    min_tilt_snr: float = 5.0,
    **fit_options,
) -> LatencyEstimate:
    """Estimates the scan-to-joint clock latency from two passes over one fixed plate with
    opposite wrist velocities (see the module doc for the model and the sign).

    ``forth`` and ``back`` hold each pass's scans; ``joints`` covers both. ``latency`` is the
    starting value (default: ``forth.latency``). Each pass is fitted with ``method``
    (estimators.fit_plane, ``fit_options``). Raises LatencyUnobservableError when either fit's
    θn is below ``min_tilt`` or below ``min_tilt_snr`` times its normal's standard deviation
    (the azimuth is undefined: at θn = 0 no latency can be seen), or when the passes do not
    turn the wrist in opposite directions.
    """
    from .estimators import fit_plane  # estimators import scipy; keep this module light

    lat0 = forth.latency if latency is None else float(latency)
    if not math.isfinite(lat0):
        raise ContinuousSweepError(f"latency must be finite, got {lat0!r}")

    def fit(lat):
        out = []
        for name, asm in (("forth", forth), ("back", back)):
            sw, rep = asm.sweep(joints, latency=lat)
            if not rep.beams_kept:
                raise ContinuousSweepError(f"the {name} pass kept no beams: {rep.summary()}")
            out.append((fit_plane(sw, method, **fit_options), rep))
        return out

    lat = lat0
    (ef, rf), (eb, rb) = fit(lat)
    wf, wb = rf.mean_velocity, rb.mean_velocity
    if not (wf * wb < 0.0):
        raise LatencyUnobservableError(
            f"the passes must turn the wrist in opposite directions; their mean velocities are "
            f"{wf:.4g} and {wb:.4g} rad/s"
        )
    for name, est in (("forth", ef), ("back", eb)):
        sn = math.sqrt(max(float(np.trace(est.normal_covariance)), 0.0))
        need = max(min_tilt, min_tilt_snr * sn)
        if not est.plane_angle >= need:
            raise LatencyUnobservableError(
                f"the {name} pass's plane is θn = {math.degrees(est.plane_angle):.4f} deg from "
                f"the wrist axis (need >= {math.degrees(need):.4f} deg): its azimuth is "
                "undefined and a turn about z_w does not change it, so no latency can be "
                "estimated; tilt the plate"
            )
    d0 = None
    converged = False
    it = 0
    while it < max_iterations:
        it += 1
        pf, _ = normal_azimuth(ef.normal)
        pb, _ = normal_azimuth(eb.normal)
        d = _wrap(pf - pb)
        if d0 is None:
            d0 = d
        e = -d / (wf - wb)
        lat += e
        (ef, rf), (eb, rb) = fit(lat)
        wf, wb = rf.mean_velocity, rb.mean_velocity
        if abs(e) <= tolerance:
            converged = True
            break
    pf, sf = normal_azimuth(ef.normal, ef.normal_covariance)
    pb, sb = normal_azimuth(eb.normal, eb.normal_covariance)
    sigma = math.sqrt(sf * sf + sb * sb) / abs(wf - wb)
    return LatencyEstimate(
        latency=lat,
        sigma=sigma,
        correction=lat - lat0,
        azimuths=(pf, pb),
        plane_angles=(float(ef.plane_angle), float(eb.plane_angle)),
        initial_azimuth_difference=float(d0),
        angular_velocities=(wf, wb),
        iterations=it,
        converged=converged,
        forth=ef,
        back=eb,
        reports=(rf, rb),
    )
