"""The simulated plate and LRF (hlrf_sim.world, hlrf_sim.noise): exact geometry with noise off,
noise statistics that match each model, range limits, SCIP millimetres and error codes, seeds."""

import math

import numpy as np
import pytest
from scipy import stats

from hlrf_geometry.geometry import Mounting
from hlrf_sim.noise import (
    GaussianNoise,
    NoiseModelError,
    NoNoise,
    Outliers,
    UbgAccuracyNoise,
    UniformNoise,
    make_noise,
)
from hlrf_sim.world import UBG, LrfModel, Plate, mm_to_ranges, paper_beam_angles

D_OFFSET = 0.115
UNBOUNDED = (math.inf, math.inf)


def closed_form(tilt, distance, beam_angle, wrist_angle, d=D_OFFSET):
    """Written out for the default mounting, independently of hlrf_perception: the LRF origin is
    d (-sin ψ, cos ψ, 0), beam a points along (cos ψ sin a, sin ψ sin a, cos a); the plate passes
    through (0, 0, D) with unit normal m = (0, -sin θp, cos θp) (up to sign). Range r solves
    m·(o + r u) = D cos θp."""
    a = np.asarray(beam_angle, dtype=float)[None, :]
    psi = np.asarray(wrist_angle, dtype=float)[:, None]
    my, mz = -math.sin(tilt), math.cos(tilt)
    o_m = d * np.cos(psi) * my
    u_m = np.sin(psi) * np.sin(a) * my + np.cos(a) * mz
    return (distance * mz - o_m) / u_m


def wrist_grid(m=36):
    return np.radians(np.arange(m) * 360.0 / m)


@pytest.mark.parametrize("tilt_deg", [0.0, 10.0, 20.0, 30.0, 45.0])
def test_noise_off_every_range_is_the_analytic_ray_plane_distance(tilt_deg):
    tilt = math.radians(tilt_deg)
    lrf = LrfModel(
        Plate.paper(tilt, 0.8, size=UNBOUNDED), Mounting.with_offset(D_OFFSET), NoNoise()
    )
    a = paper_beam_angles()
    assert a.shape == (114,)
    psi = wrist_grid(36)
    r = lrf.sweep(psi)
    assert r.shape == (36, 114)
    np.testing.assert_allclose(r, closed_form(tilt, 0.8, a, psi), rtol=0, atol=1e-9)


def test_noise_off_full_scan_matches_closed_form_where_it_hits_and_reads_no_return_elsewhere():
    tilt, dist = math.radians(15.0), 0.8
    lrf = LrfModel(Plate.paper(tilt, dist, size=UNBOUNDED), noise=NoNoise())
    for psi in (0.0, 1.0, 2.5):
        a = UBG.beam_angles()
        ref = closed_form(tilt, dist, a, [psi])[0]
        hit = (ref > 0) & (ref <= 5.6)
        r = lrf.scan(psi)
        assert r.shape == (682,)
        np.testing.assert_allclose(r[hit], ref[hit], rtol=0, atol=1e-9)
        assert np.all(np.isposinf(r[~hit]))
        assert hit.sum() > 200 and (~hit).sum() > 200  # both cases exercised


def test_full_scan_angles_are_the_ubg_steps_44_to_725():
    a = UBG.beam_angles()
    assert len(a) == 682
    assert a[0] == pytest.approx((44 - 384) * 2 * math.pi / 1024, abs=1e-15)
    assert a[-1] == pytest.approx((725 - 384) * 2 * math.pi / 1024, abs=1e-15)
    assert np.allclose(np.diff(a), 2 * math.pi / 1024)
    assert (UBG.range_min, UBG.range_max) == (0.020, 5.600)


def test_a_beam_that_misses_the_finite_plate_reads_no_return():
    # Plate 0.4 m (along x_w) by 0.2 m, facing the sensor at 0.8 m, wrist at 0: beam a hits at
    # x = 0.8 tan a, y = 0.115; so it hits iff |0.8 tan a| <= 0.2 and |0.115| <= 0.1 -> never (y).
    plate = Plate.paper(0.0, 0.8, size=(0.4, 0.2))
    r = LrfModel(plate, noise=NoNoise()).scan(0.0)
    assert np.all(np.isposinf(r))
    plate = Plate.paper(0.0, 0.8, size=(0.4, 0.3))
    r = LrfModel(plate, noise=NoNoise()).scan(0.0)
    a = UBG.beam_angles()
    expect_hit = (np.cos(a) > 0) & (np.abs(0.8 * np.tan(a)) <= 0.2)
    assert np.array_equal(np.isfinite(r), expect_hit)
    np.testing.assert_allclose(r[expect_hit], 0.8 / np.cos(a[expect_hit]), atol=1e-12)


def _errors(noise, distance=0.8, m=360, seed=1):
    lrf = LrfModel(Plate.paper(math.radians(10), distance, size=UNBOUNDED), noise=noise, seed=seed)
    psi = np.radians(np.arange(m) * (360.0 / m))
    rd = lrf.measure(paper_beam_angles(), psi)
    return (rd.ranges - rd.true_ranges).ravel(), rd.true_ranges.ravel()


def _check_mean_and_var(e, var):
    n = e.size
    assert abs(e.mean()) < 5 * math.sqrt(var / n), f"mean {e.mean()} not 0"
    # the sample variance's standard error is sqrt((mu4 - var^2) / n); bound mu4 by the sample's
    mu4 = np.mean((e - e.mean()) ** 4)
    assert abs(e.var() - var) < 5 * math.sqrt((mu4 - var * var) / n), (
        f"variance {e.var()} vs {var}"
    )


def test_uniform_noise_matches_the_model():
    h = 0.010
    e, _ = _errors(UniformNoise(h))
    assert e.size == 360 * 114
    assert e.min() >= -h and e.max() <= h
    assert e.min() < -h * 0.999 and e.max() > h * 0.999  # fills the band
    _check_mean_and_var(e, h * h / 3.0)
    assert stats.kstest(e, stats.uniform(loc=-h, scale=2 * h).cdf).pvalue > 1e-3
    assert stats.kstest(e, stats.norm(scale=h / math.sqrt(3)).cdf).pvalue < 1e-6  # not a Gaussian


def test_gaussian_noise_matches_the_model():
    s = 0.004
    e, _ = _errors(GaussianNoise(s))
    _check_mean_and_var(e, s * s)
    assert stats.kstest(e, stats.norm(scale=s).cdf).pvalue > 1e-3
    assert np.abs(e).max() > 3 * s  # not clipped


@pytest.mark.parametrize("distance, band", [(0.8, 0.010), (3.0, None)])
def test_ubg_accuracy_bands_match_the_model(distance, band):
    e, true = _errors(UbgAccuracyNoise(), distance=distance)
    ref_band = np.where(true <= 1.0, 0.010, 0.01 * true)
    if band is not None:
        assert np.all(ref_band == band)
    else:
        assert ref_band.min() > 0.02  # every range is beyond 1 m: the ±1 % band
    z = e / ref_band
    assert np.all(np.abs(z) <= 1.0) and np.abs(z).max() > 0.999
    _check_mean_and_var(z, 1.0 / 3.0)
    assert stats.kstest(z, stats.uniform(loc=-1, scale=2).cdf).pvalue > 1e-3


def test_ubg_gaussian_variant_uses_the_band_as_three_sigma():
    e, true = _errors(UbgAccuracyNoise(distribution="gaussian"), distance=3.0)
    z = e / (0.01 * true) * 3.0
    _check_mean_and_var(z, 1.0)
    assert stats.kstest(z, stats.norm().cdf).pvalue > 1e-3


def test_dropouts_are_reported_as_scip_error_codes_at_the_given_rate():
    rate, codes = 0.05, (0, 1, 2, 7)
    lrf = LrfModel(
        Plate.paper(0.0, 0.8, size=UNBOUNDED),
        noise=NoNoise(),
        outliers=Outliers(dropout_rate=rate, dropout_codes=codes),
        seed=3,
    )
    rd = lrf.measure(paper_beam_angles(), wrist_grid(360))
    mm, r = rd.mm.ravel(), rd.ranges.ravel()
    n = mm.size
    dropped = mm < 20
    assert abs(dropped.mean() - rate) < 5 * math.sqrt(rate * (1 - rate) / n)
    assert set(np.unique(mm[dropped]).tolist()) == set(codes)
    counts = np.array([np.sum(mm == c) for c in codes])
    assert stats.chisquare(counts).pvalue > 1e-3  # codes drawn uniformly
    assert np.all(np.isposinf(r[mm == 0])) and np.all(np.isnan(r[dropped & (mm != 0)]))
    assert np.all(np.isfinite(r[~dropped]))
    np.testing.assert_array_equal(mm[~dropped], np.rint(r[~dropped] * 1000))


def test_gross_outliers_lengthen_the_range_by_the_model_amount():
    rate, lo, hi = 0.1, 0.05, 0.5
    lrf = LrfModel(
        Plate.paper(0.2, 0.8, size=UNBOUNDED),
        noise=NoNoise(),
        outliers=Outliers(gross_rate=rate, gross_min=lo, gross_max=hi),
        seed=4,
    )
    rd = lrf.measure(paper_beam_angles(), wrist_grid(360))
    extra = (rd.ranges - rd.true_ranges).ravel()
    out = extra != 0
    n = extra.size
    assert abs(out.mean() - rate) < 5 * math.sqrt(rate * (1 - rate) / n)
    assert extra[out].min() >= lo and extra[out].max() <= hi
    assert stats.kstest(extra[out], stats.uniform(loc=lo, scale=hi - lo).cdf).pvalue > 1e-3
    assert np.all(extra >= 0)  # multipath: always longer


def test_range_limits_give_scip_error_codes_and_rep117_values():
    far = LrfModel(Plate.paper(0.0, 6.0, size=UNBOUNDED), noise=NoNoise())
    mm = far.scan_mm(0.0)
    assert mm.dtype == np.uint32 and mm.shape == (769,)
    assert np.all(mm[44:726] == 0) and np.all(np.isposinf(far.scan(0.0)))
    near = LrfModel(
        Plate.paper(0.0, 0.015, size=UNBOUNDED), Mounting.with_offset(0.0), noise=NoNoise()
    )
    a = UBG.beam_angles()
    close = np.cos(a) > 0.015 / 0.020  # these hit nearer than 20 mm
    r, mm = near.scan(0.0), near.scan_mm(0.0)[44:726]
    assert np.all(np.isneginf(r[close])) and np.all(mm[close] == 6)
    assert close.sum() > 100


def test_scan_mm_is_the_rounded_range_with_19_outside_the_measurable_steps():
    lrf = LrfModel(Plate.paper(math.radians(5), 0.8), noise=UniformNoise(), seed=9)
    mm = lrf.scan_mm(0.7, now=12.5)
    lrf2 = LrfModel(Plate.paper(math.radians(5), 0.8), noise=UniformNoise(), seed=9)
    r = lrf2.scan(0.7)
    assert np.all(mm[:44] == 19) and np.all(mm[726:] == 19)
    hit = np.isfinite(r)
    assert hit.sum() > 100
    np.testing.assert_array_equal(mm[44:726][hit], np.rint(r[hit] * 1000).astype(np.uint32))
    assert np.all(mm[44:726][~hit] == 0)
    back = mm_to_ranges(mm[44:726])
    assert np.all(np.abs(back[hit] - r[hit]) <= 0.0005) and np.all(np.isposinf(back[~hit]))


def test_the_same_seed_gives_the_same_bytes_and_another_seed_does_not():
    def run(seed):
        lrf = LrfModel(
            Plate.paper(0.3, 0.8),
            noise=UbgAccuracyNoise(),
            outliers=Outliers(dropout_rate=0.02, gross_rate=0.02),
            seed=seed,
        )
        return (
            lrf.sweep(wrist_grid(12)).tobytes()
            + lrf.scan_mm(0.2).tobytes()
            + lrf.scan(np.linspace(0, 0.1, 682)).tobytes()
        )

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_a_moving_wrist_gives_each_beam_its_own_wrist_angle():
    lrf = LrfModel(Plate.paper(math.radians(20), 0.8, size=UNBOUNDED), noise=NoNoise())
    a = UBG.beam_angles()
    psi = np.linspace(0.0, 0.5, 682)
    r = lrf.scan(psi)
    ref = np.array(
        [closed_form(math.radians(20), 0.8, [a[i]], [psi[i]])[0, 0] for i in range(682)]
    )
    hit = (ref > 0) & (ref <= 5.6)
    np.testing.assert_allclose(r[hit], ref[hit], atol=1e-9)


def test_bad_noise_parameters_are_refused_with_a_reason():
    with pytest.raises(NoiseModelError, match="unknown noise model"):
        make_noise("pink")
    with pytest.raises(NoiseModelError, match="half_width"):
        UniformNoise(-1.0)
    with pytest.raises(NoiseModelError, match="probability"):
        Outliers(dropout_rate=1.5)
    with pytest.raises(NoiseModelError, match="SCIP error codes"):
        Outliers(dropout_codes=(25,))


def test_the_sim_core_does_not_import_rclpy():
    import subprocess
    import sys

    code = (
        "import sys, hlrf_sim.world, hlrf_sim.noise, hlrf_sim.wrist, hlrf_sim.manipulator, "
        "hlrf_sim.sim; "
        "print('rclpy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
