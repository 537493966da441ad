"""``verify(run) -> report``: every check of the verification, written as json, md and plots."""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io import write_figure, write_json, write_text  # noqa: E402
from ..run import RunResult  # noqa: E402
from .assumptions import estimate_constants, saturation_defect  # noqa: E402
from .bounds import (  # noqa: E402
    aux_rates,
    theorem3_bound,
    theorem3_constants,
    theorem3_residual,
    theorem_bounds,
)
from .sampled import (  # noqa: E402
    aux_pointwise,
    fit_rates,
    sample_hbar,
    surface_pointwise,
    surface_samples,
)
from .sweeps import sweep  # noqa: E402
from .trajectory import DecreaseCheck, check_v1, check_v2, check_v3, derivatives  # noqa: E402

DELTAS = (0.1, 0.3, 0.5, 0.7, 0.9)


def settle_time(t: np.ndarray, x: np.ndarray, tol: float, after: float = 0.0) -> float | None:
    """First time >= ``after`` from which ``x <= tol`` holds to the end, else None."""
    ok = (x <= tol) | (t < after)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(max(t[bad[-1] + 1], after)) if bad.size else float(max(t[0], after))


def measured_times(res: RunResult, v3: DecreaseCheck, residuals: dict[float, float]
                   ) -> dict[str, Any]:
    """Settling times read off the run for T1, T2 and T3."""
    sg = res.signals
    t = res.t
    sat = np.any(np.abs(sg["u"] - sg["v"]) > 1e-12, axis=1)
    t_sat_end = float(t[np.flatnonzero(sat)[-1]]) if sat.any() else 0.0
    hb = np.linalg.norm(sg["hbar"], axis=1)
    t1 = settle_time(t, hb, 1e-6, after=t_sat_end)
    S1 = np.linalg.norm(sg["S1"], axis=1)
    return {
        "last_saturated_time": t_sat_end,
        "T1_hbar_below_1e-6_after_last_saturation": None if t1 is None else t1 - t_sat_end,
        "S1_norm_below_0.05": settle_time(t, S1, 0.05),
        "S1_norm_min_after_5s": float(S1[t >= 5].min()) if np.any(t >= 5) else None,
        "T3_V3_in_residual_set": {str(dl): settle_time(t, v3.V, r) for dl, r in
                                  residuals.items()},
    }


def _plot_decrease(check: DecreaseCheck, path: Path) -> None:
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a0.semilogy(check.t, np.maximum(check.V, 1e-300), "C0")
    a0.set_ylabel("V")
    a0.set_title(f"{check.name}: V, -V_dot and -rhs")
    a0.set_ylim(bottom=max(np.nanmax(check.V) * 1e-16, 1e-300) if np.any(check.V > 0) else None)
    pos = np.where(check.active, -check.Vdot, np.nan)
    a1.semilogy(check.t, np.where(pos > 0, pos, np.nan), "C0", lw=1, label="-V_dot (where > 0)")
    a1.semilogy(check.t, np.where(-check.rhs > 0, -check.rhs, np.nan), "k--", lw=1,
                label="-rhs (where > 0)")
    bad = check.violated
    if bad.any():
        a1.plot(check.t[bad], np.maximum(np.abs(check.Vdot[bad]), 1e-300), "r.", ms=2,
                label="violation")
    a1.set_xlabel("t (s)")
    a1.legend(loc="upper right", fontsize=8)
    for ax in (a0, a1):
        ax.grid(True, alpha=0.3)
    try:
        write_figure(path, fig)
    finally:
        plt.close(fig)


def _plot_sweep(sw: dict[str, Any], bounds: dict[str, Any], path: Path) -> None:
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 4))
    a = sw["aux"]
    a0.semilogx(a["x0"], a["drake"], "o-", label="measured (Drake)")
    a0.semilogx(a["x0"], a["exact"], "x", label="exact (quadrature)")
    for key, style in (("printed", "r--"), ("corrected", "m-."), ("tight", "g:")):
        a0.axhline(bounds["T1"][key], ls=style[1:], color=style[0], label=f"T1 {key}")
    a0.set_xlabel("|hbar(0)|")
    a0.set_ylabel(f"time to |hbar_i| <= {a['tol']:g} |d_i| (s)")
    a0.set_title("Auxiliary system (24), u = v")
    s = sw["surface"]
    a1.semilogx(s["x0"], s["phi"], "o-", label="measured, phi (29)-(30)")
    a1.semilogx(s["x0"], s["sig"], "s-", label="measured, Sig (34)")
    t2 = bounds["T2"]
    for key, style in (("printed", "r--"), ("corrected", "m-."), ("tight", "g:")):
        a1.axhline(t2[key] - bounds["T1"][key], ls=style[1:], color=style[0],
                   label=f"T2 - T1 {key}")
    a1.set_xlabel("|S1(0)|")
    a1.set_ylabel(f"time to ||S1|| <= {s['tol']:g} (s)")
    a1.set_title("S1 on the surface s = 0, hbar = 0")
    for ax in (a0, a1):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    try:
        write_figure(path, fig)
    finally:
        plt.close(fig)


def _plot_t3(deltas: np.ndarray, T3: np.ndarray, horizon: float, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.semilogy(deltas, T3, "C0")
    ax.axhline(horizon, color="r", ls="--", label=f"horizon {horizon:g} s")
    ax.set_xlabel("delta")
    ax.set_ylabel("T3 bound (55) (s)")
    ax.set_title("T3 as a function of delta, with estimated theta*, eps*")
    ax.grid(True, alpha=0.3)
    ax.legend()
    try:
        write_figure(path, fig)
    finally:
        plt.close(fig)


def check_verifiable(cfg: Any) -> None:
    """Raise ValueError unless the run is the paper controller, whole, on the nominal arm.

    The checks rebuild derivatives from the paper's equations and the paper's
    closed-form plant (:mod:`drake_fxt.reference`), so they do not apply to
    baselines, ablations or a mismatched plant.
    """
    c, pm = cfg.controller, cfg.scenario.plant_mismatch
    if c.kind != "paper":
        raise ValueError(f"controller.kind is {c.kind!r}: verify checks the paper controller's "
                         "theorems and needs kind 'paper'")
    off = [f.name for f in fields(c.ablation) if not getattr(c.ablation, f.name)]
    if off:
        raise ValueError(f"controller.ablation has {', '.join(off)} switched off: verify needs "
                         "the whole paper controller")
    if list(pm.link_mass_scale) != [1.0, 1.0] or pm.payload_mass != 0.0:
        raise ValueError("scenario.plant_mismatch is set: verify needs the nominal arm, whose "
                         "closed form its derivatives use")


def verify(res: RunResult, out_dir: Path | None = None, *, n_samples: int = 100_000,
           sweep_points: int = 2, fit_stride: int = 10, seed: int = 0) -> dict[str, Any]:
    """Run every check on ``res``; write the report into ``out_dir`` if given."""
    check_verifiable(res.config)
    cfg = res.config
    P = cfg.controller.params()
    rng = np.random.default_rng(seed)
    d = derivatives(res)

    # 4. assumptions first: theta*, eps* feed T3 and V3
    est = estimate_constants(res, d, stride=fit_stride)
    tau_star = float(abs(cfg.scenario.disturbance_amplitude) * math.sqrt(P.n))
    k3 = theorem3_constants(P, est["theta_star"], tau_star, est["eps_star"], n_networks=P.n)

    # 1. bounds
    bounds = theorem_bounds(P)
    deltas = np.linspace(0.02, 0.98, 49)
    T3 = np.array([theorem3_bound(k3, dl) for dl in deltas])
    residuals = {dl: theorem3_residual(k3, dl) for dl in DELTAS}
    bounds["T3"] = {"C": k3.C, "D": k3.D, "F": k3.F, "alpha": k3.alpha,
                    "by_delta": {str(dl): {"bound": theorem3_bound(k3, dl),
                                           "residual_V3": residuals[dl]} for dl in DELTAS},
                    "min_over_delta": float(np.min(T3)),
                    "tau_star": tau_star, "theta_star": est["theta_star"],
                    "eps_star": est["eps_star"]}

    # 2. decrease along the trajectory
    c1, c2 = check_v1(res, d), check_v2(res)
    c3 = check_v3(res, d, est["theta_star"], tau_star, est["eps_star"])
    measured = measured_times(res, c3, residuals)

    # 3. sampled states and the LP
    hb = sample_hbar(rng, n_samples, P.n, box=10.0)
    p1 = aux_pointwise(P, hb)
    ts, S1s = surface_samples(P, rng, n_samples, t_max=cfg.scenario.t_final)
    p2_phi, p2_sig = surface_pointwise(P, ts, S1s), surface_pointwise(P, ts, S1s, proof_form=True)
    r1 = aux_rates(P)
    lp1 = fit_rates(p1.V, p1.Vdot, r1.a, r1.b, ref=(r1.alpha, r1.beta))
    a2 = (P.m2 + P.n2) / (2 * P.n2)
    b2 = (P.p2 + P.q2) / (2 * P.q2)
    lp2_phi = fit_rates(p2_phi.V, p2_phi.Vdot, a2, b2, ref=(bounds["T2"]["rates"]["alpha"],
                                                             bounds["T2"]["rates"]["beta"]))
    lp2_sig = fit_rates(p2_sig.V, p2_sig.Vdot, a2, b2, ref=(bounds["T2"]["rates"]["alpha"],
                                                             bounds["T2"]["rates"]["beta"]))

    # 5. fixed time, shown
    sw = sweep(P, points_per_decade=sweep_points)

    report = {
        "run": {"status": res.status, "t_end": res.t_end, "samples": int(len(res.t))},
        "bounds": bounds, "measured": measured,
        "decrease_trajectory": [c.summary() for c in (c1, c2, c3)],
        "decrease_sampled": {"V1": p1.summary(), "V2_phi": p2_phi.summary(),
                             "V2_sig": p2_sig.summary(),
                             "sample_set": {"n": n_samples, "hbar_box": 10.0,
                                            "S1_magnitudes": [1e-6, 5.0],
                                            "t": [0.0, cfg.scenario.t_final]}},
        "lp": {"V1": {**lp1, "paper_alpha": r1.alpha, "paper_beta": r1.beta,
                      "paper_tight_bound": r1.tight},
               "V2_phi": lp2_phi, "V2_sig": lp2_sig},
        "assumptions": {"saturation": saturation_defect(res), "rbf_fit": est},
        "sweep": sw,
    }
    if out_dir is not None:
        out = Path(out_dir)
        files = []
        for c in (c1, c2, c3):
            name = f"fig_decrease_{c.name.split(':')[0]}.png"
            _plot_decrease(c, out / name)
            files.append(name)
        _plot_sweep(sw, bounds, out / "fig_fixed_time_sweep.png")
        _plot_t3(deltas, T3, cfg.scenario.t_final, out / "fig_T3_delta.png")
        files += ["fig_fixed_time_sweep.png", "fig_T3_delta.png"]
        report["figures"] = files
        write_json(out / "verification.json", report)
        write_text(out / "verification.md", render_markdown(report))
    return report


def _f(x: Any, nd: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        if math.isinf(x):
            return "∞"
        return f"{x:.{nd}g}"
    return str(x)


def render_markdown(r: dict[str, Any]) -> str:
    """A readable report: tables and a plain verdict per check."""
    b, m = r["bounds"], r["measured"]
    sw = r["sweep"]
    aux_sup = max(sw["aux"]["drake"])
    surf_sup = max(sw["surface"]["phi"])
    lines = ["# Verification of the paper's Lyapunov inequalities and settling-time bounds", "",
             f"Run: status `{r['run']['status']}`, {r['run']['samples']} samples to "
             f"t = {r['run']['t_end']:g} s. Every number below is computed by "
             "`drake_fxt.verification`.", "",
             "## 1. Settling-time bounds (s)", "",
             "| bound | printed | corrected | tight | measured |", "|---|---|---|---|---|",
             f"| T1 (25) | {_f(b['T1']['printed'])} | {_f(b['T1']['corrected'])} | "
             f"{_f(b['T1']['tight'])} | {_f(aux_sup)} (sweep sup); "
             f"{_f(m['T1_hbar_below_1e-6_after_last_saturation'])} after the last saturation |",
             f"| T2 (31) | {_f(b['T2']['printed'])} | {_f(b['T2']['corrected'])} | "
             f"{_f(b['T2']['tight'])} | {_f(aux_sup + surf_sup)} (T1 + surface sweep sup) |"]
    t3 = b["T3"]
    by = t3["by_delta"]
    lines += [f"| T3 (55), δ = 0.5 | {_f(by['0.5']['bound'])} | same (no misprint in (55)) | "
              "— (no comparison system: F > 0) | "
              f"{_f(m['T3_V3_in_residual_set']['0.5'])} (V3 enters (54)) |", "",
              f"h lower bound used for T2: h_i ≥ 2/(σ_i(0)(k1i + k2i)) = "
              f"{', '.join(_f(x) for x in b['T2']['h_lower_bound'])} (see docs/verification.md).",
              "", f"T3 uses C = {_f(t3['C'])}, D = {_f(t3['D'])}, F = {_f(t3['F'])} from "
              f"θ* = {_f(t3['theta_star'])}, τd* = {_f(t3['tau_star'])}, ε* = {_f(t3['eps_star'])}"
              " (item 4).", "",
              "| δ | T3 bound (s) | residual set V3 ≤ | measured entry time (s) |",
              "|---|---|---|---|"]
    for dl, v in by.items():
        lines.append(f"| {dl} | {_f(v['bound'])} | {_f(v['residual_V3'])} | "
                     f"{_f(m['T3_V3_in_residual_set'][dl])} |")
    horizon = r["run"]["t_end"]
    verdict = ("says something within the horizon" if t3["min_over_delta"] < horizon
               else "says nothing within the horizon")
    v3max = r["decrease_trajectory"][2].get("max_V")
    vacuous = [dl for dl, v in by.items() if v3max is not None and v["residual_V3"] >= v3max]
    if vacuous:
        lines += ["", f"With these estimates the residual set (54) contains every state of the "
                  f"run for δ = {', '.join(vacuous)} (max V3 along the run = {_f(v3max)}), so "
                  "(52) and (54) hold there vacuously: F is dominated by θ*, which one "
                  "trajectory does not identify (item 4)."]
    lines += ["", f"**Verdict T3:** the smallest T3 over δ is {_f(t3['min_over_delta'])} s, so "
              "the "
              f"bound {verdict} of {horizon:g} s.", "",
              "## 2. Lyapunov decrease along the trajectory", "",
              "| inequality | samples | violated | worst margin (at t) | relative | FD error | "
              "attribution |", "|---|---|---|---|---|---|---|"]
    for c in r["decrease_trajectory"]:
        att = "; ".join(f"{k}: {100 * v:.1f} %" for k, v in c["attribution"].items()) or "—"
        lines.append(f"| {c['inequality']} | {c['samples_tested']} | "
                     f"{100 * c['violation_fraction']:.2f} % | {_f(c['worst_margin'])} "
                     f"({_f(c['worst_margin_time'])}) | {_f(c['worst_relative_margin'])} | "
                     f"{_f(c['fd_relative_error'])} | {att} |")
    lines += ["", "FD error: median of |ΔV − trapezoid(V̇)| / |ΔV| over the logged intervals "
              "whose |ΔV| is at least 0.1 % of the largest: the derivative computed from the "
              "math functions against the logged V.", "",
              "## 3. Decrease on sampled states", "",
              "| inequality | samples | violated | worst relative margin | worst V |",
              "|---|---|---|---|---|"]
    for c in r["decrease_sampled"].values():
        if "inequality" in c:
            lines.append(f"| {c['inequality']} | {c['samples']} | "
                         f"{100 * c['violation_fraction']:.2f} % | "
                         f"{_f(c['worst_relative_margin'])} | {_f(c['worst_V'])} |")
    lp = r["lp"]
    lines += ["", "Largest constants with V̇ ≤ −αV^a − βV^b on every sample (cvxpy LP), along "
              "the direction of the paper's (α, β); scale > 1 means the samples allow more:", "",
              "| system | scale | α | β | β max at that α | α max at that β | tight bound (s) |"
              " paper α, β | paper tight (s) |", "|---|---|---|---|---|---|---|---|---|"]
    t2_tight = b["T2"]["tight"] - b["T1"]["tight"]
    refs = {"V1 (28)": ("V1", lp["V1"]["paper_alpha"], lp["V1"]["paper_beta"],
                        lp["V1"]["paper_tight_bound"]),
            "V2 (37), φ": ("V2_phi", b["T2"]["rates"]["alpha"], b["T2"]["rates"]["beta"],
                           t2_tight),
            "V2 (37), Sig": ("V2_sig", b["T2"]["rates"]["alpha"], b["T2"]["rates"]["beta"],
                             t2_tight)}
    for label, (key, pa, pb, pt) in refs.items():
        x = lp[key]
        lines.append(f"| {label} | {_f(x['scale'])} | {_f(x['alpha'])} | {_f(x['beta'])} | "
                     f"{_f(x['beta_max_at_alpha'])} | {_f(x['alpha_max_at_beta'])} | "
                     f"{_f(x['tight_bound'])} | {_f(pa)}, {_f(pb)} | {_f(pt)} |")
    lines += ["",
              "## 4. Assumptions", ""]
    sat = r["assumptions"]["saturation"]
    lines += [f"max |u − v| = {', '.join(_f(x) for x in sat['max_abs_u_minus_v'])} N m against "
              f"U = {_f(sat['U'])}; ‖u − v‖ > U on {100 * sat['fraction_exceeding_U']:.2f} % of "
              "samples.", "", "| fitting set | ridge | samples | θ* | ε* | RMS residual |",
              "|---|---|---|---|---|---|"]
    for f in r["assumptions"]["rbf_fit"]["fits"]:
        lines.append(f"| {f['set']} | {f['ridge']:g} | {f['samples']} | {_f(f['theta_star'])} | "
                     f"{_f(f['eps_star'])} | {_f(f['eps_rms'])} |")
    fit = r["assumptions"]["rbf_fit"]
    lines += ["", f"θ* ranges over {_f(fit['theta_star_range'][0])} … "
              f"{_f(fit['theta_star_range'][1])} and ε* over {_f(fit['eps_star_range'][0])} … "
              f"{_f(fit['eps_star_range'][1])} across the fitting sets.", "",
              "## 5. Fixed time, shown", "",
              "| \\|x0\\| (aux) | measured (s) | exact (s) |", "|---|---|---|"]
    for x, a, e in zip(sw["aux"]["x0"], sw["aux"]["drake"], sw["aux"]["exact"], strict=True):
        lines.append(f"| {x:.0e} | {_f(a)} | {_f(e)} |")
    lines += ["", "| \\|S1(0)\\| | measured, φ (s) | measured, Sig (s) |", "|---|---|---|"]
    for x, a, e in zip(sw["surface"]["x0"], sw["surface"]["phi"], sw["surface"]["sig"],
                       strict=True):
        lines.append(f"| {x:.0e} | {_f(a)} | {_f(e)} |")
    lev_aux = aux_sup < b["T1"]["tight"]
    lev_s = surf_sup < b["T2"]["tight"] - b["T1"]["tight"]
    lines += ["", f"**Verdict:** the auxiliary system's settling time levels off at "
              f"{_f(aux_sup)} s, {'below' if lev_aux else 'NOT below'} the tight T1 "
              f"{_f(b['T1']['tight'])} s. On the surface the settling time levels off at "
              f"{_f(surf_sup)} s, {'below' if lev_s else 'NOT below'} the tight surface part "
              f"{_f(b['T2']['tight'] - b['T1']['tight'])} s of T2; with φ the last part, inside "
              "|S1| ≤ μ, is only exponential, so the time grows like log(1/tol) as tol → 0.", ""]
    lines += ["Figures: " + ", ".join(f"`{f}`" for f in r.get("figures", [])), ""]
    return "\n".join(lines)
