"""One detection pipeline (pure, no rclpy): a sweep assembled in any mode, fitted, judged and
turned into the result record. plane_detector (live) and ``hlrf_bag detect`` (offline) both call
it, so a replayed bag and the offline rebuild compute the same plane by construction; the seam
detector plugs in here too.

    sg = StopAndGo(cfg)              # stop_and_go: one scan per stop
    sg.add(scan, measured_angle)     # SweepError: this scan cannot be used (take the next)
    swept = sg.swept()
    swept = window_swept(scans, joints, [(t_from_ns, t_to_ns)], cfg)   # continuous, passive
    judged = judge(swept, "pca", cfg, dropped={"scans": (3, 120)})
    judged.sound, judged.report.text(), judged.est

Every way a sweep cannot give a plane is a :class:`PipelineError` whose ``code`` is DetectPlane's
``error`` (``degenerate``, ``peer_lost``, ``timeout``); an unsound fit is a judged result with
``sound`` false (the node refuses it, ``hlrf_bag detect`` reports it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hlrf_geometry.geometry import GeometryError, Sweep

from .continuous import (
    ContinuousSweepAssembler,
    ContinuousSweepError,
    SweepReport,
    estimate_latency,
    joint_stream_of,
    scans_in_window,
    stream_gap,
)
from .estimators import fit_plane
from .soundness import SoundnessReport, check_plane
from .sweep import SweepAssembler, SweepError


class PipelineError(Exception):
    """A sweep that cannot give a plane; ``code`` is DetectPlane's ``error`` for it."""

    def __init__(self, message: str, code: str):
        super().__init__(message)
        self.code = code


@dataclass
class Swept:
    """An assembled sweep, ready to fit, and what to report about it."""

    kind: str  # stop_and_go, continuous, passive
    sweep: Sweep
    scans: int
    beams_aimed: int
    wrist_angles: list
    start_ns: int  # the first scan's stamp
    end_ns: int  # the last beam of the last scan
    notes: list = field(default_factory=list)  # appended to a result's message
    latency: float = math.nan  # a round trip's estimate (s)
    latency_sd: float = math.nan
    used: list = field(default_factory=list)  # the ScanData used, in order
    report: SweepReport | None = None

    @property
    def stamp_ns(self) -> int:
        """The result's stamp: the last scan used."""
        return int(self.used[-1].stamp_ns) if self.used else int(self.end_ns)


def _scan_end_ns(sc) -> int:
    return int(sc.stamp_ns + round(sc.time_increment * (sc.ranges.size - 1) * 1e9))


class StopAndGo:
    """A stop-and-go sweep: at each stop one scan, placed at the wrist angle measured there."""

    def __init__(self, cfg):
        self._asm = SweepAssembler(mounting=cfg.mounting, scan_angle=cfg.scan_angle)
        self.angles: list = []
        self.used: list = []

    def add(self, scan, angle: float) -> int:
        """Adds ``scan`` (inputs.ScanData) at ``angle`` (rad); SweepError when its fan cannot
        be cut (the caller drops it as ``fan`` and takes the next scan). Returns its usable
        beams."""
        n = self._asm.add_scan(
            scan.ranges,
            scan.angle_min,
            scan.angle_increment,
            float(angle),
            scan.range_min,
            scan.range_max,
        )
        self.angles.append(float(angle))
        self.used.append(scan)
        return n

    def __len__(self) -> int:
        return len(self.angles)

    @property
    def beams_per_scan(self) -> int:
        return self._asm.beams_per_scan

    def swept(self) -> Swept:
        try:
            sweep = self._asm.sweep()
        except SweepError as e:
            raise PipelineError(f"degenerate sweep: {e}", "degenerate") from None
        return Swept(
            "stop_and_go",
            sweep,
            len(self.angles),
            len(self.angles) * self._asm.beams_per_scan,
            list(self.angles),
            int(self.used[0].stamp_ns),
            _scan_end_ns(self.used[-1]),
            used=list(self.used),
        )


def check_stream(stamps_ns, t_from_ns: int, t_to_ns: int, max_gap: float, what: str) -> None:
    """The joint stream may not stop for longer than ``max_gap`` over the window (by its own
    stamps, whether or not a beam fell in the gap): PipelineError ``peer_lost`` naming it."""
    gap, at = stream_gap(stamps_ns, t_from_ns, t_to_ns)
    if gap > max_gap:
        raise PipelineError(
            f"the /joint_states stream stopped mid-sweep ({what}): no joint state for "
            f"{gap:.3f} s from {(at - t_from_ns) / 1e9:.3f} s into the sweep (max_joint_gap "
            f"{max_gap:g} s)",
            "peer_lost",
        )


def _joint_stream(joints):
    if len(joints) < 2:
        raise PipelineError(f"only {len(joints)} usable /joint_states during the sweep", "timeout")
    try:
        return joint_stream_of(joints)
    except ContinuousSweepError as e:
        raise PipelineError(f"unusable /joint_states: {e}", "degenerate") from None


def _assemble(scans, stream, rel, cfg, latency: float):
    asm = ContinuousSweepAssembler(
        mounting=cfg.mounting,
        scan_angle=cfg.scan_angle,
        latency=latency,
        max_gap=cfg.max_joint_gap,
    )
    for sc in scans:
        try:
            asm.add_scan(
                sc.ranges,
                sc.angle_min,
                sc.angle_increment,
                rel(sc.stamp_ns),
                sc.time_increment,
                sc.range_min,
                sc.range_max,
            )
        except SweepError as e:
            raise PipelineError(f"unusable scan in the sweep: {e}", "degenerate") from None
    if not len(asm):
        raise PipelineError("no usable /scan during the motion", "timeout")
    sweep, report = asm.sweep(stream, latency=latency)
    return sweep, report, asm


def _check_gaps(report: SweepReport, what: str) -> None:
    if report.dropped.get("joint_gap", 0):
        raise PipelineError(
            f"the /joint_states stream stopped mid-sweep ({what}): "
            f"{report.dropped['joint_gap']} beams fell in a gap between joint states longer "
            f"than max_joint_gap; {report.summary()}",
            "peer_lost",
        )


def _scan_angles(asm, stream, latency: float) -> list:
    """The wrist angle at the middle beam of each scan (rad), for the result."""
    t = asm.beam_times()
    mid = t[:, t.shape[1] // 2] + latency
    ia = stream.angles_at(mid)
    return [float(a) for a in np.where(ia.valid, ia.angles, np.nan)]


def window_swept(
    scans,
    joints,
    windows,
    cfg,
    kind: str = "continuous",
    latency: float | None = None,
    round_trip_method: str | None = None,
) -> Swept:
    """A continuous or passive sweep: the scans (inputs.ScanData) that lie inside the motion's
    ``windows`` (``[(t_from_ns, t_to_ns), ...]``; two for a round trip, forth and back), each
    beam at the wrist angle of its own time from ``joints`` (inputs.JointSample, in order).
    ``round_trip_method``: estimate the scan-to-joint clock latency from the two passes with
    that estimator first, then assemble with it."""
    what = f"{kind} sweep"
    t0, t1 = windows[0][0], windows[-1][1]
    check_stream([j.stamp_ns for j in joints], t0, t1, cfg.max_joint_gap, what)
    stream, rel = _joint_stream(joints)
    lat = cfg.latency if latency is None else float(latency)
    passes = [scans_in_window(scans, a, b) for a, b in windows]
    est_lat, est_sd, note = math.nan, math.nan, ""
    if round_trip_method is not None and len(passes) == 2:
        _, rep_f, asm_f = _assemble(passes[0], stream, rel, cfg, lat)
        _, rep_b, asm_b = _assemble(passes[1], stream, rel, cfg, lat)
        _check_gaps(rep_f, "forward pass")
        _check_gaps(rep_b, "backward pass")
        try:
            e = estimate_latency(asm_f, asm_b, stream, method=round_trip_method)
            lat, est_lat, est_sd = e.latency, e.latency, e.sigma
            note = (
                f"latency between the scan and joint clocks {lat * 1000:.3f} ± "
                f"{est_sd * 1000:.3f} ms (forth and back)"
            )
        except ContinuousSweepError as e:
            note = f"latency not estimated: {e}"
    used = [sc for ps in passes for sc in ps]
    sweep, report, asm = _assemble(used, stream, rel, cfg, lat)
    _check_gaps(report, what)
    return Swept(
        kind,
        sweep,
        report.scans_given,
        report.beams_total,
        _scan_angles(asm, stream, lat),
        int(used[0].stamp_ns),
        _scan_end_ns(used[-1]),
        notes=[report.summary()] + ([note] if note else []),
        latency=est_lat,
        latency_sd=est_sd,
        used=used,
        report=report,
    )


@dataclass
class Judged:
    """A sweep fitted and judged: the estimate and its soundness report."""

    est: object  # estimators' PlaneEstimate
    report: SoundnessReport

    @property
    def sound(self) -> bool:
        return self.report.sound


def judge(swept: Swept, method: str, cfg, dropped: dict | None = None) -> Judged:
    """Fits ``swept`` with ``method`` and checks it against the configuration's soundness
    rules (``dropped``: ``{"scans": (dropped, received), ...}`` of the inputs). PipelineError
    ``degenerate`` when no plane can be fitted at all."""
    n, aimed = len(swept.sweep), swept.beams_aimed
    if n < cfg.min_points:
        raise PipelineError(
            f"degenerate sweep: only {n} usable points of {aimed} beams aimed into the fan "
            f"(min_points {cfg.min_points}); is the plate in range?",
            "degenerate",
        )
    try:
        est = fit_plane(swept.sweep, method=method)
    except GeometryError as e:
        raise PipelineError(f"degenerate sweep ({type(e).__name__}): {e}", "degenerate") from None
    report = check_plane(est, swept.sweep.scan_index, swept.scans, aimed, cfg.rules, dropped)
    return Judged(est, report)
