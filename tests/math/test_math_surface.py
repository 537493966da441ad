import numpy as np
import pytest

from drake_fxt.math.surface import phi, phi_coefficients, phi_derivative, sig, sign, sliding_surface

P2, Q2, MU = 17, 23, 0.1


def test_sig_by_hand():
    np.testing.assert_allclose(sig([-8.0, 0.0, 4.0], 1 / 3), [-2.0, 0.0, 4 ** (1 / 3)])
    np.testing.assert_allclose(sig([-2.0, 3.0], 2.0), [-4.0, 9.0])


def test_sign_exact_and_smoothed():
    np.testing.assert_array_equal(sign([-2.0, 0.0, 0.5]), [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(sign([0.01, -1.0], 0.01), [np.tanh(1.0), np.tanh(-100.0)])


def test_phi_coefficients_by_hand():
    r = P2 / Q2
    l1, l2 = phi_coefficients(P2, Q2, MU)
    assert l1 == pytest.approx((2 - r) * MU ** (r - 1))
    assert l2 == pytest.approx((r - 1) * MU ** (r - 2))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_phi_is_C1_at_mu(side):
    eps = 1e-9
    inner, outer = side * (MU - eps), side * (MU + eps)
    assert phi(inner, P2, Q2, MU) == pytest.approx(phi(outer, P2, Q2, MU), abs=1e-8)
    assert phi_derivative(inner, P2, Q2, MU) == pytest.approx(
        phi_derivative(outer, P2, Q2, MU), rel=1e-6)
    # and the value at mu itself is Sig^(p/q)(mu)
    assert phi(side * MU, P2, Q2, MU) == pytest.approx(side * MU ** (P2 / Q2))


def test_phi_branches():
    # polynomial branch iff |S1| <= mu
    l1, l2 = phi_coefficients(P2, Q2, MU)
    np.testing.assert_allclose(phi([0.05, -0.05], P2, Q2, MU),
                               [l1 * 0.05 + l2 * 0.05 ** 2, -(l1 * 0.05 + l2 * 0.05 ** 2)])
    np.testing.assert_allclose(phi([0.5, -2.0], P2, Q2, MU),
                               [0.5 ** (P2 / Q2), -(2.0 ** (P2 / Q2))])
    assert phi(0.0, P2, Q2, MU) == 0.0


def test_phi_derivative_matches_finite_differences(rng):
    x = np.concatenate([rng.uniform(-0.099, 0.099, 50), rng.uniform(0.11, 3, 25),
                        -rng.uniform(0.11, 3, 25)])
    eps = 1e-7
    fd = (phi(x + eps, P2, Q2, MU) - phi(x - eps, P2, Q2, MU)) / (2 * eps)
    np.testing.assert_allclose(phi_derivative(x, P2, Q2, MU), fd, rtol=1e-6)
    assert np.all(np.isfinite(phi_derivative(np.array([0.0]), P2, Q2, MU)))


def test_sliding_surface_by_hand():
    S1 = np.array([0.5, -0.05])
    S2 = np.array([0.1, 0.2])
    hbar = np.array([0.3, -0.1])
    L1, L2 = np.array([5.0, 3.0]), np.array([5.0, 4.0])
    l1, l2 = phi_coefficients(P2, Q2, MU)
    expected = np.array([
        0.1 + 5 * 0.5 ** (23 / 17) + 5 * 0.5 ** (17 / 23) - 0.3,
        0.2 - 3 * 0.05 ** (23 / 17) + 4 * (-(l1 * 0.05) - l2 * 0.05 ** 2) + 0.1,
    ])
    np.testing.assert_allclose(sliding_surface(S1, S2, hbar, L1, L2, 23, 17, P2, Q2, MU),
                               expected, rtol=1e-12)
