import numpy as np
import pytest

from drake_fxt.math.envelope import (
    envelope_bounds,
    error_transform,
    inside_envelope,
    performance_function,
    psi_terms,
    s2_error,
    transform_gain,
    transform_gain_from_S1,
    transformed_error,
)

K1 = np.array([1.0, 0.8])
K2 = np.array([0.8, 1.0])
SIG = dict(sigma0=[1.5, 1.5], sigma_inf=[0.02, 0.02], varpi=[1.0, 1.0])


def test_performance_function_by_hand():
    s, sd, sdd = performance_function(0.0, **SIG)
    np.testing.assert_allclose(s, [1.5, 1.5])
    np.testing.assert_allclose(sd, [-1.48, -1.48])
    np.testing.assert_allclose(sdd, [1.48, 1.48])
    s, sd, _ = performance_function(np.log(2.0), **SIG)
    np.testing.assert_allclose(s, [0.76, 0.76])  # 1.48 / 2 + 0.02
    np.testing.assert_allclose(sd, [-0.74, -0.74])


def test_performance_function_derivatives_match_finite_differences():
    eps = 1e-6
    for t in (0.3, 2.0, 7.5):
        s_p, sd_p, _ = performance_function(t + eps, **SIG)
        s_m, sd_m, _ = performance_function(t - eps, **SIG)
        _, sd, sdd = performance_function(t, **SIG)
        np.testing.assert_allclose((s_p - s_m) / (2 * eps), sd, rtol=1e-7)
        np.testing.assert_allclose((sd_p - sd_m) / (2 * eps), sdd, rtol=1e-7)


def test_performance_function_vectorised_over_time():
    t = np.array([0.0, 1.0, 2.0])
    s, _, _ = performance_function(t, **SIG)
    assert s.shape == (3, 2)
    np.testing.assert_allclose(s[1], performance_function(1.0, **SIG)[0])


def test_envelope_bounds_use_k1_below_and_k2_above():
    lo, hi = envelope_bounds([1.5, 1.5], K1, K2)
    np.testing.assert_allclose(lo, [-1.5, -1.2])
    np.testing.assert_allclose(hi, [1.2, 1.5])
    assert inside_envelope([-1.49, 1.49], [1.5, 1.5], K1, K2).all()
    assert not inside_envelope([0.8, 0.0], [1.0, 1.0], K1, K2)[0]  # strict
    assert not inside_envelope([0.0, -1.21], [1.5, 1.5], K1, K2)[1]


def test_transformed_error_by_hand_and_inverse_of_19(rng):
    np.testing.assert_allclose(transformed_error([0.0, 0.0], [1.0, 1.0], K1, K2),
                               [0.5 * np.log(1 / 0.8), 0.5 * np.log(0.8 / 1)])
    S = rng.normal(size=(50, 2)) * 2
    sigma = rng.uniform(0.02, 1.5, size=(50, 2))
    z1 = sigma * error_transform(S, K1, K2)
    np.testing.assert_allclose(transformed_error(z1, sigma, K1, K2), S, rtol=1e-9, atol=1e-9)


def test_transformed_error_is_nan_outside_envelope():
    S1 = transformed_error([1.3, 0.0], [1.5, 1.5], K1, K2)
    assert np.isnan(S1[0]) and np.isfinite(S1[1])


def test_dS1_dt_equals_h_S2_along_a_trajectory():
    # z1(t) chosen smooth and inside the envelope; z2 = dz1/dt exactly.
    def z1(t):
        return np.array([0.3 * np.exp(-2 * t) * np.cos(3 * t), 0.4 * np.exp(-1.5 * t)])

    def z2(t):
        return np.array([0.3 * np.exp(-2 * t) * (-2 * np.cos(3 * t) - 3 * np.sin(3 * t)),
                         -0.6 * np.exp(-1.5 * t)])

    eps = 1e-6
    for t in (0.1, 0.8, 2.5):
        def S1(tt):
            return transformed_error(z1(tt), performance_function(tt, **SIG)[0], K1, K2)
        fd = (S1(t + eps) - S1(t - eps)) / (2 * eps)
        sigma, sd, sdd = performance_function(t, **SIG)
        psi, _ = psi_terms(sigma, sd, sdd)
        h = transform_gain(z1(t), sigma, K1, K2)
        np.testing.assert_allclose(fd, h * s2_error(z1(t), z2(t), psi), rtol=1e-6)
        assert np.all(h > 0)


def test_psi_dot_matches_finite_difference():
    eps = 1e-6
    for t in (0.2, 3.0):
        p_p, _ = psi_terms(*performance_function(t + eps, **SIG))
        p_m, _ = psi_terms(*performance_function(t - eps, **SIG))
        _, pd = psi_terms(*performance_function(t, **SIG))
        np.testing.assert_allclose((p_p - p_m) / (2 * eps), pd, rtol=1e-6)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_envelope_functions_work_for_n_joints(n, rng):
    k1, k2 = np.full(n, 0.9), np.full(n, 1.1)
    sigma = np.full(n, 0.5)
    z1 = rng.uniform(-0.4, 0.5, n)
    S1 = transformed_error(z1, sigma, k1, k2)
    assert S1.shape == (n,)
    np.testing.assert_allclose(sigma * error_transform(S1, k1, k2), z1, rtol=1e-10)


def test_gain_in_S1_equals_gain_in_z1(rng):
    S = rng.uniform(-6, 6, size=(200, 2))
    sigma = rng.uniform(0.02, 1.5, size=(200, 2))
    z1 = sigma * error_transform(S, K1, K2)
    np.testing.assert_allclose(transform_gain_from_S1(S, sigma, K1, K2),
                               transform_gain(z1, sigma, K1, K2), rtol=1e-9)
    # the minimum over S1 is at S1 = 0: h >= 2 / (sigma (k1 + k2))
    np.testing.assert_allclose(transform_gain_from_S1(np.zeros(2), 1.0, K1, K2), 2 / (K1 + K2))
