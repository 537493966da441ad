"""The verifier: closed forms, hand values, synthetic data, and deliberately broken systems."""

import dataclasses
import json
import math

import numpy as np
import pytest

from drake_fxt.config import config_from_yaml_text
from drake_fxt.run import simulate
from drake_fxt.verification.bounds import (
    Rates,
    aux_rates,
    h_lower_bound,
    lemma1_bound,
    settling_time_from,
    surface_rates,
    theorem3_bound,
    theorem3_constants,
    theorem_bounds,
    tight_settling_time,
    tight_settling_time_quad,
)
from drake_fxt.verification.sampled import (
    aux_pointwise,
    fit_rates,
    sample_hbar,
    surface_pointwise,
    surface_samples,
)
from drake_fxt.verification.sweeps import (
    aux_settling_time_drake,
    aux_settling_time_exact,
    surface_settling_time,
)
from drake_fxt.verification.trajectory import DecreaseCheck, check_v1, check_v2, derivatives


# ---------------------------------------------------------------- bounds
def test_tight_bound_closed_form_half_and_three_halves():
    for a, b in [(1.0, 1.0), (2.0, 3.0), (0.1, 40.0)]:
        assert tight_settling_time(a, b, 1.5, 0.5) == pytest.approx(math.pi / math.sqrt(a * b))


@pytest.mark.parametrize("a, b", [(38 / 34, 28 / 34), (1.3, 0.6), (3.0, 0.2)])
def test_tight_bound_equals_its_integral(a, b):
    assert tight_settling_time(2.5, 0.7, a, b) == pytest.approx(
        tight_settling_time_quad(2.5, 0.7, a, b), rel=1e-8)


def test_tight_bound_is_below_lemma1_and_is_the_sup_of_settling_times():
    r = Rates(20.0, 17.7, 38 / 34, 28 / 34)
    assert r.tight < r.lemma1
    for v0 in (1e-3, 1.0, 1e3, 1e9):
        assert settling_time_from(v0, r.alpha, r.beta, r.a, r.b) < r.tight
    # the rest from V0 to infinity is below int dV / (alpha V^a) = V0^(1-a) / (alpha (a-1))
    v0 = 1e12
    rest = r.tight - settling_time_from(v0, r.alpha, r.beta, r.a, r.b)
    assert 0 < rest < v0 ** (1 - r.a) / (r.alpha * (r.a - 1))
    assert rest == pytest.approx(v0 ** (1 - r.a) / (r.alpha * (r.a - 1)), rel=1e-2)


def test_corrected_T1_by_hand(P):
    # alpha = 2^(-4/34) 2^(38/34) 10 = 20; beta = 2^(28/34) 10
    r = aux_rates(P)
    assert r.alpha == pytest.approx(20.0)
    assert r.beta == pytest.approx(10 * 2 ** (28 / 34))
    assert r.beta == pytest.approx(17.70, abs=5e-3)
    hand = 1 / 20 * 2 * 17 / (21 - 17) + 1 / (10 * 2 ** (28 / 34)) * 2 * 17 / (17 - 11)
    assert theorem_bounds(P)["T1"]["corrected"] == pytest.approx(hand)
    assert hand == pytest.approx(0.7452, abs=1e-4)


def test_printed_and_corrected_T2_differ_by_the_misprint(P):
    b = theorem_bounds(P)
    # (31) prints 2^((p2+q2)/(2n2)); the proof's (37) gives 2^((p2+q2)/(2q2)).
    rp, rc = surface_rates(P, printed=True), surface_rates(P)
    assert rp.beta == pytest.approx(rc.beta * 2 ** (40 / 34 - 40 / 46))
    assert b["T2"]["printed"] < b["T2"]["corrected"]
    np.testing.assert_allclose(h_lower_bound(P), 2 / (1.5 * 1.8))


def test_lemma1_rejects_bad_exponents():
    with pytest.raises(ValueError, match="a > 1 > b"):
        lemma1_bound(1.0, 1.0, 0.9, 0.5)


def test_T3_by_delta_and_degenerate_constants(P):
    k = theorem3_constants(P, theta_star=1.0, tau_star=0.42, eps_star=1.0)
    assert k.C > 0 and k.D > 0
    assert theorem3_bound(k, 0.25) == pytest.approx(2 * theorem3_bound(k, 0.5))
    weak = dataclasses.replace(P, K1=np.array([0.1, 0.1]))  # lambda_min(K1) too small: C < 0
    assert theorem3_bound(theorem3_constants(weak, 1.0, 0.42, 1.0), 0.5) == math.inf
    with pytest.raises(ValueError, match="delta"):
        theorem3_bound(k, 1.0)


# ---------------------------------------------------------------- LP
def test_lp_recovers_known_constants():
    V = np.logspace(-8, 8, 2000)
    for a, b, alpha, beta in [(1.5, 0.5, 3.0, 2.0), (38 / 34, 28 / 34, 20.0, 17.7)]:
        fit = fit_rates(V, -alpha * V ** a - beta * V ** b, a, b, ref=(alpha, beta))
        assert fit["alpha"] == pytest.approx(alpha, rel=1e-5)
        assert fit["beta"] == pytest.approx(beta, rel=1e-5)
        assert fit["scale"] == pytest.approx(1.0, rel=1e-5)


def test_lp_reports_weaker_constants_when_they_are_weaker():
    V = np.logspace(-6, 6, 500)
    fit = fit_rates(V, -0.5 * V ** 1.5 - 2 * V ** 0.5, 1.5, 0.5, ref=(1.0, 1.0))
    assert fit["scale"] == pytest.approx(0.5, rel=1e-5)
    assert fit["beta_max_at_alpha"] == pytest.approx(2.0, rel=1e-3)


def test_lp_is_infeasible_where_V_grows():
    V = np.logspace(-3, 3, 50)
    Vdot = -V.copy()
    Vdot[10] = 0.1
    assert fit_rates(V, Vdot, 1.5, 0.5)["status"] == "infeasible"


# ---------------------------------------------------------------- sampled states
def test_aux_inequality_holds_on_samples(P, rng):
    c = aux_pointwise(P, sample_hbar(rng, 20_000, 2, 10.0)).summary()
    assert c["violation_fraction"] == 0.0


@pytest.mark.parametrize("broken", ["H1 wrong sign", "no fast term"])
def test_verifier_flags_a_broken_auxiliary_system(P, rng, broken):
    bad = (dataclasses.replace(P, H1=-P.H1) if broken == "H1 wrong sign"
           else dataclasses.replace(P, H1=np.zeros(2)))
    # the rates stay the paper's: the system no longer earns them
    c = aux_pointwise(bad, sample_hbar(rng, 20_000, 2, 10.0), rates=aux_rates(P)).summary()
    assert c["violation_fraction"] > 0.05
    assert c["worst_relative_margin"] > 0


def test_surface_inequality_fails_only_through_phi(P, rng):
    t, S1 = surface_samples(P, rng, 20_000)
    with_phi = surface_pointwise(P, t, S1).summary()
    with_sig = surface_pointwise(P, t, S1, proof_form=True).summary()
    assert with_sig["violation_fraction"] == 0.0
    assert with_phi["violation_fraction"] > 0.1
    small = np.all(np.abs(S1) <= P.mu, axis=1)
    c = surface_pointwise(P, t[~small], S1[~small])
    assert not np.any((c.Vdot - c.rhs)[np.all(np.abs(S1[~small]) > P.mu, axis=1)] > 1e-9
                      * np.abs(c.rhs[np.all(np.abs(S1[~small]) > P.mu, axis=1)]))


# ---------------------------------------------------------------- along a run
@pytest.fixture(scope="module")
def short():
    res = simulate(config_from_yaml_text("scenario:\n  t_final: 1.0\n"))
    return res, derivatives(res)


def test_v1_violations_are_attributed_to_saturation(short):
    res, d = short
    s = check_v1(res, d).summary()
    assert s["violation_fraction"] > 0
    assert s["attribution"]["|u - v| > U (saturated)"] == pytest.approx(1.0)
    assert s["fd_relative_error"] < 0.05


def test_v2_violations_are_attributed(short):
    res, _ = short
    s = check_v2(res).summary()
    assert s["violation_fraction"] > 0.5
    assert s["attribution"]["unexplained"] == 0.0
    assert s["fd_relative_error"] < 0.05


def test_derivative_cross_check_catches_a_wrong_derivative(short):
    res, d = short
    good = check_v1(res, d)
    flipped = dataclasses.replace(d, xdot=-d.xdot)
    bad = check_v1(res, flipped)
    assert good.fd_rel_error < 0.05 < 1.0 < bad.fd_rel_error


def test_decrease_check_counts_violations():
    t = np.linspace(0, 1, 5)
    c = DecreaseCheck("x", t, V=np.ones(5), Vdot=np.array([-2, -1, 0, -3, 1.0]),
                      rhs=-np.ones(5), active=np.ones(5, bool),
                      causes={"odd": np.array([False, False, True, False, False])})
    s = c.summary()
    assert s["violation_fraction"] == pytest.approx(0.4)
    assert s["worst_margin"] == pytest.approx(2.0) and s["worst_margin_time"] == 1.0
    assert s["attribution"] == {"odd": 0.5, "unexplained": 0.5}


# ---------------------------------------------------------------- sweeps
def test_aux_sweep_levels_off_below_the_tight_bound(P):
    times = [aux_settling_time_drake(P, x) for x in (1e-2, 1e2, 1e6)]
    exact = [aux_settling_time_exact(P, x) for x in (1e-2, 1e2, 1e6)]
    np.testing.assert_allclose(times, exact, rtol=2e-2)
    assert times[0] < times[1] < times[2] < aux_rates(P).tight
    assert times[2] - times[1] < 0.5 * (times[1] - times[0])  # levelling off


def test_surface_sweep_levels_off(P):
    t_small, t_mid, t_big = (surface_settling_time(P, x) for x in (1e-4, 1.0, 100.0))
    assert t_small < t_mid < t_big
    assert t_big - t_mid < 0.1
    tight = surface_rates(P).tight
    assert surface_settling_time(P, 100.0, use_phi=False) < t_big < tight


def test_aux_without_fast_term_is_not_fixed_time(P):
    slow = dataclasses.replace(P, H1=np.zeros(2))
    assert aux_settling_time_exact(slow, 1e6) > 10 * aux_settling_time_exact(P, 1e6)


# ---------------------------------------------------------------- report
def test_verify_cli_on_a_short_run(tmp_path, short):
    from drake_fxt.cli import main

    run = tmp_path / "run"
    cfg = tmp_path / "short.yaml"
    cfg.write_text("scenario:\n  t_final: 1.0\n")
    assert main(["simulate", "--config", str(cfg), "--out", str(run), "--quiet"]) == 0
    out = tmp_path / "ver"
    assert main(["verify", "--run", str(run), "--out", str(out), "--samples", "2000",
                 "--sweep-points", "1"]) == 0
    rep = json.loads((out / "verification.json").read_text())
    assert set(rep) >= {"bounds", "decrease_trajectory", "decrease_sampled", "lp",
                        "assumptions", "sweep", "measured"}
    assert rep["bounds"]["T1"]["corrected"] == pytest.approx(0.7452, abs=1e-4)
    assert rep["assumptions"]["rbf_fit"]["theta_star"] > 0
    md = (out / "verification.md").read_text()
    assert "Verdict" in md and "| T1 (25) |" in md
    for f in rep["figures"]:
        assert (out / f).stat().st_size > 0


def test_verify_cli_bad_run_dir(tmp_path, capsys):
    from drake_fxt.cli import main

    assert main(["verify", "--run", str(tmp_path)]) == 2
    assert "--run" in capsys.readouterr().err


@pytest.mark.slow
def test_full_sweeps_level_off_below_the_tight_bounds(P):
    from drake_fxt.verification.sweeps import sweep

    sw = sweep(P, points_per_decade=2)
    aux, surf = np.array(sw["aux"]["drake"]), np.array(sw["surface"]["phi"])
    assert len(sw["aux"]["x0"]) == 17 and sw["aux"]["x0"][-1] / sw["aux"]["x0"][0] == 1e8
    assert len(sw["surface"]["x0"]) == 17
    np.testing.assert_allclose(aux, sw["aux"]["exact"], rtol=2e-2)
    assert np.all(np.diff(aux) > 0) and aux.max() < aux_rates(P).tight
    assert aux[-1] - aux[-5] < 0.1 * aux[-1]  # the last two decades add under 10 %
    assert surf.max() < surface_rates(P).tight
    assert surf[-1] - surf[-5] < 0.05 * surf[-1]


def test_verify_refuses_baselines_ablations_and_mismatch(tmp_path, capsys):
    from drake_fxt.cli import main

    for text, what in [("controller:\n  kind: pd_gravity\n", "controller.kind"),
                       ("controller:\n  ablation: {adaptation: false}\n", "adaptation"),
                       ("scenario:\n  plant_mismatch: {payload_mass: 1.0}\n", "plant_mismatch")]:
        cfg = tmp_path / "c.yaml"
        cfg.write_text(text)
        assert main(["verify", "--config", str(cfg)]) == 2
        assert what in capsys.readouterr().err
