"""plane_detector: serves /detect_plane (DetectPlane). stop_and_go: for each wrist stop it sends
/move_wrist, waits until /joint_states show the wrist settled, takes the first /scan stamped
after that and crops it to the scan angle; then it fits the plane in {W}, checks that the fit is
sound, and publishes it.

Thin node over the pure core: goal checks (detect_request.py), message checks (inputs.py),
assembly (sweep.py), estimators (estimators.py), soundness (soundness.py). It subscribes to
/scan and /joint_states only while a goal runs, so an idle detector costs nothing. One goal at a
time (a second one is rejected); every goal ends with a result, also when the node stops.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionClient
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, LaserScan, PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker

from hlrf_common.goals import GoalFailed
from hlrf_common.lifecycle import HlrfNode
from hlrf_common.lifecycle import main as run_node
from hlrf_common.params import ConfigError, Param, ParamTable
from hlrf_common.waits import Interrupted, PeerLost, WaitError, WaitTimeout, steady_timer
from hlrf_interfaces.action import DetectPlane, MoveWrist
from hlrf_interfaces.msg import Plane

from .continuous import (
    ContinuousSweepAssembler,
    ContinuousSweepError,
    estimate_latency,
    joint_stream_of,
    passive_window,
    scans_in_window,
    stream_gap,
)
from .conversions import (
    plane_marker,
    plane_msg,
    plane_msg_in_frame,
    plane_pose,
    pose_matrix,
    scan_data,
    scan_msg,
    stamp_ns,
    sweep_cloud,
)
from .detect_request import DetectDefaults, GoalError, plan_detection
from .estimators import METHODS, fit_plane
from .geometry import GeometryError, Mounting
from .inputs import (
    DropCounter,
    JointLimits,
    JointStreamCheck,
    SequenceCheck,
    StampWindow,
    StreamCheck,
    check_joint,
    check_scan,
    check_stamp,
)
from .soundness import SoundnessRules, check_plane
from .sweep import SweepAssembler, SweepError

TWO_PI = 2.0 * math.pi
# /scan and /joint_states: best effort (a sensor stream: never wait for a lost sample), but a
# history of 100: a continuous sweep needs every sample, and a detector stalled for a moment by
# a loaded host must find them queued (with depth 5, 50 Hz joint states lost 0.1 s).
INPUT_QOS = QoSProfile(
    depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
)
# A MoveWrist goal whose goal response has not come within this (s) is sent once more.
GOAL_RESEND_AFTER = 2.0
# Feedback is repeated at least this often while a goal runs (s).
HEARTBEAT_PERIOD = 0.5
# The detector's own watch runs every 50 ms while a goal waits: a pause longer than this means
# the detector itself did not run (a stopped process, a loaded host), not that a driver stopped.
HELD_UP = 0.5
# Joint samples one goal keeps (the oldest half goes beyond it): bounded memory for any goal.
MAX_JOINT_SAMPLES = 50_000


def _mounting_file_problem(path: str):
    """Why a mounting_file cannot be used, or None (checked before the value is accepted)."""
    if not path:
        return None
    from .handeye import HandEyeError, read_mounting_file

    try:
        read_mounting_file(path)
    except (OSError, HandEyeError) as e:
        return f"mounting_file {path!r}: {e}"
    return None


def _limits_in_order(v):
    if v["wrist_lower_limit"] >= v["wrist_upper_limit"]:
        return (
            f"wrist_lower_limit ({v['wrist_lower_limit']}) must be below wrist_upper_limit "
            f"({v['wrist_upper_limit']})"
        )
    if (
        not v["wrist_lower_limit"] - 1e-9
        <= v["wrist_start"]
        <= v["wrist_end"]
        <= v["wrist_upper_limit"] + 1e-9
    ):
        return (
            f"the default sweep wrist_start..wrist_end ({v['wrist_start']}..{v['wrist_end']}) "
            f"must lie within the wrist limits ({v['wrist_lower_limit']}.."
            f"{v['wrist_upper_limit']}) and start <= end"
        )
    return None


TABLE = ParamTable(
    [
        Param("method", "pca", "default estimator", choices=tuple(sorted(METHODS))),
        Param(
            "scan_angle",
            math.radians(40.0),
            "theta_s: part of each scan kept around the LRF axis (rad)",
            lo=0.01,
            hi=math.radians(240.0),
        ),
        Param("wrist_start", 0.0, "default first wrist angle (rad)", lo=-TWO_PI, hi=TWO_PI),
        Param(
            "wrist_end",
            math.radians(300.0),
            "default last wrist angle (rad)",
            lo=-TWO_PI,
            hi=TWO_PI,
        ),
        Param(
            "wrist_step",
            math.radians(30.0),
            "default wrist step of a stop_and_go sweep (rad)",
            lo=1e-3,
            hi=TWO_PI,
        ),
        Param(
            "wrist_lower_limit",
            0.0,
            "wrist soft limit (rad): sweeps outside are refused",
            lo=-TWO_PI,
            hi=TWO_PI,
        ),
        Param(
            "wrist_upper_limit",
            math.radians(300.0),
            "wrist soft limit (rad)",
            lo=-TWO_PI,
            hi=TWO_PI,
        ),
        Param(
            "velocity",
            1.0,
            "default wrist speed of a continuous sweep (rad/s)",
            lo=0.0,
            lo_open=True,
            hi=20.0,
        ),
        Param(
            "max_velocity",
            4.0,
            "fastest continuous sweep a goal may ask for (rad/s)",
            lo=0.0,
            lo_open=True,
            hi=20.0,
        ),
        Param(
            "passive_timeout",
            30.0,
            "default s a passive goal waits for the motion",
            lo=0.0,
            lo_open=True,
            hi=600.0,
        ),
        Param(
            "joint_name", "wrist_joint", "joint in /joint_states that turns the LRF", nonempty=True
        ),
        Param(
            "wrist_frame",
            "wrist_link",
            "frame {W} of the published plane and cloud",
            nonempty=True,
        ),
        Param(
            "laser_frame",
            "laser",
            "header.frame_id a /scan must carry (others are dropped)",
            nonempty=True,
        ),
        Param(
            "move_timeout",
            15.0,
            "s to wait for one /move_wrist goal",
            lo=0.0,
            lo_open=True,
            hi=600.0,
        ),
        Param(
            "settle_timeout",
            5.0,
            "s to wait for the wrist to settle after a move",
            lo=0.0,
            lo_open=True,
            hi=600.0,
        ),
        Param(
            "scan_timeout",
            1.0,
            "s to wait for a usable scan stamped after settling (the UBG sends one every 25 ms)",
            lo=0.0,
            lo_open=True,
            hi=600.0,
        ),
        Param(
            "server_wait",
            5.0,
            "s to wait for the /move_wrist server to appear",
            lo=0.0,
            lo_open=True,
            hi=600.0,
        ),
        Param(
            "joint_timeout",
            1.0,
            "s without any /joint_states while a goal needs them before the "
            "wrist's driver counts as gone; also how late a joint state or scan stamped on "
            "time may arrive (continuous, passive)",
            lo=0.0,
            lo_open=True,
            hi=600.0,
        ),
        Param(
            "settle_tolerance",
            math.radians(0.2),
            "settled when |position - target| is below this (rad)",
            lo=0.0,
            hi=1.0,
        ),
        Param(
            "settle_velocity",
            0.01,
            "settled when |velocity| is below this (rad/s)",
            lo=0.0,
            hi=10.0,
        ),
        Param(
            "settle_time", 0.0, "extra s to wait after the joint reports settled", lo=0.0, hi=10.0
        ),
        Param(
            "stamp_max_age",
            2.0,
            "messages stamped more than this many s before now are dropped",
            lo=0.0,
            lo_open=True,
            hi=3600.0,
        ),
        Param(
            "stamp_max_future",
            StampWindow.max_future,
            "messages stamped more than this many s after now are dropped (the clock "
            "tolerance between the drivers' hosts and this one)",
            lo=0.0,
            hi=3600.0,
        ),
        Param(
            "joint_max_velocity",
            JointLimits.max_velocity,
            "a joint state reporting, or moving, faster than this (rad/s) is dropped as "
            "implausible",
            lo=0.0,
            lo_open=True,
            hi=1000.0,
        ),
        Param(
            "joint_max_acceleration",
            JointLimits.max_acceleration,
            "a joint state whose velocity changed faster than this (rad/s^2) is dropped as "
            "implausible",
            lo=0.0,
            lo_open=True,
            hi=1e5,
        ),
        Param(
            "joint_velocity_tolerance",
            JointLimits.velocity_tolerance,
            "how far a joint state's reported velocity may be from its position change (rad/s)",
            lo=0.0,
            hi=100.0,
        ),
        Param(
            "joint_position_noise",
            JointLimits.position_noise,
            "a joint position reading's own noise (rad; an encoder tick)",
            lo=0.0,
            hi=1.0,
        ),
        Param(
            "max_stops",
            1000,
            "most stops a stop_and_go goal may ask for (a smaller wrist_step is refused)",
            lo=2,
            hi=100000,
        ),
        Param("base_frame", "base_link", "frame of /wrist_pose and /plane_base", nonempty=True),
        Param(
            "pose_tolerance",
            1.0,
            "a /wrist_pose stamped within this (s) of the sweep gives the plane in base_frame",
            lo=0.0,
            hi=3600.0,
        ),
        Param(
            "mounting_file",
            "",
            "a mounting YAML (hlrf_mounting/1, from calibrate_mounting): "
            "the mounting from it instead of mounting_translation / mounting_rpy",
            check=lambda path: _mounting_file_problem(path),
        ),
        Param(
            "idle_unsubscribe",
            10.0,
            "s after a goal until /scan and /joint_states are unsubscribed (an idle detector "
            "then costs nothing; 0 = at once)",
            lo=0.0,
            hi=3600.0,
        ),
        Param(
            "latency",
            0.0,
            "s added to every scan's beam times before the joint states are interpolated "
            "(continuous, passive): the offset from the scan clock to the joint clock; a "
            "round_trip goal measures it",
            lo=-1.0,
            hi=1.0,
        ),
        Param(
            "max_joint_gap",
            0.25,
            "continuous, passive: beams in a gap between joint states longer than this (s) "
            "cannot be placed; such a gap aborts the goal (the joint stream stopped). 50 Hz "
            "joint states are 20 ms apart; a loaded driver may miss a few",
            lo=0.0,
            lo_open=True,
            hi=10.0,
        ),
        Param(
            "mounting_translation",
            [0.0, 0.115, 0.0],
            "{W}->{S} translation (m)",
            length=3,
            lo=-2.0,
            hi=2.0,
        ),
        Param(
            "mounting_rpy",
            [-math.pi / 2, -math.pi / 2, 0.0],
            "{W}->{S} roll, pitch, yaw (rad)",
            length=3,
            lo=-TWO_PI,
            hi=TWO_PI,
        ),
        Param("min_points", 30, "fewest usable points a sweep may have", lo=3),
        Param(
            "max_rms",
            SoundnessRules.max_rms,
            "largest rms residual of a sound plane (m)",
            lo=0.0,
            lo_open=True,
            hi=1.0,
        ),
        Param(
            "min_scans", SoundnessRules.min_scans, "fewest scans that must contribute points", lo=2
        ),
        Param(
            "min_scan_points",
            SoundnessRules.min_scan_points,
            "points a scan must give to count as contributing",
            lo=1,
        ),
        Param(
            "min_valid_fraction",
            SoundnessRules.min_valid_fraction,
            "fewest usable beams, as a fraction of the beams aimed into the fan",
            lo=0.0,
            hi=1.0,
        ),
        Param(
            "min_eigen_ratio",
            SoundnessRules.min_eigen_ratio,
            "smallest lambda2/lambda1 of a sound plane",
            lo=1.0,
        ),
        Param(
            "min_inlier_fraction",
            SoundnessRules.min_inlier_fraction,
            "fewest inliers a robust fit may keep, as a fraction of its points",
            lo=0.0,
            hi=1.0,
        ),
        Param(
            "min_rms",
            SoundnessRules.min_rms,
            "smallest rms residual of a sound plane (m): the sensor's noise floor; real "
            "ranges never fit this well",
            lo=0.0,
            hi=1.0,
        ),
        Param(
            "max_dropped_fraction",
            SoundnessRules.max_dropped_fraction,
            "largest fraction of a goal's scans, or of its joint states, that may have been "
            "dropped for the plane to be sound",
            lo=0.0,
            hi=1.0,
        ),
    ],
    checks=[_limits_in_order],
)


@dataclass
class _Swept:
    """A sweep ready to fit: the points, the scans and beams behind them, what to report."""

    sweep: object
    scans: int
    beams_aimed: int
    wrist_angles: list
    stamp_ns: int
    note: str  # appended to the result message
    latency: float = math.nan
    latency_sd: float = math.nan
    used: list = None  # the ScanData used (all modes), in order


class _Session:
    """What one goal collects: the checked messages, the drop counts, its heartbeat."""

    def __init__(self, node: "PlaneDetector"):
        self.node = node
        self.started = time.monotonic()
        self.scans: list = []  # (ScanData) checked, oldest first
        self.scans_seen = 0  # checked scans received in this session
        self.joint = None  # newest JointSample
        self.joints: list = []  # every checked JointSample (continuous / passive)
        self.last_joint_rx = None  # monotonic time of the last /joint_states received at all
        self.scan_drops = DropCounter()
        self.joint_drops = DropCounter()
        self.move_feedback_rx = None
        self.feedback = None  # the goal's last feedback, repeated as a heartbeat
        self.on_scan = None  # called after each checked scan (continuous / passive feedback)
        self.poses: list = []  # (stamp_ns, 4x4 B_W T) from /wrist_pose, checked
        self.pose_drops = DropCounter()
        p = node.p
        self.joint_check = JointStreamCheck(
            JointLimits(
                p.joint_max_velocity,
                p.joint_max_acceleration,
                p.joint_velocity_tolerance,
                p.joint_position_noise,
            )
        )
        self.scan_order = StreamCheck()
        self.sources = {t: SequenceCheck(t) for t in ("scan", "joint_states", "wrist_pose")}
        self.joints_received = 0  # /joint_states naming our joint, checked or not
        self.scans_received = 0
        self.conflict: str | None = None  # two sources of one input: the goal cannot succeed
        self._watched = None  # monotonic time watch_wrist last ran
        self._resumed = None  # when it ran again after the detector was held up
        self.held_up = 0.0  # the longest time this detector did not run during the goal
        self._goal_handle = None
        self._heartbeat = steady_timer(node, HEARTBEAT_PERIOD, self._beat)

    def close(self):
        self.node.destroy_timer(self._heartbeat)

    def publish_feedback(self, goal_handle, fb) -> None:
        self._goal_handle, self.feedback = goal_handle, fb
        goal_handle.publish_feedback(fb)

    def _beat(self):
        """Feedback at least every HEARTBEAT_PERIOD while the goal runs: a client (the Fig. 4
        loop) tells a working detector from a dead one by it."""
        if self._goal_handle is not None and self.feedback is not None:
            self._goal_handle.publish_feedback(self.feedback)

    def set_conflict(self, text: str) -> None:
        if self.conflict is None:
            self.conflict = text
            self.node.get_logger().error(f"inputs disagree: {text}")
            self.node.waits.notify()

    def _source(self, topic: str, info) -> None:
        """Two live writers on one input interleave their publication sequence numbers (one
        writer's only grow). Message evidence, not the graph's publisher count: a driver that
        was killed stays in the graph until its lease ends, and sends nothing."""
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        text = self.sources[topic].check(seq)
        if text is not None and self.conflict is None:
            self.set_conflict(f"{text}; publishers now: {self.node.publishers_of(topic)}")

    def watch_conflict(self):
        """The goal's end when two sources feed one input (GoalFailed, error "conflict")."""
        if self.conflict is not None:
            return GoalFailed(
                f"conflicting inputs, no plane reported: {self.conflict}", error="conflict"
            )
        return None

    def watch(self):
        """watch_conflict, then watch_wrist: the watch of every wait of a goal that moves."""
        return self.watch_conflict() or self.watch_wrist()

    def _window(self):
        p = self.node.p
        return StampWindow(p.stamp_max_age, p.stamp_max_future)

    def _on_joint(self, msg, info=None):
        self.last_joint_rx = time.monotonic()
        node = self.node
        sample, drop = check_joint(
            msg.name,
            msg.position,
            msg.velocity,
            stamp_ns(msg.header.stamp),
            node.p.joint_name,
            node.now_ns(),
            self._window(),
        )
        if sample is None and drop is None:  # not our joint (other joints' publishers)
            return
        self.joints_received += 1
        self._source("joint_states", info)  # only publishers of our joint count
        if sample is not None:
            drop = self.joint_check.check(sample)
            if drop is not None:
                sample = None
        if drop is not None:
            self.joint_drops.add(*drop)
            node.count_drop("joint_states", *drop)
        if sample is not None:
            self.joint = sample
            self.joints.append(sample)
            if len(self.joints) > MAX_JOINT_SAMPLES:  # ~17 min at 50 Hz: drop the oldest half
                del self.joints[: MAX_JOINT_SAMPLES // 2]
        node.waits.notify()

    def _on_scan(self, msg, info=None):
        node = self.node
        self.scans_received += 1
        self._source("scan", info)
        scan = scan_data(msg)
        drop = check_scan(scan, node.p.laser_frame, node.now_ns(), self._window())
        if drop is None:
            drop = self.scan_order.check(scan.stamp_ns)
        if drop is not None:
            self.scan_drops.add(*drop)
            node.count_drop("scan", *drop)
        else:
            self.scans_seen += 1
            self.scans.append(scan)
            if len(self.scans) > 4000:  # ~100 s of scans: drop the oldest half
                del self.scans[:2000]
            if self.on_scan is not None:
                self.on_scan()
        node.waits.notify()

    def watch_wrist(self):
        """PeerLost when the wrist's driver has gone silent or left the graph. Silence counts
        only while this detector itself runs: after it was held up (a stopped process, a
        loaded host), the queued messages are taken first and the driver is not blamed for
        the detector's own pause (its message says the detector was held up)."""
        p = self.node.p
        now = time.monotonic()
        prev, self._watched = self._watched, now
        if prev is not None and now - prev > HELD_UP:
            self.held_up = max(self.held_up, now - prev)
            self._resumed = now
            return None
        last = self.last_joint_rx if self.last_joint_rx is not None else self.started
        if self._resumed is not None:
            last = max(last, self._resumed)  # a fresh joint_timeout from the resumption
        silent = now - last
        # Before the first message allow discovery time as well (a subscription made for this
        # goal must first be matched with the wrist driver's publisher).
        limit = (
            p.joint_timeout
            if self.last_joint_rx is not None
            else max(p.joint_timeout, p.server_wait)
        )
        if silent > limit:
            heard = (
                "none since the goal started"
                if self.last_joint_rx is None
                else f"the last {silent:.2f} s ago"
            )
            return PeerLost(
                f"no /joint_states for {silent:.2f} s ({heard}): the wrist's driver "
                "(sim_node or wrist_node, serving /move_wrist) is gone or stalled"
                + (
                    f" (this detector was itself held up for {self.held_up:.2f} s)"
                    if self.held_up
                    else ""
                )
            )
        return None

    def _on_pose(self, msg, info=None):
        self._source("wrist_pose", info)
        node = self.node
        p = node.p
        reason = None
        if msg.header.frame_id != p.base_frame:
            reason = ("frame", f"frame_id {msg.header.frame_id!r}, expected {p.base_frame!r}")
        else:
            st = check_stamp(stamp_ns(msg.header.stamp), node.now_ns(), self._window())
            if st is not None:
                reason = st
            else:
                try:
                    self.poses.append((stamp_ns(msg.header.stamp), pose_matrix(msg.pose)))
                    if len(self.poses) > 2000:
                        del self.poses[:1000]
                except ValueError as e:
                    reason = ("nonfinite", str(e))
        if reason is not None:
            self.pose_drops.add(*reason)
            node.count_drop("wrist_pose", *reason)

    def pose_during(self, t0_ns: int, t1_ns: int, tolerance_s: float):
        """The wrist's pose B_W T during [t0, t1] (ns): ``(pose, None)``, or ``(None, why)``
        when no pose is stamped within ``tolerance_s`` of the window or the wrist moved in it."""
        tol = int(tolerance_s * 1e9)
        inside = [(t, m) for t, m in self.poses if t0_ns - tol <= t <= t1_ns + tol]
        if not inside:
            return None, (
                f"no /wrist_pose within {tolerance_s:g} s of the sweep"
                if self.poses or self.pose_drops.total
                else "no /wrist_pose"
            )
        first = inside[0][1]
        for _t, m in inside:
            if np.abs(m - first).max() > 1e-6:
                return None, "the wrist's pose changed during the sweep"
        mid = (t0_ns + t1_ns) // 2
        return min(inside, key=lambda tm: abs(tm[0] - mid))[1], None

    def drop_lines(self) -> list:
        return (
            self.scan_drops.lines("scan ")
            + self.joint_drops.lines("joint_states ")
            + self.pose_drops.lines("wrist_pose ")
        )


class PlaneDetector(HlrfNode):
    def __init__(self):
        super().__init__("plane_detector", TABLE)
        self._mounting_from_file = None
        self._mounting_from_file = self._load_mounting_file()
        self._plane_pub = self.create_publisher(Plane, "plane", 10)
        self._pose_pub = self.create_publisher(PoseStamped, "plane_pose", 10)
        self._cloud_pub = self.create_publisher(PointCloud2, "sweep_cloud", 2)
        self._marker_pub = self.create_publisher(Marker, "plane_marker", 2)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._move = ActionClient(self, MoveWrist, "move_wrist")
        self._drops = {
            "scan": DropCounter(),
            "joint_states": DropCounter(),
            "wrist_pose": DropCounter(),
        }
        self._plane_base_pub = self.create_publisher(Plane, "plane_base", 10)
        self._goals = {"succeeded": 0, "aborted": 0}
        self._last_outcome = "no goal yet"
        self._session = None  # the running goal's inputs
        self._inputs = []  # /joint_states and /scan subscriptions while goals need them
        self._idle_timer = None
        self.detect = self.goal_server(DetectPlane, "detect_plane", self._run)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info("plane_detector ready: action /detect_plane")

    # -- inputs: subscribed while goals run ----------------------------------------------

    def _open_session(self) -> "_Session":
        if self._idle_timer is not None:
            self.destroy_timer(self._idle_timer)
            self._idle_timer = None
        if not self._inputs:
            self._inputs = [
                self.create_subscription(JointState, "joint_states", self._on_joint, INPUT_QOS),
                self.create_subscription(LaserScan, "scan", self._on_scan, INPUT_QOS),
                self.create_subscription(PoseStamped, "wrist_pose", self._on_pose, 10),
            ]
        self._session = _Session(self)
        return self._session

    def _close_session(self, session) -> None:
        session.close()
        self._session = None
        if self.p.idle_unsubscribe == 0.0:
            self._unsubscribe()
        else:  # keep the matched subscriptions for the next goal (an AlignPlane loop's)
            self._idle_timer = steady_timer(self, self.p.idle_unsubscribe, self._unsubscribe)

    def _unsubscribe(self) -> None:
        if self._idle_timer is not None:
            self.destroy_timer(self._idle_timer)
            self._idle_timer = None
        if self._session is None:
            for sub in self._inputs:
                self.destroy_subscription(sub)
            self._inputs = []

    def _on_joint(self, msg, info):
        if self._session is not None:
            self._session._on_joint(msg, info)

    def _on_scan(self, msg, info):
        if self._session is not None:
            self._session._on_scan(msg, info)

    def _on_pose(self, msg, info):
        if self._session is not None:
            self._session._on_pose(msg, info)

    def publishers_of(self, topic: str) -> str:
        """The nodes publishing ``topic`` now, for a message ("/sim_node, /fake_scanner")."""
        infos = self.get_publishers_info_by_topic(self.resolve_topic_name(topic))

        def name(i):
            if "_UNKNOWN_" in i.node_name:  # its node's name is not discovered yet
                return f"a publisher with gid {bytes(i.endpoint_gid[:8]).hex()}"
            return f"{i.node_namespace.rstrip('/')}/{i.node_name}"

        return ", ".join(sorted(name(i) for i in infos)) or "none"

    # -- helpers --------------------------------------------------------------------------

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def count_drop(self, topic, key, text) -> None:
        self._drops[topic].add(key, text)
        self.get_logger().debug(f"dropped a /{topic} message: {key}: {text}")

    def _mounting(self) -> Mounting:
        if self._mounting_from_file is not None:
            return self._mounting_from_file
        r, p, y = self.p.mounting_rpy
        return Mounting(tuple(self.p.mounting_translation), r, p, y)

    def _load_mounting_file(self):
        """The mounting of mounting_file (None when not set); a bad file refuses the start or
        the parameter change with the reason."""
        path = self.p.mounting_file
        if not path:
            return None
        from .handeye import HandEyeError, read_mounting_file

        try:
            m = read_mounting_file(path).mounting
        except (OSError, HandEyeError) as e:
            raise ConfigError(f"mounting_file {path!r}: {e}") from None
        self.get_logger().info(
            f"mounting from {path}: translation {list(m.translation)} m, "
            f"rpy [{m.roll:.6f}, {m.pitch:.6f}, {m.yaw:.6f}] rad"
        )
        return m

    def on_params_changed(self, changed):
        if "mounting_file" in changed:  # (readable: the table's check read it)
            self._mounting_from_file = self._load_mounting_file()

    def _defaults(self) -> DetectDefaults:
        p = self.p
        return DetectDefaults(
            method=p.method,
            wrist_start=p.wrist_start,
            wrist_end=p.wrist_end,
            wrist_step=p.wrist_step,
            velocity=p.velocity,
            max_velocity=p.max_velocity,
            lower=p.wrist_lower_limit,
            upper=p.wrist_upper_limit,
            passive_timeout=p.passive_timeout,
            min_step=TABLE["wrist_step"].lo,
            max_stops=p.max_stops,
        )

    def _rules(self) -> SoundnessRules:
        return SoundnessRules.of(self.p)

    # -- the action -----------------------------------------------------------------------

    async def _run(self, goal_handle, scope):
        t0 = time.monotonic()
        try:
            plan = plan_detection(goal_handle.request, self._defaults(), METHODS)
        except GoalError as e:
            raise GoalFailed(f"refused: {e}", error="bad_goal") from None
        self.get_logger().info(f"/detect_plane: {plan.describe()}")
        session = self._open_session()
        try:
            await self._clock_running(scope)
            if plan.mode == "stop_and_go":
                asm, angles, used = await self._stop_and_go(goal_handle, scope, plan, session)
                try:
                    sweep = asm.sweep()
                except SweepError as e:
                    raise GoalFailed(f"degenerate sweep: {e}", error="degenerate") from None
                swept = _Swept(
                    sweep,
                    len(angles),
                    len(angles) * asm.beams_per_scan,
                    angles,
                    used[-1].stamp_ns,
                    "",
                    used=used,
                )
            elif plan.mode == "continuous":
                swept = await self._continuous(goal_handle, scope, plan, session)
            else:
                swept = await self._passive(goal_handle, scope, plan, session)
            return self._finish(plan, swept, session, t0)
        except GoalFailed as e:
            self._last_outcome = f"aborted: {e}"
            self._goals["aborted"] += 1
            e.fields.update(self._partial(session, t0))
            raise
        except (Interrupted, WaitError) as e:
            self._last_outcome = f"aborted: {e}"
            self._goals["aborted"] += 1
            self.detect.set_partial(goal_handle, **self._partial(session, t0))
            raise
        finally:
            self._close_session(session)

    async def _clock_running(self, scope) -> None:
        """Waits (server_wait s at most) until the node's clock runs: with use_sim_time it
        reads 0 until the first /clock arrives, and every stamp check and time window of the
        goal is taken against it."""
        if self.now_ns() > 0:
            return
        p = self.p
        try:
            await self.waits.until(
                lambda: True if self.now_ns() > 0 else None, p.server_wait, "", scope
            )
        except (Interrupted, PeerLost):
            raise
        except WaitError:
            raise GoalFailed(
                f"timeout: the node's clock did not start within {p.server_wait:g} s "
                "(use_sim_time is true and no /clock has arrived: play the bag with --clock, "
                "or start the node without use_sim_time)",
                error="timeout",
            ) from None

    def _partial(self, session, t0) -> dict:
        return {
            "scans_dropped": session.scan_drops.total,
            "drop_reasons": session.drop_lines(),
            "duration": time.monotonic() - t0,
            "latency": math.nan,
            "latency_sd": math.nan,
        }

    async def _stop_and_go(self, goal_handle, scope, plan, session):
        p = self.p
        asm = SweepAssembler(mounting=self._mounting(), scan_angle=p.scan_angle)
        angles, used = [], []
        fb = DetectPlane.Feedback()
        n = len(plan.stops)
        fb.scans_total = n
        session.publish_feedback(goal_handle, fb)  # started: 0 of n (and the heartbeat runs)
        for j, target in enumerate(plan.stops):
            target = float(target)
            t_move = time.monotonic()
            await self._move_to(target, scope, session)
            t_settle = time.monotonic()
            settled_ns, position = await self._settled(target, scope, session)
            t_scan = time.monotonic()
            while True:  # the first usable scan stamped after the settle
                scan = await self._next_scan(settled_ns, target, j, n, scope, session)
                try:
                    asm.add_scan(
                        scan.ranges,
                        scan.angle_min,
                        scan.angle_increment,
                        position,
                        scan.range_min,
                        scan.range_max,
                    )
                    break
                except SweepError as e:
                    session.scan_drops.add("fan", str(e))
                    self.count_drop("scan", "fan", str(e))
                    settled_ns = scan.stamp_ns
            angles.append(position)
            used.append(scan)
            self.get_logger().debug(
                f"stop {j + 1}/{n} at {math.degrees(position):.2f} deg: move "
                f"{t_settle - t_move:.3f} s, settle {t_scan - t_settle:.3f} s, scan "
                f"{time.monotonic() - t_scan:.3f} s"
            )
            # Scans older than this stop are of no further use.
            session.scans = [s for s in session.scans if s.stamp_ns > scan.stamp_ns]
            fb.scans_collected, fb.scans_total, fb.wrist_angle = j + 1, n, position
            fb.scans_dropped = session.scan_drops.total
            session.publish_feedback(goal_handle, fb)
        return asm, angles, used

    async def _move_to(self, target, scope, session, velocity=0.0, timeout=None):
        p = self.p
        move_timeout = p.move_timeout if timeout is None else timeout
        deg = f"{math.degrees(target):.1f} deg"
        if not self._move.server_is_ready():
            try:
                await self.waits.until(
                    lambda: True if self._move.server_is_ready() else None,
                    p.server_wait,
                    "",
                    scope,
                )
            except WaitError as e:
                if isinstance(e, Interrupted):
                    raise
                raise GoalFailed(
                    f"/move_wrist action server not available within "
                    f"{p.server_wait:g} s (is sim_node or wrist_node running?)",
                    error="no_server",
                ) from None

        def watch():
            if not self._move.server_is_ready():
                return PeerLost("the /move_wrist action server left the graph")
            return session.watch()

        goal = MoveWrist.Goal(position=target, max_velocity=float(velocity))
        send = self._move.send_goal_async(goal)
        what = f"/move_wrist did not answer the goal {deg}"
        first = min(GOAL_RESEND_AFTER, move_timeout)
        try:
            handle = await self.waits.future(send, first, what, scope, watch)
        except WaitTimeout:
            # A goal sent to a server that has just gone (a restarted driver whose old
            # participant is still in the graph) gets no answer: a MoveWrist goal is an
            # absolute position, so sending it once more is safe (the newer one preempts).
            self.get_logger().warning(
                f"no goal response from /move_wrist within {first:g} s: sending the goal {deg} "
                "once more"
            )
            send = self._move.send_goal_async(goal)
            handle = await self.waits.future(send, move_timeout - first, what, scope, watch)
        if not handle.accepted:
            raise GoalFailed(
                f"failed move: /move_wrist rejected the goal {deg}", error="move_failed"
            )
        try:
            res = await self.waits.future(
                handle.get_result_async(),
                move_timeout,
                f"the wrist did not reach {deg} within {move_timeout:g} s",
                scope,
                watch,
            )
        except (Interrupted, WaitError):
            handle.cancel_goal_async()  # stop the wrist where it is
            raise
        if not res.result.success:
            raise GoalFailed(
                f"failed move to {deg}: {res.result.message or 'no reason given'}",
                error="move_failed",
            )

    async def _settled(self, target, scope, session):
        p = self.p
        after = self.now_ns()

        def settled():
            j = session.joint
            if j is None or j.stamp_ns < after:
                return None
            if (
                abs(j.position - target) <= p.settle_tolerance
                and abs(j.velocity) <= p.settle_velocity
            ):
                return j.stamp_ns, j.position
            return None

        try:
            stamp, position = await self.waits.until(
                settled, p.settle_timeout, "", scope, session.watch
            )
        except (Interrupted, PeerLost):
            raise
        except WaitError:
            j = session.joint
            seen = (
                "no usable /joint_states"
                if j is None
                else f"last {p.joint_name} at {math.degrees(j.position):.2f} deg, "
                f"{j.velocity:.3f} rad/s"
            )
            drops = session.joint_drops.summary("joint states")
            raise GoalFailed(
                f"timeout: the wrist did not settle at {math.degrees(target):.1f} deg "
                f"within {p.settle_timeout:g} s ({seen}; {drops})",
                error="timeout",
            ) from None
        if p.settle_time > 0:
            await self.waits.sleep(p.settle_time, scope)
        return max(stamp, self.now_ns()), position

    async def _next_scan(self, after_ns, target, j, n, scope, session):
        p = self.p

        def first_after():
            for s in session.scans:
                if s.stamp_ns > after_ns:
                    return s
            return None

        # The first scan of a goal may also wait for its new subscription to be matched.
        timeout = p.scan_timeout if session.scans_seen else max(p.scan_timeout, p.server_wait)
        try:
            return await self.waits.until(first_after, timeout, "", scope, session.watch)
        except (Interrupted, PeerLost):
            raise
        except WaitError:
            newest = session.scans[-1].stamp_ns if session.scans else None
            seen = (
                "no usable /scan received"
                if newest is None
                else f"newest usable /scan stamped {(after_ns - newest) / 1e9:.3f} s before the "
                "settle time"
            )
            raise GoalFailed(
                f"timeout: no usable /scan stamped after the wrist settled at "
                f"{math.degrees(target):.1f} deg within {p.scan_timeout:g} s (stop {j + 1}/{n}; "
                f"{seen}; {session.scan_drops.summary('scans')})",
                error="timeout",
            ) from None

    # -- continuous and passive ------------------------------------------------------------

    def _joint_stream(self, session):
        """(JointStream, rel): the goal's joint samples, and ``rel`` turning a stamp (ns) into
        seconds since the first of them (continuous.time_origin_ns: full precision whatever
        the node's clock reads)."""
        js = session.joints
        if len(js) < 2:
            raise GoalFailed(
                f"only {len(js)} usable /joint_states during the sweep "
                f"({session.joint_drops.summary('joint states')})",
                error="timeout",
            )
        try:
            return joint_stream_of(js)
        except ContinuousSweepError as e:
            raise GoalFailed(f"unusable /joint_states: {e}", error="degenerate") from None

    async def _inputs_after(self, t_ns, scope, session):
        """Waits for a joint sample and a scan stamped after ``t_ns`` (the end of the motion),
        so every beam up to it can be placed and no late scan is left out: samples stamped on
        time may arrive up to joint_timeout late (a driver whose publish blocked sends them in
        a burst; their stamps, not their arrival, place them)."""
        p = self.p

        def arrived():
            joint_ok = session.joint is not None and session.joint.stamp_ns > t_ns
            scan_ok = bool(session.scans) and session.scans[-1].stamp_ns > t_ns
            return True if joint_ok and scan_ok else None

        try:
            await self.waits.until(arrived, p.joint_timeout, "", scope, session.watch)
        except (Interrupted, PeerLost):
            raise
        except WaitError:
            missing = [
                name
                for name, ok in (
                    ("/joint_states", session.joint is not None and session.joint.stamp_ns > t_ns),
                    ("/scan", bool(session.scans) and session.scans[-1].stamp_ns > t_ns),
                )
                if not ok
            ]
            raise GoalFailed(
                f"timeout: no {' and no '.join(missing)} stamped after the end of the motion "
                f"within {p.joint_timeout:g} s (joint_timeout: how late a sample may arrive)",
                error="timeout",
            ) from None

    def _assemble(self, scans, joints, rel, plan, latency):
        """scans -> (Sweep, SweepReport, assembler), each beam at its own wrist angle."""
        p = self.p
        asm = ContinuousSweepAssembler(
            mounting=self._mounting(),
            scan_angle=p.scan_angle,
            latency=latency,
            max_gap=p.max_joint_gap,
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
                raise GoalFailed(f"unusable scan in the sweep: {e}", error="degenerate") from None
        if not len(asm):
            raise GoalFailed(
                f"no usable /scan during the motion ({'; '.join(self._session_drops(scans))})",
                error="timeout",
            )
        sweep, report = asm.sweep(joints, latency=latency)
        return sweep, report, asm

    def _session_drops(self, _scans):
        return [self._drops["scan"].summary("scans")]

    @staticmethod
    def _check_gaps(report, what):
        if report.dropped.get("joint_gap", 0):
            raise GoalFailed(
                f"the /joint_states stream stopped mid-sweep ({what}): "
                f"{report.dropped['joint_gap']} beams fell in a gap between joint states longer "
                f"than max_joint_gap; {report.summary()}",
                error="peer_lost",
            )

    def _check_stream(self, session, t_from_ns, t_to_ns, what) -> None:
        """The joint stream itself may not stop for longer than max_joint_gap over the sweep,
        whether or not a beam fell inside the gap (a held-up detector loses samples from its
        queue: the gap shows in the stamps)."""
        gap, at = stream_gap([j.stamp_ns for j in session.joints], t_from_ns, t_to_ns)
        if gap > self.p.max_joint_gap:
            raise GoalFailed(
                f"the /joint_states stream stopped mid-sweep ({what}): no joint state for "
                f"{gap:.3f} s from {(at - t_from_ns) / 1e9:.3f} s into the sweep (max_joint_gap "
                f"{self.p.max_joint_gap:g} s)",
                error="peer_lost",
            )

    def _scans_between(self, session, t_from_ns, t_to_ns):
        """Checked scans whose first beam is at or after t_from and whose last beam is at or
        before t_to (ns)."""
        return scans_in_window(session.scans, t_from_ns, t_to_ns)

    async def _continuous(self, goal_handle, scope, plan, session):
        p = self.p
        fb = DetectPlane.Feedback()
        span = plan.end - plan.start
        per_pass = span / plan.velocity
        scan_time = 0.025
        fb.scans_total = int(round((per_pass + 1.0) / scan_time)) * (2 if plan.round_trip else 1)
        session.publish_feedback(goal_handle, fb)
        # To the start, at rest (at the wrist's own speed).
        await self._move_to(plan.start, scope, session)
        t_from, _pos = await self._settled(plan.start, scope, session)
        # The scans must flow before the wrist turns (a driver still connecting would leave
        # the motion unseen): one usable scan stamped after the settle first.
        await self._next_scan(t_from, plan.start, 0, 1, scope, session)
        passes = [plan.end] + ([plan.start] if plan.round_trip else [])
        windows = []
        base = len(session.scans)
        session.on_scan = lambda: self._continuous_feedback(goal_handle, session, fb, base)
        timeout = max(p.move_timeout, 2.0 * per_pass + 5.0)
        try:
            for target in passes:
                await self._move_to(
                    target, scope, session, velocity=plan.velocity, timeout=timeout
                )
                t_to, _pos = await self._settled(target, scope, session)
                windows.append((t_from, t_to))
                t_from = t_to
        finally:
            session.on_scan = None
        await self._inputs_after(windows[-1][1], scope, session)
        self._check_stream(session, windows[0][0], windows[-1][1], "continuous sweep")
        joints, rel = self._joint_stream(session)
        pass_scans = [self._scans_between(session, a, b) for a, b in windows]
        latency, estimated, latency_sd, note = p.latency, math.nan, math.nan, ""
        if plan.round_trip:
            _, rep_f, asm_f = self._assemble(pass_scans[0], joints, rel, plan, latency)
            _, rep_b, asm_b = self._assemble(pass_scans[1], joints, rel, plan, latency)
            self._check_gaps(rep_f, "forward pass")
            self._check_gaps(rep_b, "backward pass")
            try:
                est = estimate_latency(asm_f, asm_b, joints, method=plan.method)
                latency, latency_sd = est.latency, est.sigma
                estimated = latency
                note = (
                    f"; latency between the scan and joint clocks {latency * 1000:.3f} ± "
                    f"{latency_sd * 1000:.3f} ms (forth and back)"
                )
            except ContinuousSweepError as e:
                note = f"; latency not estimated: {e}"
        scans = [sc for ps in pass_scans for sc in ps]
        sweep, report, asm = self._assemble(scans, joints, rel, plan, latency)
        self._check_gaps(report, "continuous sweep")
        return _Swept(
            sweep,
            report.scans_given,
            report.beams_total,
            self._scan_angles(asm, joints, latency),
            scans[-1].stamp_ns,
            f"; {report.summary()}{note}",
            estimated,
            latency_sd,
            used=scans,
        )

    @staticmethod
    def _scan_angles(asm, joints, latency) -> list:
        """The wrist angle at the middle beam of each scan (rad), for the result."""
        t = asm.beam_times()
        mid = t[:, t.shape[1] // 2] + latency
        ia = joints.angles_at(mid)
        return [float(a) for a in np.where(ia.valid, ia.angles, np.nan)]

    def _continuous_feedback(self, goal_handle, session, fb, base):
        fb.scans_collected = len(session.scans) - base
        if session.joint is not None:
            fb.wrist_angle = session.joint.position
        fb.scans_dropped = session.scan_drops.total
        session.publish_feedback(goal_handle, fb)

    async def _passive(self, goal_handle, scope, plan, session):
        """No wrist command: wait until the joint states show the wrist has covered
        start..end (either way), then assemble the scans of that motion."""
        p = self.p
        fb = DetectPlane.Feedback()
        # wrist_angle stays NaN until a joint state arrives: the goal is armed (it sees the
        # motion from its start) once a feedback shows scans_collected >= 1 and a finite
        # wrist_angle. The subscriptions of a detector idle for idle_unsubscribe s are made
        # for the goal and take a few hundred ms to match.
        fb.wrist_angle = math.nan
        session.publish_feedback(goal_handle, fb)
        lo, hi = plan.start, plan.end
        tol = p.settle_tolerance

        seen = {"n": -1, "t": 0.0}

        def covered():
            # passive_window looks at every sample so far: evaluated when new samples came,
            # at most every 50 ms (a flood of joint states must not cost O(n^2))
            n, now = len(session.joints), time.monotonic()
            if n == seen["n"] or now - seen["t"] < 0.05:
                return None
            seen["n"], seen["t"] = n, now
            return passive_window(session.joints, lo, hi, tol)

        session.on_scan = lambda: self._continuous_feedback(goal_handle, session, fb, 0)
        try:
            t_from, t_to = await self.waits.until(
                covered, plan.timeout, "", scope, session.watch_conflict
            )
        except (Interrupted, PeerLost):
            raise
        except WaitError:
            j = session.joint
            seen = (
                "no usable /joint_states"
                if j is None
                else f"last {p.joint_name} at {math.degrees(j.position):.2f} deg"
            )
            if session.joints:
                first = session.joints[0].position
                seen += f", first at {math.degrees(first):.2f} deg"
                if lo + tol < first < hi - tol:
                    seen += (
                        ": the motion had begun before the goal received joint states (start "
                        "it after the goal's first feedback with a finite wrist_angle)"
                    )
            raise GoalFailed(
                f"timeout: the wrist did not move over {math.degrees(lo):.1f}.."
                f"{math.degrees(hi):.1f} deg within {plan.timeout:g} s ({seen}; "
                f"{session.joint_drops.summary('joint states')})",
                error="timeout",
            ) from None
        finally:
            session.on_scan = None
        await self._inputs_after(t_to, scope, session)
        self._check_stream(session, t_from, t_to, "passive sweep")
        joints, rel = self._joint_stream(session)
        scans = self._scans_between(session, t_from, t_to)
        sweep, report, asm = self._assemble(scans, joints, rel, plan, p.latency)
        self._check_gaps(report, "passive sweep")
        return _Swept(
            sweep,
            report.scans_given,
            report.beams_total,
            self._scan_angles(asm, joints, p.latency),
            scans[-1].stamp_ns,
            f"; {report.summary()}",
            math.nan,
            math.nan,
            used=scans,
        )

    def _finish(self, plan, swept, session, t0):
        p = self.p
        conflict = session.watch_conflict()
        if conflict is not None:
            raise conflict
        sweep, num_scans, beams_aimed = swept.sweep, swept.scans, swept.beams_aimed
        angles, stamp = swept.wrist_angles, swept.stamp_ns
        if len(sweep) < p.min_points:
            raise GoalFailed(
                f"degenerate sweep: only {len(sweep)} usable points of {beams_aimed} beams "
                f"aimed into the fan (min_points {p.min_points}); is the plate in range?",
                error="degenerate",
            )
        try:
            est = fit_plane(sweep, method=plan.method)
        except GeometryError as e:
            raise GoalFailed(
                f"degenerate sweep ({type(e).__name__}): {e}", error="degenerate"
            ) from None
        dropped = {
            "scans": (session.scan_drops.total, session.scans_received),
            "joint states": (session.joint_drops.total, session.joints_received),
        }
        report = check_plane(
            est, sweep.scan_index, num_scans, beams_aimed, self._rules(), dropped=dropped
        )
        header = Header(frame_id=p.wrist_frame)
        header.stamp.sec, header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
        msg = plane_msg(est, header, report.scans_contributing)
        fields = {
            "plane": msg,
            "scans_used": num_scans,
            "wrist_angles": [float(a) for a in angles],
            "latency": swept.latency,
            "latency_sd": swept.latency_sd,
        }
        if plan.return_scans and swept.used:
            fields["scans"] = [scan_msg(sd) for sd in swept.used]
        base_note = ""
        if swept.used:
            last = swept.used[-1]
            t1 = last.stamp_ns + int(round(last.time_increment * (last.ranges.size - 1) * 1e9))
            pose, why = session.pose_during(swept.used[0].stamp_ns, t1, p.pose_tolerance)
            if pose is not None:
                fields["plane_base"] = plane_msg_in_frame(msg, pose, p.base_frame)
            else:
                base_note = f"; no plane in {p.base_frame}: {why}"
        if not report.sound:
            raise GoalFailed(
                f"unsound plane, not reported: {report.text()}", **fields, error="unsound"
            )
        self._plane_pub.publish(msg)
        self._pose_pub.publish(plane_pose(est, header))
        self._cloud_pub.publish(sweep_cloud(sweep.points, sweep.scan_index, sweep.ranges, header))
        self._marker_pub.publish(plane_marker(est, header))
        if "plane_base" in fields:
            self._plane_base_pub.publish(fields["plane_base"])
        r = DetectPlane.Result()
        for k, v in {**self._partial(session, t0), **fields}.items():
            setattr(r, k, v)
        r.success = True
        r.message = (
            f"plane from {est.num_points} points, {num_scans} scans "
            f"({report.scans_contributing} contributing): theta_n "
            f"{math.degrees(est.plane_angle):.3f} deg, rms {est.rms_residual * 1000:.2f} mm, "
            f"{plan.method} {est.compute_time * 1000:.2f} ms; "
            f"{session.scan_drops.summary('scans')}{swept.note}{base_note}"
        )
        self._last_outcome = "succeeded"
        self._goals["succeeded"] += 1
        return r

    # -- diagnostics ----------------------------------------------------------------------

    def _publish_diagnostics(self):
        st = DiagnosticStatus(name="plane_detector: inputs", hardware_id="plane_detector")
        dropped = sum(c.total for c in self._drops.values())
        st.level = DiagnosticStatus.WARN if dropped else DiagnosticStatus.OK
        st.message = (
            f"{dropped} messages dropped since start" if dropped else "no messages dropped"
        )
        values = {
            "goals succeeded": self._goals["succeeded"],
            "goals aborted": self._goals["aborted"],
            "last goal": self._last_outcome,
        }
        for topic, c in self._drops.items():
            for k, n in c.counts.items():
                values[f"/{topic} dropped: {k}"] = f"{n} (last: {c.last[k]})"
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._diag_pub.publish(arr)


def main(args=None) -> int:
    return run_node(PlaneDetector, args, label="plane_detector")


if __name__ == "__main__":
    sys.exit(main())
