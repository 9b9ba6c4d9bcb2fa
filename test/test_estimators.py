"""The plane estimators behind fit_plane (hlrf_perception.estimators): exactness on noise-free
sweeps, robustness to gross outliers, reproducible random draws, and the typed errors.

The Monte Carlo accuracy claims are in test_estimators_mc.py.
"""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import (
    CoincidentPointsError,
    CollinearPointsError,
    InsufficientPointsError,
    Mounting,
    NonFiniteInputError,
    PlaneModel,
    Sweep,
    angle_between_normals,
    beam_angles,
    beam_rays,
    paper_beam_count,
    ray_plane_ranges,
    scans_to_sweep,
    wrist_angles,
)
from hlrf_perception.estimators import (
    METHODS,
    NEEDS_BEAMS,
    ROBUST,
    BeamsRequiredError,
    UnknownMethodError,
    describe,
    fit_plane,
    ransac_iterations,
)

ALL = sorted(METHODS)
SEEDED = {"ransac", "msac"}
MOUNTINGS = {
    "paper_sim": Mounting(),
    "prototype": Mounting.with_offset(0.0687),
    "tilted": Mounting(translation=(0.02, 0.09, 0.05), roll=-1.5, pitch=-1.45, yaw=0.1),
}


def exact_sweep(tilt, step_deg=10.0, mounting=Mounting(), dist=0.8, scan_deg=40.0):
    a = beam_angles(paper_beam_count(math.radians(scan_deg)))
    psi = wrist_angles(math.radians(step_deg))
    plane = PlaneModel.paper(tilt, dist)
    o, u = beam_rays(a, psi, mounting)
    return plane, scans_to_sweep(ray_plane_ranges(o, u, plane), a, psi, mounting)


def with_ranges(sweep, r):
    return Sweep(
        points=sweep.origins + r[:, None] * sweep.directions,
        origins=sweep.origins,
        directions=sweep.directions,
        ranges=r,
        scan_index=sweep.scan_index,
        wrist_angles=sweep.wrist_angles,
    )


def opts(method, seed=0):
    return {"seed": seed} if method in SEEDED else {}


# --------------------------------------------------------------------------------------------
# Noise-free sweeps: every estimator is exact.


@pytest.mark.parametrize("mounting", MOUNTINGS.values(), ids=MOUNTINGS.keys())
@pytest.mark.parametrize("tilt_deg", [0.0, 10.0, 30.0, 45.0])
@pytest.mark.parametrize("method", ALL)
def test_noise_free_sweep_recovers_the_normal_to_1e_6_rad(method, tilt_deg, mounting):
    plane, sweep = exact_sweep(math.radians(tilt_deg), 10.0, mounting)
    est = fit_plane(sweep, method, **opts(method))
    assert angle_between_normals(est.normal, plane.normal) < 1e-6
    assert est.normal @ plane.normal > 0  # toward the sensor, as the truth is
    assert np.linalg.norm(est.normal) == pytest.approx(1.0, abs=1e-12)
    assert est.plane_angle == pytest.approx(math.radians(tilt_deg), abs=1e-6)
    assert est.offset == pytest.approx(plane.offset, abs=1e-6)
    assert est.point @ est.normal == pytest.approx(est.offset, abs=1e-9)
    assert est.rms_residual < 1e-6
    assert est.method == method
    assert est.num_points == len(sweep)
    # Noise-free: every point lies on the plane, so every point is an inlier.
    assert est.inliers.shape == (len(sweep),) and est.inliers.all()
    assert est.num_inliers == len(sweep)
    assert est.eigenvalues.shape == (3,) and np.all(np.diff(est.eigenvalues) >= 0)
    assert est.normal_covariance.shape == (3, 3) and np.all(np.isfinite(est.normal_covariance))
    assert est.compute_time > 0


@pytest.mark.parametrize("method", ALL)
def test_coarse_wrist_step_and_two_scans(method):
    """Delta theta_w = 30 deg (12 scans) and 180 deg (two parallel lines 230 mm apart)."""
    for step in (30.0, 180.0):
        plane, sweep = exact_sweep(math.radians(20.0), step)
        est = fit_plane(sweep, method, **opts(method))
        assert angle_between_normals(est.normal, plane.normal) < 1e-6, step


@pytest.mark.parametrize("method", sorted(set(ALL) - NEEDS_BEAMS))
def test_point_methods_take_bare_points_and_a_viewpoint(method):
    plane, sweep = exact_sweep(math.radians(15.0))
    est = fit_plane(sweep.points, method, **opts(method))
    assert angle_between_normals(est.normal, plane.normal) < 1e-6
    assert est.normal @ plane.normal > 0  # default viewpoint: the frame origin (the wrist)
    away = fit_plane(sweep.points, method, viewpoint=(0.0, 0.0, 5.0), **opts(method))
    assert away.normal @ plane.normal < 0
    assert away.offset == pytest.approx(-est.offset, abs=1e-6)


# --------------------------------------------------------------------------------------------
# Gross outliers.

OUTLIER_FRACTION = 0.10


def outlier_sweep(tilt_deg, seed):
    """The paper's sweep (uniform +-10 mm) with 10 % of the ranges replaced by values 50-300 mm
    in front of or behind the plate (spatter, clamps, a second surface). Returns the plane, the
    sweep and the mask of replaced beams."""
    plane, sweep = exact_sweep(math.radians(tilt_deg))
    rng = np.random.default_rng(seed)
    k = len(sweep)
    r = sweep.ranges + rng.uniform(-0.010, 0.010, k)
    bad = np.zeros(k, dtype=bool)
    bad[rng.choice(k, int(round(OUTLIER_FRACTION * k)), replace=False)] = True
    r[bad] = sweep.ranges[bad] + rng.choice([-1.0, 1.0], bad.sum()) * rng.uniform(
        0.05, 0.30, bad.sum()
    )
    return plane, with_ranges(sweep, r), bad


def test_robust_set_is_what_the_docs_say():
    assert ROBUST == {"msac", "hough"}
    assert ROBUST <= set(METHODS)


@pytest.mark.parametrize("tilt_deg", [0.0, 20.0, 30.0])
@pytest.mark.parametrize("method", sorted(ROBUST))
def test_robust_estimators_stay_within_0_2_deg_with_10_percent_outliers(method, tilt_deg):
    for seed in range(3):
        plane, sweep, bad = outlier_sweep(tilt_deg, seed)
        est = fit_plane(sweep, method, **opts(method, seed))
        assert math.degrees(angle_between_normals(est.normal, plane.normal)) < 0.2
        # A replaced range is >= 50 mm off along a beam at most ~25 deg from the normal, i.e.
        # >= 45 mm off the plane: outside the 2 sigma = 11.5 mm band. A kept one is <= 10 mm off.
        # So the inlier mask is exactly the complement of the outliers.
        np.testing.assert_array_equal(est.inliers, ~bad)
        assert est.num_inliers == len(sweep) - bad.sum()


@pytest.mark.parametrize("tilt_deg", [20.0, 30.0])
def test_pca_does_not_stay_within_0_2_deg_with_10_percent_outliers(tilt_deg):
    """The outliers lie along the beams, a cone about z_w; on a tilted plate (normal theta_p away
    from z_w) they pull the PCA normal toward z_w by far more than 0.2 deg."""
    for seed in range(3):
        plane, sweep, _ = outlier_sweep(tilt_deg, seed)
        est = fit_plane(sweep, "pca")
        assert math.degrees(angle_between_normals(est.normal, plane.normal)) > 0.2


@pytest.mark.parametrize("method", ["range_ml", "minimax"])
def test_range_space_fits_are_not_robust(method):
    """Least squares and L-infinity have no outlier rejection: said in the docs, shown here."""
    errs = []
    for seed in range(3):
        plane, sweep, _ = outlier_sweep(20.0, seed)
        errs.append(
            math.degrees(angle_between_normals(fit_plane(sweep, method).normal, plane.normal))
        )
    assert max(errs) > 0.2


def test_msac_with_range_ml_refit_is_robust_and_uses_the_beams():
    plane, sweep, bad = outlier_sweep(30.0, 1)
    est = fit_plane(sweep, "msac", refit="range_ml", seed=1)
    assert math.degrees(angle_between_normals(est.normal, plane.normal)) < 0.2
    np.testing.assert_array_equal(est.inliers, ~bad)
    with pytest.raises(BeamsRequiredError):
        fit_plane(sweep.points, "msac", refit="range_ml", seed=1)


def near_surface_sweep(tilt_deg, seed):
    """The paper's sweep (uniform +-10 mm) with a second surface close behind the plate: 10 % of
    the beams on one half of it read 18-22 mm long, i.e. 14.0-22.0 mm off the plate (incidence up
    to 40 deg at theta_p = 20 deg): outside the 2 sigma = 11.5 mm inlier band but inside msac's
    first, twice as wide band (lo_scale 2)."""
    plane, sweep = exact_sweep(math.radians(tilt_deg))
    rng = np.random.default_rng(seed)
    k = len(sweep)
    r = sweep.ranges + rng.uniform(-0.010, 0.010, k)
    x = sweep.points[:, 0]
    bad = np.zeros(k, dtype=bool)
    half = np.flatnonzero(x > np.median(x))
    bad[rng.choice(half, int(OUTLIER_FRACTION * k), replace=False)] = True
    r[bad] = sweep.ranges[bad] + rng.uniform(0.018, 0.022, bad.sum())
    return plane, with_ranges(sweep, r), bad


@pytest.mark.parametrize("tilt_deg", [0.0, 10.0, 20.0])
def test_msac_local_optimisation_drops_a_surface_inside_its_first_wide_band(tilt_deg):
    """The refits at the final threshold (Chum's LO with a shrinking band) are what removes points
    the first, wide band let in. Points only (refit="pca": the range-space step cannot mend the
    inlier set here). Measured over these 12 cases: 0.003-0.072 deg and the inlier set exact;
    without the refits (PCA on the wide band) 0.60-0.70 deg and 80-154 points wrong, as PCA of
    all points (0.61-0.70 deg)."""
    for seed in range(4):
        plane, sweep, bad = near_surface_sweep(tilt_deg, seed)
        est = fit_plane(sweep.points, "msac", refit="pca", seed=seed)
        assert math.degrees(angle_between_normals(est.normal, plane.normal)) < 0.2, seed
        np.testing.assert_array_equal(est.inliers, ~bad)
        # The surface does tilt a fit that keeps it (so the check above can fail).
        pca = fit_plane(sweep.points, "pca")
        assert math.degrees(angle_between_normals(pca.normal, plane.normal)) > 0.4, seed


# --------------------------------------------------------------------------------------------
# RANSAC parameters and reproducibility.


def test_paper_ransac_iteration_count():
    # Sec. 4.3 / Table 5: alpha = 0.955, P = 0.999, m = 3 give N = 4.
    assert ransac_iterations(0.955, 0.999, 3) == 4
    # (1 - 0.5^3)^N <= 0.01 first at N = 35 (0.875^34 = 0.0106, 0.875^35 = 0.0093).
    assert ransac_iterations(0.5, 0.99, 3) == 35
    assert ransac_iterations(1.0, 0.99) == 1


def test_paper_ransac_defaults():
    d = describe()["ransac"]
    assert d["inlier_ratio"] == 0.955 and d["probability"] == 0.999
    assert d["sigma"] == pytest.approx(0.010 / math.sqrt(3.0))  # uniform +-10 mm
    assert d["threshold"] is None  # 2 sigma
    assert d["refit"] is False  # the paper keeps the 3-point plane


@pytest.mark.parametrize("method", sorted(SEEDED))
def test_seeds_make_the_random_draw_reproducible(method):
    _, sweep, _ = outlier_sweep(20.0, 7)
    a = fit_plane(sweep, method, seed=42)
    b = fit_plane(sweep, method, seed=42)
    c = fit_plane(sweep, method, rng=np.random.default_rng(42))
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_array_equal(a.inliers, b.inliers)
    np.testing.assert_array_equal(a.normal, c.normal)
    others = [fit_plane(sweep, method, seed=s).normal for s in range(43, 48)]
    if method == "ransac":
        # The paper's RANSAC returns a 3-point plane: different draws give different planes.
        assert any(not np.array_equal(a.normal, o) for o in others)


def test_paper_ransac_returns_a_plane_through_three_of_the_points():
    _, sweep, _ = outlier_sweep(10.0, 3)
    est = fit_plane(sweep, "ransac", seed=3)
    res = np.abs(sweep.points @ est.normal - est.offset)
    assert np.sort(res)[:3].max() < 1e-12
    np.testing.assert_array_equal(est.inliers, res < 2.0 * 0.010 / math.sqrt(3.0))


# --------------------------------------------------------------------------------------------
# Typed errors.


def sweep_of(points):
    p = np.asarray(points, dtype=float)
    u = np.tile([0.0, 0.0, 1.0], (len(p), 1)) if p.ndim == 2 and p.shape[1:] == (3,) else p
    return Sweep(
        points=p,
        origins=p - u,
        directions=u,
        ranges=np.ones(len(p)),
        scan_index=np.zeros(len(p), int),
        wrist_angles=np.zeros(1),
    )


@pytest.mark.parametrize("method", ALL)
def test_too_few_points(method):
    for pts in (np.zeros((2, 3)), np.zeros((0, 3))):
        with pytest.raises(InsufficientPointsError):
            fit_plane(sweep_of(pts), method, **opts(method))
    flat = np.zeros((10, 2))
    with pytest.raises(InsufficientPointsError, match="shape"):
        fit_plane(sweep_of(flat) if method in NEEDS_BEAMS else flat, method, **opts(method))


@pytest.mark.parametrize("method", ALL)
def test_non_finite_input(method):
    _, sweep = exact_sweep(0.1)
    pts = sweep.points.copy()
    pts[5, 2] = np.nan
    bad = Sweep(
        pts, sweep.origins, sweep.directions, sweep.ranges, sweep.scan_index, sweep.wrist_angles
    )
    with pytest.raises(NonFiniteInputError):
        fit_plane(bad, method, **opts(method))
    if method in NEEDS_BEAMS:
        u = sweep.directions.copy()
        u[3, 0] = np.inf
        with pytest.raises(NonFiniteInputError):
            fit_plane(
                Sweep(
                    sweep.points,
                    sweep.origins,
                    u,
                    sweep.ranges,
                    sweep.scan_index,
                    sweep.wrist_angles,
                ),
                method,
            )


@pytest.mark.parametrize("method", ALL)
def test_coincident_points(method):
    with pytest.raises(CoincidentPointsError):
        fit_plane(sweep_of(np.tile([0.1, 0.2, 0.8], (50, 1))), method, **opts(method))


@pytest.mark.parametrize("method", ALL)
def test_collinear_points(method):
    # One scan: a line. And two scans 180 deg apart with no offset: still one line.
    a = beam_angles(114)
    o, u = beam_rays(a, [0.0])
    one = scans_to_sweep(ray_plane_ranges(o, u, PlaneModel.paper(0.2)), a, [0.0])
    with pytest.raises(CollinearPointsError):
        fit_plane(one, method, **opts(method))
    _, two = exact_sweep(math.radians(20), step_deg=180.0, mounting=Mounting.with_offset(0.0))
    with pytest.raises(CollinearPointsError):
        fit_plane(two, method, **opts(method))


@pytest.mark.parametrize("method", sorted(NEEDS_BEAMS))
def test_range_methods_need_a_sweep(method):
    _, sweep = exact_sweep(0.2)
    with pytest.raises(BeamsRequiredError, match="Sweep"):
        fit_plane(sweep.points, method)
    with pytest.raises(InsufficientPointsError):
        fit_plane(
            Sweep(
                sweep.points,
                sweep.origins[:10],
                sweep.directions,
                sweep.ranges,
                sweep.scan_index,
                sweep.wrist_angles,
            ),
            method,
        )


def test_errors_are_value_errors_with_the_geometry_base():
    from hlrf_geometry.geometry import GeometryError

    assert issubclass(BeamsRequiredError, GeometryError)
    assert issubclass(UnknownMethodError, ValueError)


def test_unknown_method_and_option():
    _, sweep = exact_sweep(0.2)
    with pytest.raises(UnknownMethodError, match="choose one of"):
        fit_plane(sweep, "lsq")
    with pytest.raises(TypeError):
        fit_plane(sweep, "pca", threshold=0.01)


def test_registry_names():
    assert set(METHODS) == {"pca", "ransac", "msac", "hough", "range_ml", "minimax"}
    assert NEEDS_BEAMS == {"range_ml", "minimax"}


@pytest.mark.parametrize("tilt_deg", [0.0, 10.0, 30.0])
def test_hough_accumulator_peak_alone_is_within_one_final_cell(tilt_deg):
    """Without the refit, the answer is a node of the final (alpha, beta) grid: on a noise-free
    sweep it is within one final cell (0.01 deg) of the truth."""
    plane, sweep = exact_sweep(math.radians(tilt_deg), 10.0, MOUNTINGS["tilted"])
    est = fit_plane(sweep, "hough", refit=False, final_step=math.radians(0.01))
    assert math.degrees(angle_between_normals(est.normal, plane.normal)) < 0.01
    assert est.inliers.all()


def test_msac_range_ml_refit_is_the_range_ml_plane_on_a_clean_sweep():
    """msac's refit is one Gauss-Newton step from the PCA plane; the step is second order in
    PCA's ~5e-4 rad error, so it lands within ~1e-7 rad of the converged range_ml plane."""
    plane, sweep = exact_sweep(math.radians(25.0))
    rng = np.random.default_rng(5)
    noisy = with_ranges(sweep, sweep.ranges + rng.uniform(-0.010, 0.010, len(sweep)))
    a = fit_plane(noisy, "msac", seed=0)
    b = fit_plane(noisy, "range_ml", tol=1e-12)
    assert a.inliers.all()
    assert angle_between_normals(a.normal, b.normal) < 1e-6
    assert a.offset == pytest.approx(b.offset, abs=1e-6)
