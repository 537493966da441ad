"""Lyapunov functions V1 (26), V2 (32), V3 (44) along a logged run, and their decrease checks.

Every derivative is computed from the package's math functions: the closed-loop
right-hand side :func:`drake_fxt.reference.closed_loop_rhs` (which composes
(1), (2), (24), (41)-(43)), (23) for S1, and a central difference of the surface
(29) along that right-hand side for s.  Each derivative is then cross-checked
against finite differences of the logged V.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..math.control import controller_signals
from ..math.envelope import performance_function, psi_terms, s2_error, transform_gain
from ..math.surface import phi, sig
from ..math.trajectory import sinusoidal_reference
from ..reference import closed_loop_rhs
from ..run import RunResult
from .bounds import Rates, aux_rates, theorem3_constants
from .lyapunov import v1_decrease, v2_decrease

#: Violations smaller than this (relative to |V_dot| + |rhs|) are rounding.
REL_TOL = 1e-9


@dataclass
class DecreaseCheck:
    """A sample-by-sample check of ``V_dot <= rhs``.

    ``active`` marks the samples where the inequality is tested (V above a
    floor); ``causes`` maps a cause name to a boolean mask over samples.  A
    violation is attributed to the first cause, in order, that holds there.
    """

    name: str
    t: np.ndarray
    V: np.ndarray
    Vdot: np.ndarray
    rhs: np.ndarray
    active: np.ndarray
    causes: dict[str, np.ndarray] = field(default_factory=dict)
    fd_rel_error: float = float("nan")

    @property
    def violated(self) -> np.ndarray:
        """Mask of active samples where ``V_dot > rhs`` beyond rounding."""
        tol = REL_TOL * (np.abs(self.Vdot) + np.abs(self.rhs)) + 1e-300
        return self.active & (self.Vdot - self.rhs > tol)

    def attribution(self) -> dict[str, float]:
        """Fraction of the violations explained by each cause (first match wins)."""
        bad = self.violated
        left = bad.copy()
        out: dict[str, float] = {}
        total = max(int(bad.sum()), 1)
        for cause, mask in self.causes.items():
            hit = left & mask
            out[cause] = float(hit.sum()) / total
            left &= ~mask
        out["unexplained"] = float(left.sum()) / total
        return out

    def summary(self) -> dict[str, Any]:
        """Violation fraction, worst margin (max of V_dot - rhs) and attribution."""
        bad = self.violated
        n_active = int(self.active.sum())
        margin = np.where(self.active, self.Vdot - self.rhs, -np.inf)
        k = int(np.argmax(margin)) if n_active else 0
        return {
            "inequality": self.name,
            "samples_tested": n_active,
            "violation_fraction": float(bad.sum()) / n_active if n_active else 0.0,
            "worst_margin": float(margin[k]) if n_active else None,
            "worst_margin_time": float(self.t[k]) if n_active else None,
            "worst_relative_margin": float(margin[k] / max(abs(self.rhs[k]), 1e-300))
            if n_active else None,
            "fd_relative_error": self.fd_rel_error,
            "max_V": float(np.max(self.V)) if len(self.V) else None,
            "attribution": self.attribution() if bad.any() else {},
            "first_violation_time": float(self.t[np.argmax(bad)]) if bad.any() else None,
        }


def fd_relative_error(t: np.ndarray, V: np.ndarray, Vdot: np.ndarray,
                      min_change: float = 1e-3) -> float:
    """Median over logged intervals of ``|dV - trapz(V_dot)| / |dV|``.

    Near 0 for a V_dot that is the derivative of V, near 1 or above for one that
    is not (for example with a sign error).  Only intervals whose change
    ``|dV|`` is at least ``min_change`` of the largest change are used: where V
    barely moves (the sign terms chattering faster than the log period, or the
    last instants of a finite-time approach to 0) V_dot sampled at the log
    period aliases and says nothing about the derivative.  NaN if no interval
    qualifies.
    """
    dV = np.diff(V)
    trap = 0.5 * (Vdot[1:] + Vdot[:-1]) * np.diff(t)
    scale = np.abs(dV)
    if not scale.size or scale.max() == 0:
        return float("nan")
    keep = scale >= min_change * scale.max()
    return float(np.median(np.abs(dV - trap)[keep] / scale[keep]))


def states(res: RunResult) -> np.ndarray:
    """Closed-loop states ``[q, qdot, hbar, theta_hat, tau_hat]`` at every sample."""
    sg = res.signals
    return np.column_stack([sg["q"], sg["qdot"], sg["hbar"], sg["theta_hat"], sg["tau_hat"]])


@dataclass
class Derivatives:
    """State derivatives and s_dot at every logged sample."""

    x: np.ndarray
    xdot: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray


def derivatives(res: RunResult, eps: float = 1e-7) -> Derivatives:
    """``x_dot`` from the closed-loop RHS and ``s_dot`` by central differences along it."""
    cfg = res.config
    P = cfg.controller.params()
    n = P.n
    f = closed_loop_rhs(cfg)
    qd = cfg.scenario.q_desired
    ref_args = (qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)
    X = states(res)
    Xdot = np.empty_like(X)
    s = np.empty((len(X), n))
    s_dot = np.empty((len(X), n))

    def surface(t: float, x: np.ndarray) -> np.ndarray:
        ref = sinusoidal_reference(t, *ref_args)
        return controller_signals(t, x[:n], x[n:2 * n], *ref, x[2 * n:3 * n], x[3 * n],
                                  x[3 * n + 1], P).s

    with np.errstate(all="ignore"):
        for k, (t, x) in enumerate(zip(res.t, X, strict=True)):
            xd = f(t, x)
            Xdot[k] = xd
            s[k] = surface(t, x)
            s_dot[k] = (surface(t + eps, x + eps * xd) - surface(t - eps, x - eps * xd)) / (2 * eps)
    return Derivatives(x=X, xdot=Xdot, s=s, s_dot=s_dot)


def check_v1(res: RunResult, d: Derivatives, rates: Rates | None = None,
             v_floor: float = 1e-14) -> DecreaseCheck:
    """(28) for V1 = hbar^T hbar / 2 (26), with V1_dot = hbar^T hbar_dot (27).

    Cause of a violation: ``|u - v| > U``, which (28) assumes away.
    """
    P = res.config.controller.params()
    n = P.n
    V, Vdot = v1_decrease(d.x[:, 2 * n:3 * n], d.xdot[:, 2 * n:3 * n])
    rates = aux_rates(P) if rates is None else rates
    du = np.abs(res.signals["u"] - res.signals["v"])
    return DecreaseCheck(
        name="V1: (28)", t=res.t, V=V, Vdot=Vdot, rhs=rates.rhs(V), active=V > v_floor,
        causes={"|u - v| > U (saturated)": np.any(du > P.U + 1e-12, axis=1)},
        fd_rel_error=fd_relative_error(res.t, V, Vdot))


def check_v2(res: RunResult, v_floor: float = 1e-14, s_tol: float = 1e-3,
             hbar_tol: float = 1e-6) -> DecreaseCheck:
    """(37) for V2 = S1^T S1 / 2 (32), with V2_dot = sum S1_i h_i S2_i by (23).

    The right-hand side uses the instantaneous ``alpha0 = min h_i Lambda1_i``
    and ``beta0 = min h_i Lambda2_i`` of (36).  Causes of a violation, in order:
    ``s != 0`` (|s| > s_tol: not on the surface, which (34) assumes),
    ``hbar != 0`` (which (34) drops), and ``|S1| <= mu`` (phi of (30) is then
    polynomial, not the Sig^(p2/q2) of (33)).
    """
    P = res.config.controller.params()
    sg = res.signals
    sigma, sd, sdd = performance_function(res.t, P.sigma0, P.sigma_inf, P.varpi)
    psi, _ = psi_terms(sigma, sd, sdd)
    z1 = sg["z1"]
    S1 = sg["S1"]
    S2 = s2_error(z1, sg["qdot"] - sg["qdot_des"], psi)
    h = transform_gain(z1, sigma, P.k1, P.k2)
    V, Vdot, rhs = v2_decrease(S1, S2, h, P)
    return DecreaseCheck(
        name="V2: (37)", t=res.t, V=V, Vdot=Vdot, rhs=rhs, active=V > v_floor,
        causes={"s != 0 (off the surface)": np.any(np.abs(sg["s"]) > s_tol, axis=1),
                "hbar != 0": np.any(np.abs(sg["hbar"]) > hbar_tol, axis=1),
                "|S1| <= mu (phi polynomial)": np.any(np.abs(S1) <= P.mu, axis=1)},
        fd_rel_error=fd_relative_error(res.t, V, Vdot))


def check_v3(res: RunResult, d: Derivatives, theta_star: float, tau_star: float,
             eps_star: float, v_floor: float = 1e-14) -> DecreaseCheck:
    """(52) for V3 of (44) with given estimates of theta*, tau_d*, eps*.

    ``V3_dot = s^T M0 s_dot - theta_tilde theta_hat_dot - tau_tilde tau_hat_dot / kd``
    (45).  Cause of a violation: ``s^T f(Z)`` not covered by (47) with these
    estimates, i.e. the estimates are too small; reported as unexplained.
    """
    P = res.config.controller.params()
    n = P.n
    k = theorem3_constants(P, theta_star, tau_star, eps_star, n_networks=P.n)
    th, ta = d.x[:, 3 * n], d.x[:, 3 * n + 1]
    th_t, ta_t = theta_star - th, tau_star - ta
    V = 0.5 * np.sum(d.s * P.M0 * d.s, axis=1) + 0.5 * th_t ** 2 + ta_t ** 2 / (2 * P.kd)
    Vdot = (np.sum(d.s * P.M0 * d.s_dot, axis=1) - th_t * d.xdot[:, 3 * n]
            - ta_t * d.xdot[:, 3 * n + 1] / P.kd)
    Vp = np.maximum(V, 0.0)
    rhs = -k.alpha * Vp ** k.a - k.D * Vp ** k.b + k.F
    return DecreaseCheck(name="V3: (52)", t=res.t, V=V, Vdot=Vdot, rhs=rhs, active=V > v_floor,
                         fd_rel_error=fd_relative_error(res.t, V, Vdot))


def phi_gap(S1: np.ndarray, P: Any) -> np.ndarray:
    """``Sig^(p2/q2)(S1) - phi(S1)``: how far (30) is from the (33) that the proof uses."""
    return sig(S1, P.p2 / P.q2) - phi(S1, P.p2, P.q2, P.mu)
