"""The manipulator model behind /align_tool (hlrf_sim.manipulator): Em exactly as configured,
stand-off kept, refusals, and the LRF seeing the moved plate (hlrf_sim.sim)."""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import angle_between_normals, plane_angle
from hlrf_sim.manipulator import AlignmentError, ManipulatorModel, rotation_between
from hlrf_sim.sim import SimConfig, Simulation
from hlrf_sim.world import Plate

EM = math.radians(3.0)


def standoff(plate):
    """Distance from the wrist origin to the plate along z_w."""
    return plate.plane.offset / plate.normal[2]


@pytest.mark.parametrize("tilt_deg", [0.0, 5.0, 10.0, 20.0, 30.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fixed_em_leaves_exactly_em_between_the_new_wrist_axis_and_the_plate_normal(
    tilt_deg, seed
):
    plate = Plate.paper(math.radians(tilt_deg), 0.8)
    arm = ManipulatorModel(plate, em=EM, em_mode="fixed", seed=seed)
    res = arm.align(plate.normal)
    assert res.success, res.message
    assert res.rotation == pytest.approx(math.radians(tilt_deg), abs=1e-12)
    assert res.error == EM
    assert plane_angle(arm.plate.normal) == pytest.approx(EM, abs=1e-9)
    assert standoff(arm.plate) == pytest.approx(0.8, abs=1e-12)


def test_without_em_the_wrist_axis_ends_exactly_on_the_normal_and_keeps_the_stand_off():
    plate = Plate.paper(math.radians(25), 0.8)
    pivot = np.array([0.0, 0.0, 0.8])
    arm = ManipulatorModel(plate, em=0.0)
    res = arm.align(plate.normal)
    assert res.success
    np.testing.assert_allclose(arm.plate.normal, [0, 0, -1], atol=1e-12)
    assert standoff(arm.plate) == pytest.approx(0.8, abs=1e-12)
    # the pivot is a plate point that does not move: it is the plate centre here
    np.testing.assert_allclose(res.pivot, pivot)
    np.testing.assert_allclose(arm.plate.center, pivot, atol=1e-12)


def test_the_error_direction_is_random_and_uniform_mode_spreads_the_magnitude():
    normals = []
    for seed in range(40):
        plate = Plate.paper(math.radians(10), 0.8)
        arm = ManipulatorModel(plate, em=EM, seed=seed)
        arm.align(plate.normal)
        normals.append(arm.plate.normal)
    normals = np.array(normals)
    # all 3 deg from -z, but in different directions: their horizontal parts point all around
    az = np.arctan2(normals[:, 1], normals[:, 0])
    assert np.ptp(np.sort(az)) > math.radians(300)
    errs = []
    for seed in range(400):
        plate = Plate.paper(math.radians(10), 0.8)
        arm = ManipulatorModel(plate, em=EM, em_mode="uniform", seed=seed)
        res = arm.align(plate.normal)
        errs.append(plane_angle(arm.plate.normal))
        assert res.error == pytest.approx(errs[-1], abs=1e-9)
    errs = np.array(errs)
    assert errs.max() <= EM + 1e-12
    # uniform on [0, Em]: mean Em/2 +- 5 standard errors (Em / sqrt(12 n))
    assert abs(errs.mean() - EM / 2) < 5 * EM / math.sqrt(12 * len(errs))


def test_rotations_above_the_limit_are_refused_and_change_nothing():
    plate = Plate.paper(math.radians(50), 0.8)
    arm = ManipulatorModel(plate, max_rotation=math.radians(45))
    res = arm.align(plate.normal)
    assert not res.success and "exceeds" in res.message and "45.000" in res.message
    assert res.rotation == pytest.approx(math.radians(50))
    assert arm.plate is plate


@pytest.mark.parametrize("bad", [[0, 0, 0], [math.nan, 0, 1], [1, 2], "up"])
def test_bad_normals_are_refused_with_a_message(bad):
    plate = Plate.paper(0.1, 0.8)
    arm = ManipulatorModel(plate)
    res = arm.align(bad)
    assert not res.success and res.message
    assert arm.plate is plate


@pytest.mark.parametrize("scale", [1e-300, 1e-3, 1e300])
def test_any_finite_length_of_the_normal_gives_the_same_motion(scale):
    # (0, 0, 1e300) once overflowed to NaN inside the norm (pytest.ini makes the warning fail).
    plate = Plate.paper(math.radians(12), 0.8)
    a, b = ManipulatorModel(plate, seed=5, em=0.0), ManipulatorModel(plate, seed=5, em=0.0)
    ra, rb = a.align(plate.normal), b.align(np.asarray(plate.normal) * scale)
    assert ra.success and rb.success, rb.message
    np.testing.assert_allclose(a.plate.normal, b.plate.normal, atol=1e-15)


def test_either_sign_of_the_normal_gives_the_same_motion():
    plate = Plate.paper(math.radians(12), 0.8)
    a, b = ManipulatorModel(plate, seed=5), ManipulatorModel(plate, seed=5)
    a.align(plate.normal)
    b.align(-plate.normal)
    np.testing.assert_allclose(a.plate.normal, b.plate.normal, atol=1e-15)


def test_bad_settings_are_refused():
    with pytest.raises(AlignmentError, match="em_mode"):
        ManipulatorModel(Plate.paper(0, 0.8), em_mode="gaussian")
    with pytest.raises(AlignmentError):
        ManipulatorModel(Plate.paper(0, 0.8), em=-1.0)


def test_rotation_between_takes_a_onto_b():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = rng.normal(size=3), rng.normal(size=3)
        r = rotation_between(a, b)
        np.testing.assert_allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-12)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)


def test_after_alignment_the_lrf_sees_the_moved_plate():
    sim = Simulation(
        SimConfig(plate_tilt=math.radians(20), noise="none", em=0.0, plate_size=(0.0, 0.0))
    )
    res = sim.align(sim.plate.normal)
    assert res.success
    # the plate is now square to z_w at 0.8 m: beam a of the default mounting reads 0.8 / cos a
    a = sim.spec.beam_angles()
    r = sim.lrf.scan(0.0)
    hit = np.cos(a) > 0.8 / 5.6
    np.testing.assert_allclose(r[hit], 0.8 / np.cos(a[hit]), atol=1e-9)
    # and with Em the plate the LRF sees is 3 degrees off
    sim = Simulation(SimConfig(plate_tilt=math.radians(20), noise="none", seed=3))
    sim.align(sim.plate.normal)
    assert plane_angle(sim.lrf.plate.normal) == pytest.approx(EM, abs=1e-9)
    assert angle_between_normals(sim.lrf.plate.normal, sim.manipulator.plate.normal) == 0.0
