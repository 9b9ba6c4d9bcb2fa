"""Faults and bad input through the real graph (issue 9): rogue publishers, most beams lost, peers
stopped with SIGINT or killed with SIGKILL, the detector itself stopped mid-goal. Never a wrong
plane reported as success, never a goal left unanswered."""

import array
import math
import signal
import time

import pytest

from graph_helpers import MEAN_ERR_30DEG_300, Detect, R, bound, error_deg, start_graph, true_plane

pytestmark = pytest.mark.graph


def rogue_scans(ros, make, rate=100.0):
    """Publishes make() as /scan at ``rate`` Hz from the test's node (a second publisher)."""
    from sensor_msgs.msg import LaserScan

    pub = ros.node.create_publisher(LaserScan, "scan", 10)

    def tick():
        m = make()
        m.header.stamp = ros.node.get_clock().now().to_msg()
        pub.publish(m)

    return ros.in_executor(lambda: ros.node.create_timer(1.0 / rate, tick))


def ubg_scan(n=682, frame="laser", value=0.8):
    from sensor_msgs.msg import LaserScan

    m = LaserScan()
    m.header.frame_id = frame
    m.angle_min, m.angle_increment = -2.0862138, 2 * math.pi / 1024
    m.angle_max = m.angle_min + 681 * m.angle_increment
    m.time_increment, m.scan_time = 0.025 / 1024, 0.025
    m.range_min, m.range_max = 0.02, 5.6
    m.ranges = array.array("f", [value] * n)
    return m


@pytest.mark.parametrize(
    "make",
    [
        lambda: ubg_scan(n=2000),
        lambda: ubg_scan(n=100_000),
        lambda: ubg_scan(frame=""),
        lambda: ubg_scan(frame="other_laser"),
    ],
    ids=["2000-ranges", "100000-ranges", "empty-frame", "wrong-frame"],
)
def test_rogue_scans_from_a_second_publisher_end_the_goal_as_a_conflict(procs, ros, make):
    """A second /scan publisher, even of malformed scans the checks would drop: one sensor,
    one source; the goal ends as a conflict naming /scan and both publishers, never a plane."""
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, sim_params={"plate_tilt": R(20.0), "seed": 1})
    rogue_scans(ros, make)
    res = Detect(ros).run(step_deg=30.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED and not r.success, r.message
    assert r.error == "conflict", r.message
    assert "/scan" in r.message and "more than one publisher" in r.message, r.message
    assert "/sim_node" in r.message and "/hlrf_test_client" in r.message, r.message


def test_joint_states_from_a_second_publisher_stamped_hours_ahead_are_a_conflict(procs, ros):
    """A second source of the wrist joint (here stamped hours ahead, so dropped as well): the
    goal ends as a conflict naming /joint_states, never a plane."""
    from action_msgs.msg import GoalStatus
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState

    start_graph(procs, ros, sim_params={"plate_tilt": R(10.0), "seed": 2})
    pub = ros.node.create_publisher(JointState, "joint_states", 10)

    def tick():
        m = JointState()
        now = ros.node.get_clock().now().nanoseconds + 7200 * 10**9
        m.header.stamp = Time(sec=now // 10**9, nanosec=now % 10**9)
        m.name, m.position, m.velocity = ["wrist_joint"], [1.0], [0.0]
        pub.publish(m)

    ros.in_executor(lambda: ros.node.create_timer(0.01, tick))
    res = Detect(ros).run(step_deg=30.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED and r.error == "conflict", r.message
    assert "/joint_states" in r.message and "more than one publisher" in r.message, r.message


def test_joint_states_of_other_joints_from_another_publisher_are_fine(procs, ros):
    """A cell's robot driver publishes its own joints on /joint_states too: a second publisher
    that does not name the wrist joint is no conflict, and the plane is right."""
    from action_msgs.msg import GoalStatus
    from sensor_msgs.msg import JointState

    start_graph(procs, ros, sim_params={"plate_tilt": R(10.0), "seed": 2})
    truth = true_plane(ros)
    pub = ros.node.create_publisher(JointState, "joint_states", 10)

    def tick():
        m = JointState()
        m.header.stamp = ros.node.get_clock().now().to_msg()
        m.name, m.position, m.velocity = ["shoulder", "elbow"], [0.1, 0.2], [0.0, 0.0]
        pub.publish(m)

    ros.in_executor(lambda: ros.node.create_timer(0.01, tick))
    res = Detect(ros).run(step_deg=30.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_SUCCEEDED, r.message
    assert error_deg(r.plane, truth) < bound(MEAN_ERR_30DEG_300)


def test_a_sweep_with_most_beams_lost_is_refused_as_unsound(procs, ros):
    from action_msgs.msg import GoalStatus

    # 90 % of the beams that hit the plate read a SCIP error code (NaN / inf on /scan).
    start_graph(procs, ros, sim_params={"plate_tilt": R(10.0), "dropout_rate": 0.9})
    res = Detect(ros).run(step_deg=30.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED and not r.success
    assert r.error == "unsound"
    assert "of the 1254 beams aimed at the plate gave a range" in r.message
    assert r.plane.num_points < 0.5 * 1254  # the refused plane comes back for diagnosis


def test_a_flood_of_all_nan_scans_never_yields_a_wrong_success(procs, ros):
    """All-NaN scans at 200 Hz from a second /scan publisher: a conflict, never a plane."""
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, sim_params={"plate_tilt": R(20.0), "seed": 3})
    rogue_scans(ros, lambda: ubg_scan(value=math.nan), rate=200.0)
    res = Detect(ros).run(step_deg=30.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED and r.error == "conflict", r.message


# ---------------------------------------------------------------------------------------------
# Peers that stop, and the detector itself stopped mid-goal.


def wait_exit(p, timeout):
    t0 = time.monotonic()
    try:
        code = p.proc.wait(timeout)
    except Exception:
        return None, timeout
    return code, time.monotonic() - t0


def test_ctrl_c_to_the_detector_mid_sweep_answers_the_goal_and_exits_within_2_s(procs, ros):
    from action_msgs.msg import GoalStatus
    from sensor_msgs.msg import JointState

    procs.node("hlrf_sim", "sim_node", params={"wrist_max_velocity": 0.5})
    det_p = procs.node("hlrf_perception", "plane_detector")
    ros.wait_for_nodes({"sim_node", "plane_detector"}, procs=procs)
    joints = []
    ros.node.create_subscription(JointState, "joint_states", joints.append, 50)
    det = Detect(ros)
    handle = det.send(step_deg=30.0)
    ros.wait_for(lambda: max([0] + det.collected()) >= 2, 30.0, "two scans")
    ros.wait_for(lambda: joints and abs(joints[-1].velocity[0]) > 0.1, 10.0, "a move")
    t0 = time.monotonic()
    det_p.proc.send_signal(signal.SIGINT)
    res = det.result(handle, timeout=2.0)
    assert time.monotonic() - t0 < 2.0
    assert res.status == GoalStatus.STATUS_ABORTED
    assert (
        res.result.error == "shutdown" and "plane_detector is shutting down" in res.result.message
    )
    code, dt = wait_exit(det_p, 2.0)
    assert code == 0 and time.monotonic() - t0 < 2.0, (code, det_p.output())
    assert "exception" not in det_p.output().lower(), det_p.output()
    # The move it had started was canceled: the wrist comes to rest short of its target.
    k = len(joints)
    ros.wait_for(
        lambda: len(joints) > k and abs(joints[-1].velocity[0]) < 1e-6, 10.0, "the wrist to stop"
    )


def test_sim_stopped_mid_move_aborts_the_sweep_at_once_naming_it(procs, ros):
    from action_msgs.msg import GoalStatus

    sim = procs.node("hlrf_sim", "sim_node", params={"wrist_max_velocity": 0.3})
    procs.node("hlrf_perception", "plane_detector")
    ros.wait_for_nodes({"sim_node", "plane_detector"}, procs=procs)
    det = Detect(ros)
    handle = det.send(step_deg=30.0)
    ros.wait_for(lambda: max([0] + det.collected()) >= 1, 30.0, "the first scan")
    time.sleep(0.3)  # into the second move (30 deg at 0.3 rad/s takes ~1.8 s)
    t0 = time.monotonic()
    sim.proc.send_signal(signal.SIGINT)
    res = det.result(handle, timeout=5.0)
    assert time.monotonic() - t0 < 3.0
    assert res.status == GoalStatus.STATUS_ABORTED
    assert "sim_node is shutting down" in res.result.message, res.result.message
    assert wait_exit(sim, 2.0)[0] == 0


def test_sim_killed_mid_sweep_is_noticed_within_3_s(procs, ros):
    from action_msgs.msg import GoalStatus

    sim = procs.node("hlrf_sim", "sim_node", params={"wrist_max_velocity": 0.3})
    procs.node("hlrf_perception", "plane_detector")
    ros.wait_for_nodes({"sim_node", "plane_detector"}, procs=procs)
    det = Detect(ros)
    handle = det.send(step_deg=30.0)
    ros.wait_for(lambda: max([0] + det.collected()) >= 1, 30.0, "the first scan")
    time.sleep(0.3)
    t0 = time.monotonic()
    sim.proc.send_signal(signal.SIGKILL)
    res = det.result(handle, timeout=10.0)
    assert time.monotonic() - t0 < 3.0
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.error == "peer_lost"
    assert "/joint_states" in res.result.message and "/move_wrist" in res.result.message


def test_joint_states_stopping_mid_continuous_sweep_abort_it_naming_them(procs, ros):
    from action_msgs.msg import GoalStatus

    # The sim stops /joint_states for 0.4 s, 0.8 s into each move (shorter than joint_timeout:
    # only the gap in the stream shows it).
    start_graph(procs, ros, sim_params={"plate_tilt": R(20.0), "fault_joint_pause": [0.8, 0.4]})
    res = Detect(ros).run(mode="continuous", velocity=2.0)
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED, r.message
    assert "/joint_states stream stopped mid-sweep" in r.message and r.error == "peer_lost"


def test_no_wrist_at_all_for_a_continuous_sweep(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, with_sim=False, detector_params={"server_wait": 1.0})
    res = Detect(ros).run(mode="continuous", velocity=1.0)
    assert res.status == GoalStatus.STATUS_ABORTED and res.result.error == "no_server"
