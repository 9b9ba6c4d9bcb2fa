"""``hlrf_bag detect``: the sweeps of a bag, rebuilt offline with plane_detector's core and fitted
with each method asked for. Pure Python + numpy, no rclpy.

The messages pass the detector's own checks (hlrf_perception.inputs: check_scan, check_joint;
"now" is each message's receive time), the sweeps are found as sweeps.py describes, and each is
assembled with the detector's assemblers (hlrf_perception.sweep.SweepAssembler for stop-and-go,
hlrf_perception.continuous.ContinuousSweepAssembler and JointStream for continuous and passive
sweeps), fitted with hlrf_perception.estimators.fit_plane and judged with
hlrf_perception.soundness.check_plane, with the detector's parameters (:class:`DetectConfig`;
its defaults are plane_detector's, ``--params FILE`` reads a ROS parameter file's
``plane_detector`` section). The truth is the last /sim/plane received before the sweep began.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from hlrf_perception.continuous import ContinuousSweepAssembler, joint_stream_of
from hlrf_perception.estimators import METHODS, fit_plane
from hlrf_perception.geometry import GeometryError, Mounting, angle_between_normals
from hlrf_perception.inputs import (
    NS,
    JointLimits,
    JointStreamCheck,
    StampWindow,
    StreamCheck,
    check_joint,
    check_scan,
    scan_data,
    stamp_ns,
)
from hlrf_perception.soundness import SoundnessRules, check_plane
from hlrf_perception.sweep import SweepAssembler, SweepError

from .bag import Bag
from .errors import BagError
from .sweeps import JointRec, ScanRec, find_chains, find_rests, passive_selection
from .sweeps import stop_and_go_picks as _picks

MODES = ("auto", "stop_and_go", "passive")
GOAL_SUCCEEDED = 4  # action_msgs/msg/GoalStatus.STATUS_SUCCEEDED


class NoJointStates(BagError):
    """The bag has no usable joint states, so no sweep can be found."""


@dataclass(frozen=True)
class DetectConfig:
    """plane_detector's parameters that shape a sweep (same names and defaults; a test checks
    them against the node's table) and detect's own options."""

    scan_angle: float = math.radians(40.0)
    mounting_translation: tuple = (0.0, 0.115, 0.0)
    mounting_rpy: tuple = (-math.pi / 2, -math.pi / 2, 0.0)
    joint_name: str = "wrist_joint"
    laser_frame: str = "laser"
    settle_tolerance: float = math.radians(0.2)
    settle_velocity: float = 0.01
    settle_time: float = 0.0
    stamp_max_age: float = 2.0
    stamp_max_future: float = StampWindow.max_future
    joint_max_velocity: float = JointLimits.max_velocity
    joint_max_acceleration: float = JointLimits.max_acceleration
    joint_velocity_tolerance: float = JointLimits.velocity_tolerance
    joint_position_noise: float = JointLimits.position_noise
    latency: float = 0.0
    max_joint_gap: float = 0.25
    min_points: int = 30
    max_rms: float = SoundnessRules.max_rms
    min_scans: int = SoundnessRules.min_scans
    min_scan_points: int = SoundnessRules.min_scan_points
    min_valid_fraction: float = SoundnessRules.min_valid_fraction
    min_eigen_ratio: float = SoundnessRules.min_eigen_ratio
    min_inlier_fraction: float = SoundnessRules.min_inlier_fraction
    min_rms: float = SoundnessRules.min_rms
    max_dropped_fraction: float = SoundnessRules.max_dropped_fraction
    # detect's own
    scan_topic: str = "/scan"
    joint_topic: str = "/joint_states"
    truth_topic: str = "/sim/plane"
    move_status_topic: str = "/move_wrist/_action/status"
    max_stop: float = 5.0  # s: a rest longer than this ends a chain
    min_span: float = math.radians(5.0)  # rad: shorter chains are not sweeps

    DETECTOR_PARAMS = (
        "scan_angle",
        "mounting_translation",
        "mounting_rpy",
        "joint_name",
        "laser_frame",
        "settle_tolerance",
        "settle_velocity",
        "settle_time",
        "stamp_max_age",
        "stamp_max_future",
        "joint_max_velocity",
        "joint_max_acceleration",
        "joint_velocity_tolerance",
        "joint_position_noise",
        "latency",
        "max_joint_gap",
        "min_points",
        "max_rms",
        "min_scans",
        "min_scan_points",
        "min_valid_fraction",
        "min_eigen_ratio",
        "min_inlier_fraction",
        "min_rms",
        "max_dropped_fraction",
    )

    def mounting(self) -> Mounting:
        r, p, y = (float(v) for v in self.mounting_rpy)
        return Mounting(tuple(float(v) for v in self.mounting_translation), r, p, y)

    def rules(self) -> SoundnessRules:
        return SoundnessRules.of(self)

    def window(self) -> StampWindow:
        return StampWindow(self.stamp_max_age, self.stamp_max_future)

    def joint_limits(self) -> JointLimits:
        return JointLimits(
            self.joint_max_velocity,
            self.joint_max_acceleration,
            self.joint_velocity_tolerance,
            self.joint_position_noise,
        )

    def with_params_file(self, path) -> "DetectConfig":
        """The ``plane_detector: ros__parameters:`` values of a ROS 2 parameter file."""
        import yaml

        p = Path(path)
        try:
            doc = yaml.safe_load(p.read_text())
        except OSError as e:
            raise BagError(f"--params {p}: cannot read: {e.strerror or e}") from None
        except yaml.YAMLError as e:
            raise BagError(f"--params {p}: not YAML: {e}") from None
        params = {}
        if isinstance(doc, dict):
            for key, section in doc.items():
                if str(key).strip("/").split("/")[-1] == "plane_detector" and isinstance(
                    section, dict
                ):
                    params = section.get("ros__parameters") or {}
        if not params:
            raise BagError(f"--params {p}: no plane_detector: ros__parameters: section")
        changes = {}
        kinds = {f.name: type(getattr(self, f.name)) for f in fields(self)}
        for k, v in params.items():
            if k in self.DETECTOR_PARAMS:
                if kinds[k] is tuple:
                    if not (isinstance(v, list) and len(v) == 3):
                        raise BagError(f"--params {p}: {k} must be a list of 3 numbers")
                    v = tuple(float(x) for x in v)
                elif kinds[k] is float:
                    v = float(v)
                elif kinds[k] is int:
                    v = int(v)
                changes[k] = v
        return replace(self, **changes)


@dataclass
class SweepFit:
    """One sweep fitted with one method (a row of the table, a line of --json)."""

    sweep: int
    kind: str  # stop_and_go, continuous, passive
    start_ns: int
    end_ns: int
    wrist_start: float  # rad
    wrist_end: float
    scans: int
    points: int
    method: str
    normal: list | None = None
    offset: float = math.nan
    plane_angle: float = math.nan
    rms: float = math.nan
    sound: bool = False
    problems: str = ""
    truth: dict | None = None
    error_deg: float = math.nan
    notes: list = field(default_factory=list)

    def to_json(self) -> dict:
        def num(x):
            return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x

        return {
            "sweep": self.sweep,
            "kind": self.kind,
            "start": self.start_ns,
            "end": self.end_ns,
            "wrist_start": self.wrist_start,
            "wrist_end": self.wrist_end,
            "scans": self.scans,
            "points": self.points,
            "method": self.method,
            "normal": self.normal,
            "offset": num(self.offset),
            "plane_angle": num(self.plane_angle),
            "rms": num(self.rms),
            "sound": self.sound,
            "problems": self.problems,
            "truth": self.truth,
            "error_deg": num(self.error_deg),
            "notes": self.notes,
        }


@dataclass
class Inputs:
    joints: list  # JointRec
    scans: list  # ScanRec
    truth: list  # (log_ns, Plane object)
    dropped: dict  # "scan: reason" -> count
    notes: list = field(default_factory=list)  # sweeps found but not rebuilt, and why
    move_done: list = field(default_factory=list)  # ns: receive times of MoveWrist successes


def load_inputs(bag: Bag, cfg: DetectConfig) -> Inputs:
    """The checked scans and joint samples and the truth, in the bag's message order."""
    joints, scans, truth, dropped, done = [], [], [], {}, []
    succeeded = set()
    window = cfg.window()
    # the detector's stream checks too (stamps in order, a motion the wrist can make)
    joint_check, scan_order = JointStreamCheck(cfg.joint_limits()), StreamCheck()
    topics = {cfg.scan_topic, cfg.joint_topic, cfg.truth_topic, cfg.move_status_topic}
    for order, m in enumerate(bag.messages):
        if m.topic not in topics or m.topic not in bag.topics:
            continue
        try:
            msg = bag.decode(m)
        except BagError as e:
            key = f"{m.topic}: undecodable"
            dropped[key] = dropped.get(key, 0) + 1
            if dropped[key] == 1:
                bag.notes.append(f"{m.topic}: {e}")
            continue
        if m.topic == cfg.joint_topic and hasattr(msg, "position"):
            stamp = stamp_ns(msg.header.stamp)
            names = list(msg.name)
            sample, drop = check_joint(
                names,
                msg.position,
                msg.velocity,
                stamp,
                cfg.joint_name,
                m.log_time,
                window,
            )
            if sample is not None:
                drop = joint_check.check(sample)
                if drop is not None:
                    sample = None
            if drop is not None:
                key = f"joint_states: {drop[0]}"
                dropped[key] = dropped.get(key, 0) + 1
            if sample is not None:
                i = names.index(cfg.joint_name)
                joints.append(JointRec(sample, m.log_time, order, i < len(msg.velocity)))
        elif m.topic == cfg.scan_topic and hasattr(msg, "ranges"):
            scan = scan_data(msg)
            drop = check_scan(scan, cfg.laser_frame, m.log_time, window)
            if drop is None:
                drop = scan_order.check(scan.stamp_ns)
            if drop is not None:
                key = f"scan: {drop[0]}"
                dropped[key] = dropped.get(key, 0) + 1
            else:
                scans.append(ScanRec(scan, m.log_time, order))
        elif m.topic == cfg.truth_topic and hasattr(msg, "normal"):
            truth.append((m.log_time, msg))
        elif m.topic == cfg.move_status_topic and hasattr(msg, "status_list"):
            for st in msg.status_list:
                uid = bytes(st.goal_info.goal_id.uuid)
                if int(st.status) == GOAL_SUCCEEDED and uid not in succeeded:
                    succeeded.add(uid)
                    done.append(m.log_time)
    return Inputs(joints, scans, truth, dropped, move_done=sorted(done))


def _truth_at(truth, t_ns: int):
    """The last truth received at or before t_ns (the first one if all came later)."""
    chosen = None
    for log_ns, msg in truth:
        if log_ns <= t_ns:
            chosen = msg
        else:
            break
    if chosen is None and truth:
        chosen = truth[0][1]
    return chosen


def _truth_dict(msg) -> dict:
    return {
        "normal": [float(msg.normal.x), float(msg.normal.y), float(msg.normal.z)],
        "offset": float(msg.offset),
        "plane_angle": float(msg.plane_angle),
        "frame_id": msg.header.frame_id,
    }


@dataclass
class Rebuilt:
    """One rebuilt sweep, ready to fit."""

    kind: str
    sweep: object  # geometry.Sweep
    scans: int
    beams_aimed: int
    start_ns: int
    end_ns: int
    wrist_start: float
    wrist_end: float
    notes: list


def rebuild_stop_and_go(chain, inputs: Inputs, cfg: DetectConfig) -> Rebuilt | None:
    asm = SweepAssembler(mounting=cfg.mounting(), scan_angle=cfg.scan_angle)

    def add(rec, angle):
        s = rec.scan
        asm.add_scan(s.ranges, s.angle_min, s.angle_increment, angle, s.range_min, s.range_max)

    picks, notes = _picks(
        chain,
        inputs.joints,
        inputs.scans,
        cfg.settle_tolerance,
        cfg.settle_velocity,
        add,
        inputs.move_done,
        cfg.settle_time,
    )
    if len(picks) < 2:
        return None
    sweep = asm.sweep()
    return Rebuilt(
        "stop_and_go",
        sweep,
        len(picks),
        len(picks) * asm.beams_per_scan,
        picks[0].scan.scan.stamp_ns,
        picks[-1].scan.scan.stamp_ns,
        chain.start,
        chain.end,
        notes,
    )


def rebuild_passive(chain, inputs: Inputs, cfg: DetectConfig, kind: str) -> Rebuilt | None:
    lo, hi = min(chain.start, chain.end), max(chain.start, chain.end)
    sel = passive_selection(
        inputs.joints, inputs.scans, chain.rests[0].first, lo, hi, cfg.settle_tolerance
    )
    if sel is None or not sel.scans:
        return None
    joints, rel = joint_stream_of([j.sample for j in sel.joints])
    asm = ContinuousSweepAssembler(
        mounting=cfg.mounting(),
        scan_angle=cfg.scan_angle,
        latency=cfg.latency,
        max_gap=cfg.max_joint_gap,
    )
    for rec in sel.scans:
        sc = rec.scan
        asm.add_scan(
            sc.ranges,
            sc.angle_min,
            sc.angle_increment,
            rel(sc.stamp_ns),
            sc.time_increment,
            sc.range_min,
            sc.range_max,
        )
    sweep, report = asm.sweep(joints, latency=cfg.latency)
    notes = [report.summary()]
    if report.dropped.get("joint_gap", 0):
        notes.append(
            f"{report.dropped['joint_gap']} beams in gaps between joint states longer than "
            "max_joint_gap: plane_detector would abort this sweep"
        )
    return Rebuilt(
        kind,
        sweep,
        report.scans_given,
        report.beams_total,
        sel.t_from_ns,
        sel.t_to_ns,
        lo,
        hi,
        notes,
    )


def find_sweeps(inputs: Inputs, cfg: DetectConfig, mode: str = "auto"):
    """The sweeps of the bag, rebuilt (a list of Rebuilt; sweeps that give fewer than two scans
    are left out)."""
    if mode not in MODES:
        raise BagError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    rests = find_rests(inputs.joints, cfg.settle_velocity, cfg.settle_tolerance)
    out = []
    for chain in find_chains(rests, cfg.max_stop):
        if chain.span < cfg.min_span:
            continue
        what = (
            f"the {chain.kind.replace('_', '-')} motion {math.degrees(chain.start):.1f}.."
            f"{math.degrees(chain.end):.1f} deg at {(chain.rests[0].t0_ns) / NS:.3f} s"
        )
        try:
            if mode == "passive":
                rb = rebuild_passive(chain, inputs, cfg, "passive")
            elif chain.kind == "stop_and_go" or mode == "stop_and_go":
                rb = rebuild_stop_and_go(chain, inputs, cfg)
            else:
                rb = rebuild_passive(chain, inputs, cfg, "continuous")
        except (SweepError, GeometryError) as e:
            inputs.notes.append(f"{what}: not rebuilt: {e}")
            continue
        if rb is None or rb.scans < 2:
            inputs.notes.append(f"{what}: fewer than two usable scans, not a sweep")
            continue
        out.append(rb)
    return out


def fit_sweep(index: int, rb: Rebuilt, method: str, inputs: Inputs, cfg: DetectConfig):
    row = SweepFit(
        sweep=index,
        kind=rb.kind,
        start_ns=rb.start_ns,
        end_ns=rb.end_ns,
        wrist_start=rb.wrist_start,
        wrist_end=rb.wrist_end,
        scans=rb.scans,
        points=len(rb.sweep),
        method=method,
        notes=list(rb.notes),
    )
    truth = _truth_at(inputs.truth, rb.start_ns) if inputs.truth else None
    if truth is not None:
        row.truth = _truth_dict(truth)
        changed = [
            m
            for t, m in inputs.truth
            if rb.start_ns <= t <= rb.end_ns
            and angle_between_normals([m.normal.x, m.normal.y, m.normal.z], row.truth["normal"])
            > 1e-12
        ]
        if changed:
            row.notes.append("the truth (/sim/plane) changed during this sweep")
    if len(rb.sweep) < cfg.min_points:
        row.problems = (
            f"degenerate sweep: only {len(rb.sweep)} usable points of {rb.beams_aimed} beams "
            f"(min_points {cfg.min_points})"
        )
        return row
    try:
        est = fit_plane(rb.sweep, method=method)
    except GeometryError as e:
        row.problems = f"degenerate sweep ({type(e).__name__}): {e}"
        return row
    report = check_plane(est, rb.sweep.scan_index, rb.scans, rb.beams_aimed, cfg.rules())
    row.normal = [float(v) for v in est.normal]
    row.offset = float(est.offset)
    row.plane_angle = float(est.plane_angle)
    row.rms = float(est.rms_residual)
    row.sound = report.sound
    row.problems = "" if report.sound else report.text()
    if row.truth is not None:
        row.error_deg = math.degrees(angle_between_normals(est.normal, row.truth["normal"]))
    return row


def detect(bag: Bag, methods=("pca",), cfg: DetectConfig = DetectConfig(), mode: str = "auto"):
    """(rows, inputs): every sweep of the bag fitted with every method. Raises NoJointStates
    when the bag has no usable joint states."""
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise BagError(
            f"unknown method {', '.join(bad)}; choose from {', '.join(sorted(METHODS))}"
        )
    if cfg.joint_topic not in bag.topics or not bag.topics[cfg.joint_topic].count:
        have = ", ".join(sorted(bag.topics)) or "none"
        raise NoJointStates(
            f"{bag.path}: no {cfg.joint_topic} messages (topics: {have}); detect finds the "
            "sweeps from the wrist's joint states, so it cannot detect anything in this bag"
        )
    inputs = load_inputs(bag, cfg)
    if not inputs.joints:
        raise NoJointStates(
            f"{bag.path}: none of the {bag.topics[cfg.joint_topic].count} {cfg.joint_topic} "
            f"messages is usable for joint {cfg.joint_name!r} ({inputs.dropped or 'not named'})"
        )
    rows = []
    for i, rb in enumerate(find_sweeps(inputs, cfg, mode), 1):
        for method in methods:
            rows.append(fit_sweep(i, rb, method, inputs, cfg))
    return rows, inputs


def format_table(rows, start_ns: int) -> list[str]:
    head = (
        f"{'sweep':>5} {'kind':<11} {'t [s]':>7} {'wrist [deg]':>13} {'scans':>5} "
        f"{'points':>6} {'method':<8} {'θn [deg]':>9} {'offset [mm]':>11} {'rms [mm]':>8} "
        f"{'truth θ [deg]':>13} {'error [deg]':>11}  sound"
    )
    out = [head]
    for r in rows:
        t = (r.start_ns - start_ns) / NS
        wr = f"{math.degrees(r.wrist_start):.1f}..{math.degrees(r.wrist_end):.1f}"
        tp = "" if r.truth is None else f"{math.degrees(r.truth['plane_angle']):.3f}"
        err = "" if not math.isfinite(r.error_deg) else f"{r.error_deg:.4f}"
        if r.normal is None:
            fit = f"{'':>9} {'':>11} {'':>8}"
        else:
            fit = f"{math.degrees(r.plane_angle):9.4f} {r.offset * 1000:11.2f} {r.rms * 1000:8.3f}"
        out.append(
            f"{r.sweep:5d} {r.kind:<11} {t:7.2f} {wr:>13} {r.scans:5d} {r.points:6d} "
            f"{r.method:<8} {fit} {tp:>13} {err:>11}  "
            + ("yes" if r.sound else f"no: {r.problems}")
        )
    return out


def json_lines(rows) -> list[str]:
    return [json.dumps(r.to_json(), allow_nan=False) for r in rows]
