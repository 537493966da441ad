"""``verify(run) -> report``: every check of the verification, written as json, md and plots.

Every check ends in a verdict (:data:`STATUSES`): ``pass`` or ``fail`` by the
rule printed with it; ``holds where assumed`` when it is violated only where
an assumption of its inequality fails; ``vacuous`` when the run cannot test
the bound; or ``not applicable`` with the reason (:mod:`.applicability`), for
example a signal the run's controller does not have.  :func:`summary_lines`
gives one numbered line per verdict; every number a verdict quotes is in the
table of its section of ``verification.md``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..figures import minmax_decimate, write_in_formats
from ..io import write_json, write_text
from ..metrics import settling_time
from ..run import RunResult
from .applicability import THEOREM1, THEOREM2, THEOREM3, law_config, law_of, why_not
from .assumptions import MAX_DENSE_FEATURES, estimate_constants, saturation_defect
from .bounds import (
    Rates,
    aux_rates,
    surface_rates,
    t1_bounds,
    t2_bounds,
    theorem3_bound,
    theorem3_constants,
    theorem3_infimum,
    theorem3_residual,
)
from .plant import model_dynamics, saturation_bound
from .sampled import (
    PointwiseCheck,
    aux_pointwise,
    fit_rates,
    sample_hbar,
    surface_pointwise,
    surface_samples,
)
from .sweeps import aux_sweep, surface_sweep
from .trajectory import (
    LOOP_SIGNALS,
    V1_SIGNALS,
    V2_SIGNALS,
    DecreaseCheck,
    check_v1,
    check_v2,
    check_v3,
    derivatives,
)

#: The values of delta of the T3 table.
DELTAS = (0.1, 0.3, 0.5, 0.7, 0.9)
#: Above this FD error (:func:`~.trajectory.fd_relative_error`) a V_dot is not
#: the derivative of V, and the decrease check along the run fails.
FD_LIMIT = 0.05
#: The RBF fit identifies theta* and eps* when each varies across the fitting
#: sets by at most this factor.
FIT_SPREAD = 2.0
#: ||hbar|| below this counts as settled for the T1 measured on the run.
HBAR_SETTLED = 1e-6
#: Largest |u - v| that counts as "not saturated".
SAT_TOL = 1e-12
#: The signals every report reads (saturation, the measured times); each check
#: that reads others says "not applicable" without them (:func:`.applicability.why_not`).
RUN_SIGNALS = ("u", "v")
PASS, FAIL, NA = "pass", "fail", "not applicable"
#: A check violated only where an assumption of its inequality fails (every
#: violation has a listed cause): the inequality is not shown false, nor shown to hold.
HOLDS_WHERE_ASSUMED = "holds where assumed"
#: A bound that the run cannot test (every case is trivially satisfied).
VACUOUS = "vacuous"
#: Every status, in the order the summary counts them; only FAIL is a failure
#: (``verify --strict`` exits 5 on it).
STATUSES = (PASS, HOLDS_WHERE_ASSUMED, VACUOUS, FAIL, NA)
#: The dense cross-check of the RBF fit must give the kernel fit's theta* to this
#: relative difference.
DENSE_AGREEMENT = 1e-6
_NA = "not_applicable"

#: The checks and their rules, in report order: (section, check, rule).
RULES: dict[str, tuple[int, str]] = {
    "T1 (25)": (1, "pass when every measured settling time is at most each bound of the row "
                   "(printed, corrected, tight)"),
    "T2 (31)": (1, "pass when the measured settling time is at most each bound of the row"),
    "T3 (55)": (1, "a δ of the table is tested when T3(δ) is within the run and the "
                   "residual set (54) does not contain every state of the run; pass when, "
                   "for every tested δ, V3 stays in (54) from a time no later than T3(δ); "
                   "vacuous when no δ is tested"),
    "V1 (28) along the run": (2, "with the FD error below "
                                 f"{FD_LIMIT:g}: pass when no sample violates the inequality, "
                                 "holds where assumed when every violation has a listed cause "
                                 "(an assumption of the inequality fails there); fail "
                                 "otherwise"),
    "V2 (37) along the run": (2, "the same rule"),
    "V3 (52) along the run": (2, "the same rule; (52) lists no cause, so every violation "
                                 "fails it"),
    "V1 (28) on samples, u = v": (3, "pass when no sample violates the inequality"),
    "V2 (37) on samples, φ (29)-(30)": (3, "the same rule"),
    "V2 (37) on samples, Sig (34)": (3, "the same rule"),
    "|u − v| ≤ U (2)": (4, "pass when no sample has ‖u − v‖ > U"),
    "RBF fit: θ*, ε* (14)": (4, f"pass when θ* and ε* each vary by at most a factor "
                                f"{FIT_SPREAD:g} across the fitting sets (one run identifies "
                                "them) and, where the dense cross-check runs (at most "
                                f"{MAX_DENSE_FEATURES} features), its θ* is the kernel fit's "
                                f"to {DENSE_AGREEMENT:g} relative"),
    "fixed time: auxiliary (24)": (5, "pass when the largest settling time of the sweep is "
                                      "at most the tight T1"),
    "fixed time: surface (29)": (5, "pass when the largest settling time of the sweep, with φ "
                                    "and with Sig, is at most the tight surface part of T2"),
}


# ---------------------------------------------------------------- formatting
def _f(x: Any, nd: int = 4) -> str:
    """A number as every table and verdict prints it (4 significant digits)."""
    if x is None:
        return "—"
    if isinstance(x, float):
        if math.isnan(x):
            return "—"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        return f"{x:.{nd}g}"
    return str(x)


def _pct(frac: float) -> str:
    return f"{100 * frac:.2f}"


def _count(k: int, frac: float) -> str:
    return f"{k} ({_pct(frac)} %)"


def _verdict(check: str, status: str, key: str, detail: str) -> dict[str, Any]:
    section, rule = RULES[check]
    return {"section": section, "check": check, "status": status, "key": key,
            "detail": detail, "rule": rule}


def _not_applicable(check: str, reason: str) -> dict[str, Any]:
    return _verdict(check, NA, reason, reason)


# ---------------------------------------------------------------- progress
class _Progress:
    """One line per step on stderr: its number, what it does, and how long it took."""

    def __init__(self, enabled: bool, total: int) -> None:
        self.enabled, self.total, self.k = enabled, total, 0
        self.durations: dict[str, float] = {}

    @contextmanager
    def step(self, label: str, skip: str | None = None) -> Iterator[None]:
        """Time the body; with ``skip`` print the reason instead (the body should do nothing)."""
        self.k += 1
        if self.enabled:
            print(f"verify [{self.k}/{self.total}] {label} ...", end="", file=sys.stderr,
                  flush=True)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            self.durations[label] = dt
            if self.enabled:
                print(f" not applicable: {skip}" if skip else f" {dt:.1f} s", file=sys.stderr,
                      flush=True)


# ---------------------------------------------------------------- measured times
def measured_times(res: RunResult, v3: DecreaseCheck | None,
                   residuals: dict[float, float]) -> dict[str, Any]:
    """Settling times read off the run, by :func:`drake_fxt.metrics.settling_time`.

    T1: from the last saturated sample, the time until ``||hbar||`` stays below
    :data:`HBAR_SETTLED` (only then does (24) run with u = v, as (28) assumes).
    T3: for each delta, the time from which V3 stays in the residual set (54).
    A key is absent when the run lacks the signal it needs.
    """
    sg, t = res.signals, res.t
    sat = np.any(np.abs(sg["u"] - sg["v"]) > SAT_TOL, axis=1)
    t_sat_end = float(t[np.flatnonzero(sat)[-1]]) if sat.any() else float(t[0])
    out: dict[str, Any] = {"last_saturated_time": t_sat_end}
    if "hbar" in sg:
        after = t >= t_sat_end
        t1 = settling_time(t[after], np.linalg.norm(sg["hbar"][after], axis=1), HBAR_SETTLED)
        out["T1_hbar_below_1e-6_after_last_saturation"] = None if t1 is None else t1 - t_sat_end
    if "S1" in sg:
        S1 = np.linalg.norm(sg["S1"], axis=1)
        out["S1_norm_below_0.05"] = settling_time(t, S1, 0.05)
        out["S1_norm_min_after_5s"] = float(S1[t >= 5].min()) if np.any(t >= 5) else None
    if v3 is not None:
        out["T3_V3_in_residual_set"] = {str(dl): settling_time(t, v3.V, r)
                                        for dl, r in residuals.items()}
    return out


# ---------------------------------------------------------------- figures
def decrease_figure(check: DecreaseCheck) -> Any:
    """V (log) above, V_dot and the rhs (symlog) below, violations marked; a Figure.

    The log axis of V is limited to the data, so a nearly constant V is a line
    inside the frame; the symlog axis shows both signs of V_dot and the rhs over
    every decade, linear within ``±linthresh`` (in its label).  The legend lists
    only lines that have data.  Lines are thinned by
    :func:`drake_fxt.figures.minmax_decimate`, which keeps every extreme.
    """
    # lazy: matplotlib only when drawing
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 6), layout="constrained")
    a0, a1 = fig.subplots(2, 1, sharex=True)
    eq = check.name.split(":")[1].strip()
    V = np.asarray(check.V, float)
    pos = np.isfinite(V) & (V > 0)
    a0.set_yscale("log")
    if pos.any():
        a0.plot(*minmax_decimate(check.t, np.where(pos, V, np.nan)), "C0", lw=1, label="V")
        lo, hi = float(V[pos].min()), float(V[pos].max())
        a0.set_ylim(lo / 3, hi * 3)
    a0.set_ylabel("V (log scale)")
    a0.set_title(f"{check.name}: V, its derivative and the right-hand side of {eq}")
    curves = [(check.Vdot, "C0", "-", r"$\dot V$"), (check.rhs, "k", "--", f"rhs of {eq}")]
    mags = [np.abs(y[np.isfinite(y) & (y != 0)]) for y, *_ in curves]
    meds = [float(np.median(m)) for m in mags if m.size]
    linthresh = 10.0 ** (math.floor(math.log10(min(meds))) - 2) if meds else 1.0
    a1.set_yscale("symlog", linthresh=linthresh)
    for y, color, ls, label in curves:
        if np.any(np.isfinite(y)):
            a1.plot(*minmax_decimate(check.t, y), color=color, ls=ls, lw=1, label=label)
    bad = check.violated
    if bad.any():
        a1.plot(check.t[bad], check.Vdot[bad], "r.", ms=3, label=r"violation: $\dot V$ > rhs")
    a1.set_ylabel(f"$\\dot V$ and rhs (symlog, linear within ±{linthresh:.0e})")
    a1.set_xlabel("t (s)")
    for ax in (a0, a1):
        _plain_ticks(ax)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    return fig


def _plain_ticks(ax: Any) -> None:
    """Tick labels of a log or symlog y axis as plain text (``1e+04``), not mathtext.

    Many decades give many labels, and mathtext parses each one at every draw;
    at most about 9 decades are labelled.
    """
    # lazy: matplotlib only when drawing
    from matplotlib.ticker import FuncFormatter, LogLocator, SymmetricalLogLocator

    loc = ax.yaxis.get_major_locator()
    if isinstance(loc, (LogLocator, SymmetricalLogLocator)):
        loc.set_params(numticks=9)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:.0e}" if y else "0"))


def _sweep_panel(ax: Any, sweep: dict[str, Any], curves: tuple[tuple[str, str, str], ...], *,
                 bound: str, ylabel: str, xlabel: str, title: str) -> None:
    """Draw one panel of :func:`sweep_figure`: the measured times and the bounds.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    sweep : dict
        One sweep of the report (``aux`` or ``surface``): the initial
        conditions ``x0``, the measured series, ``bounds`` and ``tol``; or, if
        it is not applicable, the reason under ``_NA`` (written in the panel).
    curves : tuple of (str, str, str)
        Per measured series: its key in ``sweep``, format string and legend label.
    bound : str
        The legend label of the bounds; each variant adds its name.
    ylabel : str
        The y label, with the field ``{tol:g}`` for ``sweep["tol"]``.
    xlabel : str
        The x label.
    title : str
        The panel's title.
    """
    if _NA in sweep:
        ax.text(0.5, 0.5, f"not applicable: {sweep[_NA]}", ha="center", transform=ax.transAxes)
    else:
        for key, fmt, label in curves:
            ax.semilogx(sweep["x0"], sweep[key], fmt, label=label)
        for key, color, ls in (("printed", "r", "--"), ("corrected", "m", "-."),
                               ("tight", "g", ":")):
            ax.axhline(sweep["bounds"][key], ls=ls, color=color, label=f"{bound} {key}")
        ax.set_ylabel(ylabel.format(tol=sweep["tol"]))
        ax.legend(fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_title(title)


def sweep_figure(sw: dict[str, Any]) -> Any:
    """Settling time against the initial condition, with the bounds drawn in; a Figure."""
    # lazy: matplotlib only when drawing
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4), layout="constrained")
    a0, a1 = fig.subplots(1, 2)
    _sweep_panel(a0, sw["aux"], (("drake", "o-", "measured (Drake)"),
                                 ("exact", "x", "exact (quadrature)")),
                 bound="T1 (25)", ylabel="time to $|\\bar h_i| \\leq$ {tol:g} $|d_i|$ (s)",
                 xlabel=r"$|\bar h(0)|$", title=r"Auxiliary system (24), $u = v$")
    _sweep_panel(a1, sw["surface"], (("phi", "o-", r"measured, $\phi$ (29)-(30)"),
                                     ("sig", "s-", "measured, Sig (34)")),
                 bound="T2 − T1 (31)", ylabel="time to $\\|S_1\\| \\leq$ {tol:g} (s)",
                 xlabel=r"$|S_1(0)|$", title=r"$S_1$ on the surface $s = 0$, $\bar h = 0$")
    for ax in (a0, a1):
        ax.grid(True, alpha=0.3)
    return fig


def t3_figure(deltas: np.ndarray, T3: np.ndarray, infimum: float, horizon: float) -> Any:
    """T3 (55) against delta, with its infimum (delta -> 1) and the run's horizon; a Figure."""
    # lazy: matplotlib only when drawing
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.subplots()
    ax.semilogy(deltas, T3, "C0", label="T3 (55)")
    ax.axhline(infimum, color="C0", ls=":",
               label=f"infimum {_f(infimum)} s (δ → 1, not attained)")
    ax.axhline(horizon, color="r", ls="--", label=f"run horizon {horizon:g} s")
    ax.set_xlabel("δ")
    ax.set_ylabel("T3 bound (55) (s, log scale)")
    ax.set_title("T3 as a function of δ, with the estimated θ*, ε*")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


# ---------------------------------------------------------------- verdicts
def _bound_verdict(check: str, b: dict[str, Any], measured: list[tuple[float, str]]
                   ) -> dict[str, Any]:
    if _NA in b:
        return _not_applicable(check, b[_NA])
    bounds = {k: float(b[k]) for k in ("printed", "corrected", "tight")}
    kmin = min(bounds, key=bounds.__getitem__)
    worst = max(m for m, _ in measured)
    ok = worst <= bounds[kmin]
    what = " and ".join(f"{_f(m)} s ({label})" for m, label in measured)
    rel = "at most" if ok else "above"
    return _verdict(check, PASS if ok else FAIL,
                    f"measured {_f(worst)} s {'<=' if ok else '>'} {kmin} bound "
                    f"{_f(bounds[kmin])} s",
                    f"measured {what}, {rel} the smallest bound, {kmin} {_f(bounds[kmin])} s.")


def _t3_verdict(t3: dict[str, Any], measured: dict[str, Any], horizon: float,
                v3max: float | None) -> dict[str, Any]:
    check = "T3 (55)"
    if _NA in t3:
        return _not_applicable(check, t3[_NA])
    entry = measured["T3_V3_in_residual_set"]
    rows = t3["by_delta"]
    beyond = [dl for dl, row in rows.items() if row["bound"] > horizon]
    holds_all = [dl for dl, row in rows.items()
                 if v3max is not None and row["residual_V3"] >= v3max]
    tested = [dl for dl in rows if dl not in beyond and dl not in holds_all]
    bad = [dl for dl in tested if entry[dl] is None or entry[dl] > rows[dl]["bound"]]
    times = [e for e in entry.values() if e is not None]
    never = [dl for dl, e in entry.items() if e is None]
    if not times:
        when = "V3 does not stay in the residual set (54) within the run for any δ"
    elif len(set(times)) == 1:
        when = f"V3 stays in the residual set (54) from t = {_f(times[0])} s"
    else:
        when = (f"V3 stays in the residual set (54) from t = {_f(min(times))} … "
                f"{_f(max(times))} s, depending on δ")
    if times:
        when += (f", and not within the run for δ = {', '.join(never)}" if never
                 else " for every δ")
    untested = []
    if holds_all:
        untested.append(f"for δ = {', '.join(holds_all)} the set contains every state of the "
                        f"run (max V3 {_f(v3max)})")
    if beyond:
        untested.append(f"for δ = {', '.join(beyond)} T3(δ) is beyond the run's "
                        f"{_f(horizon)} s")
    untested_text = ("; untested: " + ", and ".join(untested)) if untested else ""
    inf = t3["infimum_over_delta"]
    inf_text = f". T3 > {_f(inf)} s for every δ (the infimum, as δ → 1, is not attained)"
    detail = f"{when}{untested_text}{inf_text}"
    if bad:
        return _verdict(check, FAIL, f"V3 not in (54) by T3(delta) for delta = {', '.join(bad)}",
                        f"{detail}; later than T3(δ) for δ = {', '.join(bad)}.")
    if not tested:
        parts = ([f"(54) contains every state (max V3 {_f(v3max)}) for delta = "
                  f"{', '.join(holds_all)}"] if holds_all else []) + \
            ([f"T3(delta) beyond the run's {_f(horizon)} s for delta = {', '.join(beyond)}"]
             if beyond else [])
        return _verdict(check, VACUOUS, "no delta tested: " + "; ".join(parts)
                        + f"; inf T3 {_f(inf)} s",
                        f"{when}{untested_text}: no δ tests the bound{inf_text}.")
    return _verdict(check, PASS, f"V3 in (54) by T3(delta) for delta = {', '.join(tested)} "
                    f"(tested); inf T3 {_f(inf)} s", f"{detail}; within T3(δ) for every "
                    "tested δ.")


def _decrease_verdict(check: str, s: dict[str, Any]) -> dict[str, Any]:
    if _NA in s:
        return _not_applicable(check, s[_NA])
    n, k = s["samples_tested"], s["violations"]
    unexplained = s["attribution"].get("unexplained", 0.0) if k else 0.0
    fd = s["fd_relative_error"]
    fd_ok = fd is None or not math.isfinite(fd) or fd < FD_LIMIT
    fd_text = (f"FD error {_f(fd)}" if fd is not None and math.isfinite(fd)
               else "FD error not measurable (V does not change)")
    what = f"{k} of {n} samples violate ({_pct(s['violation_fraction'])} %)"
    causes = "; ".join(f"{c}: {100 * x:.1f} %" for c, x in s["attribution"].items()
                       if c != "unexplained" and x > 0)
    if k:
        what += (f", each where an assumption fails ({causes})" if unexplained == 0
                 else f", unexplained: {100 * unexplained:.1f} % of them")
    if unexplained > 0 or not fd_ok:
        status = FAIL
        key = f"{k} of {n} violate, some unexplained; {fd_text}"
    elif k:
        status = HOLDS_WHERE_ASSUMED
        key = f"{k} of {n} violate ({_pct(s['violation_fraction'])} %), all where assumed: " \
              f"{causes}; {fd_text}"
    else:
        status, key = PASS, f"0 of {n} violate; {fd_text}"
    return _verdict(check, status, key, f"{what}; {fd_text}.")


def _sampled_verdict(check: str, s: dict[str, Any], lp: dict[str, Any]) -> dict[str, Any]:
    if _NA in s:
        return _not_applicable(check, s[_NA])
    k, n = s["violations"], s["samples"]
    return _verdict(check, PASS if k == 0 else FAIL,
                    f"{k} of {n} violate; LP scale {_f(lp['scale'])}",
                    f"{k} of {n} samples violate ({_pct(s['violation_fraction'])} %); the "
                    f"LP's largest constants along the paper's direction are "
                    f"{_f(lp['scale'])} × the paper's (α, β).")


def _saturation_verdict(sat: dict[str, Any]) -> dict[str, Any]:
    check = "|u − v| ≤ U (2)"
    k, n = sat["samples_exceeding_U"], sat["samples"]
    worst = max(sat["max_abs_u_minus_v"])
    return _verdict(check, PASS if k == 0 else FAIL,
                    f"||u - v|| > U on {k} of {n} samples",
                    f"‖u − v‖ > U on {k} of {n} samples ({_pct(sat['fraction_exceeding_U'])} %); "
                    f"max |u − v| = {_f(worst)} N m against U = {_f(sat['U'])} N m.")


def _spread(lo: float, hi: float) -> float:
    if hi == lo:
        return 1.0
    return hi / lo if lo > 0 else math.inf


def _fit_verdict(fit: dict[str, Any]) -> dict[str, Any]:
    check = "RBF fit: θ*, ε* (14)"
    if _NA in fit:
        return _not_applicable(check, fit[_NA])
    (t0, t1), (e0, e1) = fit["theta_star_range"], fit["eps_star_range"]
    ok = _spread(t0, t1) <= FIT_SPREAD and _spread(e0, e1) <= FIT_SPREAD
    dense = fit.get("dense_check")
    dense_ok = dense is None or dense["theta_relative_difference"] <= DENSE_AGREEMENT
    dense_text = ("" if dense is None else
                  f"; the dense ridge solve gives θ* {_f(dense['theta_star'])}, "
                  f"{_f(dense['theta_relative_difference'])} relative from the kernel fit's"
                  + ("" if dense_ok else f", more than {DENSE_AGREEMENT:g}: a bug"))
    key = f"theta* {_f(t0)} .. {_f(t1)}, eps* {_f(e0)} .. {_f(e1)}" + (
        "" if dense is None else f"; dense check {_f(dense['theta_relative_difference'])}")
    return _verdict(check, PASS if ok and dense_ok else FAIL, key,
                    f"θ* ranges over {_f(t0)} … {_f(t1)} and ε* over {_f(e0)} … {_f(e1)} "
                    "across the fitting sets" + ("" if ok else
                                                 ": the run does not identify them, and F of "
                                                 "(51), so T3's residual set (54), rests on θ*")
                    + dense_text + ".")


def _sweep_verdicts(sw: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    a, s = sw["aux"], sw["surface"]
    check = "fixed time: auxiliary (24)"
    if _NA in a:
        out.append(_not_applicable(check, a[_NA]))
    else:
        sup, tight = max(a["drake"]), a["bounds"]["tight"]
        ok = sup <= tight
        out.append(_verdict(check, PASS if ok else FAIL,
                            f"largest {_f(sup)} s {'<=' if ok else '>'} tight T1 {_f(tight)} s",
                            f"the settling time over the sweep is at most {_f(sup)} s "
                            f"(quadrature: {_f(max(a['exact']))} s), "
                            f"{'below' if ok else 'above'} the tight T1 {_f(tight)} s."))
    check = "fixed time: surface (29)"
    if _NA in s:
        out.append(_not_applicable(check, s[_NA]))
    else:
        sup_phi, sup_sig = max(s["phi"]), max(s["sig"])
        tight = s["bounds"]["tight"]
        ok = max(sup_phi, sup_sig) <= tight
        out.append(_verdict(check, PASS if ok else FAIL,
                            f"largest {_f(sup_phi)} s (phi), {_f(sup_sig)} s (Sig) "
                            f"{'<=' if ok else '>'} {_f(tight)} s",
                            f"the settling time over the sweep is at most {_f(sup_phi)} s with "
                            f"φ and {_f(sup_sig)} s with Sig, {'below' if ok else 'above'} the "
                            f"tight surface part of T2, {_f(tight)} s."))
    return out


def _count_line(vs: list[dict[str, Any]]) -> str:
    """``13 checks: 5 pass, 2 holds where assumed, ...``: each status of :data:`STATUSES`."""
    return f"{len(vs)} checks: " + ", ".join(
        f"{sum(v['status'] == st for v in vs)} {st}" for st in STATUSES)


def failed_checks(report: dict[str, Any]) -> list[str]:
    """The checks whose verdict is ``fail`` (what ``verify --strict`` exits 5 on)."""
    return [v["check"] for v in report["verdicts"] if v["status"] == FAIL]


def summary_lines(report: dict[str, Any]) -> list[str]:
    """A count of the verdicts, then one numbered line per check: its verdict and key number.

    Lines are numbered 1 … k in order; the report's section of each check
    follows its number as ``§s``.
    """
    vs = report["verdicts"]
    width = max(len(v["check"]) for v in vs)
    sw = max(len(v["status"]) for v in vs)
    k = len(str(len(vs)))
    lines = [f"verify: {_count_line(vs)}"]
    lines += [f"  {i:>{k}}. §{v['section']} {v['check']:<{width}}  {v['status']:<{sw}}  "
              f"{v['key']}" for i, v in enumerate(vs, 1)]
    return lines


# ---------------------------------------------------------------- verify
def _plant_text(dyn: Any) -> str:
    """What the derivatives along the run were computed with, for the report."""
    damping = ", ".join(f"{x:g}" for x in dyn.damping)
    return f"M, C, G of the MultibodyPlant of {dyn.source}; joint damping (N m s/rad): {damping}"


def _rate_bounds(printed: Rates, corrected: Rates) -> dict[str, float]:
    """Printed, corrected (Lemma 1) and tight settling-time bounds of one inequality."""
    return {"printed": printed.lemma1, "corrected": corrected.lemma1, "tight": corrected.tight}


def _lp(p: PointwiseCheck, rates: Rates) -> dict[str, Any]:
    """:func:`~.sampled.fit_rates` along the paper's ``rates``, with the paper's constants."""
    return {**fit_rates(p.V, p.Vdot, rates.a, rates.b, ref=(rates.alpha, rates.beta)),
            "paper_alpha": rates.alpha, "paper_beta": rates.beta,
            "paper_tight_bound": rates.tight}


def verify(res: RunResult, out_dir: Path | None = None, *, n_samples: int = 100_000,
           sweep_points: int = 2, fit_stride: int = 10, seed: int = 0,
           progress: bool = False, plant: Any = None, plant_context: Any = None
           ) -> dict[str, Any]:
    """Run every check on ``res``; write the report into ``out_dir`` if given.

    Parameters
    ----------
    res : RunResult
        The run to check.  Any run: a check that needs a signal the run lacks,
        or a part of the paper controller it does not have, is reported as not
        applicable with the reason.
    out_dir : Path, optional
        Where to write ``verification.json``, ``verification.md`` and the figures.
    n_samples : int
        Sampled states per check of section 3.
    sweep_points : int
        Initial conditions per decade in the fixed-time sweeps.
    fit_stride : int
        Every ``fit_stride``-th sample enters the RBF fit.
    seed : int
        Seed of the sampled states.
    progress : bool
        Print one line per step, with its duration, to stderr.
    plant : MultibodyPlant or drake_fxt.plant.model.Arm, optional
        The run's plant, for the checks that rebuild the closed loop (1) (V3,
        the RBF fit, T3).  Default: the MultibodyPlant of the run's
        ``scenario.model`` with its ``scenario.plant_mismatch``, built once
        here; a run whose plant was built in Python
        (``scenario.model.file: python://...``) needs it passed, else those
        checks are not applicable.  A bare MultibodyPlant must have the run's
        n joints as its q, v and actuation, in order
        (:func:`~.plant.from_plant`).
    plant_context : Context, optional
        A context of ``plant`` whose parameters are the simulated arm's (for
        example the plant's context in the run's diagram); it is cloned.
        Default: ``plant``'s default context.

    Returns
    -------
    dict
        The report (as ``verification.json``); ``report["verdicts"]`` holds one
        verdict per check and :func:`summary_lines` prints them.
    """
    cfg = res.config
    law = law_config(cfg)
    P = law_of(cfg)
    present = set(res.signals)
    rng = np.random.default_rng(seed)
    prog = _Progress(progress, total=8 if out_dir is not None else 7)
    na_loop = why_not(cfg, present, LOOP_SIGNALS, ablations=THEOREM3, paper_run=True)
    dyn = None
    if na_loop is None:  # the loop's checks need the plant: built once, here
        dyn, na_loop = model_dynamics(cfg, P.n, plant, plant_context)
    if dyn is not None:
        try:
            saturation_bound(cfg, dyn)
        except ValueError as e:
            dyn, na_loop = None, str(e)
    # the RBF fit needs the loop; T3 and V3 need the fit's theta*, eps*
    na_fit = na_t3 = na_loop
    na_t1 = why_not(cfg, ablations=THEOREM1)
    na_t2 = why_not(cfg, ablations=THEOREM1 + THEOREM2)
    na_s2 = why_not(cfg, ablations=THEOREM2)

    d = est = None
    with prog.step("closed-loop derivatives along the run", skip=na_loop):
        if dyn is not None:
            d = derivatives(res, dyn)
    with prog.step("RBF fit of f(Z): theta*, eps* (14)-(15)", skip=na_fit):
        if d is not None and na_fit is None:
            est = estimate_constants(res, d, stride=fit_stride)

    # 1. bounds
    with prog.step("settling-time bounds T1 (25), T2 (31), T3 (55)"):
        bounds: dict[str, Any] = {"T1": t1_bounds(P) if na_t1 is None else {_NA: na_t1},
                                  "T2": t2_bounds(P) if na_t2 is None else {_NA: na_t2}}
        residuals: dict[float, float] = {}
        deltas = np.linspace(0.02, 0.98, 49)
        T3 = np.zeros(0)
        if est is not None:
            tau_star = float(abs(cfg.scenario.disturbance_amplitude) * math.sqrt(P.n))
            k3 = theorem3_constants(P, est["theta_star"], tau_star, est["eps_star"],
                                    n_networks=P.n)
            T3 = np.array([theorem3_bound(k3, dl) for dl in deltas])
            residuals = {dl: theorem3_residual(k3, dl) for dl in DELTAS}
            bounds["T3"] = {"C": k3.C, "D": k3.D, "F": k3.F, "alpha": k3.alpha,
                            "by_delta": {str(dl): {"bound": theorem3_bound(k3, dl),
                                                   "residual_V3": residuals[dl]}
                                         for dl in DELTAS},
                            "infimum_over_delta": theorem3_infimum(k3),
                            "infimum_note": "the limit as delta -> 1; not attained: the "
                                            "residual set (54) grows without bound",
                            "tau_star": tau_star, "theta_star": est["theta_star"],
                            "eps_star": est["eps_star"]}
        else:
            bounds["T3"] = {_NA: na_t3}

    # 2. decrease along the trajectory
    with prog.step("Lyapunov decrease along the run (28), (37), (52)"):
        na_v1 = why_not(cfg, present, V1_SIGNALS)
        na_v2 = why_not(cfg, present, V2_SIGNALS, ablations=THEOREM2, paper_run=True)
        c1 = check_v1(res) if na_v1 is None else None
        c2 = check_v2(res) if na_v2 is None else None
        c3 = (check_v3(res, d, est["theta_star"], bounds["T3"]["tau_star"], est["eps_star"])
              if d is not None and est is not None else None)
        trajectory = [c.summary() if c is not None else {"inequality": name, _NA: reason}
                      for c, name, reason in ((c1, "V1: (28)", na_v1), (c2, "V2: (37)", na_v2),
                                              (c3, "V3: (52)", na_t3))]
        measured = measured_times(res, c3, residuals)

    # 3. sampled states and the LP
    with prog.step(f"decrease on {n_samples} sampled states (28), (37)"):
        p1 = p2_phi = p2_sig = None
        if na_t1 is None:
            p1 = aux_pointwise(P, sample_hbar(rng, n_samples, P.n, box=10.0))
        if na_s2 is None:
            ts, S1s = surface_samples(P, rng, n_samples, t_max=cfg.scenario.t_final)
            p2_phi = surface_pointwise(P, ts, S1s)
            p2_sig = surface_pointwise(P, ts, S1s, proof_form=True)
    with prog.step("LP for the best constants (cvxpy)"):
        lp = {"V1": _lp(p1, aux_rates(P)) if p1 is not None else {_NA: na_t1}}
        for key, p in (("V2_phi", p2_phi), ("V2_sig", p2_sig)):
            lp[key] = _lp(p, surface_rates(P)) if p is not None else {_NA: na_s2}

    # 5. fixed time, shown
    with prog.step("fixed-time sweeps over 8 decades"):
        sw = {"aux": {**aux_sweep(P, points_per_decade=sweep_points),
                      "bounds": _rate_bounds(aux_rates(P, printed=True), aux_rates(P))}
              if na_t1 is None else {_NA: na_t1},
              "surface": {**surface_sweep(P, points_per_decade=sweep_points),
                          "bounds": _rate_bounds(surface_rates(P, printed=True),
                                                 surface_rates(P))}
              if na_s2 is None else {_NA: na_s2}}

    def pointwise(p: Any, reason: str | None) -> dict[str, Any]:
        return p.summary() if p is not None else {_NA: reason}

    report: dict[str, Any] = {
        "run": {"status": res.status, "t_end": res.t_end, "samples": int(len(res.t)),
                "controller": cfg.controller.kind, "law": law.controller.kind,
                "signals": sorted(present),
                "joints": P.n, "plant": _plant_text(dyn) if dyn is not None else None},
        "bounds": bounds, "measured": measured,
        "decrease_trajectory": trajectory,
        "decrease_sampled": {"V1": pointwise(p1, na_t1), "V2_phi": pointwise(p2_phi, na_s2),
                             "V2_sig": pointwise(p2_sig, na_s2),
                             "sample_set": {"n": n_samples, "hbar_box": 10.0,
                                            "S1_magnitudes": [1e-6, 5.0],
                                            "t": [0.0, cfg.scenario.t_final]}},
        "lp": lp,
        "assumptions": {"saturation": saturation_defect(res, P),
                        "rbf_fit": est if est is not None else {_NA: na_fit}},
        "sweep": sw,
    }
    report["verdicts"] = verdicts(report)
    if out_dir is not None:
        with prog.step("figures and report"):
            out = Path(out_dir)
            makers = {f"fig_decrease_{c.name.split(':')[0]}.png": lambda c=c: decrease_figure(c)
                      for c in (c1, c2, c3) if c is not None}
            if _NA not in sw["aux"] or _NA not in sw["surface"]:
                makers["fig_fixed_time_sweep.png"] = lambda: sweep_figure(sw)
            if len(T3):
                makers["fig_T3_delta.png"] = lambda: t3_figure(
                    deltas, T3, bounds["T3"]["infimum_over_delta"], cfg.scenario.t_final)
            # in the run's output.figure_formats, at its dpi, as the run's own figures
            report["figures"] = [file for name, make in makers.items()
                                 for file in write_in_formats(make, name, out, cfg.output)]
            report["durations_s"] = prog.durations
            write_json(out / "verification.json", report)
            write_text(out / "verification.md", render_markdown(report))
    report["durations_s"] = prog.durations
    return report


def verdicts(r: dict[str, Any]) -> list[dict[str, Any]]:
    """One verdict per check of :data:`RULES`, from the report's results."""
    b, m, sw = r["bounds"], r["measured"], r["sweep"]
    t1_measured = []
    if _NA not in sw["aux"]:
        t1_measured.append((max(sw["aux"]["drake"]), "sweep sup"))
    t1_run = m.get("T1_hbar_below_1e-6_after_last_saturation")
    if t1_run is not None:
        t1_measured.append((t1_run, "run, after the last saturation"))
    t2_measured = ([(max(sw["aux"]["drake"]) + max(sw["surface"]["phi"]),
                     "T1 + surface sweep sup")]
                   if _NA not in sw["aux"] and _NA not in sw["surface"] else [])
    v3 = r["decrease_trajectory"][2]
    out = [_bound_verdict("T1 (25)", b["T1"], t1_measured),
           _bound_verdict("T2 (31)", b["T2"], t2_measured),
           _t3_verdict(b["T3"], m, r["run"]["t_end"], v3.get("max_V"))]
    out += [_decrease_verdict(check, s) for check, s in
            zip(("V1 (28) along the run", "V2 (37) along the run", "V3 (52) along the run"),
                r["decrease_trajectory"], strict=True)]
    ds, lp = r["decrease_sampled"], r["lp"]
    out += [_sampled_verdict("V1 (28) on samples, u = v", ds["V1"], lp["V1"]),
            _sampled_verdict("V2 (37) on samples, φ (29)-(30)", ds["V2_phi"], lp["V2_phi"]),
            _sampled_verdict("V2 (37) on samples, Sig (34)", ds["V2_sig"], lp["V2_sig"])]
    out += [_saturation_verdict(r["assumptions"]["saturation"]),
            _fit_verdict(r["assumptions"]["rbf_fit"])]
    out += _sweep_verdicts(sw)
    return out


# ---------------------------------------------------------------- markdown
def _verdict_lines(r: dict[str, Any], section: int) -> list[str]:
    lines = []
    for v in r["verdicts"]:
        if v["section"] == section:
            body = "" if v["status"] == NA else f" {v['detail']}"
            head = f"{v['status']}: {v['key']}" if v["status"] == NA else v["status"]
            lines += [f"**Verdict {v['check']}: {head}.**{body}", "", f"Rule: {v['rule']}.", ""]
    return lines


def _na_row(label: str, reason: str, cols: int) -> str:
    return f"| {label} | not applicable: {reason} |" + " |" * (cols - 2)


def _section_bounds(r: dict[str, Any]) -> list[str]:
    b, m, sw = r["bounds"], r["measured"], r["sweep"]
    lines = ["## 1. Settling-time bounds (s)", "",
             "| bound | printed | corrected | tight | measured |", "|---|---|---|---|---|"]
    if _NA in b["T1"]:
        lines.append(_na_row("T1 (25)", b["T1"][_NA], 5))
    else:
        t1_run = m.get("T1_hbar_below_1e-6_after_last_saturation")
        run_text = ("hbar absent from the run" if "T1_hbar_below_1e-6_after_last_saturation"
                    not in m else f"{_f(t1_run)} on the run, after the last saturation "
                    f"(t = {_f(m['last_saturated_time'])} s)")
        lines.append(f"| T1 (25) | {_f(b['T1']['printed'])} | {_f(b['T1']['corrected'])} | "
                     f"{_f(b['T1']['tight'])} | {_f(max(sw['aux']['drake']))} (sweep sup); "
                     f"{run_text} |")
    if _NA in b["T2"]:
        lines.append(_na_row("T2 (31)", b["T2"][_NA], 5))
    else:
        t2m = max(sw["aux"]["drake"]) + max(sw["surface"]["phi"])
        lines.append(f"| T2 (31) | {_f(b['T2']['printed'])} | {_f(b['T2']['corrected'])} | "
                     f"{_f(b['T2']['tight'])} | {_f(t2m)} (T1 + surface sweep sup) |")
        lines += ["", "h lower bound used for T2: h_i ≥ 2/(σ_i(0)(k1i + k2i)) = "
                  f"{', '.join(_f(x) for x in b['T2']['h_lower_bound'])} "
                  "(see docs/verification.md)."]
    t3 = b["T3"]
    lines += [""]
    if _NA in t3:
        # a table row, like every not-applicable row: the verdict's numbers are in a table
        lines += ["| bound | T3 (55) |", "|---|---|", f"| T3 (55) | not applicable: {t3[_NA]} |",
                  ""]
    else:
        v3max = r["decrease_trajectory"][2].get("max_V")
        entry = m["T3_V3_in_residual_set"]
        horizon = r["run"]["t_end"]
        lines += ["T3 (55) with the constants of (51), (53) from item 4 (τd* = a √n bounds "
                  "‖τd‖):", "", "| quantity | value |", "|---|---|",
                  f"| run horizon (s) | {_f(horizon)} |", f"| max V3 along the run | {_f(v3max)} |",
                  f"| θ* | {_f(t3['theta_star'])} |", f"| τd* | {_f(t3['tau_star'])} |",
                  f"| ε* | {_f(t3['eps_star'])} |", f"| C (53) | {_f(t3['C'])} |",
                  f"| D (53) | {_f(t3['D'])} |", f"| F (51) | {_f(t3['F'])} |", "",
                  "| δ | T3 bound (55) (s) | residual set (54): V3 ≤ | V3 stays in (54) from "
                  "(s) | T3(δ) within the run |", "|---|---|---|---|---|"]
        for dl, v in t3["by_delta"].items():
            lines.append(f"| {dl} | {_f(v['bound'])} | {_f(v['residual_V3'])} | "
                         f"{_f(entry[dl])} | {'yes' if v['bound'] <= horizon else 'no'} |")
        inf = t3["infimum_over_delta"]
        lines += [f"| δ → 1 (infimum; not attained: the residual set (54) grows without bound) "
                  f"| {_f(inf)} | ∞ | — | {'yes' if inf <= horizon else 'no'} |", "",
                  "T3(δ) is proportional to 1/δ, so it falls as δ grows, toward the infimum "
                  "at δ → 1; but the residual set (54) ∝ 1/(1 − δ)^(1/a) grows without bound "
                  "there, so the infimum is a limit, not a bound attained by any δ.", ""]
    return lines + _verdict_lines(r, 1)


def _section_trajectory(r: dict[str, Any]) -> list[str]:
    lines = ["## 2. Lyapunov decrease along the trajectory", "",
             "Every logged sample is tested.", "",
             "| inequality | samples | violated | worst margin (at t) | relative | FD error | "
             "attribution |", "|---|---|---|---|---|---|---|"]
    for c in r["decrease_trajectory"]:
        if _NA in c:
            lines.append(_na_row(c["inequality"], c[_NA], 7))
            continue
        att = "; ".join(f"{k}: {100 * v:.1f} %" for k, v in c["attribution"].items()) or "—"
        att = att.replace("|", "\\|")  # a cause such as |u - v| > U, inside a table cell
        lines.append(f"| {c['inequality']} | {c['samples_tested']} | "
                     f"{_count(c['violations'], c['violation_fraction'])} | "
                     f"{_f(c['worst_margin'])} ({_f(c['worst_margin_time'])}) | "
                     f"{_f(c['worst_relative_margin'])} | {_f(c['fd_relative_error'])} | "
                     f"{att} |")
    lines += ["", "FD error: median of |ΔV − trapezoid(V̇)| / |ΔV| over the logged intervals "
              "whose |ΔV| is at least 0.1 % of the largest: the derivative computed from the "
              "math functions against the logged V.", ""]
    return lines + _verdict_lines(r, 2)


def _section_sampled(r: dict[str, Any]) -> list[str]:
    lines = ["## 3. Decrease on sampled states", "",
             "| inequality | samples | violated | worst relative margin | worst V |",
             "|---|---|---|---|---|"]
    names = {"V1": "V1: (28), u = v", "V2_phi": "V2: (37), s = 0 with (29)-(30) phi",
             "V2_sig": "V2: (37), s = 0 with (34) Sig"}
    for key, name in names.items():
        c = r["decrease_sampled"][key]
        if _NA in c:
            lines.append(_na_row(name, c[_NA], 5))
            continue
        lines.append(f"| {c['inequality']} | {c['samples']} | "
                     f"{_count(c['violations'], c['violation_fraction'])} | "
                     f"{_f(c['worst_relative_margin'])} | {_f(c['worst_V'])} |")
    lp = r["lp"]
    lines += ["", "Largest constants with V̇ ≤ −αV^a − βV^b on every sample (cvxpy LP), along "
              "the direction of the paper's (α, β); scale > 1 means the samples allow more:", "",
              "| system | scale | α | β | β max at that α | α max at that β | tight bound (s) "
              "| paper α, β | paper tight (s) |", "|---|---|---|---|---|---|---|---|---|"]
    rows = [("V1 (28)", "V1"), ("V2 (37), φ", "V2_phi"), ("V2 (37), Sig", "V2_sig")]
    for label, key in rows:
        x = lp[key]
        if _NA in x:
            lines.append(_na_row(label, x[_NA], 9))
            continue
        pa, pb, pt = x["paper_alpha"], x["paper_beta"], x["paper_tight_bound"]
        lines.append(f"| {label} | {_f(x['scale'])} | {_f(x['alpha'])} | {_f(x['beta'])} | "
                     f"{_f(x['beta_max_at_alpha'])} | {_f(x['alpha_max_at_beta'])} | "
                     f"{_f(x['tight_bound'])} | {_f(pa)}, {_f(pb)} | {_f(pt)} |")
    return lines + [""] + _verdict_lines(r, 3)


def _section_assumptions(r: dict[str, Any]) -> list[str]:
    sat = r["assumptions"]["saturation"]
    lines = ["## 4. Assumptions", "", "| saturation defect | value |", "|---|---|"]
    lines += [f"| max \\|u − v\\|, joint {i + 1} (N m) | {_f(x)} |"
              for i, x in enumerate(sat["max_abs_u_minus_v"])]
    lines += [f"| U (N m) | {_f(sat['U'])} |",
              f"| samples with ‖u − v‖ > U | {sat['samples_exceeding_U']} of {sat['samples']} "
              f"({_pct(sat['fraction_exceeding_U'])} %) |", ""]
    fit = r["assumptions"]["rbf_fit"]
    if _NA in fit:
        lines += ["| fit | RBF fit of f(Z) (14)-(15) |", "|---|---|",
                  f"| RBF fit of f(Z) | not applicable: {fit[_NA]} |", ""]
    else:
        lines += [f"Kernel ridge regression on the Gram matrix of the {fit['features']}-feature "
                  "network (docs/verification.md, section 4); N is the fitting set's samples "
                  "(every stride-th), ε* is measured on every sample.", "",
                  "| fitting set | stride | ridge | samples N | θ* | ε* | RMS residual |",
                  "|---|---|---|---|---|---|---|"]
        for f in fit["fits"]:
            lines.append(f"| {f['set']} | {f['stride']} | {f['ridge']:g} | {f['samples']} | "
                         f"{_f(f['theta_star'])} | {_f(f['eps_star'])} | {_f(f['eps_rms'])} |")
        dense = fit.get("dense_check")
        if dense is not None:
            lines += ["", "| dense cross-check (first row's set and ridge) | value |",
                      "|---|---|", f"| θ* | {_f(dense['theta_star'])} |",
                      f"| θ* relative difference | {_f(dense['theta_relative_difference'])} |",
                      f"| ε* | {_f(dense['eps_star'])} |",
                      f"| ε* relative difference | {_f(dense['eps_relative_difference'])} |"]
        lines.append("")
    return lines + _verdict_lines(r, 4)


def _section_sweeps(r: dict[str, Any]) -> list[str]:
    sw = r["sweep"]
    lines = ["## 5. Fixed time, shown", ""]
    a = sw["aux"]
    if _NA in a:
        lines += [f"Auxiliary system: not applicable: {a[_NA]}.", ""]
    else:
        lines += ["| \\|x0\\| (aux) | measured (s) | exact (s) |", "|---|---|---|"]
        lines += [f"| {x:.0e} | {_f(m)} | {_f(e)} |"
                  for x, m, e in zip(a["x0"], a["drake"], a["exact"], strict=True)]
        lines += [f"| largest | {_f(max(a['drake']))} | {_f(max(a['exact']))} |",
                  f"| bound: tight T1 (25) | {_f(a['bounds']['tight'])} | "
                  f"{_f(a['bounds']['tight'])} |",
                  ""]
    s = sw["surface"]
    if _NA in s:
        lines += [f"Surface: not applicable: {s[_NA]}.", ""]
    else:
        tight = s["bounds"]["tight"]
        lines += ["| \\|S1(0)\\| | measured, φ (s) | measured, Sig (s) |", "|---|---|---|"]
        lines += [f"| {x:.0e} | {_f(p)} | {_f(g)} |"
                  for x, p, g in zip(s["x0"], s["phi"], s["sig"], strict=True)]
        lines += [f"| largest | {_f(max(s['phi']))} | {_f(max(s['sig']))} |",
                  f"| bound: tight T2 − T1 (31) | {_f(tight)} | {_f(tight)} |", "",
                  "With φ the last part, inside |S1| ≤ μ, is only exponential, so the time "
                  "grows like log(1/tol) as tol → 0.", ""]
    return lines + _verdict_lines(r, 5)


def render_markdown(r: dict[str, Any]) -> str:
    """A readable report: one section per check group, its tables, and a verdict per check."""
    run = r["run"]
    lines = ["# Verification of the paper's Lyapunov inequalities and settling-time bounds", "",
             f"Run: status `{run['status']}`, controller `{run['controller']}`, "
             f"{run['samples']} samples to t = {run['t_end']:g} s. Every number below is "
             "computed by `drake_fxt.verification`.", ""]
    if run.get("plant"):
        lines += [f"The closed loop along the run (V3, the RBF fit, T3) is rebuilt with the "
                  f"{run['plant']}.", ""]
    if run["controller"] != run.get("law", run["controller"]):
        lines += [f"The bounds, the sampled states and the sweeps are those of the paper's "
                  f"law with this config's block `controller.{run['law']}`; the checks on the "
                  f"run need the paper controller's signals and are not applicable.", ""]
    lines += [f"{_count_line(r['verdicts'])}. Each section ends with a verdict per check and the "
              "rule it follows.", ""]
    for part in (_section_bounds, _section_trajectory, _section_sampled, _section_assumptions,
                 _section_sweeps):
        lines += part(r)
    lines += ["Figures: " + ", ".join(f"`{f}`" for f in r.get("figures", [])), ""]
    return "\n".join(lines)
