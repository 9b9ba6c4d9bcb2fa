"""Hand-eye geometry (Eq. 1-3) and ray-plane ranges, checked against a plain per-beam
implementation written out from the paper, and against each other."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hlrf_geometry.geometry import (
    GeometryError,
    Mounting,
    PlaneModel,
    beam_angles,
    beam_rays,
    paper_beam_count,
    plane_angle,
    ray_plane_ranges,
    rot_z,
    rpy_matrix,
    scans_to_sweep,
    to_base,
    wrist_angles,
)


def reference_point(r, a, psi, mounting):
    """Eq. 1-2 for one beam, with 4x4 matrices: W_P = Rz(psi) W_S T S_beam T [0 0 r 1]^T.

    The beam frame has its z axis along the beam: in {S} (LaserScan convention, beam in x-y at
    angle a) that is the rotation taking z to (cos a, sin a, 0).
    """
    beam_z = np.array([math.cos(a), math.sin(a), 0.0])
    beam_x = np.array([0.0, 0.0, 1.0])
    beam_y = np.cross(beam_z, beam_x)
    s_beam = np.eye(4)
    s_beam[:3, :3] = np.column_stack([beam_x, beam_y, beam_z])
    wrist = np.eye(4)
    wrist[:3, :3] = rot_z(psi)
    p = wrist @ mounting.matrix() @ s_beam @ np.array([0.0, 0.0, r, 1.0])
    return p[:3]


mountings = st.builds(
    Mounting,
    translation=st.tuples(*[st.floats(-0.2, 0.2)] * 3),
    roll=st.floats(-math.pi, math.pi),
    pitch=st.floats(-math.pi, math.pi),
    yaw=st.floats(-math.pi, math.pi),
)


def test_default_mounting_points_the_lrf_along_z_w_with_the_offset_normal_to_the_fan():
    m = Mounting()
    R = m.rotation
    np.testing.assert_allclose(R[:, 0], [0, 0, 1], atol=1e-15)  # central axis x_s -> z_w
    np.testing.assert_allclose(m.offset, [0, 0.115, 0])
    fan_normal = R[:, 2]  # z_s is normal to the scan fan
    assert abs(fan_normal @ [0, 0, 1]) < 1e-15
    assert abs(abs(fan_normal @ m.offset) - 0.115) < 1e-15  # the offset is along the fan normal
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_paper_beam_count_and_angles():
    k = paper_beam_count(math.radians(40))
    assert k == 114
    a = beam_angles(k)
    assert a.shape == (114,)
    np.testing.assert_allclose(np.diff(a), 2 * math.pi / 1024)
    assert a.mean() == pytest.approx(0.0, abs=1e-15)


def test_wrist_angles_paper_simulation_and_prototype():
    assert len(wrist_angles(math.radians(10))) == 36
    assert len(wrist_angles(math.radians(180))) == 2
    proto = wrist_angles(math.radians(30), 0.0, math.radians(300))
    assert len(proto) == 300 // 30 + 1
    assert proto[-1] == pytest.approx(math.radians(300))
    with pytest.raises(GeometryError, match="positive"):
        wrist_angles(0.0)
    with pytest.raises(GeometryError, match="before"):
        wrist_angles(0.1, 1.0, 0.5)


@settings(max_examples=40, deadline=None)
@given(mounting=mountings, seed=st.integers(0, 2**32 - 1))
def test_vectorised_sweep_matches_per_beam_reference(mounting, seed):
    rng = np.random.default_rng(seed)
    m, k = 5, 7
    psi = rng.uniform(-math.pi, math.pi, m)
    a = rng.uniform(-2.0, 2.0, (m, k))
    r = rng.uniform(0.05, 3.0, (m, k))
    sweep = scans_to_sweep(r, a, psi, mounting)
    assert len(sweep) == m * k
    ref = np.array(
        [reference_point(r[j, i], a[j, i], psi[j], mounting) for j in range(m) for i in range(k)]
    )
    np.testing.assert_allclose(sweep.points, ref, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sweep.directions, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        sweep.origins + sweep.ranges[:, None] * sweep.directions, sweep.points, atol=1e-15
    )
    assert list(sweep.scan_index) == [j for j in range(m) for _ in range(k)]


def test_invalid_readings_are_dropped_with_their_beams():
    r = np.array([[0.5, np.nan, np.inf, 0.01, 0.7, 6.0]])
    a = np.linspace(-0.2, 0.2, 6)
    sweep = scans_to_sweep(r, a, [0.0], range_min=0.02, range_max=5.6)
    np.testing.assert_array_equal(sweep.ranges, [0.5, 0.7])
    assert sweep.points.shape == sweep.origins.shape == sweep.directions.shape == (2, 3)


def test_shape_mismatch_is_a_clear_error():
    with pytest.raises(GeometryError, match="wrist angles"):
        scans_to_sweep(np.ones((3, 4)), np.zeros(4), [0.0, 1.0])
    with pytest.raises(GeometryError, match="do not match"):
        scans_to_sweep(np.ones((2, 4)), np.zeros(5), [0.0, 1.0])


@settings(max_examples=40, deadline=None)
@given(
    mounting=mountings,
    tilt=st.floats(0, 0.7),
    dist=st.floats(0.3, 2.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_ray_plane_ranges_land_on_the_plane(mounting, tilt, dist, seed):
    rng = np.random.default_rng(seed)
    plane = PlaneModel.paper(tilt, dist)
    psi = rng.uniform(-math.pi, math.pi, 4)
    a = beam_angles(50)
    o, u = beam_rays(a, psi, mounting)
    r = ray_plane_ranges(o, u, plane)
    hit = np.isfinite(r)
    pts = np.broadcast_to(o, u.shape)[hit] + r[hit][:, None] * u[hit]
    np.testing.assert_allclose(pts @ plane.normal, plane.offset, atol=1e-12)
    assert (r[hit] > 0).all()
    # Misses are rays pointing away from (or along) the plate.
    away = (u @ plane.normal) * (plane.offset - np.broadcast_to(o, u.shape) @ plane.normal)
    assert (away[~hit] <= 1e-12).all()


def test_paper_plate_geometry():
    plane = PlaneModel.paper(math.radians(20), 0.8)
    assert plane_angle(plane.normal) == pytest.approx(math.radians(20))
    assert plane.normal[2] < 0  # points back toward the wrist
    assert plane.normal @ [0, 0, 0.8] == pytest.approx(plane.offset)
    # Straight down the wrist axis the range is the stand-off.
    r = ray_plane_ranges(np.zeros((1, 3)), np.array([[0, 0, 1.0]]), plane)
    assert r[0] == pytest.approx(0.8)


def test_to_base_applies_the_robot_pose():
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(0.1, -0.2, 0.3)
    t[:3, 3] = [1.0, 2.0, 0.5]
    pts = np.random.default_rng(0).normal(size=(10, 3))
    out = to_base(pts, t)
    ref = (t @ np.c_[pts, np.ones(10)].T).T[:, :3]
    np.testing.assert_allclose(out, ref, atol=1e-14)
    sweep = scans_to_sweep(np.full((2, 3), 0.8), np.zeros(3), [0.0, 1.0])
    sb = sweep.transformed(t)
    assert sb.frame_id == "base_link"
    np.testing.assert_allclose(sb.points, to_base(sweep.points, t))
    np.testing.assert_allclose(
        sb.origins + sb.ranges[:, None] * sb.directions, sb.points, atol=1e-14
    )


def test_bad_mounting_is_rejected():
    with pytest.raises(GeometryError, match="translation"):
        Mounting(translation=(0, float("nan"), 0))
    with pytest.raises(GeometryError, match="roll"):
        Mounting(roll=float("inf"))
