"""The stop rule of a stop-and-go sweep, against a wrist whose timing the test controls: the scan
used at a stop is stamped after the first /joint_states sample that shows the wrist settled at
that stop, never one taken while it still moved (DetectPlane.action: "wait until the joint has
settled, take the first scan stamped after that").

The test process is the wrist and the sensor: a /move_wrist server that answers at once (a driver
that reports the goal written, not reached), /joint_states at 100 Hz that pause for QUIET s after
each goal (so the newest sample when the result arrives is from before the goal: at the first
stop it shows the wrist at rest on the target already), then show the wrist moving until MOTION s
after the goal and at rest on the target after that, and /scan at 40 Hz with the noise-free
ranges of a plate seen from the wrist angle /joint_states show. So every scan stamped
before a stop's settle sample was taken elsewhere, and the plane is exact only if none was used.
With the real sim the wrist has settled when its move's result arrives, and a detector that took
a scan up to 50 ms early or trusted a sample from before the result passed the other node tests
(make mutants: detector-scan-before-settle, detector-settle-ignores-stamp).
"""

import math
import threading

import numpy as np
import pytest

from graph_helpers import Detect, R, normal_of
from hlrf_geometry.geometry import (
    UBG_ANGLE_INCREMENT,
    Mounting,
    PlaneModel,
    angle_between_normals,
    beam_rays,
    ray_plane_ranges,
)

pytestmark = pytest.mark.graph

MOTION = 0.4  # s each move shows the wrist moving after its goal arrived
QUIET = 0.25  # s without /joint_states after a goal (the driver busy writing it)
OFF = 0.05  # rad: how far from the target the moving wrist is shown (well outside 0.2 deg)
UBG_ANGLE_MIN = (44 - 384) * UBG_ANGLE_INCREMENT  # steps 44..725 of 1024, front step 384
UBG_BEAMS = 725 - 44 + 1
PLATE = PlaneModel.paper(math.radians(20.0), 0.8)


class FakeWrist:
    """/move_wrist, /joint_states and /scan from the test's node (see the module doc)."""

    def __init__(self, ros, rest_offset: float = 0.0):
        """``rest_offset`` (rad): where the wrist comes to rest, from the goal (a servo that
        settles inside its tolerance but off the target)."""
        from rclpy.action import ActionServer
        from sensor_msgs.msg import JointState, LaserScan

        from hlrf_interfaces.action import MoveWrist

        self.ros, self.MoveWrist, self.rest_offset = ros, MoveWrist, rest_offset
        self.lock = threading.Lock()
        self.target, self.moving_until, self.quiet_until = 0.0, 0, 0
        self.goals = []  # targets, in order
        self.settle_ns = []  # per goal: stamp of the first at-rest sample after it
        self.scan_ns = []  # stamps of every scan published
        self._beams = UBG_ANGLE_MIN + UBG_ANGLE_INCREMENT * np.arange(UBG_BEAMS)

        def make():
            self.joint_pub = ros.node.create_publisher(JointState, "joint_states", 10)
            self.scan_pub = ros.node.create_publisher(LaserScan, "scan", 10)
            self.server = ActionServer(ros.node, MoveWrist, "move_wrist", self._execute)
            ros.node.create_timer(0.01, self._joint_tick)
            ros.node.create_timer(0.025, self._scan_tick)

        ros.in_executor(make)

    def _now_ns(self) -> int:
        return self.ros.node.get_clock().now().nanoseconds

    def _execute(self, goal_handle):
        target = float(goal_handle.request.position)
        with self.lock:
            self.target = target
            now = self._now_ns()
            self.moving_until = now + int(MOTION * 1e9)
            self.quiet_until = now + int(QUIET * 1e9)
            self.goals.append(target)
            self.settle_ns.append(None)
        goal_handle.succeed()
        return self.MoveWrist.Result(position=target, success=True, message="goal written")

    def _state(self, now_ns):
        """(position, velocity) shown at now_ns; records the first at-rest sample of a goal."""
        with self.lock:
            if now_ns < self.moving_until:
                return self.target - OFF, 0.5
            if self.settle_ns and self.settle_ns[-1] is None:
                self.settle_ns[-1] = now_ns
            return self.target + self.rest_offset, 0.0

    def _joint_tick(self):
        from sensor_msgs.msg import JointState

        now = self._now_ns()
        if now < self.quiet_until:
            return
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(now, 1_000_000_000)
        position, velocity = self._state(now)
        m.name, m.position, m.velocity = ["wrist_joint"], [position], [velocity]
        self.joint_pub.publish(m)

    def _scan_tick(self):
        import array

        from sensor_msgs.msg import LaserScan

        now = self._now_ns()
        with self.lock:
            psi = self.target - OFF if now < self.moving_until else self.target + self.rest_offset
        o, u = beam_rays(self._beams, [psi], Mounting())
        r = ray_plane_ranges(o, u, PLATE)[0]
        m = LaserScan()
        m.header.frame_id = "laser"
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(now, 1_000_000_000)
        m.angle_min, m.angle_increment = UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT
        m.angle_max = UBG_ANGLE_MIN + (UBG_BEAMS - 1) * UBG_ANGLE_INCREMENT
        m.time_increment, m.scan_time = 0.0, 0.025  # every beam at the stamp
        m.range_min, m.range_max = 0.02, 5.6
        m.ranges = array.array("f", np.where(r < 5.6, r, np.inf).tolist())
        self.scan_ns.append(now)
        self.scan_pub.publish(m)


def test_each_stop_uses_a_scan_stamped_after_the_wrist_settled_there(procs, ros):
    from action_msgs.msg import GoalStatus

    wrist = FakeWrist(ros)
    # The fake sensor is noise-free (the plane must come out exact): no noise floor here.
    procs.node("hlrf_perception", "plane_detector", params={"min_rms": 0.0})
    ros.wait_for_nodes({"plane_detector"}, procs=procs)
    det = Detect(ros)
    res = det.run(det.goal(step_deg=30.0, return_scans=True))
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    r = res.result
    assert wrist.goals == pytest.approx(np.radians(np.arange(0, 301, 30)).tolist())
    assert len(r.scans) == 11 and r.scans_used == 11
    used = [s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec for s in r.scans]
    for j, (t_scan, t_settle) in enumerate(zip(used, wrist.settle_ns, strict=True)):
        assert t_settle is not None, f"stop {j}: the next goal came before the wrist settled here"
        assert t_scan in wrist.scan_ns, f"stop {j}: a scan the sensor never sent"
        assert t_scan > t_settle, (
            f"stop {j} ({math.degrees(wrist.goals[j]):.0f} deg): the scan used is stamped "
            f"{(t_settle - t_scan) / 1e6:.1f} ms before the wrist settled"
        )
    np.testing.assert_allclose(r.wrist_angles, wrist.goals, atol=1e-12)
    # Only scans taken at rest: the noise-free plate exactly (float32 ranges: ~1e-7 rad); a
    # scan taken OFF away and placed at the target would tilt it by >= 1e-3 rad.
    assert angle_between_normals(normal_of(r.plane), PLATE.normal) < 1e-5
    assert r.plane.plane_angle == pytest.approx(R(20.0), abs=1e-5)


def test_a_stop_places_its_scan_at_the_measured_angle_not_the_commanded_one(procs, ros):
    """A wrist that settles 0.15° off each target (inside settle_tolerance, 0.2°): every scan
    must be placed at the angle the joint states measured at that stop, not at the goal's.
    The result's wrist angles are the measured ones and the noise-free plate comes out exact;
    placed at the commanded angles the plane tilts by ~0.15° (no test reached this before:
    every test wrist stopped exactly on its target)."""
    from action_msgs.msg import GoalStatus

    off = math.radians(0.15)
    wrist = FakeWrist(ros, rest_offset=off)
    procs.node("hlrf_perception", "plane_detector", params={"min_rms": 0.0})
    ros.wait_for_nodes({"plane_detector"}, procs=procs)
    res = Detect(ros).run(step_deg=30.0, timeout=120.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_SUCCEEDED, r.message
    np.testing.assert_allclose(r.wrist_angles, np.array(wrist.goals) + off, atol=1e-12)
    err = angle_between_normals(normal_of(r.plane), PLATE.normal)
    assert err < 1e-5, f"{math.degrees(err):.2e} deg off the plate"
