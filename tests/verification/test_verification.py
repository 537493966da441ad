"""The verifier: closed forms, hand values, synthetic data, and deliberately broken systems."""

import contextlib
import dataclasses
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from _helpers import THREE_LINK, chain_urdf

from drake_fxt.config import config_from_yaml_text
from drake_fxt.controllers.paper import control_params
from drake_fxt.math.lyapunov import v1_decrease, v3_decrease
from drake_fxt.run import RunResult, simulate
from drake_fxt.verification.applicability import THEOREM1, THEOREM2, THEOREM3, why_not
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
from drake_fxt.verification.report import (
    RULES,
    STATUSES,
    decrease_figure,
    measured_times,
    render_markdown,
    summary_lines,
    verify,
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
from drake_fxt.verification.trajectory import (
    DecreaseCheck,
    check_v1,
    check_v2,
    check_v3,
    derivatives,
    fd_relative_error,
)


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
def short(short_paper_run):
    return short_paper_run


def test_v1_violations_are_attributed_to_saturation(short):
    res, d = short
    s = check_v1(res).summary()
    assert s["violation_fraction"] > 0
    assert s["attribution"]["|u - v| > U (saturated)"] == pytest.approx(1.0)
    assert s["fd_relative_error"] < 0.05


def test_every_check_along_the_run_tests_every_sample(short):
    # V1 used to test only the samples with V1 > 1e-14 (679 of 20001 on the paper run)
    res, d = short
    hbar = np.linalg.norm(res.signals["hbar"], axis=1)
    assert np.any(0.5 * hbar ** 2 <= 1e-14)  # the run has settled samples
    for c in (check_v1(res), check_v2(res), check_v3(res, d, 1e8, 0.42, 300.0)):
        s = c.summary()
        assert s["samples_tested"] == len(res.t)
        assert s["violations"] == int(round(s["violation_fraction"] * len(res.t)))


def test_v1_uses_the_logged_u_and_v(short):
    # (24) at the logged hbar, u, v: the closed-loop rhs gives the same hbar_dot
    res, d = short
    n = res.config.n
    V, Vdot = v1_decrease(res.signals["hbar"], d.xdot[:, 2 * n:3 * n])
    c = check_v1(res)
    np.testing.assert_allclose(c.V, V)
    np.testing.assert_allclose(c.Vdot, Vdot, rtol=1e-6, atol=1e-9 * np.abs(Vdot).max())


def test_v2_violations_are_attributed(short):
    res, _ = short
    s = check_v2(res).summary()
    assert s["violation_fraction"] > 0.5
    assert s["attribution"]["unexplained"] == 0.0
    assert s["fd_relative_error"] < 0.05


def test_derivative_cross_check_catches_a_wrong_derivative(short):
    res, d = short
    good = check_v1(res)
    assert good.fd_rel_error < 0.05 < 1.0 < fd_relative_error(good.t, good.V, -good.Vdot)
    v3 = check_v3(res, d, 1e8, 0.42, 300.0)
    flipped = check_v3(res, dataclasses.replace(d, xdot=-d.xdot, s_dot=-d.s_dot), 1e8, 0.42,
                       300.0)
    assert v3.fd_rel_error < 0.05 < 1.0 < flipped.fd_rel_error


def test_decrease_check_counts_violations():
    t = np.linspace(0, 1, 5)
    c = DecreaseCheck("x", t, V=np.ones(5), Vdot=np.array([-2, -1, 0, -3, 1.0]),
                      rhs=-np.ones(5),
                      causes={"odd": np.array([False, False, True, False, False])})
    s = c.summary()
    assert s["violation_fraction"] == pytest.approx(0.4) and s["violations"] == 2
    assert s["worst_margin"] == pytest.approx(2.0) and s["worst_margin_time"] == 1.0
    assert s["attribution"] == {"odd": 0.5, "unexplained": 0.5}


def test_v3_by_hand():
    s, s_dot = np.array([[1.0, -2.0]]), np.array([[0.5, 1.0]])
    V, Vdot = v3_decrease(s, s_dot, theta_hat=[1.0], theta_hat_dot=[2.0], tau_hat=[0.5],
                          tau_hat_dot=[3.0], theta_star=4.0, tau_star=2.5,
                          M0=np.array([2.0, 4.0]), kd=5.0)
    # V3 = (2*1 + 4*4)/2 + 3^2/2 + 2^2/(2*5); V3_dot = (2*0.5 - 4*2*1) - 3*2 - 2*3/5
    assert V[0] == pytest.approx(9.0 + 4.5 + 0.4)
    assert Vdot[0] == pytest.approx(-7.0 - 6.0 - 1.2)


def test_v3_derivative_is_the_derivative_of_v3(rng):
    # along a smooth synthetic path, V3_dot integrates to the change of V3
    t = np.linspace(0.0, 1.0, 2001)
    s = np.column_stack([np.sin(3 * t), np.cos(2 * t)])
    s_dot = np.column_stack([3 * np.cos(3 * t), -2 * np.sin(2 * t)])
    th, th_dot = t ** 2, 2 * t
    ta, ta_dot = np.exp(-t), -np.exp(-t)
    V, Vdot = v3_decrease(s, s_dot, th, th_dot, ta, ta_dot, 3.0, 0.4, np.array([2.0, 4.0]),
                          15.0)
    assert fd_relative_error(t, V, Vdot) < 1e-5


def test_measured_T1_uses_the_metrics_settling_rule(paper_config):
    # one rule, drake_fxt.metrics.settling_time: |x| strictly below the threshold
    from drake_fxt.metrics import settling_time

    t = np.linspace(0.0, 1.0, 11)
    hbar = np.zeros((11, 2))
    hbar[:, 0] = [5, 4, 3, 2, 1e-6, 1e-6, 1e-7, 1e-8, 0, 0, 0]
    u = np.zeros((11, 2))
    v = u.copy()
    v[:3, 0] = 60.0  # saturated until t = 0.2
    res = RunResult(config=paper_config, t=t, signals={"u": u, "v": v, "hbar": hbar},
                    status="complete", reason=None, t_end=1.0, wall_time=0.0)
    m = measured_times(res, None, {})
    assert m["last_saturated_time"] == pytest.approx(0.2)
    after = t >= 0.2
    expected = settling_time(t[after], np.linalg.norm(hbar[after], axis=1), 1e-6) - 0.2
    # |hbar| = 1e-6 exactly at t = 0.4, 0.5 is not below 1e-6: settled from t = 0.6
    assert m["T1_hbar_below_1e-6_after_last_saturation"] == pytest.approx(expected)
    assert expected == pytest.approx(0.4)


# ---------------------------------------------------------------- sweeps
@pytest.mark.slow
def test_aux_sweep_levels_off_below_the_tight_bound(P):
    times = [aux_settling_time_drake(P, x) for x in (1e-2, 1e2, 1e6)]
    exact = [aux_settling_time_exact(P, x) for x in (1e-2, 1e2, 1e6)]
    np.testing.assert_allclose(times, exact, rtol=2e-2)
    assert times[0] < times[1] < times[2] < aux_rates(P).tight
    assert times[2] - times[1] < 0.5 * (times[1] - times[0])  # levelling off


@pytest.mark.slow
def test_the_looser_accuracy_above_1_is_used_and_costs_no_accuracy(P):
    # from x0 = 1e4 the state spends its first decades above 1: the accuracy there
    # changes the time (it is used), and the time is as close to the exact one as at 1e-6
    # (measured: 6.4e-4 s against 8.1e-4 s off)
    loose = aux_settling_time_drake(P, 1e4)
    tight = aux_settling_time_drake(P, 1e4, accuracy_above_1=1e-6)
    exact = aux_settling_time_exact(P, 1e4)
    assert loose != tight
    assert abs(loose - exact) <= 1.25 * abs(tight - exact)
    assert loose == pytest.approx(exact, rel=6e-3)
    # below 1 the accuracy is the absolute one the tolerance needs: a start below 1 is unchanged
    assert aux_settling_time_drake(P, 0.5) == aux_settling_time_drake(P, 0.5,
                                                                      accuracy_above_1=1e-2)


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
_EQ_REF = re.compile(r"\(\d+\)|\(\d+\)[–-]\(\d+\)|\(\d+[–-]\d+\)")
_NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?(?:e[+-]?\d+)?(?![\w.])")


def _numbers(text: str) -> set[str]:
    """The numbers of a text, equation references such as (25) or (29)-(30) left out."""
    return set(_NUMBER.findall(_EQ_REF.sub(" ", text)))


def unquoted_verdict_numbers(md: str) -> dict[str, set[str]]:
    """For each verdict line of verification.md, the numbers it quotes that no table of its
    section holds (tables: every line starting with '|')."""
    missing: dict[str, set[str]] = {}
    for section in md.split("\n## ")[1:]:
        lines = section.splitlines()
        table = set().union(*(_numbers(x) for x in lines if x.startswith("|")))
        for x in lines:
            if x.startswith("**Verdict"):
                lost = _numbers(x) - table
                if lost:
                    missing[x[:60]] = lost
    return missing


@pytest.fixture(scope="module")
def short_report(short, tmp_path_factory):
    """``drake-fxt verify`` on a folder of the 1 s run, as a user runs it: the run (the same
    as ``short``'s), the report as read back from verification.json, the report folder,
    stderr and stdout.  The run's figures are PNG and SVG at 60 dpi; the report's follow."""
    from drake_fxt.cli import main

    res, _ = short
    d = tmp_path_factory.mktemp("ver")
    cfg = d / "short.yaml"
    cfg.write_text("scenario:\n  t_final: 1.0\noutput:\n  figure_formats: [png, svg]\n"
                   "  dpi: 60\n")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "--config", str(cfg), "--out", str(d / "run"), "--quiet"]) == 0
    out, err, std = d / "rep", io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        rc = main(["verify", "--run", str(d / "run"), "--out", str(out), "--samples", "2000",
                   "--sweep-points", "1"])
    assert rc == 0, err.getvalue()
    with np.load(d / "run" / "trajectory.npz") as z:  # the run is short's, bit for bit
        np.testing.assert_array_equal(z["t"], res.t)
        np.testing.assert_array_equal(z["q"], res.signals["q"])
    rep = json.loads((out / "verification.json").read_text())
    return res, rep, out, err.getvalue(), std.getvalue()


@pytest.mark.slow
def test_the_reports_figures_follow_the_runs_formats_and_dpi(short_report):
    from PIL import Image

    _, rep, out, _ = short_report[:4]
    stems = {f.rsplit(".", 1)[0] for f in rep["figures"]}
    assert len(stems) == 5 and sorted(rep["figures"]) == sorted(
        f"{s}.{ext}" for s in stems for ext in ("png", "svg"))
    assert all(f"`{f}`" in (out / "verification.md").read_text() for f in rep["figures"])
    assert b"<svg" in (out / "fig_T3_delta.svg").read_bytes()[:400]
    with Image.open(out / "fig_T3_delta.png") as im:  # 6 x 3.5 in at 60 dpi
        assert im.size == (360, 210)


@pytest.mark.slow
def test_every_number_a_verdict_quotes_is_in_its_sections_table(short_report):
    _, rep, out, _ = short_report[:4]
    md = (out / "verification.md").read_text()
    n_verdicts = md.count("**Verdict")
    assert n_verdicts == len(rep["verdicts"]) == len(RULES)
    for sec in range(1, 6):  # every section has a verdict, and a rule with it
        body = md.split(f"\n## {sec}. ")[1].split("\n## ")[0]
        assert "**Verdict" in body and "Rule: " in body
    assert unquoted_verdict_numbers(md) == {}
    # the checker finds a quoted number that is not in the table: the old T3 verdict
    bad = re.sub(r"(\*\*Verdict T3 \(55\): [a-z ]+\.\*\*)",
                 r"\1 the smallest T3 over δ is 47.03 s;", md)
    assert bad != md
    assert list(unquoted_verdict_numbers(bad).values()) == [{"47.03"}]


@pytest.mark.slow
def test_T3_infimum_is_the_limit_at_delta_one_and_in_the_table(short_report):
    _, rep, out, _ = short_report[:4]
    t3 = rep["bounds"]["T3"]
    inf = t3["infimum_over_delta"]
    # T3 is proportional to 1/delta: the infimum over (0, 1) is delta * T3(delta), not attained
    for dl, row in t3["by_delta"].items():
        assert row["bound"] == pytest.approx(inf / float(dl))
        assert row["bound"] > inf
    md = (out / "verification.md").read_text()
    row = next(x for x in md.splitlines() if x.startswith("| δ → 1"))
    assert "not attained" in row and f"| {inf:.4g} |" in row and "| ∞ |" in row
    verdict = next(x for x in md.splitlines() if x.startswith("**Verdict T3"))
    assert f"{inf:.4g} s" in verdict and "not attained" in verdict


@pytest.mark.slow
def test_verdicts_follow_their_rules(short_report):
    res, rep, _, _ = short_report[:4]
    v = {x["check"]: x for x in rep["verdicts"]}
    assert {x["status"] for x in rep["verdicts"]} <= set(STATUSES)
    # U = 0 and the run saturates: the assumption |u - v| <= U fails
    assert v["|u − v| ≤ U (2)"]["status"] == "fail"
    # (37) with phi fails on samples inside |S1| <= mu; with the proof's Sig it holds
    assert v["V2 (37) on samples, φ (29)-(30)"]["status"] == "fail"
    assert v["V2 (37) on samples, Sig (34)"]["status"] == "pass"
    b = rep["bounds"]["T1"]
    sup = max(rep["sweep"]["aux"]["drake"])
    assert (v["T1 (25)"]["status"] == "pass") == (sup <= min(b["printed"], b["corrected"],
                                                             b["tight"]))
    traj = rep["decrease_trajectory"][0]
    assert traj["violations"] > 0 and traj["attribution"]["unexplained"] == 0
    assert v["V1 (28) along the run"]["status"] == "holds where assumed"
    assert v["V3 (52) along the run"]["status"] == (
        "pass" if rep["decrease_trajectory"][2]["violations"] == 0 else "fail")


@pytest.mark.slow
def test_summary_has_one_line_per_check(short_report):
    _, rep, _, _ = short_report[:4]
    lines = summary_lines(rep)
    assert len(lines) == 1 + len(rep["verdicts"])
    for st in STATUSES:
        assert f"{sum(x['status'] == st for x in rep['verdicts'])} {st}" in lines[0]
    for k, (line, x) in enumerate(zip(lines[1:], rep["verdicts"], strict=True), 1):
        assert x["check"] in line and f"  {x['status']}  " in line and x["key"] in line
        # numbered 1 ... 13, the report's section after the number as §s
        assert re.match(rf"^ *{k}\. §{x['section']} ", line), line


def _drawn(ax):
    out = {}
    for ln in ax.get_lines():
        y = np.asarray(ln.get_ydata(), float)
        if not ln.get_label().startswith("_"):
            out[ln.get_label()] = y[np.isfinite(y)]
    return out


def test_decrease_figures_draw_every_legend_entry_inside_the_frame(short):
    res, d = short
    # V3 with a large theta*: V3 ~ 1e16 and the rhs > 0 everywhere (F dominates), the case
    # where the old figure showed no curve and a legend entry without a line
    checks = (check_v1(res), check_v2(res), check_v3(res, d, 1.4e8, 0.42, 270.0))
    assert np.all(checks[2].rhs > 0) and checks[2].V.max() > 1e15
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    for c in checks:
        fig = decrease_figure(c)
        # everything inside the page with a margin: the files have no tight bounding box
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        page = fig.bbox
        ink = fig.get_tightbbox(canvas.get_renderer()).transformed(fig.dpi_scale_trans)
        assert ink.x0 >= page.x0 + 2 and ink.y0 >= page.y0 + 2, (ink, page)
        assert ink.x1 <= page.x1 - 2 and ink.y1 <= page.y1 - 2, (ink, page)
        for ax in fig.axes:
            drawn = _drawn(ax)
            legend = ax.get_legend()
            assert legend is not None
            assert [t.get_text() for t in legend.get_texts()] == list(drawn)
            lo, hi = ax.get_ylim()
            for label, y in drawn.items():
                assert y.size > 0, label
                assert lo <= y.min() and y.max() <= hi, label
        # V is not on the frame: its extremes stay inside the axes in display coordinates
        a0 = fig.axes[0]
        y = _drawn(a0)["V"]
        frac = a0.transAxes.inverted().transform(
            a0.transData.transform(np.column_stack([[c.t[0], c.t[0]], [y.min(), y.max()]])))
        assert np.all((frac[:, 1] > 0.02) & (frac[:, 1] < 0.98))
        assert "symlog" in fig.axes[1].get_ylabel() and fig.axes[1].get_yscale() == "symlog"


@pytest.mark.slow
def test_verify_progress_lines_on_stderr(short_report):
    _, rep, _, err = short_report[:4]
    lines = err.strip().splitlines()
    # verification.json is written in the last step, so it times the 7 before it
    labels = [*rep["durations_s"], "figures and report"]
    assert len(lines) == 8 == len(labels)
    for k, (line, label) in enumerate(zip(lines, labels, strict=True), 1):
        assert line.startswith(f"verify [{k}/8] {label} ... ")
        assert re.search(r"\.\.\. \d+\.\d s$", line), line


def _without_figures(res):
    """``res`` with ``output.figure_formats: []``: its report draws none (tested elsewhere)."""
    return dataclasses.replace(res, config=dataclasses.replace(
        res.config, output=dataclasses.replace(res.config.output, figure_formats=[])))


def _without(res, *names):
    return dataclasses.replace(res, signals={k: v for k, v in res.signals.items()
                                             if k not in names})


@pytest.mark.slow
def test_verify_reports_absent_signals_as_not_applicable(short):
    res, _ = short
    rep = verify(_without(res, "hbar", "theta_hat", "tau_hat"), n_samples=200, sweep_points=1)
    v = {x["check"]: x for x in rep["verdicts"]}
    assert v["V1 (28) along the run"]["status"] == "not applicable"
    assert v["V1 (28) along the run"]["key"] == "the controller has no hbar output"
    for check in ("V3 (52) along the run", "T3 (55)", "RBF fit: θ*, ε* (14)"):
        assert v[check]["status"] == "not applicable"
        assert v[check]["key"] == "the controller has no hbar, theta_hat, tau_hat output"
    # V2 reads no hbar except as a cause of violations, which then is not listed
    assert rep["decrease_trajectory"][1]["violations"] > 0
    assert v["V2 (37) along the run"]["status"] == "holds where assumed"
    assert "hbar != 0" not in rep["decrease_trajectory"][1]["attribution"]
    assert "T1_hbar_below_1e-6_after_last_saturation" not in rep["measured"]
    md = render_markdown(rep)
    assert "not applicable: the controller has no hbar output" in md
    assert unquoted_verdict_numbers(md) == {}


@pytest.mark.slow
def test_verify_cli_on_a_short_run(short_report):
    _, rep, out, err, std = short_report
    assert "verify [8/8] figures and report" in err
    assert std.startswith(f"verify: {len(RULES)} checks: ")
    assert all(f"{k}. §{sec} {check}" in std
               for k, (check, (sec, _)) in enumerate(RULES.items(), 1))
    assert std.rstrip().endswith(f"verification: {out}/verification.md")
    assert set(rep) >= {"bounds", "decrease_trajectory", "decrease_sampled", "lp",
                        "assumptions", "sweep", "measured", "verdicts"}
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


@pytest.mark.slow
def test_verify_runs_on_a_baseline(tmp_path, capsys):
    from drake_fxt.cli import main

    run, out = tmp_path / "run", tmp_path / "ver"
    cfg = tmp_path / "ct.yaml"
    cfg.write_text("controller:\n  kind: computed_torque\nscenario:\n  t_final: 0.2\n")
    assert main(["simulate", "--config", str(cfg), "--out", str(run), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["verify", "--run", str(run), "--out", str(out), "--samples", "200",
                 "--sweep-points", "1", "--quiet"]) == 0
    std = capsys.readouterr()  # --quiet: no progress, no summary
    assert std.err == "" and std.out.strip() == f"verification: {out}/verification.md"
    rep = json.loads((out / "verification.json").read_text())
    v = {x["check"]: x for x in rep["verdicts"]}
    loop = "the controller has no hbar, theta_hat, tau_hat output"
    expected = {"V1 (28) along the run": "the controller has no hbar output",
                "V2 (37) along the run":
                    "the controller has no sliding_surface output and no transformed error S1 (20)",
                "V3 (52) along the run": loop, "T3 (55)": loop, "RBF fit: θ*, ε* (14)": loop}
    for check, reason in expected.items():
        assert v[check]["status"] == "not applicable" and v[check]["key"] == reason, check
    # the checks of the paper controller's gains, which read no run, still apply
    for check in ("T1 (25)", "V1 (28) on samples, u = v", "fixed time: auxiliary (24)",
                  "|u − v| ≤ U (2)"):
        assert v[check]["status"] in ("pass", "fail"), check
    md = (out / "verification.md").read_text()
    assert md.count("**Verdict") == len(RULES)
    assert "not applicable: the controller has no hbar output" in md
    assert unquoted_verdict_numbers(md) == {}
    assert [f for f in rep["figures"] if f.startswith("fig_decrease")] == []


@pytest.mark.parametrize("text, kwargs, reason", [
    ("controller:\n  ablation: {adaptation: false}\n", {"ablations": THEOREM3},
     "controller.paper.ablation.adaptation off"),
    ("controller:\n  ablation: {fixed_time_surface: false}\n", {"ablations": THEOREM2},
     "controller.paper.ablation.fixed_time_surface off"),
    ("controller:\n  ablation: {fixed_time_surface: false}\n", {"ablations": THEOREM1}, None),
    ("controller:\n  kind: pd_gravity\n", {"paper_run": True},
     "controller.kind is 'pd_gravity', which does not implement the paper's law (41)-(43)"),
    # the loop's checks use the simulated (mismatched) MultibodyPlant, so a mismatch
    # no longer rules them out
    ("scenario:\n  plant_mismatch: {payload_mass: 0.1}\n",
     {"ablations": THEOREM3, "paper_run": True}, None),
])
def test_why_a_check_does_not_apply(text, kwargs, reason):
    cfg = config_from_yaml_text(text)
    assert why_not(cfg, **kwargs) == reason
    # absent signals come first
    assert why_not(cfg, {"u", "v"}, ("hbar", "u", "theta_hat"), **kwargs) == (
        "the controller has no hbar, theta_hat output")


@pytest.mark.slow
def test_importing_the_report_leaves_matplotlib_alone():
    # the CLI sets the backend; the library neither calls matplotlib.use nor imports pyplot
    import subprocess
    import sys

    code = ("import sys, drake_fxt.verification.report; "
            "print('matplotlib' in sys.modules, 'matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]


# ---------------------------------------------------------------- the model's plant, any n
def _drake_qddot(dyn, q, qdot, tau):
    """Drake's own forward dynamics of ``dyn``'s plant: EvalTimeDerivatives, joint order."""
    plant = dyn.plant
    ctx = dyn.context.Clone()
    x = np.zeros(plant.num_positions())
    x[dyn.position_indices] = q
    v = np.zeros(plant.num_velocities())
    v[dyn.velocity_indices] = qdot
    plant.SetPositions(ctx, x)
    plant.SetVelocities(ctx, v)
    # generalized force B tau through the actuation input (B is a 0/1 map on these arms)
    plant.get_actuation_input_port().FixValue(ctx, np.linalg.lstsq(
        plant.MakeActuationMatrix(), _embed(dyn, dyn.B @ tau), rcond=None)[0])
    return plant.EvalTimeDerivatives(ctx).CopyToVector()[plant.num_positions():][
        dyn.velocity_indices]


def _embed(dyn, joint_forces):
    out = np.zeros(dyn.plant.num_velocities())
    out[dyn.velocity_indices] = joint_forces
    return out


def test_loop_derivatives_on_the_paper_arm_equal_the_closed_form(short):
    # the verifier's plant is the model's MultibodyPlant; on the paper's arm it must give
    # the closed form of Section 4 (drake_fxt.math.plant_model) to rounding
    from drake_fxt.math.disturbance import disturbance
    from drake_fxt.math.trajectory import sinusoidal_reference
    from drake_fxt.reference import closed_loop_rhs
    from drake_fxt.verification.assumptions import lumped_uncertainty

    res, d = short
    cfg = res.config
    P = control_params(cfg.controller.params)
    n = P.n
    f = closed_loop_rhs(cfg)
    with np.errstate(all="ignore"):
        want = np.array([f(t, x) for t, x in zip(res.t, d.x, strict=True)])
    ok = np.all(np.isfinite(want), axis=1)
    assert ok.mean() > 0.99
    scale = np.abs(want[ok]).max(axis=0)
    np.testing.assert_allclose(d.xdot[ok], want[ok], rtol=1e-9, atol=0)
    assert np.all(np.abs(d.xdot[ok] - want[ok]) <= 1e-9 * scale)
    Z, fz = lumped_uncertainty(res, d)
    f_closed = (P.M0 * want[:, n:2 * n] - res.signals["u"]
                - disturbance(res.t, cfg.scenario.disturbance_amplitude)[:, None])
    np.testing.assert_allclose(fz[ok], f_closed[ok], rtol=1e-9,
                               atol=1e-9 * np.abs(f_closed[ok]).max())
    np.testing.assert_array_equal(Z, d.x[:, :2 * n])
    # s_dot: the logged desired state moved by its logged rate, against the sinusoid
    qd = cfg.scenario.q_desired
    args = (qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)
    np.testing.assert_allclose(res.signals["q_des"], [sinusoidal_reference(t, *args)[0]
                                                      for t in res.t], rtol=0, atol=1e-12)


@pytest.mark.slow
def test_derivatives_use_the_mismatched_plant(tmp_path):
    # a payload at the tip: the derivatives are the simulated arm's, not the nominal closed form
    from drake_fxt.plant.arm import simulated_arm
    from drake_fxt.reference import closed_loop_rhs
    from drake_fxt.verification.plant import from_arm

    res = simulate(config_from_yaml_text(
        "scenario:\n  t_final: 0.1\n  plant_mismatch: {payload_mass: 0.5, "
        "link_mass_scale: [1.2, 0.9]}\n"))
    d = derivatives(res)
    n = 2
    nominal = closed_loop_rhs(res.config)
    k = len(res.t) // 2
    assert not np.allclose(d.xdot[k, n:2 * n], nominal(res.t[k], d.x[k])[n:2 * n], rtol=1e-3)
    pm = res.config.scenario.plant_mismatch
    dyn = from_arm(*simulated_arm(res.config.scenario.model, pm.link_mass_scale,
                                  pm.payload_mass))
    from drake_fxt.math.disturbance import disturbance

    for k in (1, len(res.t) // 3, len(res.t) - 1):
        q, qdot = d.x[k, :n], d.x[k, n:2 * n]
        u = np.clip(res.signals["v"][k], -50.0, 50.0)  # recomputed v = the logged one here
        tau = u + disturbance(res.t[k], res.config.scenario.disturbance_amplitude)
        np.testing.assert_allclose(d.xdot[k, n:2 * n], _drake_qddot(dyn, q, qdot, tau),
                                   rtol=1e-6, atol=1e-8)
    rep = verify(res, n_samples=200, sweep_points=1)
    v = {x["check"]: x for x in rep["verdicts"]}
    for check in ("V3 (52) along the run", "T3 (55)", "RBF fit: θ*, ε* (14)"):
        assert v[check]["status"] in set(STATUSES) - {"not applicable"}, check
    assert "payload_mass 0.5 kg" in rep["run"]["plant"]


def test_plant_forward_dynamics_with_damping_equal_drakes(tmp_path, rng):
    # M qddot + C qdot + G + D qdot = tau: the damping is applied as the plant applies it
    from drake_fxt.plant.model import ModelConfig, load_model
    from drake_fxt.verification.plant import from_arm

    path = tmp_path / "chain.urdf"
    path.write_text(chain_urdf(3, damping=0.7))
    dyn = from_arm(load_model(ModelConfig(file=str(path)), tmp_path))
    np.testing.assert_array_equal(dyn.damping, [0.7, 0.7, 0.7])
    for _ in range(10):
        q, qdot, tau = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)
        want = _drake_qddot(dyn, q, qdot, tau)
        np.testing.assert_allclose(dyn.forward_dynamics(q, qdot, tau), want, rtol=1e-10,
                                   atol=1e-10)
        M, Cv, G = dyn.terms(q, qdot)
        undamped = np.linalg.solve(M, tau - Cv - G)
        assert np.abs(undamped - want).max() > 1e-3  # without D qdot the test would fail


def test_only_the_dense_cross_check_has_a_feature_cap(P):
    from drake_fxt.verification.assumptions import (
        MAX_DENSE_FEATURES,
        dense_fit_weights,
        fit_weights,
        rbf_features,
    )

    assert rbf_features(P) == 5 ** 4
    eight = dataclasses.replace(P, rbf_centers=np.linspace(-1, 1, 8))  # 4096 features
    assert rbf_features(eight) > MAX_DENSE_FEATURES
    with pytest.raises(ValueError, match="4096 RBF features exceed the dense cap of 2500"):
        dense_fit_weights(np.zeros((3, 4)), np.zeros((3, 2)), eight)
    fit = fit_weights(np.zeros((3, 4)), np.ones((3, 2)), eight)  # the kernel fit has none
    assert fit.sq_norms.shape == (2,) and np.all(fit.sq_norms > 0)


@pytest.mark.slow
def test_verify_runs_on_the_three_link_arm(tmp_path):
    from drake_fxt.math.disturbance import disturbance
    from drake_fxt.verification.plant import model_dynamics

    res = simulate(config_from_yaml_text(THREE_LINK))
    assert res.status == "complete" and res.signals["q"].shape[1] == 3
    d = derivatives(res)
    dyn, why = model_dynamics(res.config, 3)
    assert why is None and dyn.source.startswith("model three_link_arm.urdf")
    u_max = np.array([80.0, 40.0, 15.0])  # the URDF's effort limits (u_max: model)
    for k in (0, len(res.t) // 2, len(res.t) - 1):
        q, qdot = d.x[k, :3], d.x[k, 3:6]
        tau = np.clip(res.signals["v"][k], -u_max, u_max) + disturbance(res.t[k], 0.3)
        np.testing.assert_allclose(d.xdot[k, 3:6], _drake_qddot(dyn, q, qdot, tau),
                                   rtol=1e-8, atol=1e-10)
    rep = verify(_without_figures(res), tmp_path / "ver", n_samples=300, sweep_points=1)
    v = {x["check"]: x for x in rep["verdicts"]}
    # 15 625 features: the kernel fit runs, and with it V3 (52) and T3 (55)
    fit = rep["assumptions"]["rbf_fit"]
    assert fit["features"] == 15625 and "dense_check" not in fit and fit["theta_star"] > 0
    for check in RULES:
        assert v[check]["status"] != "not applicable", (check, v[check]["key"])
    assert len(rep["assumptions"]["saturation"]["max_abs_u_minus_v"]) == 3
    md = (tmp_path / "ver" / "verification.md").read_text()
    assert "not applicable:" not in md and "| max \\|u − v\\|, joint 3 (N m) |" in md
    assert unquoted_verdict_numbers(md) == {}


def _synthetic_run(cfg, t):
    """A RunResult whose signals are the paper controller's along a made-up motion."""
    from drake_fxt.math.control import controller_signals
    from drake_fxt.math.trajectory import sinusoidal_reference
    from drake_fxt.run import RunResult

    P = control_params(cfg.controller.params)
    n = P.n
    qd = cfg.scenario.q_desired
    ref = [sinusoidal_reference(tk, qd.offset, qd.cos_amplitude, qd.sin_amplitude,
                                qd.frequency) for tk in t]
    e = 0.02 * np.exp(-t)[:, None] * np.cos(np.outer(t, np.arange(1, n + 1)))
    q = np.array([r[0] for r in ref]) + e
    qdot = np.array([r[1] for r in ref]) - e
    hbar = 0.01 * e
    theta, tau = 0.1 * t, 0.05 * t
    sg = [controller_signals(tk, q[k], qdot[k], *ref[k], hbar[k], theta[k], tau[k], P)
          for k, tk in enumerate(t)]
    v = np.array([x.v for x in sg])
    signals = {"q": q, "qdot": qdot, "q_des": np.array([r[0] for r in ref]),
               "qdot_des": np.array([r[1] for r in ref]),
               "qddot_des": np.array([r[2] for r in ref]),
               "z1": np.array([x.z1 for x in sg]), "S1": np.array([x.S1 for x in sg]),
               "s": np.array([x.s for x in sg]), "v": v, "u": np.clip(v, -50.0, 50.0),
               "hbar": hbar, "theta_hat": theta, "tau_hat": tau,
               "sigma": np.array([x.sigma[0] for x in sg]),
               "sigma_joints": np.array([x.sigma for x in sg])}
    return RunResult(config=cfg, t=t, signals=signals, status="complete", reason=None,
                     t_end=float(t[-1]), wall_time=0.0)


@pytest.mark.slow
def test_verify_on_seven_joints_runs_every_check(tmp_path):
    # a 7-joint chain with the Panda's joint damping, written here (no model package needed)
    from drake_fxt.verification.plant import model_dynamics

    path = tmp_path / "chain7.urdf"
    path.write_text(chain_urdf(7, damping=0.003))
    cfg = config_from_yaml_text(f"""
scenario:
  model: {{file: "{path}"}}
  q0: [0.6, 0.3, 0.2, 0.1, 0.0, -0.1, -0.2]
  q_desired: {{offset: [0.6, 0.3, 0.2, 0.1, 0.0, -0.1, -0.2], cos_amplitude: [0.0],
              sin_amplitude: [0.1]}}
controller:
  M0: [1.0]
  Lambda1: [5.0]
  Lambda2: [5.0]
  k1: [1.0]
  k2: [1.0]
  eta: [3.0]
  kN: 1.0e-5
""")
    assert cfg.n == 7
    res = _synthetic_run(cfg, np.linspace(0.0, 0.5, 51))
    dyn, why = model_dynamics(cfg, 7)
    assert why is None and np.all(dyn.damping == 0.003)
    d = derivatives(res)
    assert d.xdot.shape == (51, 23) and np.all(np.isfinite(d.xdot))
    rep = verify(_without_figures(res), tmp_path / "ver", n_samples=200, sweep_points=1)
    v = {x["check"]: x for x in rep["verdicts"]}
    assert rep["assumptions"]["rbf_fit"]["features"] == 5 ** 14
    applicable = {c for c, x in v.items() if x["status"] != "not applicable"}
    assert applicable == set(RULES)
    assert "0.003, 0.003" in rep["run"]["plant"]
    assert (tmp_path / "ver" / "verification.md").read_text().count("**Verdict") == len(RULES)


@pytest.mark.slow
def test_a_plant_built_in_python_is_passed_to_verify(short, short_report):
    # a run folder cannot rebuild a plant built in Python: the checks that need it say so,
    # and verify(..., plant=) runs them, with the same numbers as the model's plant
    from drake_fxt.plant.arm import make_arm_plant
    from drake_fxt.verification.plant import PYTHON_PLANT

    res, _ = short
    cfg = res.config
    py = dataclasses.replace(res, config=dataclasses.replace(cfg, scenario=dataclasses.replace(
        cfg.scenario, model=dataclasses.replace(cfg.scenario.model, file="python://my_arm"))))
    rep = verify(py, n_samples=2000, sweep_points=1)
    v = {x["check"]: x for x in rep["verdicts"]}
    assert PYTHON_PLANT == "the plant was built in Python; pass plant= to verify()"
    for check in ("V3 (52) along the run", "T3 (55)", "RBF fit: θ*, ε* (14)"):
        assert v[check]["status"] == "not applicable" and v[check]["key"] == PYTHON_PLANT
    assert v["V1 (28) along the run"]["status"] in set(STATUSES) - {"not applicable"}
    plant = make_arm_plant()
    rep = verify(py, n_samples=2000, sweep_points=1, plant=plant)
    _, want, _, _ = short_report[:4]
    assert rep["assumptions"]["rbf_fit"]["theta_star"] == pytest.approx(
        want["assumptions"]["rbf_fit"]["theta_star"], rel=1e-6)
    assert rep["decrease_trajectory"][2]["violations"] == want["decrease_trajectory"][2][
        "violations"]
    assert rep["run"]["plant"].startswith("M, C, G of the MultibodyPlant of the plant passed")
    from drake_fxt.plant.model import ModelConfig, load_model

    three = load_model(ModelConfig(file="package://drake_fxt/three_link_arm.urdf"), Path.cwd())
    with pytest.raises(ValueError, match=r"^plant: has 3 positions.*the run has 2 joints"):
        verify(py, n_samples=200, sweep_points=1, plant=three.plant)


@pytest.mark.parametrize("form", ["paper", "scaled"])
def test_the_fit_regresses_on_the_controllers_own_regressor(form, rng):
    # phi_bar of the scaled form (its map and divisor) or phi of (14): the fit's basis has
    # the squared norm the controller uses in (41)-(42)
    from drake_fxt.math.control import regressor_sq_norm
    from drake_fxt.math.rbf import rbf_grid
    from drake_fxt.verification.assumptions import regressor_basis

    cfg = config_from_yaml_text(THREE_LINK + f"  rbf: {{form: {form}}}\n")
    P = control_params(cfg.controller.params)
    assert P.rbf_scaled == (form == "scaled")
    grid = rbf_grid(P.rbf_centers, 6)
    for _ in range(3):
        q, qdot = rng.uniform(-1.5, 1.5, 3), rng.uniform(-3, 3, 3)
        want = regressor_sq_norm(q, qdot, P)
        got = [float(b @ b) for b in (regressor_basis(np.r_[q, qdot], P, i, grid)
                                      for i in range(3))]
        np.testing.assert_allclose(got, want, rtol=1e-12)
