import numpy as np
import pytest

from drake_fxt.math.adaptation import tau_hat_dot, theta_hat_dot
from drake_fxt.math.auxiliary import hbar_dot


def test_hbar_dot_by_hand():
    hbar = np.array([0.5, -2.0])
    u, v = np.array([50.0, -50.0]), np.array([80.0, -20.0])
    H1, H2, M0 = np.array([10.0, 10.0]), np.array([10.0, 10.0]), np.array([2.0, 4.0])
    got = hbar_dot(hbar, u, v, H1, H2, M0, 21, 17, 11, 17, U=1.5)
    expected = np.array([
        -10 * 0.5 ** (21 / 17) - 10 * 0.5 ** (11 / 17) - 1.5 / 2 + (50 - 80) / 2,
        10 * 2 ** (21 / 17) + 10 * 2 ** (11 / 17) + 1.5 / 4 + (-50 + 20) / 4,
    ])
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_hbar_dot_without_saturation_decays_towards_zero():
    for h in (1e-6, 0.3, 40.0):
        hd = hbar_dot(np.array([h, -h]), np.zeros(2), np.zeros(2), np.ones(2), np.ones(2),
                      np.ones(2), 21, 17, 11, 17)
        assert hd[0] < 0 < hd[1]


def test_theta_hat_dot_by_hand():
    s = np.array([0.2, -0.1])
    rbf = np.array([400.0, 500.0])
    got = theta_hat_dot(0.8, s, rbf, 5.0, 3.0, 3.0, 37, 29, 31, 33)
    expected = 2.5 * (0.04 * 400 + 0.01 * 500) - 3 * 0.8 ** (37 / 29) - 3 * 0.8 ** (31 / 33)
    assert got == pytest.approx(expected, rel=1e-12)


def test_theta_hat_dot_reduces_to_printed_form_with_one_width():
    s = np.array([0.3, 0.4])
    got = theta_hat_dot(0.0, s, np.array([7.0, 7.0]), 5.0, 3.0, 3.0, 37, 29, 31, 33)
    assert got == pytest.approx(2.5 * (s @ s) * 7.0)


def test_tau_hat_dot_by_hand():
    s = np.array([0.3, 0.4])
    got = tau_hat_dot(2.0, s, 15.0, 0.9, 0.9, 37, 29, 31, 33)
    assert got == pytest.approx(15 * 0.5 - 0.9 * 2 ** (37 / 29) - 0.9 * 2 ** (31 / 33))
    # odd-integer powers of a negative estimate are real: Sig
    assert tau_hat_dot(-1.0, np.zeros(2), 15.0, 0.9, 0.9, 37, 29, 31, 33) == pytest.approx(1.8)
