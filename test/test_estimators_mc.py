"""Seeded Monte Carlo over the paper's simulated set-up (Sec. 3.1: 114 beams in 40 deg,
d = 115 mm, plate 800 mm away, Delta theta_w = 10 deg, 4104 points), with the paper's error
figures: E_theta = mean of theta_n - theta_p, sigma_theta its standard deviation, and the maximum
error |E_theta| + sigma_theta.

The expectations come from the noise model, not from running the estimators:

* PCA's bias: range noise e_i along beam u_i adds s^2 mean(u u^T) to the expected covariance
  of the points (s^2 the noise variance); its smallest eigenvector is tilted off the plate
  normal, which predicts E_theta of PCA. range_ml fits in range space, where the noise enters
  linearly, so its E_theta is zero to first order.
* The Gaussian Cramer-Rao bound on sigma_theta follows from the Fisher information J^T J / s^2
  of the range model at the truth (J the derivatives of r_hat_i(n, c)): least squares attains
  it for any noise of variance s^2; no unbiased estimator beats it under Gaussian noise; under
  bounded (uniform) noise the minimax fit, whose error falls as 1/n, goes far below it.
"""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import (
    Mounting,
    PlaneModel,
    beam_angles,
    beam_rays,
    paper_beam_count,
    plane_angle,
    ray_plane_ranges,
    scans_to_sweep,
    wrist_angles,
)
from hlrf_perception.estimators import fit_plane

TRIALS = 200
HALF_WIDTH = 0.010  # uniform +-10 mm (Table 1)
S2 = HALF_WIDTH**2 / 3.0  # its variance

A = beam_angles(paper_beam_count(math.radians(40.0)))
PSI = wrist_angles(math.radians(10.0))
MOUNT = Mounting()
O, U = beam_rays(A, PSI, MOUNT)


def trials(tilt_deg, noise, methods, seed):
    """theta_n - theta_p in degrees, (TRIALS,) per method."""
    plane = PlaneModel.paper(math.radians(tilt_deg))
    r0 = ray_plane_ranges(O, U, plane)
    rng = np.random.default_rng(seed)
    out = {m: np.empty(TRIALS) for m in methods}
    for t in range(TRIALS):
        if noise == "uniform":
            nz = rng.uniform(-HALF_WIDTH, HALF_WIDTH, r0.shape)
        else:
            nz = rng.normal(0.0, math.sqrt(S2), r0.shape)
        sweep = scans_to_sweep(r0 + nz, A, PSI, MOUNT)
        for m in methods:
            out[m][t] = math.degrees(fit_plane(sweep, m).plane_angle) - tilt_deg
    return out


def stats(err):
    e, s = float(np.mean(err)), float(np.std(err, ddof=1))
    return e, s, abs(e) + s


def exact(tilt_deg):
    plane = PlaneModel.paper(math.radians(tilt_deg))
    return plane, scans_to_sweep(ray_plane_ranges(O, U, plane), A, PSI, MOUNT)


def predicted_pca_bias_deg(tilt_deg):
    _, sw = exact(tilt_deg)
    c = np.cov(sw.points.T) + S2 * (sw.directions.T @ sw.directions) / len(sw)
    n = np.linalg.eigh(c)[1][:, 0]
    return math.degrees(plane_angle(n)) - tilt_deg


def crb_sigma_theta_deg(tilt_deg):
    """sqrt of the Gaussian Cramer-Rao bound on theta_n, from the range model at the truth."""
    plane, sw = exact(tilt_deg)
    n = plane.normal
    # Tangent basis at n; the range model r_hat = (c - n.o)/(n.u) with n -> n + a e1 + b e2.
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    nu = sw.directions @ n
    # d r_hat / d(a, b) = -(e . q)/(n.u) with q the point on the plane; d r_hat / dc = 1/(n.u).
    j = np.stack([-(sw.points @ e1) / nu, -(sw.points @ e2) / nu, 1.0 / nu], axis=1)
    cov = S2 * np.linalg.inv(j.T @ j)
    # theta(a, b) by central differences.
    h = 1e-6

    def theta(a, b):
        m = n + a * e1 + b * e2
        return plane_angle(m / np.linalg.norm(m))

    g = np.array([(theta(h, 0) - theta(-h, 0)) / (2 * h), (theta(0, h) - theta(0, -h)) / (2 * h)])
    return math.degrees(math.sqrt(g @ cov[:2, :2] @ g))


@pytest.fixture(scope="module")
def uniform_runs():
    return {
        t: trials(t, "uniform", ["pca", "range_ml", "minimax"], seed=100 + int(t))
        for t in (20.0, 30.0)
    }


@pytest.fixture(scope="module")
def gaussian_run():
    return trials(20.0, "gaussian", ["range_ml", "minimax"], seed=7)


@pytest.mark.parametrize("tilt_deg", [20.0, 30.0])
def test_range_ml_has_a_smaller_maximum_error_than_pca(uniform_runs, tilt_deg):
    run = uniform_runs[tilt_deg]
    e_pca, s_pca, m_pca = stats(run["pca"])
    e_ml, s_ml, m_ml = stats(run["range_ml"])
    assert m_ml < m_pca
    # Why: PCA is biased by the amount the noise model predicts, range_ml is not.
    bias = predicted_pca_bias_deg(tilt_deg)
    assert bias > 0.015  # a visible bias: 0.025 deg at 20, 0.028 deg at 30 (vs sigma ~0.03 deg)
    se = 4.0 * s_pca / math.sqrt(TRIALS)  # 4 standard errors of the mean
    assert abs(e_pca - bias) < se
    assert abs(e_ml) < 4.0 * s_ml / math.sqrt(TRIALS)
    # The spreads are alike (both are least squares, PCA near-efficient): the gain is the bias.
    assert s_ml == pytest.approx(s_pca, rel=0.15)


def test_range_ml_attains_the_cramer_rao_bound_under_gaussian_noise(gaussian_run):
    _, s_ml, _ = stats(gaussian_run["range_ml"])
    # sample std of 200 draws: relative standard error 1/sqrt(2 * 199) = 5 %; allow 3 of them.
    assert s_ml == pytest.approx(crb_sigma_theta_deg(20.0), rel=0.15)


@pytest.mark.parametrize("tilt_deg", [20.0, 30.0])
def test_minimax_beats_range_ml_under_uniform_noise(uniform_runs, tilt_deg):
    run = uniform_runs[tilt_deg]
    _, s_ml, m_ml = stats(run["range_ml"])
    _, s_mm, m_mm = stats(run["minimax"])
    assert m_mm < m_ml
    # Far below the Gaussian Cramer-Rao bound (which range_ml meets, as any least squares does).
    crb = crb_sigma_theta_deg(tilt_deg)
    assert s_ml == pytest.approx(crb, rel=0.15)
    assert s_mm < 0.25 * crb


def test_minimax_loses_to_range_ml_under_gaussian_noise(gaussian_run):
    _, s_ml, m_ml = stats(gaussian_run["range_ml"])
    _, s_mm, m_mm = stats(gaussian_run["minimax"])
    assert m_mm > m_ml
    # The Gaussian bound holds for minimax too: it cannot go below it.
    assert s_mm > crb_sigma_theta_deg(20.0)


def test_range_ml_normal_covariance_predicts_its_spread():
    """The reported (J^T J)^-1 sigma_hat^2 matches the scatter of the normal over Gaussian trials
    (200 samples: the trace of a sample covariance is good to ~10 %)."""
    plane = PlaneModel.paper(math.radians(20.0))
    r0 = ray_plane_ranges(O, U, plane)
    rng = np.random.default_rng(21)
    normals, covs = [], []
    for _ in range(TRIALS):
        sweep = scans_to_sweep(r0 + rng.normal(0.0, math.sqrt(S2), r0.shape), A, PSI, MOUNT)
        est = fit_plane(sweep, "range_ml")
        normals.append(est.normal)
        covs.append(est.normal_covariance)
    emp = np.cov(np.array(normals).T)
    pred = np.mean(covs, axis=0)
    assert np.trace(emp) == pytest.approx(np.trace(pred), rel=0.25)
    assert abs(plane.normal @ pred @ plane.normal) < 1e-3 * np.trace(pred)  # tangent to the sphere


def test_msac_points_only_ray_refit_beats_orthogonal_least_squares():
    """Bare points (no beams): msac's default refit takes each point's beam as the ray from the
    frame origin and fits in range space; on the prototype geometry (d = 68.7 mm, 580 mm, high
    incidence at the fan's ends) with Gaussian noise along the beams it is more accurate than
    its orthogonal least-squares (PCA) refit. Paired over 4 x 100 seeded sweeps: measured
    -0.0058° (standard error 0.0014°) on 2026-12-22; required: better by 3 standard errors."""
    from hlrf_geometry.geometry import angle_between_normals
    from hlrf_perception.ransac import msac_fit
    from hlrf_sim.paper import paper_sweeps

    diffs = []
    for tilt in (0, 10, 20, 30):
        b = paper_sweeps(math.radians(tilt), 30.0, 100, seed=[3, tilt], geometry="prototype",
                         noise_model="gaussian", noise=0.00577)  # fmt: skip
        for k in range(100):
            r = b.ranges[k]
            ok = np.isfinite(r)
            p = (b.origins + r[:, None] * b.directions)[ok]
            ray = angle_between_normals(msac_fit(p, seed=k).normal, b.plane.normal)
            pca = angle_between_normals(msac_fit(p, seed=k, refit="pca").normal, b.plane.normal)
            diffs.append(math.degrees(ray - pca))
    d = np.asarray(diffs)
    se = d.std(ddof=1) / math.sqrt(d.size)
    assert d.mean() + 3.0 * se < 0.0, (d.mean(), se)
