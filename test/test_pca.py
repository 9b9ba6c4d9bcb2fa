"""The paper's PCA plane (Sec. 3.1) and its degenerate inputs."""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import (
    CoincidentPointsError,
    CollinearPointsError,
    GeometryError,
    InsufficientPointsError,
    Mounting,
    NonFiniteInputError,
    PlaneModel,
    angle_between_normals,
    beam_angles,
    beam_rays,
    paper_beam_count,
    ray_plane_ranges,
    scans_to_sweep,
    wrist_angles,
)
from hlrf_perception.plane_fit import pca_fit, sym3_eigh

MOUNTINGS = {
    "paper_sim": Mounting(),
    "prototype": Mounting.with_offset(0.0687),
    "tilted": Mounting(translation=(0.02, 0.09, 0.05), roll=-1.5, pitch=-1.45, yaw=0.1),
    "skewed": Mounting(translation=(-0.03, 0.12, -0.01), roll=-1.7, pitch=-1.6, yaw=-0.2),
}


def exact_sweep(tilt, step_deg=10.0, mounting=Mounting(), dist=0.8, scan_deg=40.0, end_deg=None):
    a = beam_angles(paper_beam_count(math.radians(scan_deg)))
    psi = wrist_angles(
        math.radians(step_deg), 0.0, None if end_deg is None else math.radians(end_deg)
    )
    plane = PlaneModel.paper(tilt, dist)
    o, u = beam_rays(a, psi, mounting)
    return plane, scans_to_sweep(ray_plane_ranges(o, u, plane), a, psi, mounting)


@pytest.mark.parametrize("mounting", MOUNTINGS.values(), ids=MOUNTINGS.keys())
@pytest.mark.parametrize("tilt_deg", [0.0, 5.0, 10.0, 20.0, 30.0, 45.0])
@pytest.mark.parametrize("step_deg", [10.0, 30.0, 180.0])
def test_noise_free_sweep_recovers_the_normal_to_1e_9_rad(mounting, tilt_deg, step_deg):
    plane, sweep = exact_sweep(math.radians(tilt_deg), step_deg, mounting)
    est = pca_fit(sweep.points, viewpoint=sweep.origins.mean(axis=0))
    assert angle_between_normals(est.normal, plane.normal) < 1e-9
    assert est.normal @ plane.normal > 0  # oriented toward the sensor, like the truth
    assert est.plane_angle == pytest.approx(math.radians(tilt_deg), abs=1e-9)
    assert est.offset == pytest.approx(plane.offset, abs=1e-9)
    # rms comes from lambda_1 of one-pass moments: round-off of (0.8 m)^2 leaves ~1e-8 m.
    assert est.rms_residual < 1e-7
    assert est.num_points == est.num_inliers == len(sweep)
    np.testing.assert_allclose(est.point @ plane.normal, plane.offset, atol=1e-9)


def test_paper_sweep_has_4104_points():
    _, sweep = exact_sweep(0.0)
    assert len(sweep) == 36 * 114 == 4104


def test_two_scans_180_degrees_apart_are_not_degenerate_with_the_default_mounting():
    plane, sweep = exact_sweep(math.radians(20), step_deg=180.0)
    assert len(sweep) == 2 * 114
    est = pca_fit(sweep.points)
    assert angle_between_normals(est.normal, plane.normal) < 1e-9
    # lambda_2 is set by the 2d = 230 mm between the two parallel lines, not by round-off.
    assert est.eigenvalues[1] > 1e-3


def test_two_scans_180_apart_without_an_offset_are_one_line():
    _, sweep = exact_sweep(math.radians(20), step_deg=180.0, mounting=Mounting.with_offset(0.0))
    with pytest.raises(CollinearPointsError, match="line"):
        pca_fit(sweep.points)


def test_a_single_noisy_scan_is_collinear():
    rng = np.random.default_rng(3)
    a = beam_angles(114)
    o, u = beam_rays(a, [0.0])
    r = ray_plane_ranges(o, u, PlaneModel.paper(0.2)) + rng.uniform(-0.01, 0.01, (1, 114))
    pts = scans_to_sweep(r, a, [0.0]).points
    # With noise the points are not exactly on a line, but the two small spreads are alike.
    pts = pts + rng.normal(scale=0.003, size=pts.shape) * [1, 1, 0]
    with pytest.raises(CollinearPointsError):
        pca_fit(pts)


def test_too_few_points():
    with pytest.raises(InsufficientPointsError, match="at least 3"):
        pca_fit(np.zeros((2, 3)))
    with pytest.raises(InsufficientPointsError, match="shape"):
        pca_fit(np.zeros((10, 2)))
    with pytest.raises(InsufficientPointsError):
        pca_fit(np.zeros((0, 3)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_points(bad):
    _, sweep = exact_sweep(0.1)
    pts = sweep.points.copy()
    pts[17, 1] = bad
    with pytest.raises(NonFiniteInputError, match="1 of 4104 points"):
        pca_fit(pts)


def test_coincident_points():
    with pytest.raises(CoincidentPointsError, match="coincide"):
        pca_fit(np.tile([0.1, 0.2, 0.8], (50, 1)))


def test_errors_are_distinct_and_share_a_base():
    kinds = {
        InsufficientPointsError,
        NonFiniteInputError,
        CoincidentPointsError,
        CollinearPointsError,
    }
    assert len(kinds) == 4
    assert all(issubclass(k, GeometryError) and issubclass(k, ValueError) for k in kinds)
    for a in kinds:
        for b in kinds - {a}:
            assert not issubclass(a, b)


def test_normal_covariance_matches_monte_carlo_spread():
    """The first-order normal covariance predicts the scatter of the normal over noisy sweeps."""
    rng = np.random.default_rng(11)
    a = beam_angles(114)
    psi = wrist_angles(math.radians(30))
    plane = PlaneModel.paper(math.radians(10))
    o, u = beam_rays(a, psi)
    r0 = ray_plane_ranges(o, u, plane)
    normals, covs = [], []
    for _ in range(400):
        pts = scans_to_sweep(r0, a, psi).points + rng.normal(
            scale=0.005, size=(len(a) * len(psi), 3)
        )
        est = pca_fit(pts)
        normals.append(est.normal)
        covs.append(est.normal_covariance)
    normals = np.array(normals)
    emp = np.cov(normals.T)
    pred = np.mean(covs, axis=0)
    # Isotropic noise: the prediction is right to within Monte-Carlo error (400 samples: ~15%).
    assert np.trace(emp) == pytest.approx(np.trace(pred), rel=0.2)
    assert abs(pred @ plane.normal @ plane.normal) < 1e-3 * np.trace(pred)


def test_normal_covariance_is_the_first_order_formula_in_full():
    # sum over j = 2, 3 of l1 lj / (n (lj - l1)^2) vj vj^T, from LAPACK's eigenpairs of the
    # sample covariance and outer products: every element, not only the trace
    rng = np.random.default_rng(12)
    pts = rng.normal(size=(500, 3)) * [0.3, 0.1, 0.004] @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    est = pca_fit(pts)
    w, v = np.linalg.eigh(np.cov(pts.T))
    n = len(pts)
    want = sum(w[0] * w[j] / (n * (w[j] - w[0]) ** 2) * np.outer(v[:, j], v[:, j]) for j in (1, 2))
    np.testing.assert_allclose(est.normal_covariance, want, rtol=1e-9, atol=1e-12 * want.max())


def test_closed_form_eigen_matches_lapack():
    rng = np.random.default_rng(5)
    for _ in range(2000):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = np.sort(rng.uniform(0, 1, 3) * 10.0 ** rng.uniform(-8, 0, 3))
        if rng.random() < 0.2:
            lam[2] = lam[1]  # a ring: the two largest equal
        if rng.random() < 0.1:
            lam[1] = lam[0] * (1 + 1e-6)  # nearly collinear: the LAPACK fallback
        a = q @ np.diag(lam) @ q.T
        w, v = sym3_eigh(a)
        v = np.array(v).T
        w2, _ = np.linalg.eigh(a)
        np.testing.assert_allclose(w, w2, atol=1e-14 * lam[2])
        np.testing.assert_allclose(v.T @ v, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(a @ v, v * np.array(w), atol=1e-12 * lam[2])
