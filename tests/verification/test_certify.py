"""drake-fxt certify: interval forms against the float math, branch and bound, the command."""

import dataclasses
import importlib.util
import json
import math

import numpy as np
import pytest

# found, not imported: importing codac directly would leave the FPU rounding upward
if importlib.util.find_spec("codac") is None:
    pytest.skip("needs the certify extra: pip install -e '.[certify]'", allow_module_level=True)

from _helpers import run_cli  # noqa: E402

from drake_fxt.config import load_config  # noqa: E402
from drake_fxt.verification.applicability import law_of  # noqa: E402
from drake_fxt.verification.bounds import aux_rates, surface_rates  # noqa: E402
from drake_fxt.verification.certify import (  # noqa: E402
    Problem,
    branch_and_bound,
    certificate,
    draw_paving,
    parse_region,
    v1_problem,
    v2_problem,
    write_certificate,
)
from drake_fxt.verification.intervals import (  # noqa: E402
    IntervalForm,
    UpwardRounding,
    codac,
    v1_form,
    v1_rates_interval,
    v1_sides,
    v2_form,
    v2_rates_interval,
    v2_sides,
)
from drake_fxt.verification.sampled import surface_pointwise  # noqa: E402


@pytest.fixture(scope="module")
def P():
    return law_of(load_config("paper"))


def _log_points(rng, k, n, lo=1e-4, hi=1.0):
    return 10 ** rng.uniform(np.log10(lo), np.log10(hi), (k, n)) * rng.choice([-1, 1], (k, n))


def _three_joint(P, **kw):
    """The paper's gains on three joints (other numbers than the paper's, to vary the form)."""
    three = {f.name: np.resize(getattr(P, f.name), 3) for f in dataclasses.fields(P)
             if isinstance(getattr(P, f.name), np.ndarray) and getattr(P, f.name).size == 2}
    three.update(M0=np.array([2.0, 4.0, 0.5]), H1=np.array([10.0, 7.0, 12.0]))
    return dataclasses.replace(P, **{**three, **kw})


# --- the interval forms against the float math ---------------------------------------

@pytest.mark.parametrize("variant", ["paper", "U and sign width, n = 3"])
def test_v1_form_encloses_the_float_sides_at_random_points(P, variant):
    if variant != "paper":
        P = _three_joint(P, U=0.7, sign_width=0.05)
    rng = np.random.default_rng(1)
    for B in (0.0, 1.3):
        form = v1_form(P, B)
        for x in _log_points(rng, 200, P.n):
            lhs, rhs = v1_sides(P, x, B * np.sign(x))  # the worst Delta u: the form's sup
            lo, hi = form.enclose([(v, v) for v in x])
            assert lo <= lhs - rhs <= hi
            assert hi - lo <= 1e-12 * (abs(lhs) + abs(rhs)) + 1e-300  # the same value
        for _ in range(60):  # a box, a point in it and any Delta u of the parameter box
            a = _log_points(rng, 1, P.n)[0]
            box = [(v, v + w) for v, w in zip(a, 10 ** rng.uniform(-4, -1, P.n), strict=True)]
            lo, hi = form.enclose(box)
            for _ in range(5):
                x = np.array([rng.uniform(*b) for b in box])
                lhs, rhs = v1_sides(P, x, rng.uniform(-B, B, P.n))
                assert lhs - rhs <= hi
                lhs, rhs = v1_sides(P, x, B * np.sign(x))
                assert lo <= lhs - rhs <= hi


@pytest.mark.parametrize("variant", ["paper", "n = 3"])
def test_v2_form_encloses_the_float_sides_at_random_points(P, variant):
    if variant != "paper":
        P = _three_joint(P, Lambda1=np.array([5.0, 3.0, 2.0]),
                         sigma0=np.array([1.5, 1.0, 2.0]))
    rng = np.random.default_rng(2)
    form = v2_form(P)
    lo_s, hi_s = P.sigma_inf, P.sigma0
    points = np.vstack([_log_points(rng, 200, P.n, 1e-4, 4.0),
                        P.mu * rng.choice([-1.0, 1.0], (20, P.n))])  # |S1_i| = mu itself
    for x in points:
        lhs, rhs = v2_sides(P, x, P.sigma0)
        lo, hi = form.enclose([(v, v) for v in x], worst=True)
        assert lo <= lhs - rhs <= hi
        assert hi - lo <= 1e-12 * (abs(lhs) + abs(rhs))
        lo, hi = form.enclose([(v, v) for v in x])  # sigma unsplit
        for _ in range(3):
            lhs, rhs = v2_sides(P, x, rng.uniform(lo_s, hi_s))
            assert lo <= lhs - rhs <= hi
    for _ in range(60):
        a = _log_points(rng, 1, P.n, 1e-3, 3.0)[0]
        box = [(v, v + w) for v, w in zip(a, 10 ** rng.uniform(-4, -1.5, P.n), strict=True)]
        box = [(lo, -P.mu) if lo < -P.mu < hi else (P.mu, hi) if lo < P.mu < hi else (lo, hi)
               for lo, hi in box]  # no box straddles a branch
        lo, hi = form.enclose(box)
        for _ in range(5):
            x = np.array([rng.uniform(*b) for b in box])
            lhs, rhs = v2_sides(P, x, rng.uniform(lo_s, hi_s))
            assert lo <= lhs - rhs <= hi


def test_v2_form_refuses_a_box_across_mu(P):
    with pytest.raises(ValueError, match="straddles"):
        v2_form(P).enclose([(0.05, 0.2), (0.3, 0.4)])


def test_the_interval_rates_hold_the_float_rates(P):
    C = codac()
    with UpwardRounding():
        pairs = list(zip(v1_rates_interval(C, P), (aux_rates(P).alpha, aux_rates(P).beta),
                         strict=True))
        pairs += list(zip(v2_rates_interval(C, P),
                          (surface_rates(P).alpha, surface_rates(P).beta), strict=True))
        for iv, value in pairs:
            assert iv.lb() <= value <= iv.ub()
            assert iv.diam() <= 1e-12 * value


def test_codac_leaves_the_rounding_mode_as_it_found_it(P):
    v1_form(P, 1.0).enclose([(0.3, 0.31), (0.2, 0.21)])
    third = np.float64(1.0) / np.float64(3.0)
    assert float(third).hex() == "0x1.5555555555555p-2"  # rounded to nearest
    with UpwardRounding():
        assert float(np.float64(1.0) / np.float64(3.0)).hex() == "0x1.5555555555556p-2"
    assert float(np.float64(1.0) / np.float64(3.0)).hex() == "0x1.5555555555555p-2"


@pytest.mark.skipif(np.finfo(np.longdouble).nmant <= 52, reason="long double is a double here")
def test_codac_leaves_long_double_its_precision(P):
    """The import sets the x87 precision to 53 bits; the whole environment is restored."""
    v1_form(P, 1.0).enclose([(0.3, 0.31), (0.2, 0.21)])
    third = np.longdouble(1) / np.longdouble(3)
    assert third != np.longdouble(np.float64(1.0) / np.float64(3.0))
    assert abs(third * 3 - 1) <= np.finfo(np.longdouble).eps


# --- branch and bound on inequalities whose truth is known ---------------------------

def _disk(radius_sq, region=((-1.0, 1.0), (-1.0, 1.0)), ball=0.0):
    """``x1^2 + x2^2 <= radius_sq``: true on [-1, 1]^2 iff radius_sq >= 2."""
    form = IntervalForm(dim=2, build=lambda C, x, p, b: C.sqr(x[0]) + C.sqr(x[1]) - radius_sq)
    return Problem("disk", form, region, f"x^T x <= {radius_sq}",
                   lambda x: (float(x @ x), radius_sq, {"delta_u": None}), exclude_ball=ball)


def _volumes(boxes):
    return sum(float(np.prod([hi - lo for lo, hi in b])) for b in boxes)


def test_a_known_true_inequality_is_certified():
    pv = branch_and_bound(_disk(2.01), budget=60)
    assert pv.status == "certified" and not pv.undecided and not pv.refuted
    assert _volumes(pv.certified) == pytest.approx(4.0)
    for b in pv.certified:  # every certified box lies in the disk, checked at its corners
        assert sum(max(lo * lo, hi * hi) for lo, hi in b) <= 2.01


def test_a_known_false_inequality_is_refuted():
    pv = branch_and_bound(_disk(1.0), budget=60, refine_width=0.05)
    assert pv.status == "refuted"
    for c in pv.counterexamples:
        assert np.dot(c["state"], c["state"]) > 1.0 and c["lhs"] > c["rhs"]
    for b in pv.certified:
        assert sum(max(lo * lo, hi * hi) for lo, hi in b) <= 1.0
    for b in pv.refuted:  # every point of a refuted box is outside the unit disk
        assert sum(0.0 if lo <= 0 <= hi else min(lo * lo, hi * hi) for lo, hi in b) > 1.0
    assert _volumes(pv.certified + pv.refuted + pv.undecided) == pytest.approx(4.0)


def test_the_budget_running_out_leaves_undecided_boxes(P):
    ticks = iter(range(10 ** 6))
    pv = branch_and_bound(_disk(1.99), budget=40, clock=lambda: next(ticks))
    assert pv.stopped == "the budget ran out" and pv.status == "undecided"
    assert pv.undecided and pv.certified  # some were decided before it ran out
    for b in pv.certified:
        assert sum(max(lo * lo, hi * hi) for lo, hi in b) <= 1.99
    assert _volumes(pv.certified + pv.undecided) == pytest.approx(4.0)
    cert = certificate(_disk(1.99), pv, budget=40, min_width=1e-9)
    assert cert["status"] == "undecided" and cert["boxes"]["undecided"] == len(pv.undecided)
    nothing = branch_and_bound(v1_problem(P, ((-1, 1), (-1, 1)), exclude_ball=1e-3,
                                          delta_u=0.0), budget=0.0)
    assert nothing.status == "undecided" and not nothing.certified


def test_an_interrupt_stops_the_search_as_undecided():
    class Stop:
        calls = 0

        def update(self, n):
            self.calls += 1
            if self.calls == 5:
                raise KeyboardInterrupt

        def set_postfix_str(self, s):
            pass

    pv = branch_and_bound(_disk(1.99), budget=60, progress=Stop())
    assert pv.stopped == "interrupted by the user" and pv.status == "undecided"
    assert len(pv.certified) == 5  # the fifth was recorded, then the interrupt came
    assert _volumes(pv.certified + pv.undecided) == pytest.approx(4.0)  # no box lost


def test_the_ball_and_the_band_are_left_out_and_the_rest_covered(P):
    prob = v2_problem(P, ((-2.0, 2.0), (-2.0, 2.0)), exclude_ball=0.0, exclude_band=P.mu)
    pv = branch_and_bound(prob, budget=60)
    assert pv.status == "certified"
    for b in pv.certified:  # every certified box keeps |S1_i| >= mu
        assert all(lo >= P.mu or hi <= -P.mu for lo, hi in b)
    for b in pv.excluded:
        assert any(-P.mu <= lo and hi <= P.mu for lo, hi in b)
    outside = (4.0 - 2 * P.mu) ** 2
    assert _volumes(pv.certified) == pytest.approx(outside)


def test_v1_holds_for_the_papers_gains_away_from_0_and_fails_with_a_defect(P):
    """Theorem 1's (28) holds where u = v; with |Delta u| <= 1 and U = 0 it fails near 0.

    On the axis hbar = (x, 0) the beta terms cancel and
    ``g = x/M0_1 - 10 (1 - 2^(-2/17)) x^(38/17)`` is > 0 for x < 0.69.
    """
    ok = branch_and_bound(v1_problem(P, ((0.2, 1.0), (-1.0, 1.0)), exclude_ball=0.0,
                                     delta_u=0.0), budget=60)
    assert ok.status == "certified"
    bad = branch_and_bound(v1_problem(P, ((0.3, 0.5), (-0.05, 0.05)), exclude_ball=0.0,
                                      delta_u=1.0), budget=60, refine_width=0.02)
    assert bad.status == "refuted"
    x = 0.4
    assert x / 2 - 10 * (1 - 2 ** (-2 / 17)) * x ** (38 / 17) > 0
    c = bad.counterexamples[0]
    lhs, rhs = v1_sides(P, np.array(c["state"]), np.array(c["delta_u"]))
    assert lhs > rhs and c["delta_u"] == [1.0, math.copysign(1.0, c["state"][1])]


def test_v2_counterexample_is_where_phi_is_linear(P):
    prob = v2_problem(P, ((0.002, 0.02), (0.01, 0.05)), exclude_ball=0.0)
    pv = branch_and_bound(prob, budget=60, refine_width=0.01)
    assert pv.status == "refuted"
    c = pv.counterexamples[0]
    S1 = np.array([c["state"]])
    assert np.all(np.abs(S1) < P.mu)
    # verify's own sampled check at t = 0 (sigma = sigma0), with the rhs of the bounds
    check = surface_pointwise(P, np.zeros(1), S1)
    assert check.Vdot[0] == pytest.approx(c["lhs"], rel=1e-12)
    assert check.Vdot[0] > surface_rates(P).rhs(check.V)[0]


def test_the_paving_picture_of_a_3d_problem(tmp_path):
    form = IntervalForm(dim=3, build=lambda C, x, p, b: C.sqr(x[0]) + C.sqr(x[1])
                        + C.sqr(x[2]) - 3.1)
    prob = Problem("ball3", form, ((-1.0, 1.0),) * 3, "x^T x <= 3.1",
                   lambda x: (float(x @ x), 3.1, {"delta_u": None}))
    pv = branch_and_bound(prob, budget=60, refine_width=0.2)
    assert pv.status == "certified"
    draw_paving(prob, pv, tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_parse_region():
    assert parse_region("2", 2) == ((-2.0, 2.0), (-2.0, 2.0))
    assert parse_region("-1:1", 3) == ((-1.0, 1.0),) * 3
    assert parse_region("0:1,-2:-1", 2) == ((0.0, 1.0), (-2.0, -1.0))
    for bad in ("0", "1:0", "a:b", "0:1,0:1,0:1", "1:2:3"):
        with pytest.raises(ValueError, match="--region"):
            parse_region(bad, 2)


# --- the folder and the command --------------------------------------------------------

def test_write_certificate_keeps_the_folder_rule(tmp_path):
    from drake_fxt.io import FolderError

    out = tmp_path / "c"
    cert = write_certificate(_disk(1.0), out, config_text="x", budget=60, refine_width=0.1)
    assert cert["status"] == "refuted"
    assert json.loads((out / "certificate.json").read_text()) == json.loads(json.dumps(cert))
    man = json.loads((out / "manifest.json").read_text())
    assert (man["content"], man["status"], man["certificate_status"]) == (
        "certificate", "complete", "refuted")
    assert set(man["files"]) == {"certificate.json", "paving.npz", "paving.png",
                                 "manifest.json"}
    boxes = np.load(out / "paving.npz")
    assert len(boxes["refuted"]) == cert["boxes"]["refuted"] > 0
    with pytest.raises(FolderError, match="already holds"):
        write_certificate(_disk(2.01), out, config_text="x", budget=60)
    cert = write_certificate(_disk(2.01), out, config_text="x", budget=60, force=True)
    assert json.loads((out / "certificate.json").read_text())["status"] == "certified"
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "mine.txt").write_text("not ours")
    with pytest.raises(FolderError, match="not empty"):
        write_certificate(_disk(2.01), tmp_path / "other", config_text="x", budget=60,
                          force=True)


# --- the command ----------------------------------------------------------------------

def test_certify_command_certifies_a_small_box(tmp_path):
    """The quick sibling of the two slow command tests below."""
    code, stdout, _ = run_cli("certify", "--check", "V1", "--region=0.5:1,0.5:1",
                              "--exclude-ball", "0", "--out", str(tmp_path / "c"))
    assert code == 0
    assert stdout.startswith("V1: certified on [[0.5, 1.0], [0.5, 1.0]]")
    cert = json.loads((tmp_path / "c" / "certificate.json").read_text())
    assert cert["status"] == "certified" and cert["boxes"]["undecided"] == 0


def test_certify_command_writes_a_certificate(tmp_path):
    out = tmp_path / "c"
    code, stdout, _ = run_cli("certify", "--check", "V2", "--region", "2", "--exclude-band",
                              "mu", "--out", str(out), "--quiet")
    assert code == 0, stdout
    cert = json.loads((out / "certificate.json").read_text())
    for key in ("status", "region", "excluded_ball", "counterexamples", "inequality", "gains",
                "boxes", "smallest_box_width", "time_seconds"):
        assert key in cert
    assert cert["status"] == "certified" and cert["counterexamples"] == []
    assert cert["region"] == [[-2.0, 2.0], [-2.0, 2.0]]
    assert "(p2+q2)/(2q2)" in cert["inequality"] and cert["gains"]["mu"] == 0.1
    assert cert["gains"]["alpha0"] == pytest.approx(2 / (1.5 * 1.8) * 3)  # min h_lb Lambda1
    man = json.loads((out / "manifest.json").read_text())
    assert man["content"] == "certificate" and man["status"] == "complete"
    assert set(man["files"]) == {"certificate.json", "paving.npz", "paving.png",
                                 "manifest.json"}
    boxes = np.load(out / "paving.npz")
    assert len(boxes["certified"]) == cert["boxes"]["certified"]
    code, _, err = run_cli("certify", "--check", "V2", "--region", "2", "--out", str(out))
    assert code == 2 and "already holds" in err
    code, stdout, _ = run_cli("certify", "--check", "V1", "--region=0.2:1,0.2:1",
                              "--exclude-ball", "0", "--out", str(out), "--force")
    assert code == 0 and "V1: certified" in stdout
    assert json.loads((out / "certificate.json").read_text())["check"] == "V1"


def test_certify_command_refutes_and_exits_3_when_undecided(tmp_path):
    code, stdout, _ = run_cli("certify", "--check", "V1", "--delta-u", "1",
                              "--region=0.3:0.5,0.01:0.05", "--exclude-ball", "0",
                              "--out", str(tmp_path / "r"), "--quiet")
    assert code == 0
    cert = json.loads((tmp_path / "r" / "certificate.json").read_text())
    assert cert["status"] == "refuted"
    c = cert["counterexamples"][0]
    assert c["lhs"] > c["rhs"] and set(c) >= {"state", "delta_u", "lhs", "rhs"}
    code, _, _ = run_cli("certify", "--check", "V1", "--budget", "1e-6",
                         "--out", str(tmp_path / "u"), "--quiet")
    assert code == 3
    cert = json.loads((tmp_path / "u" / "certificate.json").read_text())
    assert cert["status"] == "undecided" and cert["stopped"] == "the budget ran out"


@pytest.mark.parametrize("args, message", [
    (["--check", "V2", "--delta-u", "1"], "--delta-u: applies to --check V1"),
    (["--check", "V1", "--region", "1:0"], "--region"),
    (["--check", "V1", "--exclude-band", "wide"], "--exclude-band"),
    (["--check", "V1", "--exclude-ball", "-1"], "--exclude-ball"),
    (["--check", "V1", "--budget", "0"], "--budget"),
    (["--check", "V2", "--set", "controller.paper.ablation.fixed_time_surface=false"],
     "fixed_time_surface off"),
])
def test_certify_command_usage_errors(tmp_path, args, message):
    code, _, err = run_cli("certify", *args, "--out", str(tmp_path / "x"))
    assert code == 2 and message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_an_empty_enclosure_decides_nothing():
    form = IntervalForm(dim=1, build=lambda C, x, p, b: C.sqrt(x[0]) - 10.0)
    assert form.enclose([(-2.0, -1.0)]) == (-math.inf, math.inf)  # sqrt of negatives
    assert form.enclose([(1.0, 4.0)])[1] <= -8.0
