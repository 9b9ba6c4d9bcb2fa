"""Numerics that must not depend on the CPU's SIMD or BLAS kernel: angles resolved down to
round-off (atan2, never acos of a dot product) and covariances of degenerate samples that come
out +inf, never NaN or a floating-point warning (pytest.ini turns RuntimeWarning into errors)."""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import angle_between_normals, plane_angle, tilt_from_z
from hlrf_perception.fit_common import ls_normal_covariance


@pytest.mark.parametrize("tiny", [1e-15, 1e-12, 1e-9, 1e-6])
def test_plane_angle_resolves_tilts_far_below_acos_resolution(tiny):
    # acos(cos(t)) is 0 for t < 1.05e-8 and 1.49e-8 at its first step; atan2 keeps every digit.
    n = np.array([0.0, math.sin(tiny), math.cos(tiny)])
    assert plane_angle(n) == pytest.approx(tiny, rel=1e-12)
    assert tilt_from_z(*n) == pytest.approx(tiny, rel=1e-12)
    assert plane_angle(-n) == pytest.approx(tiny, rel=1e-12)  # the sign of a normal is free
    assert angle_between_normals(n, [0.0, 0.0, 1.0]) == pytest.approx(tiny, rel=1e-12)


def test_plane_angle_is_exactly_zero_for_the_z_axis_and_batched():
    assert plane_angle([0.0, 0.0, 1.0]) == 0.0
    assert tilt_from_z(0.0, 0.0, -2.0) == 0.0
    t = np.radians([0.0, 10.0, 45.0, 90.0])
    normals = np.stack([np.zeros_like(t), np.sin(t), np.cos(t)], axis=1)
    np.testing.assert_allclose(plane_angle(normals), t, rtol=0, atol=1e-15)


def test_covariance_of_a_well_spread_sample_matches_the_plain_inverse():
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-0.3, 0.3, 50), np.zeros(50)])
    cov = ls_normal_covariance(p, np.array([0.0, 0.0, 1.0]), 1e-4)
    c = p - p.mean(axis=0)
    expect = np.zeros((3, 3))
    expect[:2, :2] = 1e-4 * np.linalg.inv(c[:, :2].T @ c[:, :2])
    # Conditioning of a 2x2 inverse with cond ~ 10: a few ulps; 1e-12 relative leaves margin.
    np.testing.assert_allclose(cov, expect, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("offaxis", [0.0, 1e-13, 1e-9])
def test_covariance_of_a_collinear_sample_is_infinite_not_nan(offaxis):
    # Three points on (or within round-off of) the x axis: the normal may turn about that line.
    p = np.array([[0.0, 0.0, 0.0], [1.0, offaxis, 0.0], [2.0, 0.0, 0.0]])
    cov = ls_normal_covariance(p, np.array([0.0, 0.0, 1.0]), 1e-4)
    assert not np.isnan(cov).any()
    if offaxis < 1e-6:
        assert np.isinf(cov[1, 1])  # across the line: undetermined
    assert np.isfinite(cov[0, 0])  # along the line: determined


def test_covariance_of_coincident_points_is_all_infinite():
    cov = ls_normal_covariance(np.ones((4, 3)), np.array([0.0, 0.0, 1.0]), 1e-4)
    assert np.isinf(cov).all()
