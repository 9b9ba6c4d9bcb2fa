"""plane_detector against sim_node (topics mode), each in its own process, over real DDS: the
plane (the whole normal against the sim's truth), the published topics, the goal checks, the
mounting it is given, and the rules of a stop (settle, the first scan after it, timeouts)."""

import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from graph_helpers import (
    MEAN_ERR_30DEG_300,
    MEAN_ERR_100DEG,
    MEAN_ERR_180DEG,
    MEAN_ERR_PROTOTYPE_30DEG,
    Detect,
    R,
    bound,
    error_deg,
    normal_of,
    start_graph,
    true_plane,
)

pytestmark = pytest.mark.graph

ROOT = Path(__file__).resolve().parents[1]


def test_detect_a_10_degree_plate_with_30_degree_steps(procs, ros):
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import PointCloud2

    from hlrf_interfaces.msg import Plane
    from hlrf_perception.conversions import cloud_points

    start_graph(procs, ros, sim_params={"plate_tilt": R(10.0), "seed": 3})
    published = {"plane": [], "pose": [], "cloud": []}
    ros.node.create_subscription(Plane, "plane", published["plane"].append, 10)
    ros.node.create_subscription(PoseStamped, "plane_pose", published["pose"].append, 10)
    ros.node.create_subscription(PointCloud2, "sweep_cloud", published["cloud"].append, 10)
    truth = true_plane(ros)
    det = Detect(ros)
    res = det.run(step_deg=30.0)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    r = res.result
    plane = r.plane
    assert r.success and r.error == ""
    # 0..300 deg in 30 deg steps: 11 scans of 114 beams, all contributing.
    assert r.scans_used == 11 and plane.num_points == 11 * 114 and plane.num_scans == 11
    assert r.scans_dropped == 0 and list(r.drop_reasons) == []
    # The whole normal against the truth, not only θn.
    assert error_deg(plane, truth) < bound(MEAN_ERR_30DEG_300)
    assert plane.header.frame_id == "wrist_link" and plane.method == "pca"
    # The measured stop angles are the planned ones (within the settle tolerance 0.2 deg).
    np.testing.assert_allclose(r.wrist_angles, np.radians(np.arange(0, 301, 30)), atol=R(0.2))
    assert r.duration > 0
    # Feedback for every scan, in order (heartbeats repeat the last one).
    assert det.collected() == list(range(0, 12))
    assert all(f.scans_total == 11 for f in det.feedback)
    ros.wait_for(
        lambda: published["plane"] and published["pose"] and published["cloud"],
        10.0,
        "the published plane",
    )
    assert published["plane"][-1].plane_angle == plane.plane_angle
    pts = cloud_points(published["cloud"][-1])
    assert pts.shape == (11 * 114, 3)
    # The cloud lies on the reported plane, to within the ±10 mm range noise.
    assert np.abs(pts @ normal_of(plane) - plane.offset).max() < 0.012
    # The pose: at the plane's point, its z axis along the normal.
    from hlrf_geometry.geometry import quaternion_matrix

    pose = published["pose"][-1].pose
    q = [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
    np.testing.assert_allclose(quaternion_matrix(q)[:, 2], normal_of(plane), atol=1e-9)
    # /plane and /plane_pose are latched: a subscriber that joins after the goal (a viewer,
    # `ros2 topic echo --once /plane`) gets the last plane; a volatile one gets nothing old.
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    late = {"latched": [], "volatile": []}
    latched = QoSProfile(
        depth=1,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        reliability=ReliabilityPolicy.RELIABLE,
    )
    ros.node.create_subscription(Plane, "plane", late["latched"].append, latched)
    ros.node.create_subscription(Plane, "plane", late["volatile"].append, 10)
    ros.wait_for(lambda: late["latched"], 10.0, "the latched /plane")
    assert late["latched"][-1].plane_angle == plane.plane_angle
    time.sleep(0.5)
    assert late["volatile"] == []


def test_two_scan_sweep_and_another_method(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, sim_params={"plate_tilt": R(20.0), "seed": 5})
    truth = true_plane(ros)
    res = Detect(ros).run(step_deg=180.0, end_deg=180.0, method="range_ml")
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert res.result.plane.num_points == 2 * 114
    assert res.result.plane.method == "range_ml"
    # range_ml is at least as accurate as PCA on this sweep (docs/estimators.md).
    assert error_deg(res.result.plane, truth) < bound(MEAN_ERR_180DEG)


BAD_GOALS = [
    ({"wrist_step": -1.0, "wrist_end": 1.0}, ["wrist_step", "-1"]),
    ({"wrist_step": -1.0, "wrist_end": 100.0}, ["wrist_end", "100"]),
    ({"wrist_step": math.nan}, ["wrist_step", "nan"]),
    ({"wrist_start": math.inf}, ["wrist_start", "inf"]),
    ({"wrist_end": R(330.0)}, ["wrist_end", "330", "upper limit"]),
    ({"wrist_start": R(100.0), "wrist_end": R(50.0)}, ["wrist_end", "before wrist_start"]),
    ({"method": "nonsense"}, ["method", "nonsense"]),
    ({"mode": "sideways"}, ["mode", "sideways"]),
    ({"mode": "continuous", "velocity": -2.0}, ["velocity", "-2"]),
    ({"mode": "continuous", "velocity": 100.0}, ["velocity", "maximum"]),
    ({"mode": "passive", "timeout": -1.0}, ["timeout"]),
    ({"round_trip": True}, ["round_trip", "continuous"]),
    ({"return_scans": True, "mode": "continuous"}, ["return_scans", "stop_and_go"]),
    ({"wrist_step": R(300.0), "wrist_end": R(100.0)}, ["single stop"]),
]


def test_bad_goals_are_refused_naming_the_field(procs, ros):
    """Each bad goal, one after the other on one detector: refused by name, and the detector
    goes on serving (the next goal is checked afresh)."""
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros)
    det = Detect(ros)
    for raw, words in BAD_GOALS:
        goal = det.goal()
        for k, v in raw.items():
            setattr(goal, k, v)
        res = det.run(goal)
        assert res.status == GoalStatus.STATUS_ABORTED, raw
        assert res.result.error == "bad_goal" and not res.result.success, raw
        for w in words:
            assert w in res.result.message, (raw, res.result.message)


def test_a_step_typed_with_four_decimals_keeps_the_last_stop_and_the_node_serves_on(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros)
    det = Detect(ros)
    bad = det.run(method="nonsense")
    assert bad.status == GoalStatus.STATUS_ABORTED
    # 30 deg typed as 0.5236 rad over 0..300 deg: ten steps overshoot 300 deg by 2e-5 rad; the
    # end stop is kept (within END_TOLERANCE) and clamped onto wrist_end.
    goal = det.goal(step_deg=0.0, end_deg=300.0)
    goal.wrist_step = 0.5236
    res = det.run(goal)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert res.result.scans_used == 11
    assert res.result.wrist_angles[-1] == pytest.approx(R(300.0), abs=R(0.2))


def test_plate_out_of_range_is_a_degenerate_sweep(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, sim_params={"plate_distance": 7.0})  # beyond DMAX 5.6 m: no returns
    res = Detect(ros).run(step_deg=100.0)
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.error == "degenerate"
    assert "degenerate sweep" in res.result.message and "0 usable points" in res.result.message


def test_no_wrist_server_aborts_with_a_reason_quickly(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, with_sim=False, detector_params={"server_wait": 2.0})
    t0 = time.monotonic()
    res = Detect(ros).run()
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.error == "no_server"
    assert "/move_wrist action server not available within 2 s" in res.result.message
    assert time.monotonic() - t0 < 2.0 + 3.0  # server_wait, plus the round trips


@pytest.mark.parametrize("mode", ["passive", "stop_and_go"])
def test_a_sim_time_detector_without_clock_aborts_naming_it(procs, ros, mode):
    """use_sim_time and no /clock: the node's clock reads 0, so no stamp check or time window
    can hold. The goal waits server_wait for the clock, then aborts saying so (its timeouts run
    on the steady clock: on the silent sim clock they would never fire)."""
    from action_msgs.msg import GoalStatus

    start_graph(
        procs,
        ros,
        with_sim=False,
        detector_params={"use_sim_time": True, "server_wait": 2.0},
    )
    t0 = time.monotonic()
    res = Detect(ros).run(mode=mode, passive_timeout=30.0, timeout=30.0)
    assert res.status == GoalStatus.STATUS_ABORTED, res.result.message
    assert res.result.error == "timeout"
    assert "the node's clock did not start within 2 s" in res.result.message
    assert "no /clock has arrived" in res.result.message
    assert time.monotonic() - t0 < 2.0 + 3.0  # server_wait, plus the round trips


def test_cancel_stops_the_sweep_and_leaves_the_wrist(procs, ros):
    from action_msgs.msg import GoalStatus
    from sensor_msgs.msg import JointState

    start_graph(procs, ros, sim_params={"wrist_max_velocity": 0.5})
    joints = []
    ros.node.create_subscription(JointState, "joint_states", joints.append, 50)
    det = Detect(ros)
    handle = det.send(step_deg=30.0)
    ros.wait_for(lambda: max([0] + det.collected()) >= 2, 30.0, "two scans")
    ros.cancel(handle)
    res = det.result(handle)
    assert res.status == GoalStatus.STATUS_CANCELED
    assert res.result.error == "canceled"
    assert max(det.collected()) < 11
    # Joint states after the result: the wrist comes to rest (the cancel reached the move).
    k = len(joints)
    ros.wait_for(
        lambda: len(joints) > k and abs(joints[-1].velocity[0]) < 1e-6, 10.0, "the wrist to stop"
    )
    stopped_at = joints[-1].position[0]
    assert stopped_at < R(300) - 1e-3  # it did not finish the sweep
    n = len(joints)
    ros.wait_for(lambda: len(joints) > n + 10, 5.0, "more joint states")
    assert joints[-1].position[0] == pytest.approx(stopped_at, abs=1e-6)  # and it stays there


def test_a_second_goal_while_one_runs_ends_busy_and_the_first_completes(procs, ros):
    """The second goal ends at once, aborted with error "busy" and a message naming the running
    goal (a goal response cannot carry a reason); the first is not disturbed."""
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros)
    det = Detect(ros)
    first = det.send(step_deg=60.0)
    assert first.accepted
    second = det.send(step_deg=60.0)
    busy = det.result(second, timeout=10.0)
    assert busy.status == GoalStatus.STATUS_ABORTED and not busy.result.success
    assert busy.result.error == "busy", busy.result.message
    assert bytes(first.goal_id.uuid).hex()[:8] in busy.result.message, busy.result.message
    res = det.result(first)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    # Free again afterwards.
    assert det.run(step_deg=150.0).status == GoalStatus.STATUS_SUCCEEDED


def test_run_time_parameter_changes_are_validated_and_applied(procs, ros):
    from action_msgs.msg import GoalStatus
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    start_graph(procs, ros)
    cli = ros.node.create_client(SetParameters, "/plane_detector/set_parameters")
    ros.wait_for(cli.service_is_ready, 20, "set_parameters")

    def set_(name, value):
        v = ParameterValue()
        if isinstance(value, str):
            v.type, v.string_value = ParameterType.PARAMETER_STRING, value
        elif isinstance(value, int):
            v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
        else:
            v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
        resp = ros.call(cli, SetParameters.Request(parameters=[Parameter(name=name, value=v)]))
        return resp.results[0]

    bad = set_("method", "nonsense")
    assert not bad.successful and "method" in bad.reason and "nonsense" in bad.reason
    bad = set_("wrist_lower_limit", 6.0)  # above the upper limit
    assert not bad.successful and "wrist_lower_limit" in bad.reason
    bad = set_("scan_timeout", -1.0)
    assert not bad.successful and "scan_timeout" in bad.reason
    assert set_("method", "range_ml").successful
    assert set_("wrist_step", 1)  # an integer for a double: accepted (rad)
    res = Detect(ros).run(step_deg=0.0, end_deg=300.0)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert res.result.plane.method == "range_ml"
    assert res.result.scans_used == 6  # 0..300 deg in steps of 1 rad: 0, 57, ..., 286 deg


def test_min_points_refuses_a_sweep_with_too_few_points(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, detector_params={"min_points": 500})
    res = Detect(ros).run(step_deg=100.0)  # 4 scans x 114 = 456 points
    assert res.status == GoalStatus.STATUS_ABORTED and res.result.error == "degenerate"
    assert "456 usable points" in res.result.message and "min_points 500" in res.result.message


# ---------------------------------------------------------------------------------------------
# The mounting the detector is given is the one it uses.


def _hardware_detector_params() -> dict:
    cfg = yaml.safe_load((ROOT / "src/hlrf_bringup/config/hardware.yaml").read_text())
    return cfg["plane_detector"]["ros__parameters"]


def test_the_prototype_geometry_of_hardware_yaml(procs, ros, tmp_path):
    """The real cell's parameter file (d = 68.7 mm) against a sim with the prototype's geometry
    (plate 580 mm away): the whole normal within the measured spread. A detector that ignored
    its mounting (115 mm default) is off by 1-2.7 deg here."""
    from action_msgs.msg import GoalStatus

    hw = _hardware_detector_params()
    assert hw["mounting_translation"] == [0.0, 0.0687, 0.0]
    params = tmp_path / "detector.yaml"
    params.write_text(yaml.safe_dump({"plane_detector": {"ros__parameters": hw}}))
    start_graph(
        procs,
        ros,
        sim_params={
            "plate_tilt": R(20.0),
            "plate_distance": 0.58,
            "mounting_translation": [0.0, 0.0687, 0.0],
            "seed": 4,
        },
        detector_args=("--ros-args", "--params-file", str(params)),
    )
    truth = true_plane(ros)
    res = Detect(ros).run(step_deg=30.0)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert error_deg(res.result.plane, truth) < bound(MEAN_ERR_PROTOTYPE_30DEG)


SKEW = {
    "mounting_translation": [0.004, 0.112, -0.003],
    "mounting_rpy": [R(-90.0 + 2.0), R(-90.0 - 1.5), R(3.0)],
}


def test_a_skewed_mounting_is_used_as_given(procs, ros):
    """Sim and detector share a mounting a few degrees and millimetres off the default: the
    normal is right; the same sweep assembled with the default mounting is not (so the check can
    fail)."""
    from action_msgs.msg import GoalStatus

    start_graph(
        procs, ros, sim_params={"plate_tilt": R(20.0), "seed": 6, **SKEW}, detector_params=SKEW
    )
    truth = true_plane(ros)
    det = Detect(ros)
    res = det.run(step_deg=100.0)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert error_deg(res.result.plane, truth) < bound(MEAN_ERR_100DEG)


def test_a_detector_with_the_wrong_mounting_is_off(procs, ros):
    from action_msgs.msg import GoalStatus

    start_graph(procs, ros, sim_params={"plate_tilt": R(20.0), "seed": 6, **SKEW})
    truth = true_plane(ros)
    res = Detect(ros).run(step_deg=100.0)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    # Negative control of the test above: the skew moves the normal well beyond the noise.
    assert error_deg(res.result.plane, truth) > bound(MEAN_ERR_100DEG)
