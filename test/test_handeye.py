"""Hand-eye calibration of the LRF mounting (hlrf_perception.handeye) against sweeps simulated
with a known TRUE mounting by the sim's own LrfModel (hlrf_sim.handeye_sim): recovery, the
analytic Jacobian, the covariance, observability reports, outliers, the YAML file, bad input."""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import (
    UBG_ANGLE_INCREMENT,
    GeometryError,
    Mounting,
    PlaneModel,
    angle_between_normals,
    beam_angles,
    rpy_from_matrix,
    rpy_matrix,
    wrist_angles,
)
from hlrf_perception import handeye as he
from hlrf_perception.fit_common import tangent_basis
from hlrf_perception.handeye import common as he_common
from hlrf_perception.handeye import solver as he_solver
from hlrf_sim.handeye_sim import plate_in_wrist, sweeps_at_poses
from hlrf_sim.noise import GaussianNoise, NoNoise, Outliers, UniformNoise
from hlrf_sim.world import LrfModel, Plate

NOMINAL = Mounting()
DEG = math.radians(1.0)
# The error: 1 deg in roll, pitch and yaw, 3 mm along each axis.
TRUE = Mounting(
    translation=(0.003, 0.115 + 0.003, 0.003),
    roll=NOMINAL.roll + DEG,
    pitch=NOMINAL.pitch + DEG,
    yaw=NOMINAL.yaw + DEG,
)
PLATE_B = Plate.paper(0.0, 0.8, size=(2.0, 2.0))  # fixed in {B}; {B} = the reference wrist pose
FAN40 = beam_angles(114)
FAN120 = beam_angles(int(round(math.radians(120.0) / UBG_ANGLE_INCREMENT)))
PSI30 = wrist_angles(math.radians(30.0), 0.0, math.radians(300.0))  # 11 scans: small, fast
LOOSE = he.Resolution(translation=0.005, angle=math.radians(0.5))  # every direction counts


def poses(tilt_deg=30.0, standoffs=(0.5, 1.1)):
    return he.propose_pose_set(
        np.eye(4), PLATE_B.plane, tilt=math.radians(tilt_deg), standoffs=list(standoffs)
    )


def true_params():
    return he.params_from_mounting(TRUE, NOMINAL)


def sweeps(noise=NoNoise(), seed=0, fan=FAN40, psi=PSI30, outliers=Outliers(), pose_set=None):
    return sweeps_at_poses(
        PLATE_B,
        poses() if pose_set is None else pose_set,
        TRUE,
        noise=noise,
        outliers=outliers,
        seed=seed,
        beam_angles=fan,
        wrist_angles_=psi,
    )


# ---------------------------------------------------------------------------------------------
# Recovery


def test_noise_free_sweeps_recover_every_mounting_parameter_and_the_plate():
    res = he.calibrate_mounting(sweeps(), NOMINAL, noise_sigma=1e-4)
    assert res.observable and res.unobservable == []
    err = res.params - true_params()
    assert np.all(np.abs(err[:3]) < 1e-9), err  # m
    assert np.all(np.abs(err[3:]) < 1e-9), err  # rad
    np.testing.assert_allclose(res.mounting.rotation, TRUE.rotation, atol=1e-9)
    np.testing.assert_allclose(res.mounting.offset, TRUE.offset, atol=1e-9)
    # Roll/pitch/yaw themselves: well defined 1 deg off the gimbal lock, amplified ~57x there.
    rpy = np.array([res.mounting.roll, res.mounting.pitch, res.mounting.yaw])
    np.testing.assert_allclose(rpy, [TRUE.roll, TRUE.pitch, TRUE.yaw], atol=1e-7)
    assert angle_between_normals(res.plate.normal, PLATE_B.plane.normal) < 1e-9
    assert abs(abs(res.plate.offset) - abs(PLATE_B.plane.offset)) < 1e-9
    assert res.rms_residual < 1e-9


def test_the_nominal_start_is_far_from_the_truth_so_recovery_means_something():
    e0, _ = he.residuals_and_jacobian(
        he_common._stack(sweeps(), 0.02, 5.6),
        np.concatenate([NOMINAL.offset, np.zeros(3)]),
        NOMINAL.rotation,
        PLATE_B.plane,
    )
    assert np.sqrt(np.mean(e0**2)) > 0.005  # the 1 deg / 3 mm error shows as >= 5 mm rms


# ---------------------------------------------------------------------------------------------
# The analytic Jacobian


def _fd_jacobian(beams, theta, r0, plate, h=1e-6):
    e1, e2 = tangent_basis(plate.normal)

    def res(t=theta, pl=plate):
        return he.residuals_and_jacobian(beams, t, r0, pl, want_jacobian=False)[0]

    cols = []
    for i in range(6):
        d = np.zeros(6)
        d[i] = h
        cols.append((res(theta + d) - res(theta - d)) / (2 * h))
    for ev in (e1, e2):
        planes = []
        for sgn in (1, -1):
            n = plate.normal + sgn * h * ev
            planes.append(PlaneModel(normal=n / np.linalg.norm(n), offset=plate.offset))
        cols.append((res(pl=planes[0]) - res(pl=planes[1])) / (2 * h))
    up, down = (PlaneModel(plate.normal, plate.offset + s * h) for s in (1, -1))
    cols.append((res(pl=up) - res(pl=down)) / (2 * h))
    return np.column_stack(cols)


def test_analytic_jacobian_matches_central_differences_away_from_the_nominal():
    beams = he_common._stack(sweeps(), 0.02, 5.6)
    # A rotation vector of ~2 deg, so the SO(3) left Jacobian is not the identity.
    theta = true_params() + np.array([1e-3, -2e-3, 1e-3, 0.01, -0.02, 0.015])
    plate = PlaneModel.from_point_normal([0.01, 0.02, 0.81], [0.05, -0.03, -1.0])
    _, jac = he.residuals_and_jacobian(beams, theta, NOMINAL.rotation, plate)
    fd = _fd_jacobian(beams, theta, NOMINAL.rotation, plate)
    # Central differences with h = 1e-6 are good to ~1e-9 of a column here; the terms a wrong
    # Jacobian would miss (e.g. J_l = I: ~1% of the rotation columns) are far above that.
    rel = np.max(np.abs(jac - fd), axis=0) / np.max(np.abs(fd), axis=0)
    assert np.all(rel < 1e-6), rel


def test_so3_exp_log_and_left_jacobian_agree_with_each_other():
    rng = np.random.default_rng(3)
    for _ in range(20):
        axis = rng.normal(size=3)
        r = axis / np.linalg.norm(axis) * rng.uniform(1e-8, 3.0)  # |r| < pi: log is unique
        np.testing.assert_allclose(he.so3_log(he.so3_exp(r)), r, rtol=1e-9, atol=1e-15)
        dr = rng.normal(size=3) * 1e-7
        lhs = he.so3_exp(r + dr) @ he.so3_exp(r).T  # exp([J_l dr]x) to first order
        w = he.so3_log(lhs)
        np.testing.assert_allclose(w, he.so3_left_jacobian(r) @ dr, rtol=1e-5, atol=1e-14)


def test_rpy_from_matrix_round_trips_including_the_gimbal_lock_of_the_default_mounting():
    rng = np.random.default_rng(4)
    cases = [(NOMINAL.roll, NOMINAL.pitch, NOMINAL.yaw), (0.3, math.pi / 2, -0.2)]
    cases += [tuple(rng.uniform(-3, 3, 3) * [1, 0.5, 1]) for _ in range(50)]
    cases += [(0.1, -math.pi / 2 + 1e-9, 0.4)]
    for rpy in cases:
        r = rpy_matrix(*rpy)
        back = rpy_matrix(*rpy_from_matrix(r))
        assert np.max(np.abs(back - r)) < 1e-14, rpy
    # At the lock only yaw + roll (pitch -90) is defined: the hint picks yaw.
    roll, pitch, yaw = rpy_from_matrix(NOMINAL.rotation, yaw_at_lock=0.25)
    assert yaw == 0.25 and abs(pitch + math.pi / 2) < 1e-15
    with pytest.raises(GeometryError):
        rpy_from_matrix(np.eye(2))


# ---------------------------------------------------------------------------------------------
# Covariance against a Monte Carlo


@pytest.mark.slow
def test_covariance_matches_the_spread_of_a_small_monte_carlo():
    trials = 30
    errs, stds = [], []
    for seed in range(trials):
        res = he.calibrate_mounting(
            sweeps(GaussianNoise(0.005), seed=seed), NOMINAL, noise_sigma=0.005, resolution=LOOSE
        )
        assert res.observable
        errs.append(res.params - true_params())
        stds.append(res.std)
    errs, stds = np.array(errs), np.array(stds)
    ratio = errs.std(axis=0, ddof=1) / stds.mean(axis=0)
    # 30 samples: the sample std is within ~13 % (1 sigma) of the true one; 0.6..1.5 is beyond
    # 3 sigma either way, and a covariance without the sigma_hat^2 factor is off by 4e4.
    assert np.all((ratio > 0.6) & (ratio < 1.5)), ratio
    # And no bias beyond 4 standard errors of the mean.
    assert np.all(np.abs(errs.mean(axis=0)) < 4 * stds.mean(axis=0) / math.sqrt(trials))


# ---------------------------------------------------------------------------------------------
# Observability


def test_a_single_sweep_is_reported_unable_to_see_z_and_the_rotation_about_z_w():
    plate = Plate.paper(math.radians(20.0), 0.8)  # tilted, so x and y are visible
    o = he.observability([np.eye(4)], plate.plane, wrist_angles=PSI30)
    assert not o.observable
    assert o.unobservable[:2] == ("z", "rotation_about_z_w")
    # The two are exact: numerically zero singular values.
    assert np.sum(o.singular_values <= 1e-9 * o.singular_values.max()) == 2
    assert "rotation_about_z_w" in o.reason and "z (" in o.reason


def test_a_single_sweep_of_a_plate_square_to_z_w_cannot_see_x_and_y_either():
    o = he.observability([np.eye(4)], PLATE_B.plane, wrist_angles=PSI30)
    assert {"z", "rotation_about_z_w", "x", "y"} <= set(o.unobservable)


def test_the_recommended_pose_set_is_observable_and_small_tilts_with_the_paper_fan_are_not():
    ok = he.observability(poses(40.0), PLATE_B, beam_angles=FAN120)
    assert ok.observable, ok.reason
    assert np.all(ok.std < 1.0)
    weak = he.observability(
        he.propose_pose_set(np.eye(4), PLATE_B.plane, tilt=math.radians(15.0), standoffs=[0.8]),
        PLATE_B,
        beam_angles=FAN40,
    )
    assert not weak.observable
    assert "z" in weak.unobservable  # seen only through 1 - cos(15 deg) = 3.4 %
    assert "larger tilts" in weak.reason and "two stand-offs" in weak.reason
    # The same check from the finite plate object (only beams that hit it count).
    assert he.propose_pose_set(np.eye(4), PLATE_B)[0].shape == (4, 4)


def test_poses_that_only_move_along_z_w_leave_z_and_the_rotation_unobservable_and_held():
    plate = Plate.paper(math.radians(20.0), 0.8, size=(2.0, 2.0))
    pose_set = []
    for dz in (0.0, 0.2, -0.2):
        t = np.eye(4)
        t[2, 3] = dz
        pose_set.append(t)
    sw = sweeps_at_poses(plate, pose_set, TRUE, seed=1, beam_angles=FAN40, wrist_angles_=PSI30)
    res = he.calibrate_mounting(sw, NOMINAL, noise_sigma=1e-4)
    assert not res.observable
    assert res.unobservable[:2] == ["z", "rotation_about_z_w"]
    # Held at the nominal values: z exactly, and no turn about the wrist axis.
    assert res.params[2] == pytest.approx(NOMINAL.offset[2], abs=1e-12)
    held = he_solver._span(res.observability.null_space)
    dev = (res.params - np.concatenate([NOMINAL.offset, np.zeros(3)])) / LOOSE.mounting_scale
    assert np.max(np.abs(held @ dev)) < 1e-9
    with pytest.raises(he.UnobservableError) as err:
        res.require_observable()
    assert err.value.unobservable == res.unobservable
    assert "z" in str(err.value)
    with pytest.raises(he.UnobservableError):
        he.MountingCalibration.from_result(res, "test")


def test_unobservable_names_a_combination_when_no_single_name_fits():
    names = he.name_directions(
        np.array([[0.0, 0.81, 0.0, 0.58, 0.0, 0.0]]) / math.hypot(0.81, 0.58),
        np.concatenate([NOMINAL.offset, np.zeros(3)]),
        he.Resolution(),
    )
    assert names == ["0.81*y+0.58*rx"]


# ---------------------------------------------------------------------------------------------
# Outliers


@pytest.mark.slow
def test_three_percent_gross_outliers_are_trimmed_and_do_not_bias_the_mounting():
    out = Outliers(gross_rate=0.03, dropout_rate=0.01)  # multipath: +5 cm .. +1 m
    sw = sweeps(UniformNoise(0.010), seed=5, fan=FAN120, outliers=out, pose_set=poses(40.0))
    res = he.calibrate_mounting(sw, NOMINAL, resolution=LOOSE)
    err = res.params - true_params()
    assert np.all(np.abs(err) < 4 * res.std), (err, res.std)
    dropped = res.num_beams - res.num_inliers
    assert 0.02 * res.num_beams < dropped < 0.05 * res.num_beams
    # Without the trimming (every beam kept after the soft_l1 stage) the same data miss by far
    # more: the outliers all read long and pull one way (seeds 5-7: 27-47 sigma; trimmed and
    # clean both within 2.4 sigma).
    untrimmed = he.calibrate_mounting(sw, NOMINAL, resolution=LOOSE, trim=1e9)
    assert np.max(np.abs(untrimmed.params - true_params()) / res.std) > 15


# ---------------------------------------------------------------------------------------------
# The mounting file


@pytest.fixture(scope="module")
def calibration():
    res = he.calibrate_mounting(sweeps(), NOMINAL, noise_sigma=1e-4)
    return he.MountingCalibration.from_result(res, "test: sim", date="2025-01-02T03:04:05+00:00")


def test_mounting_file_round_trips_every_field_exactly(tmp_path, calibration):
    cal = calibration
    path = tmp_path / "mounting.yaml"
    he.write_mounting_file(path, cal)
    back = he.read_mounting_file(path)
    assert back.mounting == cal.mounting  # dataclass equality: translation and rpy, bit-exact
    np.testing.assert_array_equal(back.mounting.rotation, cal.mounting.rotation)
    np.testing.assert_array_equal(back.covariance, cal.covariance)
    assert (back.date, back.source, back.num_poses, back.num_beams) == (
        cal.date,
        cal.source,
        cal.num_poses,
        cal.num_beams,
    )
    assert back.rms_residual == cal.rms_residual and back.unobservable == ()
    text = path.read_text()
    assert "format: hlrf_mounting/1" in text and "rpy:" in text and "translation:" in text


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.pop("translation"), "translation"),
        (lambda d: d.__setitem__("rpy", [0.0, 1.0]), "rpy"),
        (lambda d: d.__setitem__("covariance", [[0.0] * 6 for _ in range(5)]), "covariance"),
        (lambda d: d.__setitem__("format", "other/2"), "format"),
        (lambda d: d.__setitem__("translation", [0.0, float("nan"), 0.0]), "translation"),
        (lambda d: d.__setitem__("poses", "many"), "bad number"),
        (lambda d: d.pop("date"), "date"),
    ],
)
def test_a_bad_mounting_file_names_what_is_wrong(tmp_path, calibration, edit, field):
    import yaml

    d = he.mounting_to_dict(calibration)
    edit(d)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(he.MountingFileError, match=field):
        he.read_mounting_file(path)


def test_an_asymmetric_covariance_or_a_missing_file_is_refused(tmp_path, calibration):
    d = he.mounting_to_dict(calibration)
    d["covariance"][0][1] = 1.0
    with pytest.raises(he.MountingFileError, match="symmetric"):
        he.mounting_from_dict(d)
    with pytest.raises(he.MountingFileError, match="cannot read"):
        he.read_mounting_file(tmp_path / "none.yaml")
    (tmp_path / "x.yaml").write_text("a: [1, 2\n")
    with pytest.raises(he.MountingFileError, match="YAML"):
        he.read_mounting_file(tmp_path / "x.yaml")


# ---------------------------------------------------------------------------------------------
# Bad input


def _sweep(**kw):
    args = dict(
        ranges=np.full((11, 114), 0.8), beam_angles=FAN40, wrist_angles=PSI30, pose=np.eye(4)
    )
    args.update(kw)
    return he.HandEyeSweep(**args)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(ranges=np.full(114, 0.8)), "ranges must have shape"),
        (dict(wrist_angles=PSI30[:-1]), "wrist_angles must have shape"),
        (dict(beam_angles=FAN40[:-1]), "beam_angles must have shape"),
        (dict(wrist_angles=np.where(PSI30 > 1, np.nan, PSI30)), "wrist_angles contain NaN"),
        (dict(pose=np.where(np.eye(4) > 0, np.nan, 0.0)), "pose contains NaN"),
        (dict(pose=np.eye(3)), "4x4"),
        (dict(pose=np.diag([1.0, 1.0, -1.0, 1.0])), "not a proper rotation"),
        (dict(pose=2 * np.eye(4)), "not a proper rotation"),
    ],
)
def test_malformed_sweeps_raise_a_typed_error_naming_the_problem(kw, match):
    with pytest.raises(he.HandEyeInputError, match=match):
        _sweep(**kw)


def test_fewer_than_two_poses_or_bad_options_raise_typed_errors():
    one = sweeps()[:1]
    with pytest.raises(he.TooFewPosesError, match=">= 2 poses"):
        he.calibrate_mounting(one, NOMINAL)
    with pytest.raises(he.TooFewPosesError):
        he.calibrate_mounting([], NOMINAL)
    two = sweeps()[:2]
    with pytest.raises(he.HandEyeInputError, match="noise_sigma"):
        he.calibrate_mounting(two, NOMINAL, noise_sigma=0.0)
    with pytest.raises(he.HandEyeInputError, match="trim"):
        he.calibrate_mounting(two, NOMINAL, trim=0.5)
    with pytest.raises(he.HandEyeInputError, match="HandEyeSweep"):
        he.calibrate_mounting([two[0], "sweep"], NOMINAL)
    with pytest.raises(he.HandEyeInputError, match="resolution"):
        he.Resolution(translation=-1.0)
    nan_sweeps = [_sweep(ranges=np.full((11, 114), np.nan))] * 2
    with pytest.raises(he.HandEyeInputError, match="valid beams"):
        he.calibrate_mounting(nan_sweeps, NOMINAL)
    with pytest.raises(he.HandEyeInputError, match="pose 1"):
        he.observability([np.eye(4), np.full((4, 4), np.nan)], PLATE_B.plane)
    with pytest.raises(he.HandEyeInputError, match="plate must be"):
        he.observability([np.eye(4)], "plate")
    assert issubclass(he.HandEyeInputError, GeometryError)


# ---------------------------------------------------------------------------------------------
# The pose-set helper and the simulation of a plate fixed in {B}


def test_proposed_poses_aim_at_the_plate_point_at_their_stand_off_with_the_asked_tilt():
    plate = PLATE_B.plane
    ps = he.propose_pose_set(np.eye(4), plate, tilt=math.radians(25.0), standoffs=[0.6, 1.0])
    assert len(ps) == 10
    aim = np.array([0.0, 0.0, 0.8])
    for k, t in enumerate(ps):
        z = t[:3, 2]
        standoff = (0.6, 1.0)[k // 5]
        np.testing.assert_allclose(t[:3, 3] + standoff * z, aim, atol=1e-12)
        tilt = angle_between_normals(z, [0.0, 0.0, 1.0])
        assert tilt == pytest.approx(0.0 if k % 5 == 0 else math.radians(25.0), abs=1e-12)
    # Tilt axes about x_w and y_w (and their opposites): the tilted z axes point four ways.
    dirs = np.array([ps[k][:2, 2] for k in range(1, 5)])
    np.testing.assert_allclose(
        dirs @ dirs.T / np.sin(math.radians(25)) ** 2,
        [[1, 0, -1, 0], [0, 1, 0, -1], [-1, 0, 1, 0], [0, -1, 0, 1]],
        atol=1e-12,
    )
    with pytest.raises(he.HandEyeInputError, match="tilt"):
        he.propose_pose_set(np.eye(4), plate, tilt=math.radians(95.0))
    behind = np.eye(4)
    behind[2, 3] = 1.0
    with pytest.raises(he.HandEyeInputError, match="behind"):
        he.propose_pose_set(behind, plate)


def test_simulated_plate_fixed_in_base_reads_what_lrf_model_reads_of_the_same_plate_in_wrist():
    pose = he.propose_pose_set(np.eye(4), PLATE_B.plane, tilt=math.radians(20.0))[2]
    plate_w = plate_in_wrist(PLATE_B, pose)
    # Every point of the plate in {B}, taken to {W} by the inverse pose, is on the {W} plate.
    pts_b = PLATE_B.center + np.outer(np.linspace(-0.5, 0.5, 5), PLATE_B.axis_u)
    pts_w = (pts_b - pose[:3, 3]) @ pose[:3, :3]
    np.testing.assert_allclose(pts_w @ plate_w.normal, plate_w.plane.offset, atol=1e-12)
    (sw,) = sweeps_at_poses(PLATE_B, [pose], TRUE, seed=0, beam_angles=FAN40, wrist_angles_=PSI30)
    direct = LrfModel(plate_w, TRUE, seed=0).measure(FAN40, PSI30).ranges
    np.testing.assert_array_equal(sw.ranges, direct)
    # And the calibration's own model predicts those ranges with the true mounting.
    e, _ = he.residuals_and_jacobian(
        he_common._stack([sw], 0.02, 5.6), true_params(), NOMINAL.rotation, PLATE_B.plane, False
    )
    assert np.max(np.abs(e)) < 1e-12


def test_params_and_mounting_convert_both_ways():
    p = he.params_from_mounting(TRUE, NOMINAL)
    back = he.mounting_from_params(p, NOMINAL)
    np.testing.assert_allclose(back.rotation, TRUE.rotation, atol=1e-15)
    np.testing.assert_allclose(back.offset, TRUE.offset, atol=0)
    # The rpy error as a rotation vector in {W}: about y_w by 1 deg and z_w by ~2 deg
    # (at pitch -90 deg roll and yaw both turn about z_w).
    np.testing.assert_allclose(np.degrees(he.rotation_error(TRUE, NOMINAL)), [0, 1, 2], atol=2e-3)
