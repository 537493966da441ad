"""The sampled controller (``controller.sample_period``): its definition, checked on runs.

docs/paper-notes.md, "The sampled controller", is what these tests hold the
code to: samples at kT, v_k from the values at t_k, sat(v_k) held, Euler on
the controller's own states, the delay, the sensors, and the stops.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from drake_fxt import controllers
from drake_fxt.closed_loop import _controller_plant
from drake_fxt.config import ConfigError, choose_implementation, load_config, with_kind
from drake_fxt.math.auxiliary import hbar_dot
from drake_fxt.run import simulate

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "my_pd" / "my_pd.py"


def _cfg(**keys):
    """The paper's config with dotted ``keys`` (``a__b`` for ``a.b``) set."""
    return load_config(None, [(k.replace("__", "."), v) for k, v in keys.items()])


def _periods(t, T):
    """The period k of each log sample strictly inside some [t_k, t_{k+1}), else -1.

    A log sample at t_k itself may show either side (Drake publishes before
    the update at the same time, and both times are rounded), so it is left out.
    """
    x = t / T
    k = np.floor(x + 1e-6).astype(int)
    return np.where(np.abs(x - np.round(x)) > 1e-6, k, -1)


def _held(res, name, k, T):
    """The value of ``name`` held over [t_k, t_{k+1}), from the log."""
    return res.signals[name][np.flatnonzero(_periods(res.t, T) == k)[0]]


@pytest.fixture(scope="module")
def my_pd():
    """The example plug-in, registered from its script for this module's tests."""
    spec = importlib.util.spec_from_file_location("my_pd_sampled", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    controllers.register("my_pd_sampled", module.CONTROLLER)
    yield "my_pd_sampled"
    controllers.REGISTRY.unregister("my_pd_sampled")


KINDS = ("paper", "computed_torque", "computed_torque_mismatched", "pd_gravity",
         "smc_boundary_layer", "rbf_smc", "plugin")


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_runs_sampled_with_its_torque_held_and_v0_its_own(kind, request):
    """Each kind: u constant over each period, and v_0 its Diagram's output at t = 0.

    The paper's gains need T = 1e-4 s (at 1 ms Euler diverges, tested below);
    the log is four times finer than T so the hold is seen.
    """
    kind = request.getfixturevalue("my_pd") if kind == "plugin" else kind
    T = 1e-4 if kind == "paper" else 1e-3
    cfg = with_kind(_cfg(scenario__t_final=40 * T, controller__sample_period=T,
                         output__log_period=T / 4), kind)
    res = simulate(cfg, dense_start=0)
    assert res.status == "complete", res.reason
    k = _periods(res.t, T)
    u, v = res.signals["u"], res.signals["v"]
    for j in range(1, len(k)):
        if k[j] == k[j - 1] >= 0:
            assert np.array_equal(u[j], u[j - 1]) and np.array_equal(v[j], v[j - 1]), \
                (kind, res.t[j])
    assert np.any(v[1:] != v[:-1])  # and it does change from period to period
    ctrl = controllers.get(kind)
    made = ctrl.make(_controller_plant(cfg), cfg.controller.params)
    ctx = made.CreateDefaultContext()
    sg = res.signals
    made.GetInputPort("plant_state").FixValue(ctx, np.concatenate([sg["q"][0], sg["qdot"][0]]))
    made.GetInputPort("desired_state").FixValue(
        ctx, np.concatenate([sg["q_des"][0], sg["qdot_des"][0], sg["qddot_des"][0]]))
    if made.HasInputPort("applied_torque"):
        made.GetInputPort("applied_torque").FixValue(ctx, np.zeros(cfg.n))
    v0 = made.GetOutputPort("commanded_torque").Eval(ctx)
    np.testing.assert_allclose(sg["v"][0], v0, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(u[0], np.clip(v0, -cfg.u_max(), cfg.u_max()))


def test_the_auxiliary_state_takes_one_euler_step_of_24_with_its_own_delta_u():
    """hbar(t_1) = T hbar_dot(0, u_0, v_0) of (24) in its NumPy form (the run's is compiled)."""
    T = 1e-4
    cfg = _cfg(scenario__t_final=3 * T, controller__sample_period=T, output__log_period=T / 4)
    res = simulate(cfg, dense_start=0)
    p = cfg.controller.params
    u0, v0 = _held(res, "u", 0, T), _held(res, "v", 0, T)
    assert np.all(_held(res, "hbar", 0, T) == 0)
    want = T * hbar_dot(np.zeros(cfg.n), u0, v0, p.H1, p.H2, p.M0, p.m1, p.n1, p.p1, p.q1,
                        p.U, p.sign_width)
    assert np.any(u0 != v0)  # saturated at t = 0, so Delta u matters
    np.testing.assert_allclose(_held(res, "hbar", 1, T), want, rtol=1e-12)


def test_the_paper_gains_diverge_under_euler_at_1_khz_and_the_run_says_when():
    """At T = 1 ms the stiff laws (24), (42)-(43) blow up: stopped, with the reason and the time."""
    res = simulate(_cfg(scenario__t_final=0.1, controller__sample_period=1e-3), dense_start=0)
    assert res.status == "incomplete"
    assert "diverged" in res.reason and f"at the sample t = {res.t_end:.6g} s" in res.reason
    assert res.t_end < 0.1


def _z1(T, t_final):
    res = simulate(_cfg(scenario__t_final=t_final, controller__sample_period=T), dense_start=0)
    assert res.status == "complete", res.reason
    return res.signals["z1"]


def test_sampling_converges_at_first_order():
    """Halving T halves the distance of z1 to the continuous run's (ZOH and Euler: O(T)).

    Measured on 0.02 s: 3.85e-4 at 1e-4 s, 1.85e-4 at 5e-5 s (ratio 2.08).
    """
    t_final = 0.02
    ref = _z1(None, t_final)
    d1 = np.abs(_z1(1e-4, t_final) - ref).max()
    d2 = np.abs(_z1(5e-5, t_final) - ref).max()
    assert 1.7 < d1 / d2 < 2.4, (d1, d2)


#: The tolerance of the 2 s convergence test: measured 1.19e-3 rad (joint 1) at T = 1e-4 s
#: and 1.1e-4 rad at 1e-5 s (first order); 2e-3 leaves the margin of the integrator's
#: error control (accuracy 1e-3) on both runs.
Z1_TOLERANCE = 2e-3


@pytest.mark.slow
def test_a_2_s_paper_run_at_1e_4_s_is_the_continuous_one_within_tolerance():
    """The issue's convergence test: z1 at T = 1e-4 s within Z1_TOLERANCE of the continuous run."""
    d = np.abs(_z1(1e-4, 2.0) - _z1(None, 2.0)).max()
    assert d < Z1_TOLERANCE, d


def test_auto_picks_compiled_and_fused_is_refused_naming_compiled():
    cfg = _cfg(controller__sample_period=1e-3)
    assert choose_implementation(cfg)[0] == "compiled"
    with pytest.raises(ConfigError) as e:
        _cfg(controller__sample_period=1e-3, controller__implementation="fused")
    assert "\n" not in str(e.value) and "implementation: compiled" in str(e.value)


def test_no_sample_period_is_the_continuous_loop():
    """``sample_period: null`` is the default: the same config, and the loop has no sampler."""
    from drake_fxt.closed_loop import make_closed_loop
    from drake_fxt.config import dump_config

    cfg = _cfg(controller__sample_period=None, controller__implementation="compiled")
    assert dump_config(cfg) == dump_config(_cfg(controller__implementation="compiled"))
    loop = make_closed_loop(cfg)
    assert "sampler" not in loop.systems and "saturation" in loop.systems


@pytest.mark.parametrize("key, value, words", [
    ("controller.sample_period", 0.0, "finite number > 0"),
    ("controller.sample_period", -1e-3, "finite number > 0"),
    ("controller.sample_period", "fast", "controller.sample_period"),
])
def test_a_bad_sample_period_is_named(key, value, words):
    with pytest.raises(ConfigError) as e:
        load_config(None, [(key, value)])
    assert str(e.value).startswith(key) and words in str(e.value)


def test_the_plant_gets_u_k_minus_d_and_zero_before_d_samples():
    """``actuation_delay: 2``: u over [t_k, t_k+1) is sat(v_{k-2}); zero for t < 2T."""
    T, d = 1e-3, 2
    cfg = with_kind(_cfg(scenario__t_final=12 * T, controller__sample_period=T,
                         scenario__actuation_delay=d, output__log_period=T / 4), "pd_gravity")
    res = simulate(cfg, dense_start=0)
    assert res.status == "complete", res.reason
    u_max = cfg.u_max()
    for k in range(12):
        u = _held(res, "u", k, T)
        if k < d:
            assert np.all(u == 0), k
        else:
            np.testing.assert_array_equal(u, np.clip(_held(res, "v", k - d, T), -u_max, u_max))
    assert np.any(_held(res, "v", 3, T) != _held(res, "v", 1, T))  # the shift is visible


def test_the_delay_changes_nothing_in_the_controllers_own_delta_u():
    """(24) sees u_k - v_k of its own sample, delayed or not: hbar(t_1) is the same."""
    T = 1e-4
    runs = [simulate(_cfg(scenario__t_final=3 * T, controller__sample_period=T,
                          scenario__actuation_delay=d, output__log_period=T / 4), dense_start=0)
            for d in (0, 1)]
    np.testing.assert_array_equal(_held(runs[0], "hbar", 1, T), _held(runs[1], "hbar", 1, T))
    assert np.any(_held(runs[1], "hbar", 1, T) != 0)


@pytest.mark.parametrize("overrides, field, words", [
    ({"scenario.actuation_delay": 1}, "scenario.actuation_delay", "needs controller.sample_period"),
    ({"controller.sample_period": 1e-3, "scenario.actuation_delay": -1},
     "scenario.actuation_delay", "whole number of samples >= 0"),
    ({"controller.sample_period": 1e-3, "scenario.actuation_delay": 1.5},
     "scenario.actuation_delay", ""),
])
def test_a_bad_delay_is_named(overrides, field, words):
    with pytest.raises(ConfigError) as e:
        load_config(None, list(overrides.items()))
    assert str(e.value).startswith(field) and words in str(e.value), str(e.value)


def _sensed(t_final=0.1, T=1e-3, kind="pd_gravity", **sensing):
    keys = [("scenario.t_final", t_final), ("controller.sample_period", T),
            ("output.log_period", T / 4)]
    keys += [(f"scenario.sensing.{k}", v) for k, v in sensing.items()]
    res = simulate(with_kind(load_config(None, keys), kind), dense_start=0)
    assert res.status == "complete", res.reason
    return res


def _at_samples(res, name, T):
    """``name`` (a continuous signal: the true q) at each t_k of the log."""
    x = res.t / T
    on = np.abs(x - np.round(x)) < 1e-6
    return res.signals[name][on]


def _measured(res, name, T):
    """The held ``name`` of each period, from the log (one row per sample k)."""
    k = _periods(res.t, T)
    return np.array([res.signals[name][np.flatnonzero(k == i)[0]] for i in range(k.max() + 1)])


def test_noise_is_reproducible_by_seed_seen_by_the_controller_and_absent_from_the_plant():
    T, std = 1e-3, 2e-3
    a, b = _sensed(position_noise=std, velocity_noise=0.05, seed=7), \
        _sensed(position_noise=std, velocity_noise=0.05, seed=7)
    c = _sensed(position_noise=std, velocity_noise=0.05, seed=8)
    for key in ("q_meas", "qdot_meas", "q"):
        np.testing.assert_array_equal(a.signals[key], b.signals[key])
    assert np.any(a.signals["q_meas"] != c.signals["q_meas"])
    q_meas = _measured(a, "q_meas", T)
    r = q_meas - _at_samples(a, "q", T)[:len(q_meas)]
    assert abs(r.std() / std - 1) < 0.15 and abs(r.mean()) < 4 * std / np.sqrt(r.size)
    # The plant's q stays smooth (C1 under a held torque): its second differences on the
    # log grid are far below the noise's, which a noisy plant state would show.
    q = a.signals["q"]
    assert np.abs(np.diff(q, 2, axis=0)).max() < std / 20
    assert "q_meas" not in _sensed(t_final=0.01).signals  # no sensing, no q_meas


def test_an_encoder_reads_multiples_of_its_count():
    T, counts = 1e-3, 4096
    res = _sensed(encoder_counts=counts)
    q_meas = _measured(res, "q_meas", T)
    ticks = q_meas * counts / (2 * np.pi)
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-9)
    err = np.abs(q_meas - _at_samples(res, "q", T)[:len(q_meas)])
    assert err.max() <= np.pi / counts * (1 + 1e-9) and err.max() > 0.25 * np.pi / counts


def test_an_estimated_velocity_is_the_backward_difference_when_the_filter_is_open():
    """A cutoff far above 1/T makes alpha = 1: qdot_meas_k = (q_k - q_{k-1}) / T, 0 at k = 0."""
    T = 1e-3
    res = _sensed(encoder_counts=1 << 16, velocity="estimated", velocity_cutoff=1e6)
    q_meas, w = _measured(res, "q_meas", T), _measured(res, "qdot_meas", T)
    assert np.all(w[0] == 0)
    np.testing.assert_allclose(w[1:], np.diff(q_meas, axis=0) / T, rtol=1e-12, atol=1e-9)
    slow = _sensed(encoder_counts=1 << 16, velocity="estimated", velocity_cutoff=20.0)
    w_slow = _measured(slow, "qdot_meas", T)
    assert np.abs(np.diff(w_slow, axis=0)).max() < np.abs(np.diff(w, axis=0)).max()


def test_the_envelope_is_checked_on_what_the_controller_measured():
    """The paper's controller stops where its measured z1 leaves (16), though the true q is in."""
    res = simulate(load_config(None, [("scenario.t_final", 0.01),
                                      ("controller.sample_period", 1e-4),
                                      ("scenario.sensing.position_noise", 1.0)]), dense_start=0)
    assert res.status == "incomplete" and "(as measured) left the prescribed envelope" in \
        res.reason, res.reason
    env = res.config.scenario.envelope
    z1 = res.signals["z1"]
    assert np.all(z1 > -np.asarray(env.k1) * 1.4) and np.all(z1 < np.asarray(env.k2) * 1.4)


@pytest.mark.parametrize("overrides, field, words", [
    ({"scenario.sensing.position_noise": 0.01}, "scenario.sensing",
     "needs controller.sample_period"),
    ({"scenario.sensing.position_noise": -0.01}, "scenario.sensing.position_noise", ">= 0"),
    ({"scenario.sensing.position_noise": [0.1, 0.1, 0.1]}, "scenario.sensing.position_noise",
     "3 values"),
    ({"scenario.sensing.velocity": "guessed"}, "scenario.sensing.velocity",
     "measured, estimated"),
    ({"scenario.sensing.velocity": "estimated"}, "scenario.sensing.velocity_cutoff", "> 0"),
    ({"scenario.sensing.velocity_cutoff": 30.0}, "scenario.sensing.velocity_cutoff",
     "only with velocity: estimated"),
    ({"scenario.sensing.velocity": "estimated", "scenario.sensing.velocity_cutoff": 30.0,
      "scenario.sensing.velocity_noise": 0.1}, "scenario.sensing.velocity_noise", "give 0"),
    ({"scenario.sensing.seed": -1}, "scenario.sensing.seed", "whole number >= 0"),
    ({"scenario.sensing.encoder_counts": -5}, "scenario.sensing.encoder_counts",
     "whole number >= 0"),
])
def test_bad_sensing_is_named(overrides, field, words):
    keys = list(overrides.items())
    if field != "scenario.sensing":
        keys.append(("controller.sample_period", 1e-3))
    with pytest.raises(ConfigError) as e:
        load_config(None, keys)
    assert str(e.value).startswith(field) and words in str(e.value), str(e.value)


def _past_the_limit(h):
    """The three-link arm, PD sampled at 1 ms, sent to q1_d = 3.2 rad past its 2.9 rad stop."""
    cfg = with_kind(load_config("three_link", [
        ("scenario.t_final", 0.3), ("controller.sample_period", 1e-3),
        ("scenario.plant_time_step", h), ("scenario.q_desired.offset", [2.7, 0.3, 0.2]),
        ("scenario.q0", [2.85, 0.3, 0.5])]), "pd_gravity")
    res = simulate(cfg, dense_start=0)
    assert res.status == "complete", res.reason
    return res.signals["q"][:, 0].max(), cfg.arm.position_upper[0]


def test_a_discrete_plant_enforces_the_joint_limit_the_continuous_one_does_not():
    q_max, limit = _past_the_limit(0.0)
    assert q_max > limit + 0.05
    q_max, limit = _past_the_limit(1e-3)
    assert q_max < limit + 1e-6 and q_max > limit - 0.01


def test_a_discrete_plant_converges_to_the_continuous_one():
    """First order in the plant's step: z1 moves 4 times less at h / 4 (measured 3.9)."""
    def z1(h):  # 0.3 s of PD at 1 ms (smooth: the order shows early)
        cfg = with_kind(_cfg(scenario__t_final=0.3, controller__sample_period=1e-3,
                             scenario__plant_time_step=h), "pd_gravity")
        return simulate(cfg, dense_start=0).signals["z1"]
    ref = z1(0.0)
    d1, d2 = np.abs(z1(1e-3) - ref).max(), np.abs(z1(2.5e-4) - ref).max()
    assert 3.0 < d1 / d2 < 5.0, (d1, d2)


def test_a_plant_time_step_is_checked_and_keeps_the_fused_loop_out():
    with pytest.raises(ConfigError) as e:
        _cfg(scenario__plant_time_step=-1e-3)
    assert str(e.value).startswith("scenario.plant_time_step") and ">= 0" in str(e.value)
    impl, why = choose_implementation(_cfg(scenario__plant_time_step=1e-3))
    assert impl == "compiled" and "scenario.plant_time_step" in why


def test_a_built_sampled_loop_runs_new_gains_as_a_fresh_one_does():
    """``for_config`` writes the new block into the sampler's parameters (sweeps reuse loops)."""
    import dataclasses

    from drake_fxt.closed_loop import make_closed_loop

    T = 1e-4
    base = _cfg(scenario__t_final=20 * T, controller__sample_period=T)
    p = dataclasses.replace(base.controller.params, K1=[4.0, 4.0])
    blocks = {**base.controller.blocks, "paper": p}
    other = dataclasses.replace(base, controller=dataclasses.replace(base.controller,
                                                                     blocks=blocks))
    reused = simulate(make_closed_loop(base).for_config(other), dense_start=0)
    fresh = simulate(make_closed_loop(other), dense_start=0)
    same = simulate(make_closed_loop(base), dense_start=0)
    np.testing.assert_array_equal(reused.signals["v"], fresh.signals["v"])
    assert np.any(reused.signals["v"] != same.signals["v"])


def test_the_chattering_of_u_is_its_total_variation_per_second():
    """A square wave of amplitude 1 switching every 0.1 s varies 2 per switch: 20 per second."""
    from drake_fxt.metrics import u_variation_per_s

    t = np.linspace(0.0, 1.0, 1001)
    u = np.where((t // 0.1) % 2 == 0, 1.0, -1.0)[:, None] * np.array([1.0, 0.5])
    np.testing.assert_allclose(u_variation_per_s(t, u), [18.0, 9.0])  # 9 switches in [0, 1]
    assert u_variation_per_s(t[:1], u[:1]) is None


STUDIES = ["sampling.yaml", "sampling_panda.yaml"]


@pytest.mark.parametrize("name", STUDIES)
def test_the_shipped_sampling_studies_sweep_the_keys_of_the_issue(name):
    """The grid: the three controllers, T from 0.1 to 5 ms, encoder or not, delay 0 or 1."""
    from drake_fxt.sweep.spec import parse_spec

    path = Path(__file__).resolve().parents[2] / "studies" / name
    spec = parse_spec(path.read_text(), path)
    assert spec.grid["controller.kind"] == ["paper", "computed_torque", "pd_gravity"]
    assert min(spec.grid["controller.sample_period"]) == 1e-4
    assert max(spec.grid["controller.sample_period"]) == 5e-3
    assert spec.grid["scenario.actuation_delay"] == [0, 1]
    assert {} in spec.grid["scenario.sensing"] and len(spec.grid["scenario.sensing"]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("name", STUDIES)
def test_the_shipped_sampling_studies_are_valid_sweeps(name):
    """Every case of the studies validates: 3 kinds x 5 periods x 2 sensors x 2 delays."""
    from drake_fxt.sweep.spec import build_cases, parse_spec

    path = Path(__file__).resolve().parents[2] / "studies" / name
    cases = build_cases(parse_spec(path.read_text(), path))
    assert len(cases) == 60
    assert {c.values["controller.sample_period"] for c in cases} == {1e-4, 5e-4, 1e-3, 2e-3,
                                                                     5e-3}


def test_the_reference_implementation_samples_as_the_compiled_one_does():
    """The paper's two Diagram implementations, sampled: the same v to rounding."""
    T = 1e-4
    runs = [simulate(_cfg(scenario__t_final=20 * T, controller__sample_period=T,
                          controller__implementation=impl), dense_start=0)
            for impl in ("compiled", "reference")]
    np.testing.assert_allclose(runs[0].signals["v"], runs[1].signals["v"], rtol=1e-9)
    np.testing.assert_allclose(runs[0].signals["hbar"], runs[1].signals["hbar"], rtol=1e-9,
                               atol=1e-12)
