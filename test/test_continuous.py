"""The continuous sweep's pure core (hlrf_perception.continuous): beam times, the wrist angle of
every beam from the joint stream, dropped-beam counting, the stop-and-go special case, the plane
from a moving wrist, the clock-latency estimator; and the sim's side of the timing (per-beam
times, LaserScan fields, clock offset and jitter)."""

import math

import numpy as np
import pytest

from hlrf_driver import scip
from hlrf_driver.urg import scan_geometry
from hlrf_geometry.geometry import angle_between_normals, plane_angle, scans_to_sweep
from hlrf_perception.continuous import (
    AFTER_JOINT_DATA,
    BEFORE_JOINT_DATA,
    DROP_REASONS,
    HERMITE_JUMP_CONSTANT,
    INVALID_RANGE,
    JOINT_GAP,
    ContinuousSweepAssembler,
    ContinuousSweepError,
    JointStream,
    JointStreamError,
    LatencyUnobservableError,
    ScanTimingError,
    assemble_continuous,
    beam_times,
    estimate_latency,
    normal_azimuth,
)
from hlrf_perception.estimators import fit_plane
from hlrf_perception.sweep import SweepAssembler, SweepError, central_beams
from hlrf_sim.recording import record_motion, record_stops
from hlrf_sim.scip_emulator import UBG_PP
from hlrf_sim.sim import SimConfig, Simulation
from hlrf_sim.wrist import WristModel

VMAX, AMAX = 2.0, 8.0  # the sim's default wrist
H = 0.02  # 50 Hz joint states
END = math.radians(300.0)


def sim_for(tilt_deg=20.0, noise="none", seed=0, **kw):
    cfg = SimConfig(plate_tilt=math.radians(tilt_deg), noise=noise, seed=seed, **kw)
    return cfg, Simulation(cfg)


def assembler(cfg, scans, **kw):
    asm = ContinuousSweepAssembler(mounting=cfg.mounting(), **kw)
    for s in scans:
        asm.add_scan(
            s["ranges"],
            s["angle_min"],
            s["angle_increment"],
            s["stamp"],
            s["time_increment"],
            s["range_min"],
            s["range_max"],
        )
    return asm


def forth_and_back(cfg, sim, phase=0.0037):
    r = record_motion(sim, END, 1.0, joint_phase=phase)
    n_forth = len(r.scans)
    r = record_motion(sim, 0.0, r.t_end + 0.2, joint_phase=phase, recording=r)
    return (
        assembler(cfg, r.scans[:n_forth]),
        assembler(cfg, r.scans[n_forth:]),
        JointStream(*r.joints()),
    )


# -- beam times -----------------------------------------------------------------------------


def test_beam_times_start_at_the_stamp_and_step_by_time_increment():
    t = beam_times(100.0, 1e-3, np.array([0, 1, 5]))
    np.testing.assert_array_equal(t, [100.0, 100.001, 100.005])
    t2 = beam_times(np.array([1.0, 2.0]), np.array([0.5, 0.25]), np.arange(3))
    np.testing.assert_array_equal(t2, [[1.0, 1.5, 2.0], [2.0, 2.25, 2.5]])


def test_the_assembler_times_each_kept_beam_by_its_index_in_the_full_scan():
    # The kept beams are a window of a 682-beam UBG scan; each one's time follows from its
    # angle: index = (angle - angle_min) / angle_increment.
    _, sim = sim_for()
    spec = sim.spec
    asm = ContinuousSweepAssembler()
    asm.add_scan(np.ones(spec.num_beams), spec.angle_min, spec.angle_increment, 7.0, 1e-4)
    t, a = asm.beam_times()[0], asm._angles[0]
    assert t.size == 114 and 250 < (t[0] - 7.0) / 1e-4 < 300
    np.testing.assert_allclose(
        t, 7.0 + 1e-4 * (a - spec.angle_min) / spec.angle_increment, rtol=0, atol=1e-12
    )


def test_sim_beam_times_and_laserscan_fields_are_what_the_detector_assumes():
    _, sim = sim_for()
    spec = sim.spec
    # sim_node: time_increment = scan_period / 1024 (one mirror turn of 1024 steps per scan),
    # scan_time = scan_period, stamp = the first of the 682 beams.
    assert sim.time_increment * spec.ares == pytest.approx(sim.scan_period, rel=1e-15)
    tb = sim.beam_times(3.0)
    np.testing.assert_array_equal(tb, beam_times(3.0, sim.time_increment, np.arange(682)))
    assert tb[-1] - tb[0] < sim.scan_period  # a scan ends before the next one starts
    # The SCIP path: urg_node (calibrate_time) stamps step-0 time + first_ray_delay; the sim's
    # scan_mm_at(now) is the scan whose step 0 is at `now`, so the first ray is the same time.
    g = scan_geometry(
        scip.SensorParams.from_info(UBG_PP), spec.angle_min, spec.angle_max, cluster=1
    )
    assert g.first_step == spec.amin and g.count == spec.num_beams
    assert g.time_increment == pytest.approx(sim.time_increment, rel=1e-12)
    sim.wrist.command(END, 0.0)  # moving during the scans: any timing mismatch shows
    now = 0.5
    np.testing.assert_array_equal(
        sim.scan_mm_at(now)[spec.amin : spec.amax + 1], sim.scan(now + g.first_ray_delay).mm
    )


def test_a_moving_wrist_scan_from_the_sim_lands_on_the_plate_only_with_first_beam_stamps():
    cfg, sim = sim_for(20.0)
    rec = record_motion(sim, END, 1.0, joint_phase=0.0037, float32=False)
    joints = JointStream(*rec.joints())
    mid = [s for s in rec.scans if 1.5 < s["t_first"] < 2.0][:4]  # at full speed

    def residual(scans):
        sw, _ = assemble_continuous(scans, joints, mounting=cfg.mounting())
        plane = sim.plate.plane
        return np.abs(sw.points @ plane.normal - plane.offset).max()

    assert residual(mid) < 1e-9
    # Were the stamp the last beam's time (as some drivers do), the fan would be placed
    # 681 increments (16.6 ms, 33 mrad at 2 rad/s) late: points well off the plate.
    late = [dict(s, stamp=s["stamp"] - 681 * s["time_increment"]) for s in mid]
    assert residual(late) > 1e-3


# -- the joint stream -----------------------------------------------------------------------


def hermite_bound(h, jump):
    """Sup of the cubic Hermite error with one acceleration jump in an interval, computed here
    by brute force on the normalised problem (Δa = h = 1), scaled by jump h²."""
    t = np.linspace(0.0, 1.0, 801)[:, None]
    tau = np.linspace(0.0, 1.0, 801)[None, :]
    g = 0.5 * np.clip(t - tau, 0.0, None) ** 2
    herm = 0.5 * (1 - tau) ** 2 * t * t * (3 - 2 * t) + (1 - tau) * t * t * (t - 1)
    return float(np.abs(g - herm).max()) * jump * h * h


def trapezoid_stream(phase):
    w = WristModel(VMAX, AMAX, 0.05, 0.0, END)
    w.command(END, 1.0)
    ts = 0.5 + phase + H * np.arange(int((w.motion_end + 0.5) / H))
    return w, JointStream(ts, w.positions(ts), w.velocities(ts))


def test_the_hermite_constant_in_the_module_is_the_computed_supremum():
    assert hermite_bound(1.0, 1.0) == pytest.approx(HERMITE_JUMP_CONSTANT, rel=2e-3)


@pytest.mark.parametrize("phase", [0.0, 0.0037, 0.011, 0.0199])
def test_interpolation_against_the_analytic_trapezoid(phase):
    w, js = trapezoid_stream(phase)
    t = np.linspace(1.0, w.motion_end + 0.2, 60001)
    truth = w.positions(t)
    herm = js.angles_at(t, "hermite")
    lin = js.angles_at(t, "linear")
    assert herm.valid.all() and lin.valid.all()
    e_h = np.abs(herm.angles - truth).max()
    e_l = np.abs(lin.angles - truth).max()
    # Hermite: one acceleration jump of AMAX per interval at most (segments last >= 0.25 s).
    assert e_h <= hermite_bound(H, AMAX) * (1 + 1e-6) + 1e-12
    # Linear: a h² / 8 while accelerating, and it gets there (a sample interval inside a ramp).
    assert e_l <= AMAX * H * H / 8 * (1 + 1e-9) + 1e-12
    assert e_l >= 0.9 * AMAX * H * H / 8
    assert e_h < e_l / 5
    # Velocities: Hermite's derivative against the analytic velocity, away from the jumps.
    np.testing.assert_allclose(herm.velocities, w.velocities(t), atol=AMAX * H)
    # Samples are reproduced exactly, and a wrist at rest is its position exactly.
    at = js.angles_at(js.stamps)
    np.testing.assert_array_equal(at.angles, js.positions)
    last_rest = js.stamps[js.stamps <= 1.0][-1]  # the interval after it has the start in it
    rest = js.angles_at(np.linspace(0.5 + phase, last_rest, 97)).angles
    assert np.all(rest == 0.0)


def test_without_velocities_the_stream_interpolates_linearly():
    w, js = trapezoid_stream(0.003)
    nov = JointStream(js.stamps, js.positions, [])
    assert not nov.has_velocities
    t = np.linspace(1.0, 3.0, 1001)
    np.testing.assert_array_equal(nov.angles_at(t).angles, js.angles_at(t, "linear").angles)


def test_times_outside_or_in_gaps_of_the_joint_data_are_flagged():
    ts = np.array([0.0, 0.02, 0.04, 0.3, 0.32])
    js = JointStream(ts, ts * 2.0, np.full(5, 2.0))
    ia = js.angles_at(np.array([-0.01, 0.0, 0.03, 0.1, 0.32, 0.33]), max_gap=0.1)
    np.testing.assert_array_equal(ia.reason, [1, 0, 0, 3, 0, 2])
    assert np.isnan(ia.angles[[0, 3, 5]]).all()
    np.testing.assert_allclose(ia.angles[[1, 2, 4]], [0.0, 0.06, 0.64], atol=1e-15)
    assert js.angles_at(np.array([0.1]), max_gap=0.3).valid.all()


def test_from_samples_sorts_and_drops_repeated_stamps():
    js = JointStream.from_samples([0.2, 0.0, 0.1, 0.1], [2.0, 0.0, 1.0, 9.0], [1, 1, 1, 1])
    np.testing.assert_array_equal(js.stamps, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(js.positions, [0.0, 1.0, 2.0])


# -- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args,msg",
    [
        (([0.0, 0.2, 0.1], [0, 1, 2]), "strictly increase: sample 2"),
        (([0.0, 0.1, 0.1], [0, 1, 2]), "strictly increase"),
        (([0.0, 0.1], [0, 1, 2]), "same length"),
        (([0.0, 0.1], [0, 1], [1.0]), "same length"),
        (([0.0, math.nan], [0, 1]), "stamps contain 1 non-finite"),
        (([0.0, 0.1], [0, math.inf]), "positions contain 1 non-finite"),
        (([0.0, 0.1], [0, 1], [math.nan, 0.0]), "velocities contain 1 non-finite"),
        (([0.0], [0.0]), "at least 2 samples"),
        (([[0.0, 1.0]], [[0.0, 1.0]]), "1-D"),
    ],
)
def test_bad_joint_streams_raise_a_typed_error_naming_the_problem(args, msg):
    with pytest.raises(JointStreamError, match=msg):
        JointStream(*args)


def test_bad_scans_and_options_raise_typed_errors():
    asm = ContinuousSweepAssembler()
    r = np.ones(682)
    with pytest.raises(ScanTimingError, match="finite"):
        asm.add_scan(r, -2.0862, 2 * math.pi / 1024, math.nan, 1e-5)
    with pytest.raises(ScanTimingError, match=">= 0"):
        asm.add_scan(r, -2.0862, 2 * math.pi / 1024, 0.0, -1e-5)
    with pytest.raises(ContinuousSweepError, match="interpolation"):
        ContinuousSweepAssembler(interpolation="spline")
    with pytest.raises(ContinuousSweepError, match="max_gap"):
        ContinuousSweepAssembler(max_gap=0.0)
    with pytest.raises(SweepError, match="no scans"):
        asm.sweep(JointStream([0.0, 1.0], [0.0, 0.0]))
    asm.add_scan(r, -2.0862, 2 * math.pi / 1024, 0.0, 1e-5)
    with pytest.raises(JointStreamError, match="JointStream"):
        asm.sweep(([0.0, 1.0], [0.0, 0.0]))
    with pytest.raises(ContinuousSweepError, match="latency"):
        asm.sweep(JointStream([0.0, 1.0], [0.0, 0.0]), latency=math.nan)


# -- dropped beams --------------------------------------------------------------------------


def test_beams_outside_the_joint_data_and_in_gaps_are_dropped_and_counted():
    cfg, sim = sim_for(20.0, dropout_rate=0.05, noise="uniform", seed=4)
    rec = record_motion(sim, END, 1.0, joint_phase=0.0037)
    t, p, v = rec.joints()
    asm = assembler(cfg, rec.scans)
    bt = asm.beam_times()
    ranges = np.vstack(asm._ranges)
    # Keep joint data from 1.4 s to 3.2 s only, with a hole of 0.15 s (> max_gap 0.1 s).
    lo, hi, g0, g1 = 1.4, 3.2, 2.0, 2.15
    sel = (t >= lo) & (t <= hi) & ~((t > g0) & (t < g1))
    js = JointStream(t[sel], p[sel], v[sel])
    ts = js.stamps
    gap_lo, gap_hi = ts[ts <= g0].max(), ts[ts >= g1].min()
    sw, rep = asm.sweep(js, max_gap=0.1)
    before = bt < ts[0]
    after = bt > ts[-1]
    gap = (bt > gap_lo) & (bt < gap_hi)
    timed = ~(before | after | gap)
    assert rep.dropped == {
        BEFORE_JOINT_DATA: int(before.sum()),
        AFTER_JOINT_DATA: int(after.sum()),
        JOINT_GAP: int(gap.sum()),
        INVALID_RANGE: int((timed & ~np.isfinite(ranges)).sum()),
    }
    assert set(rep.dropped) == set(DROP_REASONS)
    assert min(rep.dropped.values()) > 0
    assert rep.beams_total == ranges.size == rep.beams_kept + rep.beams_dropped
    assert len(sw) == rep.beams_kept == int((timed & np.isfinite(ranges)).sum())
    assert rep.scans_given == len(rec.scans)
    assert rep.scans_used == int((timed & np.isfinite(ranges)).any(axis=1).sum())
    assert "joint gap" in rep.summary() and "before joint data" in rep.summary()
    # The kept points are still on the plate (the drops did not shift the others).
    plane = sim.plate.plane
    assert np.abs(sw.points @ plane.normal - plane.offset).max() < 0.0101


# -- stop-and-go is the special case --------------------------------------------------------


def test_a_wrist_at_rest_gives_exactly_the_stop_and_go_sweep():
    cfg, sim = sim_for(20.0, noise="uniform", seed=2, dropout_rate=0.02)
    stops = np.radians(np.arange(0.0, 301.0, 30.0))
    rec = record_stops(sim, stops, 1.0, joint_phase=0.0037)
    old = SweepAssembler(mounting=cfg.mounting())
    for s in rec.scans:
        old.add_scan(
            s["ranges"],
            s["angle_min"],
            s["angle_increment"],
            s["wrist_angle"],
            s["range_min"],
            s["range_max"],
        )
    a = old.sweep()
    b, rep = assembler(cfg, rec.scans).sweep(JointStream(*rec.joints()))
    for name in ("points", "origins", "directions", "ranges", "scan_index", "wrist_angles"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(b.wrist_angles, stops)
    assert rep.beams_dropped == rep.dropped[INVALID_RANGE] > 0
    assert rep.mean_velocity == 0.0


# -- the plane from a moving wrist ----------------------------------------------------------


def test_a_noise_free_continuous_sweep_recovers_the_plane():
    cfg, sim = sim_for(20.0)
    rec = record_motion(sim, END, 1.0, joint_phase=0.0037)  # float32 ranges, as published
    sw, rep = assembler(cfg, rec.scans).sweep(JointStream(*rec.joints()))
    assert rep.beams_kept == rep.beams_total and rep.scans_used > 100
    # the wrist turns during each scan: 5.6 mrad over the 114 kept beams at 2 rad/s
    assert np.ptp(sw.wrist_angles, axis=1).max() == pytest.approx(VMAX * 113 * sim.time_increment)
    err = angle_between_normals(fit_plane(sw, "pca").normal, sim.plate.normal)
    assert err < 1e-6
    # One angle per scan (the middle of the fan) instead of one per beam: far off.
    psi = sw.wrist_angles
    asm = assembler(cfg, rec.scans)
    per_scan = scans_to_sweep(
        np.vstack(asm._ranges), np.vstack(asm._angles), psi[:, psi.shape[1] // 2], cfg.mounting()
    )
    err_scan = angle_between_normals(fit_plane(per_scan, "pca").normal, sim.plate.normal)
    assert err_scan > 20 * err and err_scan > 2e-5


# -- latency --------------------------------------------------------------------------------


def test_a_latency_turns_the_normal_about_the_wrist_axis_by_minus_omega_latency():
    lat = 1e-3
    cfg, sim = sim_for(20.0, joint_stamp_offset=lat)
    rec = record_motion(sim, END, 1.0, joint_phase=0.0037)
    asm = assembler(cfg, rec.scans)
    js = JointStream(*rec.joints())
    right, _ = asm.sweep(js, latency=lat)
    wrong, rep = asm.sweep(js, latency=0.0)
    n_ok, n_bad = fit_plane(right, "pca").normal, fit_plane(wrong, "pca").normal
    d_az = normal_azimuth(n_bad)[0] - normal_azimuth(n_ok)[0]
    # e = L_true - L_used = +1 ms: turned by -ω e (ω the mean velocity; ramps are 17 % of it)
    assert d_az == pytest.approx(-rep.mean_velocity * lat, rel=0.02)
    # θn stays, to first order: the cloud of a 300° sweep with ramps is not turned rigidly, and
    # θn moved by 0.5 % of the azimuth change (measured: 9.7e-6 rad against 1.8e-3 rad)
    assert abs(plane_angle(n_bad) - plane_angle(n_ok)) < 0.02 * abs(d_az)


@pytest.mark.parametrize("lat", [0.0, 1e-3, -2e-3, 5e-3])
def test_the_latency_estimator_recovers_an_injected_latency_noise_free(lat):
    cfg, sim = sim_for(20.0, joint_stamp_offset=lat)
    est = estimate_latency(*forth_and_back(cfg, sim))
    assert est.converged
    assert abs(est.latency - lat) < 1e-6  # measured: 3.5e-8 s (interpolation, float32)
    assert est.angular_velocities[0] > 0 > est.angular_velocities[1]
    if lat:
        # the first azimuth difference had the sign of the derivation: φ+ - φ- = -(ω+ - ω-) e
        assert np.sign(est.initial_azimuth_difference) == -np.sign(lat)


def test_the_latency_estimator_is_right_within_its_stated_uncertainty_with_noise():
    lat, z, n = 2e-3, [], 16
    for seed in range(n):
        cfg, sim = sim_for(30.0, noise="uniform", seed=seed, joint_stamp_offset=lat)
        est = estimate_latency(*forth_and_back(cfg, sim))
        z.append((est.latency - lat) / est.sigma)
        assert 1e-4 < est.sigma < 1e-3  # ±10 mm: σ = 0.24 ms at 30° (bench_continuous_core)
    z = np.array(z)
    # Calibrated σ: 120 trials at 10-30° gave std(z) 0.92, mean(z) -0.13 (bench); with 16
    # trials std(z) has a standard error of 0.18 and mean(z) of 0.25.
    assert np.abs(z).max() < 4.0
    assert abs(z.mean()) < 0.75
    assert 0.5 < z.std(ddof=1) < 1.5


def test_the_latency_sigma_is_the_azimuth_spread_of_both_normals_over_the_velocity_gap():
    cfg, sim = sim_for(20.0, noise="uniform", seed=7, joint_stamp_offset=1e-3)
    est = estimate_latency(*forth_and_back(cfg, sim))
    # Azimuth spread of each fitted normal by sampling its covariance (independent of the
    # linearised formula in normal_azimuth).
    rng = np.random.default_rng(0)
    var = 0.0
    for fit in (est.forth, est.back):
        n = rng.multivariate_normal(fit.normal, fit.normal_covariance, 200000)
        az = np.arctan2(n[:, 1], n[:, 0])
        var += np.var(az - np.angle(np.exp(1j * az).mean()))
    wf, wb = est.angular_velocities
    assert est.sigma == pytest.approx(math.sqrt(var) / abs(wf - wb), rel=0.02)


@pytest.mark.parametrize("noise", ["none", "uniform"])
def test_the_latency_estimator_refuses_a_plate_square_to_the_wrist_axis(noise):
    cfg, sim = sim_for(0.0, noise=noise, seed=1, joint_stamp_offset=1e-3)
    with pytest.raises(LatencyUnobservableError, match="azimuth is undefined"):
        estimate_latency(*forth_and_back(cfg, sim))


def test_the_latency_estimator_refuses_two_passes_in_the_same_direction():
    cfg, sim = sim_for(20.0)
    r = record_motion(sim, math.radians(150), 1.0, joint_phase=0.0037)
    n1 = len(r.scans)
    r = record_motion(sim, END, r.t_end + 0.2, joint_phase=0.0037, recording=r)
    js = JointStream(*r.joints())
    with pytest.raises(LatencyUnobservableError, match="opposite directions"):
        estimate_latency(assembler(cfg, r.scans[:n1]), assembler(cfg, r.scans[n1:]), js)


# -- the sim's clocks -----------------------------------------------------------------------


def test_sim_clock_offsets_are_exact_and_jitter_is_seeded_gaussian():
    _, sim = sim_for(scan_stamp_offset=-0.017, joint_stamp_offset=0.002)
    t = np.linspace(0.0, 10.0, 401)
    np.testing.assert_array_equal(sim.scan_stamps(t), t + -0.017)
    np.testing.assert_array_equal(sim.joint_stamps(t), t + 0.002)
    assert sim.scan_stamps(1.0) == 1.0 - 0.017

    def stamps(seed, **kw):
        _, s = sim_for(seed=seed, **kw)
        return s.scan_stamps(np.zeros(20000)), s.joint_stamps(np.zeros(20000))

    kw = dict(scan_stamp_jitter=1e-3, joint_stamp_jitter=2e-4, joint_stamp_offset=5e-3)
    a_scan, a_joint = stamps(3, **kw)
    b_scan, b_joint = stamps(3, **kw)
    np.testing.assert_array_equal(a_scan, b_scan)
    np.testing.assert_array_equal(a_joint, b_joint)
    assert not np.array_equal(stamps(4, **kw)[0], a_scan)
    # σ of a sample std of 20000 normals: 0.5 %; of the mean: σ / 141
    assert a_scan.std() == pytest.approx(1e-3, rel=0.03)
    assert a_joint.std() == pytest.approx(2e-4, rel=0.03)
    assert abs(a_scan.mean()) < 4e-3 / 141 and abs(a_joint.mean() - 5e-3) < 8e-4 / 141
    assert abs(np.corrcoef(a_scan, a_joint)[0, 1]) < 0.03  # independent streams


def test_sim_clock_options_do_not_change_the_ranges_of_a_seed():
    def ranges(**kw):
        _, s = sim_for(20.0, noise="uniform", seed=5, **kw)
        s.scan_stamps(np.zeros(100))
        s.joint_stamps(np.zeros(100))
        return s.scan(0.0).ranges

    np.testing.assert_array_equal(
        ranges(), ranges(scan_stamp_jitter=1e-3, joint_stamp_jitter=1e-3)
    )


def test_the_sensor_and_arm_streams_of_a_seed_are_those_from_before_the_clocks():
    # Simulation splits its seed with SeedSequence.spawn; the clock streams come after the
    # sensor's and the manipulator's, so a seed's ranges and Em draws did not change.
    _, sim = sim_for(20.0, noise="uniform", seed=11)
    lrf, arm = np.random.SeedSequence(11).spawn(2)
    assert sim.lrf.rng.bit_generator.state == np.random.default_rng(lrf).bit_generator.state
    assert (
        sim.manipulator.rng.bit_generator.state == np.random.default_rng(arm).bit_generator.state
    )


@pytest.mark.parametrize(
    "kw,msg",
    [
        (dict(scan_stamp_jitter=-1e-3), "scan_stamp_jitter must be >= 0"),
        (dict(joint_stamp_jitter=math.nan), "joint_stamp_jitter must be >= 0"),
        (dict(scan_stamp_offset=math.inf), "scan_stamp_offset must be a finite"),
    ],
)
def test_bad_sim_clock_options_are_refused(kw, msg):
    with pytest.raises(ValueError, match=msg):
        sim_for(**kw)


def test_jittered_joint_stamps_still_give_the_plane_within_the_jitter_effect():
    # 0.1 ms of joint-stamp jitter at 2 rad/s: 0.2 mrad of angle noise per sample, far below
    # the range noise; the stream is sorted by from_samples.
    cfg, sim = sim_for(20.0, joint_stamp_jitter=1e-4, seed=1)
    rec = record_motion(sim, END, 1.0, joint_phase=0.0037)
    js = JointStream.from_samples(rec.joint_stamps, rec.joint_positions, rec.joint_velocities)
    sw, _ = assembler(cfg, rec.scans).sweep(js)
    err = angle_between_normals(fit_plane(sw, "pca").normal, sim.plate.normal)
    assert 1e-7 < err < 1e-4


def test_central_beams_is_the_crop_both_assemblers_use():
    _, sim = sim_for()
    idx = central_beams(682, sim.spec.angle_min, sim.spec.angle_increment, math.radians(40))
    asm = ContinuousSweepAssembler()
    asm.add_scan(np.ones(682), sim.spec.angle_min, sim.spec.angle_increment, 0.0, 1.0)
    np.testing.assert_array_equal(asm.beam_times()[0], idx.astype(float))


# -- geometry with one wrist angle per beam -------------------------------------------------


def test_per_beam_wrist_angles_place_each_beam_as_its_own_one_beam_scan():
    rng = np.random.default_rng(0)
    m, k = 7, 114
    a = (np.arange(k) - 56.5) * 2 * math.pi / 1024
    psi = rng.uniform(0.0, END, (m, k))
    r = rng.uniform(0.5, 1.0, (m, k))
    r[2, 5] = math.nan
    sw = scans_to_sweep(r, a, psi)
    # the per-scan path, one beam per "scan": the formula of the stop-and-go sweep
    one = scans_to_sweep(r.reshape(-1, 1), a[None, :].repeat(m, 0).reshape(-1, 1), psi.ravel())
    np.testing.assert_allclose(sw.points, one.points, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sw.directions, one.directions, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sw.origins, one.origins, rtol=0, atol=1e-15)
    assert len(sw) == m * k - 1 and sw.wrist_angles.shape == (m, k)
    np.testing.assert_array_equal(
        sw.scan_index, np.repeat(np.arange(m), k)[np.isfinite(r).ravel()]
    )


def test_per_beam_wrist_angles_of_the_wrong_shape_are_refused():
    from hlrf_geometry.geometry import GeometryError, beam_rays

    with pytest.raises(GeometryError, match="per-beam wrist angles"):
        scans_to_sweep(np.ones((3, 4)), np.zeros(4), np.zeros((3, 5)))
    with pytest.raises(GeometryError, match="per-beam wrist angles"):
        beam_rays(np.zeros(4), np.zeros((3, 5)))


def test_crossing_time_finds_when_the_wrist_passes_an_angle():
    ts = np.arange(6) * 0.1
    js = JointStream(ts, [0.0, 1.0, 2.0, 2.0, 1.0, 0.0])
    assert js.crossing_time(0.5) == pytest.approx(0.05, abs=1e-15)
    assert js.crossing_time(2.0) == pytest.approx(0.2, abs=1e-15)  # a sample exactly on it
    assert js.crossing_time(0.5, after=0.1) == pytest.approx(0.45, abs=1e-15)  # on the way back
    assert js.crossing_time(1.5, after=0.16) == pytest.approx(0.35, abs=1e-15)
    assert math.isnan(js.crossing_time(3.0))
    assert math.isnan(js.crossing_time(0.5, after=0.46))
    assert js.crossing_time(0.0, after=0.5) == pytest.approx(0.5, abs=1e-15)  # the last sample
