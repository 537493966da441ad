"""Eq. (41) checked through the design identity it was built for.

Substituting (41) into (39) gives, along the true closed loop,

    M0 s_dot = M0 qddot - u - K1 Sig^(m3/n3)(s) - K2 Sig^(p3/q3)(s)
               - (kN/2) theta_hat s phi^T phi - tau_hat sign(s)

with qddot from the plant (1) and hbar_dot from (24).  The test computes
s_dot by central differences of (29) along the dynamics, so it checks (20)-(23),
(29)-(30), (24) and (41) together.
"""

import dataclasses

import numpy as np
import pytest

from drake_fxt.math.auxiliary import hbar_dot
from drake_fxt.math.control import control_law, controller_signals
from drake_fxt.math.plant_model import forward_dynamics
from drake_fxt.math.surface import sig, sign
from drake_fxt.math.trajectory import sinusoidal_reference

REF = dict(offset=[0.6, 0.3], cos_amplitude=[0.5, 0.0], sin_amplitude=[0.0, 0.8],
           frequency=[1.0, 1.0])


def _s_and_rates(t, x, P, u_max=50.0, U=0.0):
    q, qdot, hbar = x[:2], x[2:4], x[4:6]
    theta, tau = 0.7, 0.4
    ref = sinusoidal_reference(t, **REF)
    sg = controller_signals(t, q, qdot, *ref, hbar, theta, tau, P)
    u = np.clip(sg.v, -u_max, u_max)
    qddot = forward_dynamics(q, qdot, u + 0.3 * np.sin(t))
    hd = hbar_dot(hbar, u, sg.v, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, U=P.U)
    return sg, u, qddot, np.concatenate([qdot, qddot, hd]), theta, tau


@pytest.mark.parametrize("U", [0.0, 2.0])
@pytest.mark.parametrize("case", range(4))
def test_sliding_dynamics_identity(P, case, U, rng):
    P = dataclasses.replace(P, U=U)
    t = [0.05, 0.4, 1.3, 3.0][case]
    ref = sinusoidal_reference(t, **REF)
    sigma = (1.5 - 0.02) * np.exp(-t) + 0.02
    q = ref[0] + rng.uniform(-0.5, 0.5, 2) * sigma * 0.8
    x = np.concatenate([q, ref[1] + rng.normal(0, 0.3, 2), rng.normal(0, 0.5, 2)])
    sg, u, qddot, xdot, theta, tau = _s_and_rates(t, x, P, U=U)
    eps = 1e-6
    s_p = _s_and_rates(t + eps, x + eps * xdot, P, U=U)[0].s
    s_m = _s_and_rates(t - eps, x - eps * xdot, P, U=U)[0].s
    s_dot = (s_p - s_m) / (2 * eps)
    s = sg.s
    expected = (P.M0 * qddot - u - P.K1 * sig(s, P.m3 / P.n3) - P.K2 * sig(s, P.p3 / P.q3)
                - 0.5 * P.kN * theta * s * sg.rbf_sq - tau * sign(s))
    np.testing.assert_allclose(P.M0 * s_dot, expected, rtol=2e-5, atol=2e-5)


def test_control_law_terms_by_hand(P):
    # With S1 = S2 = z = hbar = 0 and no reference acceleration, only the
    # s-terms remain: v = -K1 Sig(s) - K2 Sig(s) - kN/2 theta s Phi - tau sign(s).
    z = np.zeros(2)
    s = np.array([0.2, -0.1])
    rbf = np.array([400.0, 500.0])
    v = control_law(s, z, z, np.ones(2), z, z, np.ones(2), np.ones(2), z, z, 0.5, 0.3, rbf, P)
    expected = (-8 * sig(s, 37 / 29) - 8 * sig(s, 31 / 33) - 2.5 * 0.5 * s * rbf
                - 0.3 * np.sign(s))
    np.testing.assert_allclose(v, expected, rtol=1e-12)


def test_controller_signals_are_nan_outside_envelope(P):
    sg = controller_signals(0.0, [2.7, 0.8], [0, 0], [1.1, 0.3], [0, 0.8], [-0.5, 0], np.zeros(2),
                            0.0, 0.0, P)
    assert np.isnan(sg.S1[0]) and np.isnan(sg.v[0])
    assert np.isfinite(sg.S1[1])
