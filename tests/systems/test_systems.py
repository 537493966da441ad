"""Each LeafSystem against the math functions, with its inputs fixed by FixValue."""

import numpy as np
import pytest
from _helpers import feedthrough

from drake_fxt.math.adaptation import tau_hat_dot, theta_hat_dot
from drake_fxt.math.auxiliary import hbar_dot
from drake_fxt.math.control import controller_signals
from drake_fxt.math.rbf import rbf_sq_norm
from drake_fxt.math.trajectory import sinusoidal_reference
from drake_fxt.systems import (
    AdaptiveLaws,
    AuxiliarySystem,
    DesiredTrajectorySource,
    FixedTimeController,
)


def test_auxiliary_system_derivatives_and_outputs(P, rng):
    import dataclasses
    P = dataclasses.replace(P, U=1.2)
    sys = AuxiliarySystem(P)
    ctx = sys.CreateDefaultContext()
    np.testing.assert_array_equal(ctx.get_continuous_state_vector().CopyToVector(), [0, 0])
    hbar, v = rng.normal(size=2), rng.normal(0, 100, 2)
    u = np.clip(v, -50, 50)
    ctx.SetContinuousState(hbar)
    sys.GetInputPort("commanded_torque").FixValue(ctx, v)
    sys.GetInputPort("applied_torque").FixValue(ctx, u)
    got = sys.EvalTimeDerivatives(ctx).CopyToVector()
    np.testing.assert_allclose(got, hbar_dot(hbar, u, v, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1,
                                             P.q1, U=1.2), rtol=1e-14)
    np.testing.assert_array_equal(sys.GetOutputPort("hbar").Eval(ctx), hbar)
    assert not any(feedthrough(sys).values())


def test_adaptive_laws_derivatives_and_outputs(P, rng):
    sys = AdaptiveLaws(P)
    ctx = sys.CreateDefaultContext()
    np.testing.assert_array_equal(ctx.get_continuous_state_vector().CopyToVector(), [0, 0])
    ctx.SetContinuousState([0.7, 0.3])
    s, x = rng.normal(size=2), rng.normal(size=4)
    rbf = rbf_sq_norm(x, P.rbf_centers, P.eta)
    sys.GetInputPort("sliding_surface").FixValue(ctx, s)
    sys.GetInputPort("regressor_sq_norm").FixValue(ctx, rbf)
    got = sys.EvalTimeDerivatives(ctx).CopyToVector()
    np.testing.assert_allclose(got, [
        theta_hat_dot(0.7, s, rbf, P.kN, P.r1, P.r2, P.m3, P.n3, P.p3, P.q3),
        tau_hat_dot(0.3, s, P.kd, P.r3, P.r4, P.m3, P.n3, P.p3, P.q3)], rtol=1e-14)
    assert sys.GetOutputPort("theta_hat").Eval(ctx)[0] == 0.7
    assert sys.GetOutputPort("tau_hat").Eval(ctx)[0] == 0.3
    assert not any(feedthrough(sys).values())


def test_desired_trajectory_source(paper_config):
    qd = paper_config.scenario.q_desired
    sys = DesiredTrajectorySource(qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)
    ctx = sys.CreateDefaultContext()
    ctx.SetTime(1.7)
    got = sys.GetOutputPort("desired_state").Eval(ctx)
    ref = sinusoidal_reference(1.7, qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)
    np.testing.assert_allclose(got, np.concatenate(ref))
    # the paper's q_d = [0.6 + 0.5 cos t, 0.3 + 0.8 sin t]
    np.testing.assert_allclose(got[:2], [0.6 + 0.5 * np.cos(1.7), 0.3 + 0.8 * np.sin(1.7)])


def _controller_ctx(P, rng, t=0.8):
    sys = FixedTimeController(P)
    ctx = sys.CreateDefaultContext()
    ctx.SetTime(t)
    ref = sinusoidal_reference(t, [0.6, 0.3], [0.5, 0], [0, 0.8], [1, 1])
    q = ref[0] + rng.uniform(-0.05, 0.05, 2)
    x = np.concatenate([q, rng.normal(size=2)])
    hbar = rng.normal(size=2)
    vals = {"plant_state": x, "desired_state": np.concatenate(ref), "hbar": hbar,
            "theta_hat": [0.4], "tau_hat": [0.2]}
    for name, val in vals.items():
        sys.GetInputPort(name).FixValue(ctx, val)
    expected = controller_signals(t, q, x[2:], *ref, hbar, 0.4, 0.2, P)
    return sys, ctx, expected, vals


def test_controller_outputs_match_math(P, rng):
    sys, ctx, sg, _ = _controller_ctx(P, rng)
    for port, attr in (("commanded_torque", "v"), ("sliding_surface", "s"),
                       ("regressor_sq_norm", "rbf_sq"),
                       ("tracking_error", "z1"), ("transformed_error", "S1"),
                       ("performance_bound", "sigma")):
        np.testing.assert_allclose(sys.GetOutputPort(port).Eval(ctx), getattr(sg, attr),
                                   rtol=1e-14, err_msg=port)
    assert sys.num_continuous_states() == 0


def test_controller_cache_follows_inputs(P, rng):
    # A changed input must invalidate the cached signal chain (no stale values).
    sys, ctx, sg, vals = _controller_ctx(P, rng)
    v0 = sys.GetOutputPort("commanded_torque").Eval(ctx).copy()
    sys.GetInputPort("theta_hat").FixValue(ctx, [5.0])
    v1 = sys.GetOutputPort("commanded_torque").Eval(ctx)
    assert not np.allclose(v0, v1)
    x = vals["plant_state"]
    expected = controller_signals(0.8, x[:2], x[2:], vals["desired_state"][:2],
                                  vals["desired_state"][2:4], vals["desired_state"][4:],
                                  vals["hbar"], 5.0, 0.2, P)
    np.testing.assert_allclose(v1, expected.v, rtol=1e-14)
    ctx.SetTime(0.9)
    assert not np.allclose(sys.GetOutputPort("performance_bound").Eval(ctx), sg.sigma)


def test_controller_feedthrough_is_declared(P):
    ft = feedthrough(FixedTimeController(P))
    assert ft and all(ft.values())  # every output depends on every input


@pytest.mark.parametrize("n", [1, 3])
def test_systems_work_for_n_joints(n):
    from drake_fxt.math.control import ControlParams

    one = np.ones(n)
    P = ControlParams(M0=one, H1=one, H2=one, Lambda1=one, Lambda2=one, K1=one, K2=one,
                      k1=one, k2=one, sigma0=2 * one, sigma_inf=0.1 * one, varpi=one, eta=one,
                      rbf_centers=np.array([-1.0, 0.0, 1.0]), m1=5, n1=3, p1=3, q1=5, m2=5,
                      n2=3, p2=3, q2=5, m3=5, n3=3, p3=3, q3=5, mu=0.1, kN=1, kd=1, r1=1,
                      r2=1, r3=1, r4=1)
    sys = FixedTimeController(P)
    ctx = sys.CreateDefaultContext()
    for name, size in (("plant_state", 2 * n), ("desired_state", 3 * n), ("hbar", n),
                       ("theta_hat", 1), ("tau_hat", 1)):
        sys.GetInputPort(name).FixValue(ctx, np.full(size, 0.1))
    assert sys.GetOutputPort("commanded_torque").Eval(ctx).shape == (n,)
    assert np.all(np.isfinite(sys.GetOutputPort("commanded_torque").Eval(ctx)))
