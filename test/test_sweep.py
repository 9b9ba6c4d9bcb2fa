"""Sweep planning, scan cropping and assembly (the plane detector's pure core), and the
conversions to ROS messages."""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import (
    UBG_ANGLE_INCREMENT,
    Mounting,
    PlaneModel,
    angle_between_normals,
    beam_rays,
    quaternion_matrix,
    quaternion_z_to,
    ray_plane_ranges,
)
from hlrf_perception.plane_fit import pca_fit
from hlrf_perception.sweep import SweepAssembler, SweepError, central_beams, plan_wrist_angles

# A full UBG-04LX-F01 scan: steps 44..725 of 1024, front step 384 (scip2.md).
UBG_ANGLE_MIN = (44 - 384) * UBG_ANGLE_INCREMENT
UBG_BEAMS = 725 - 44 + 1


def full_scan(plane, wrist, mounting=Mounting()):
    a = UBG_ANGLE_MIN + UBG_ANGLE_INCREMENT * np.arange(UBG_BEAMS)
    o, u = beam_rays(a, [wrist], mounting)
    return ray_plane_ranges(o, u, plane)[0]


def test_plan_the_prototype_and_two_scan_sweeps():
    np.testing.assert_allclose(
        plan_wrist_angles(0, math.radians(300), math.radians(30)),
        np.radians(np.arange(0, 301, 30)),
    )
    assert len(plan_wrist_angles(0, math.pi, math.pi)) == 2
    assert (
        len(plan_wrist_angles(0, math.radians(300), math.radians(180))) == 2
    )  # 0, 180; 360 is beyond the end
    assert len(plan_wrist_angles(0.3, 0.3, 0.1)) == 1


@pytest.mark.parametrize(
    "args,msg",
    [
        ((0.0, 1.0, 0.0), "wrist_step must be > 0"),
        ((0.0, 1.0, -0.1), "wrist_step must be > 0"),
        ((1.0, 0.0, 0.1), "before wrist_start"),
        ((0.0, float("nan"), 0.1), "wrist_end must be finite"),
    ],
)
def test_bad_sweep_requests_say_what_is_wrong(args, msg):
    with pytest.raises(SweepError, match=msg):
        plan_wrist_angles(*args)


def test_sweep_outside_the_soft_limits_is_refused():
    with pytest.raises(SweepError, match="leaves the wrist limits"):
        plan_wrist_angles(0.0, math.radians(330), math.radians(30), 0.0, math.radians(300))


def test_central_beams_keep_114_beams_around_the_axis():
    idx = central_beams(UBG_BEAMS, UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT, math.radians(40))
    assert len(idx) == 114
    angles = UBG_ANGLE_MIN + UBG_ANGLE_INCREMENT * idx
    assert abs(angles.mean()) <= UBG_ANGLE_INCREMENT / 2 + 1e-12
    assert angles[-1] - angles[0] == pytest.approx(113 * UBG_ANGLE_INCREMENT)
    assert np.all(np.diff(idx) == 1)


def test_central_beams_errors():
    with pytest.raises(SweepError, match="needs"):
        central_beams(50, -0.1, 0.004, math.radians(40))
    with pytest.raises(SweepError, match="outside the scan"):
        central_beams(200, 0.1, 0.004, math.radians(40))  # a scan that does not contain the axis
    with pytest.raises(SweepError, match="angle_increment"):
        central_beams(200, -0.1, 0.0, math.radians(40))


@pytest.mark.parametrize("tilt_deg", [0.0, 15.0, 30.0])
def test_assembled_full_scans_give_the_plane(tilt_deg):
    plane = PlaneModel.paper(math.radians(tilt_deg))
    asm = SweepAssembler()
    for psi in plan_wrist_angles(0, math.radians(300), math.radians(30)):
        kept = asm.add_scan(
            full_scan(plane, psi), UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT, psi, 0.02, 5.6
        )
        assert kept == 114
    sweep = asm.sweep()
    assert len(sweep) == 11 * 114
    est = pca_fit(sweep.points, viewpoint=sweep.origins.mean(axis=0))
    assert angle_between_normals(est.normal, plane.normal) < 1e-9


def test_out_of_range_beams_are_dropped_and_mismatched_scans_refused():
    plane = PlaneModel.paper(0.2)
    asm = SweepAssembler(range_max=0.85)  # cuts the outer beams of the fan
    r = full_scan(plane, 0.0)
    kept = asm.add_scan(r, UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT, 0.0)
    idx = central_beams(UBG_BEAMS, UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT, asm.scan_angle)
    assert kept == int(np.count_nonzero(r[idx] <= 0.85)) and 0 < kept < 114
    assert len(asm.sweep()) == kept
    with pytest.raises(SweepError, match="earlier scans kept"):
        asm.add_scan(r[:600], UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT * 1.5, 0.5)
    with pytest.raises(SweepError, match="finite"):
        asm.add_scan(r, UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT, float("nan"))
    with pytest.raises(SweepError, match="no scans"):
        SweepAssembler().sweep()


@pytest.mark.parametrize("v", [(0, 0, 1), (0, 0, -1), (0.3, -0.2, -0.9), (1, 0, 0), (0, -1, 1e-9)])
def test_quaternion_takes_z_to_the_normal(v):
    v = np.asarray(v, dtype=float) / np.linalg.norm(v)
    q = quaternion_z_to(v)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    R = quaternion_matrix(q)
    np.testing.assert_allclose(R @ [0, 0, 1], v, atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_messages_carry_the_estimate():
    from std_msgs.msg import Header

    from hlrf_perception.conversions import (
        cloud_points,
        plane_marker,
        plane_msg,
        plane_pose,
        sweep_cloud,
    )

    plane = PlaneModel.paper(math.radians(12))
    asm = SweepAssembler()
    for psi in plan_wrist_angles(0, math.radians(300), math.radians(60)):
        asm.add_scan(full_scan(plane, psi), UBG_ANGLE_MIN, UBG_ANGLE_INCREMENT, psi)
    sweep = asm.sweep()
    est = pca_fit(sweep.points)
    h = Header(frame_id="wrist_link")
    m = plane_msg(est, h)
    assert m.header.frame_id == "wrist_link"
    np.testing.assert_allclose([m.normal.x, m.normal.y, m.normal.z], est.normal)
    assert m.plane_angle == pytest.approx(math.radians(12))
    assert list(m.eigenvalues) == pytest.approx(list(est.eigenvalues))
    assert m.num_points == len(sweep) and m.method == "pca"
    pose = plane_pose(est, h).pose
    R = quaternion_matrix(
        [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
    )
    np.testing.assert_allclose(R[:, 2], est.normal, atol=1e-12)
    cloud = sweep_cloud(sweep.points, sweep.scan_index, sweep.ranges, h)
    assert cloud.width == len(sweep) and cloud.point_step == 20
    np.testing.assert_allclose(cloud_points(cloud), sweep.points, atol=1e-6)  # float32
    mk = plane_marker(est, h)
    assert mk.pose == pose and mk.scale.z < mk.scale.x
