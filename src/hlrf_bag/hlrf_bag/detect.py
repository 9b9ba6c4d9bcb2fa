"""``hlrf_bag detect``: the sweeps of a bag, rebuilt offline by plane_detector's own pipeline and
fitted with each method asked for. Pure Python + numpy, no rclpy.

The messages pass the detector's own checks (``hlrf_perception.inputs.InputGate``; "now" is each
message's receive time), the sweeps are found as sweeps.py describes, and each is assembled,
fitted and judged by ``hlrf_perception.pipeline`` with the detector's configuration
(``hlrf_perception.detector_config.DetectorConfig``: plane_detector's defaults, or ``--params
FILE``'s ``plane_detector`` section, unknown keys refused, a ``mounting_file`` honoured). The
truth is the last /sim/plane received before the sweep began.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from hlrf_common.params import ConfigError
from hlrf_geometry.geometry import GeometryError, angle_between_normals
from hlrf_perception import pipeline
from hlrf_perception.detector_config import DetectorConfig
from hlrf_perception.estimators import METHODS
from hlrf_perception.inputs import NS, InputGate, scan_data, stamp_ns
from hlrf_perception.sweep import SweepError

from .bag import Bag
from .errors import BagError
from .sweeps import JointRec, ScanRec, find_chains, find_rests, passive_selection
from .sweeps import stop_and_go_picks as _picks

MODES = ("auto", "stop_and_go", "passive")
GOAL_SUCCEEDED = 4  # action_msgs/msg/GoalStatus.STATUS_SUCCEEDED


class NoJointStates(BagError):
    """The bag has no usable joint states, so no sweep can be found."""


@dataclass(frozen=True)
class DetectOptions:
    """detect's own options (the detector's are a DetectorConfig)."""

    scan_topic: str = "/scan"
    joint_topic: str = "/joint_states"
    truth_topic: str = "/sim/plane"
    seam_truth_topic: str = "/sim/seam"
    move_status_topic: str = "/move_wrist/_action/status"
    max_stop: float = 5.0  # s: a rest longer than this ends a chain
    min_span: float = math.radians(5.0)  # rad: shorter chains are not sweeps


TOPIC_TYPES = {
    "scan_topic": "sensor_msgs/msg/LaserScan",
    "joint_topic": "sensor_msgs/msg/JointState",
}


def check_topics(bag: Bag, opts: DetectOptions) -> tuple[int, str] | None:
    """``(exit code, one line)`` when the topics asked for cannot be used: a topic of another
    type (2: a wrong argument) or no scan topic in the bag (1: nothing to detect; a missing
    joint topic is NoJointStates'), or None."""
    for option, want in TOPIC_TYPES.items():
        topic = getattr(opts, option)
        t = bag.topics.get(topic)
        flag = "--" + option.replace("_", "-")
        if t is not None and t.type and t.type != want:
            return 2, f"{bag.path}: {topic} is a {t.type} topic, not {want} ({flag})"
        if t is None and option == "scan_topic":
            have = ", ".join(sorted(bag.topics)) or "none"
            return 1, f"{bag.path}: no topic {topic} in the bag ({flag}; topics: {have})"
    return None


def detector_config(params_file=None, frame_prefix: str = "") -> DetectorConfig:
    """plane_detector's configuration: its defaults, or a parameter file's ``plane_detector``
    section (BagError naming the file and the bad or unknown key); ``frame_prefix`` (a cell's
    namespace, hlrf_bag detect --namespace) where the file gives none."""
    try:
        cfg = (
            DetectorConfig.from_values({})
            if params_file is None
            else DetectorConfig.from_params_file(params_file)
        )
        if frame_prefix and not cfg.values["frame_prefix"]:
            cfg = DetectorConfig.from_values({**cfg.values, "frame_prefix": frame_prefix})
        return cfg
    except ConfigError as e:
        raise BagError(f"--params {e}") from None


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
    seam_truth: list = field(default_factory=list)  # (log_ns, Seam object)


def load_inputs(bag: Bag, cfg: DetectorConfig, opts: DetectOptions = DetectOptions()) -> Inputs:
    """The checked scans and joint samples and the truth, in the bag's message order (every
    message through the detector's InputGate, "now" its receive time)."""
    joints, scans, truth, dropped, done = [], [], [], {}, []
    succeeded = set()
    gate = InputGate(cfg.laser_frame, cfg.joint_name, cfg.window, cfg.joint_limits)
    topics = {
        opts.scan_topic,
        opts.joint_topic,
        opts.truth_topic,
        opts.move_status_topic,
        opts.seam_truth_topic,
    }
    seam_truth = []

    def count(key):
        dropped[key] = dropped.get(key, 0) + 1

    for order, m in enumerate(bag.messages):
        if m.topic not in topics or m.topic not in bag.topics:
            continue
        try:
            msg = bag.decode(m)
        except BagError as e:
            count(f"{m.topic}: undecodable")
            if dropped[f"{m.topic}: undecodable"] == 1:
                bag.notes.append(f"{m.topic}: {e}")
            continue
        if m.topic == opts.joint_topic and hasattr(msg, "position"):
            names = list(msg.name)
            sample, drop, _ = gate.joint(
                names, msg.position, msg.velocity, stamp_ns(msg.header.stamp), m.log_time
            )
            if drop is not None:
                count(f"joint_states: {drop[0]}")
            if sample is not None:
                i = names.index(cfg.joint_name)
                joints.append(JointRec(sample, m.log_time, order, i < len(msg.velocity)))
        elif m.topic == opts.scan_topic and hasattr(msg, "ranges"):
            scan, drop, _ = gate.scan(scan_data(msg), m.log_time)
            if drop is not None:
                count(f"scan: {drop[0]}")
            else:
                scans.append(ScanRec(scan, m.log_time, order))
        elif m.topic == opts.truth_topic and hasattr(msg, "normal"):
            truth.append((m.log_time, msg))
        elif m.topic == opts.seam_truth_topic and hasattr(msg, "joint_type"):
            seam_truth.append((m.log_time, msg))
        elif m.topic == opts.move_status_topic and hasattr(msg, "status_list"):
            for st in msg.status_list:
                uid = bytes(st.goal_info.goal_id.uuid)
                if int(st.status) == GOAL_SUCCEEDED and uid not in succeeded:
                    succeeded.add(uid)
                    done.append(m.log_time)
    return Inputs(joints, scans, truth, dropped, move_done=sorted(done), seam_truth=seam_truth)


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
    """One rebuilt sweep (the pipeline's Swept) and the wrist range of its motion."""

    swept: pipeline.Swept
    wrist_start: float
    wrist_end: float

    @property
    def kind(self) -> str:
        return self.swept.kind


def rebuild_stop_and_go(chain, inputs: Inputs, cfg: DetectorConfig) -> Rebuilt | None:
    sg = pipeline.StopAndGo(cfg)
    picks, notes = _picks(
        chain,
        inputs.joints,
        inputs.scans,
        cfg.settle_tolerance,
        cfg.settle_velocity,
        lambda rec, angle: sg.add(rec.scan, angle),
        inputs.move_done,
        cfg.settle_time,
    )
    if len(picks) < 2:
        return None
    swept = sg.swept()
    swept.notes.extend(notes)
    return Rebuilt(swept, chain.start, chain.end)


def rebuild_passive(chain, inputs: Inputs, cfg: DetectorConfig, kind: str) -> Rebuilt | None:
    """What a passive goal over the chain's range would assemble (sweeps.passive_selection),
    through the pipeline. A sweep the live detector would abort (a gap in the joint stream)
    is kept, with a note saying so, and fitted all the same (for diagnosis)."""
    lo, hi = min(chain.start, chain.end), max(chain.start, chain.end)
    sel = passive_selection(
        inputs.joints, inputs.scans, chain.rests[0].first, lo, hi, cfg.settle_tolerance
    )
    if sel is None or not sel.scans:
        return None
    joints = [j.sample for j in sel.joints]
    scans = [r.scan for r in sel.scans]
    windows = [(sel.t_from_ns, sel.t_to_ns)]
    try:
        swept = pipeline.window_swept(scans, joints, windows, cfg, kind)
    except pipeline.PipelineError as e:
        if e.code != "peer_lost":
            raise
        lenient = DetectorConfig(
            {**cfg.values, "max_joint_gap": 1e9}, cfg.mounting, cfg.mounting_source
        )
        swept = pipeline.window_swept(scans, joints, windows, lenient, kind)
        swept.notes.append(f"plane_detector would abort this sweep: {e}")
    return Rebuilt(swept, lo, hi)


def find_sweeps(
    inputs: Inputs, cfg: DetectorConfig, mode: str = "auto", opts: DetectOptions = DetectOptions()
):
    """The sweeps of the bag, rebuilt (a list of Rebuilt; sweeps that give fewer than two scans
    are left out)."""
    if mode not in MODES:
        raise BagError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    rests = find_rests(inputs.joints, cfg.settle_velocity, cfg.settle_tolerance)
    out = []
    for chain in find_chains(rests, opts.max_stop):
        if chain.span < opts.min_span:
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
        except (SweepError, GeometryError, pipeline.PipelineError) as e:
            inputs.notes.append(f"{what}: not rebuilt: {e}")
            continue
        if rb is None or rb.swept.scans < 2:
            inputs.notes.append(f"{what}: fewer than two usable scans, not a sweep")
            continue
        out.append(rb)
    return out


def fit_sweep(index: int, rb: Rebuilt, method: str, inputs: Inputs, cfg: DetectorConfig):
    sw = rb.swept
    row = SweepFit(
        sweep=index,
        kind=sw.kind,
        start_ns=sw.start_ns,
        end_ns=sw.end_ns,
        wrist_start=rb.wrist_start,
        wrist_end=rb.wrist_end,
        scans=sw.scans,
        points=len(sw.sweep),
        method=method,
        notes=list(sw.notes),
    )
    truth = _truth_at(inputs.truth, sw.start_ns) if inputs.truth else None
    if truth is not None:
        row.truth = _truth_dict(truth)
        changed = [
            m
            for t, m in inputs.truth
            if sw.start_ns <= t <= sw.end_ns
            and angle_between_normals([m.normal.x, m.normal.y, m.normal.z], row.truth["normal"])
            > 1e-12
        ]
        if changed:
            row.notes.append("the truth (/sim/plane) changed during this sweep")
    try:
        judged = pipeline.judge(sw, method, cfg)
    except pipeline.PipelineError as e:
        row.problems = str(e)
        return row
    est, report = judged.est, judged.report
    row.normal = [float(v) for v in est.normal]
    row.offset = float(est.offset)
    row.plane_angle = float(est.plane_angle)
    row.rms = float(est.rms_residual)
    row.sound = report.sound
    row.problems = "" if report.sound else report.text()
    if row.truth is not None:
        row.error_deg = math.degrees(angle_between_normals(est.normal, row.truth["normal"]))
    return row


def detect(
    bag: Bag,
    methods=("pca",),
    cfg: DetectorConfig | None = None,
    mode: str = "auto",
    opts: DetectOptions = DetectOptions(),
):
    """(rows, inputs): every sweep of the bag fitted with every method (``cfg``: the detector's
    configuration, plane_detector's defaults when None). Raises NoJointStates when the bag has
    no usable joint states."""
    cfg = cfg if cfg is not None else detector_config()
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise BagError(
            f"unknown method {', '.join(bad)}; choose from {', '.join(sorted(METHODS))}"
        )
    inputs = _checked_inputs(bag, cfg, opts)
    rows = []
    for i, rb in enumerate(find_sweeps(inputs, cfg, mode, opts), 1):
        for method in methods:
            rows.append(fit_sweep(i, rb, method, inputs, cfg))
    return rows, inputs


def _checked_inputs(bag: Bag, cfg: DetectorConfig, opts: DetectOptions) -> Inputs:
    """load_inputs, or NoJointStates when the bag has no usable joint states."""
    if opts.joint_topic not in bag.topics or not bag.topics[opts.joint_topic].count:
        have = ", ".join(sorted(bag.topics)) or "none"
        raise NoJointStates(
            f"{bag.path}: no {opts.joint_topic} messages (topics: {have}); detect finds the "
            "sweeps from the wrist's joint states, so it cannot detect anything in this bag"
        )
    inputs = load_inputs(bag, cfg, opts)
    if not inputs.joints:
        raise NoJointStates(
            f"{bag.path}: none of the {bag.topics[opts.joint_topic].count} {opts.joint_topic} "
            f"messages is usable for joint {cfg.joint_name!r} ({inputs.dropped or 'not named'})"
        )
    return inputs


@dataclass
class SeamFit:
    """One sweep's seam (a row of ``detect --seam``, a line of its --json): the seam in the
    sweep's frame, or ``problems`` saying why there is none; against /sim/seam when recorded."""

    sweep: int
    kind: str
    start_ns: int
    scans: int
    points: int
    joint: str = ""
    confidence: float = math.nan
    point: list | None = None
    direction: list | None = None
    length: float = math.nan
    opening_angle: float = math.nan
    gap: float = math.nan
    step: float = math.nan
    direction_sd: float = math.nan
    position_sd: float = math.nan
    problems: str = ""
    truth_joint: str = ""
    direction_error_deg: float = math.nan
    position_error: float = math.nan  # m: the seam's point from the true line
    notes: list = field(default_factory=list)

    def to_json(self) -> dict:
        def num(x):
            return None if isinstance(x, float) and not math.isfinite(x) else x

        return {k: num(v) for k, v in self.__dict__.items()}


def fit_seam(index: int, rb: Rebuilt, inputs: Inputs, cfg: DetectorConfig, expected="auto"):
    """The seam of one rebuilt sweep, as plane_detector's DetectSeam finds it."""
    import numpy as np

    from hlrf_perception.seam import SeamError, detect_seam
    from hlrf_perception.soundness import check_seam

    sw = rb.swept
    row = SeamFit(index, sw.kind, sw.start_ns, sw.scans, len(sw.sweep), notes=list(sw.notes))
    try:
        est = detect_seam(sw.sweep, cfg.seam(), expected=expected)
    except SeamError as e:
        row.problems = f"{e.code}: {e}"
        return row
    problems = check_seam(est, cfg.rules)
    row.problems = "; ".join(problems)
    row.joint, row.confidence = est.joint, float(est.confidence)
    row.point = [float(v) for v in est.point]
    row.direction = [float(v) for v in est.direction]
    row.length = float(np.linalg.norm(est.extent[1] - est.extent[0]))
    row.opening_angle, row.gap, row.step = (
        float(est.opening_angle),
        float(est.gap),
        float(est.step),
    )
    row.direction_sd, row.position_sd = float(est.direction_sd), float(est.position_sd)
    truth = _truth_at(inputs.seam_truth, sw.start_ns) if inputs.seam_truth else None
    if truth is not None:
        row.truth_joint = truth.joint_type
        d = np.array([truth.direction.x, truth.direction.y, truth.direction.z])
        q = np.array([truth.point.x, truth.point.y, truth.point.z])
        row.direction_error_deg = math.degrees(math.acos(min(1.0, abs(float(d @ est.direction)))))
        rel = est.point - q
        row.position_error = float(np.linalg.norm(rel - (rel @ d) * d))
    return row


def detect_seams(
    bag: Bag,
    cfg: DetectorConfig | None = None,
    mode: str = "auto",
    opts: DetectOptions = DetectOptions(),
    expected: str = "auto",
):
    """(rows, inputs): the seam of every sweep of the bag (SeamFit rows)."""
    cfg = cfg if cfg is not None else detector_config()
    inputs = _checked_inputs(bag, cfg, opts)
    rows = [
        fit_seam(i, rb, inputs, cfg, expected)
        for i, rb in enumerate(find_sweeps(inputs, cfg, mode, opts), 1)
    ]
    return rows, inputs


def format_seam_table(rows, start_ns: int) -> list[str]:
    from hlrf_perception.seam import size_text

    head = (
        f"{'sweep':>5} {'kind':<11} {'t [s]':>7} {'scans':>5} {'points':>6} {'joint':<7} "
        f"{'conf':>5} {'length [mm]':>11} {'opening/gap/step':>17} {'± dir [deg]':>11} "
        f"{'± pos [mm]':>10} {'truth':<7} {'dir err [deg]':>13} {'pos err [mm]':>12}"
    )
    out = [head]
    for r in rows:
        t = (r.start_ns - start_ns) / NS
        if not r.joint:
            out.append(
                f"{r.sweep:5d} {r.kind:<11} {t:7.2f} {r.scans:5d} {r.points:6d} "
                f"no seam: {r.problems}"
            )
            continue
        dim = size_text(r.joint, r.opening_angle, r.gap, r.step, digits=2)
        de = "" if not math.isfinite(r.direction_error_deg) else f"{r.direction_error_deg:.4f}"
        pe = "" if not math.isfinite(r.position_error) else f"{r.position_error * 1000:.3f}"
        out.append(
            f"{r.sweep:5d} {r.kind:<11} {t:7.2f} {r.scans:5d} {r.points:6d} {r.joint:<7} "
            f"{r.confidence:5.2f} {r.length * 1000:11.0f} {dim:>17} "
            f"{math.degrees(r.direction_sd):11.4f} {r.position_sd * 1000:10.3f} "
            f"{r.truth_joint:<7} {de:>13} {pe:>12}"
            + (f"  unsound: {r.problems}" if r.problems else "")
        )
    return out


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
