"""Lyapunov functions V1 (26), V2 (32), V3 (44) along a logged run, and their decrease checks.

Each derivative is computed from the equations, (24) for hbar, (23) for S1 and
the closed loop (1), (2), (24), (41)-(43) for V3 with the run's plant, and is
cross-checked against finite differences of the logged V at every sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..math.auxiliary import hbar_dot
from ..math.control import controller_signals
from ..math.envelope import performance_function, psi_terms, s2_error, transform_gain
from ..math.lyapunov import v1_decrease, v2_decrease, v3_decrease
from ..plant.dynamics import ArmDynamics
from ..reference import closed_loop_xdot
from ..run import RunResult
from .applicability import law_of
from .bounds import Rates, aux_rates, theorem3_constants, violates
from .plant import model_dynamics, saturation_bound

#: The signals each check along the run reads; :func:`derivatives` needs the
#: closed-loop state.
V1_SIGNALS = ("hbar", "u", "v")
V2_SIGNALS = ("z1", "qdot", "qdot_des", "S1", "s")
STATE_SIGNALS = ("q", "qdot", "hbar", "theta_hat", "tau_hat")
#: The logged desired state, which :func:`derivatives` reads.
DESIRED_SIGNALS = ("q_des", "qdot_des", "qddot_des")
#: Everything the checks of the whole loop read (derivatives, f(Z) of (15)).
LOOP_SIGNALS = STATE_SIGNALS + DESIRED_SIGNALS + ("u",)


@dataclass
class DecreaseCheck:
    """A sample-by-sample check of ``V_dot <= rhs`` at every logged sample.

    ``causes`` maps a cause name to a boolean mask over samples.  A violation
    is attributed to the first cause, in order, that holds there.
    """

    name: str
    t: np.ndarray
    V: np.ndarray
    Vdot: np.ndarray
    rhs: np.ndarray
    causes: dict[str, np.ndarray] = field(default_factory=dict)
    fd_rel_error: float = float("nan")

    @property
    def violated(self) -> np.ndarray:
        """Mask of the samples where ``V_dot > rhs`` beyond rounding (:func:`violates`)."""
        return violates(self.Vdot, self.rhs)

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
        """Samples, violations, worst margin (max of V_dot - rhs) and attribution."""
        bad = self.violated
        n = len(self.t)
        margin = self.Vdot - self.rhs
        k = int(np.argmax(margin)) if n else 0
        return {
            "inequality": self.name,
            "samples_tested": n,
            "violations": int(bad.sum()),
            "violation_fraction": float(bad.sum()) / n if n else 0.0,
            "worst_margin": float(margin[k]) if n else None,
            "worst_margin_time": float(self.t[k]) if n else None,
            "worst_relative_margin": float(margin[k] / max(abs(self.rhs[k]), 1e-300))
            if n else None,
            "fd_relative_error": self.fd_rel_error,
            "max_V": float(np.max(self.V)) if n else None,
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
    return np.column_stack([res.signals[k] for k in STATE_SIGNALS])


@dataclass
class Derivatives:
    """State derivatives and s_dot at every logged sample."""

    x: np.ndarray
    xdot: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray


def derivatives(res: RunResult, dynamics: ArmDynamics | None = None, eps: float = 1e-7
                ) -> Derivatives:
    """``x_dot`` from the closed loop with the plant's dynamics; ``s_dot`` along it.

    Parameters
    ----------
    res : RunResult
        The run; it needs :data:`LOOP_SIGNALS`.
    dynamics : ArmDynamics, optional
        The simulated arm's M, C, G and damping (:mod:`.plant`); default: the
        MultibodyPlant of the run's ``scenario.model`` with its
        ``scenario.plant_mismatch`` (:func:`~.plant.model_dynamics`).
    eps : float
        The step of the central difference of s along ``x_dot`` (s).

    Returns
    -------
    Derivatives
        ``x_dot`` is :func:`drake_fxt.reference.closed_loop_xdot` at every
        logged state, with the logged desired state (the trajectory that was
        connected); ``s_dot`` is the central difference of the surface (29)
        along it, q_d and its rate moved by their logged derivatives.

    Raises
    ------
    ValueError
        No dynamics were given and the run's model cannot give them (the reason).
    """
    cfg = res.config
    P = law_of(cfg)
    n = P.n
    if dynamics is None:
        dynamics, why = model_dynamics(cfg, n)
        if dynamics is None:
            raise ValueError(f"derivatives: {why}")
    u_max = saturation_bound(cfg, dynamics)
    a = cfg.scenario.disturbance_amplitude
    sg = res.signals
    X = states(res)
    Xdot = np.empty_like(X)
    s = np.empty((len(X), n))
    s_dot = np.empty((len(X), n))

    zero = np.zeros(n)

    def surface(t: float, x: np.ndarray, qd: np.ndarray, qd_dot: np.ndarray) -> np.ndarray:
        # s of (29) reads q_d and q_d_dot only, not q_d_ddot
        return controller_signals(t, x[:n], x[n:2 * n], qd, qd_dot, zero, x[2 * n:3 * n],
                                  x[3 * n], x[3 * n + 1], P).s

    with np.errstate(all="ignore"):
        for k, (t, x) in enumerate(zip(res.t, X, strict=True)):
            qd, qd_dot, qd_ddot = sg["q_des"][k], sg["qdot_des"][k], sg["qddot_des"][k]
            xd = closed_loop_xdot(t, x, (qd, qd_dot, qd_ddot), P, u_max, a,
                                  dynamics.forward_dynamics)
            Xdot[k] = xd
            s[k] = surface(t, x, qd, qd_dot)
            s_dot[k] = (surface(t + eps, x + eps * xd, qd + eps * qd_dot, qd_dot + eps * qd_ddot)
                        - surface(t - eps, x - eps * xd, qd - eps * qd_dot,
                                  qd_dot - eps * qd_ddot)) / (2 * eps)
    return Derivatives(x=X, xdot=Xdot, s=s, s_dot=s_dot)


def check_v1(res: RunResult, rates: Rates | None = None) -> DecreaseCheck:
    """(28) for V1 = hbar^T hbar / 2 (26), with V1_dot = hbar^T hbar_dot (27).

    ``hbar_dot`` is (24) at the logged hbar, u and v, so the check reads only
    those three signals (:data:`V1_SIGNALS`) and holds for any plant.  Cause of
    a violation: ``|u - v| > U``, which (28) assumes away.
    """
    P = law_of(res.config)
    sg = res.signals
    hd = hbar_dot(sg["hbar"], sg["u"], sg["v"], P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1,
                  P.U, P.sign_width)
    V, Vdot = v1_decrease(sg["hbar"], hd)
    rates = aux_rates(P) if rates is None else rates
    du = np.abs(sg["u"] - sg["v"])
    return DecreaseCheck(
        name="V1: (28)", t=res.t, V=V, Vdot=Vdot, rhs=rates.rhs(V),
        causes={"|u - v| > U (saturated)": np.any(du > P.U + 1e-12, axis=1)},
        fd_rel_error=fd_relative_error(res.t, V, Vdot))


def check_v2(res: RunResult, s_tol: float = 1e-3, hbar_tol: float = 1e-6) -> DecreaseCheck:
    """(37) for V2 = S1^T S1 / 2 (32), with V2_dot = sum S1_i h_i S2_i by (23).

    The right-hand side uses the instantaneous ``alpha0 = min h_i Lambda1_i``
    and ``beta0 = min h_i Lambda2_i`` of (36).  Causes of a violation, in order:
    ``s != 0`` (|s| > s_tol: not on the surface, which (34) assumes),
    ``hbar != 0`` (which (34) drops; not a cause when the run has no hbar), and
    ``|S1| <= mu`` (phi of (30) is then polynomial, not the Sig^(p2/q2) of (33)).
    """
    P = law_of(res.config)
    sg = res.signals
    sigma, sd, sdd = performance_function(res.t, P.sigma0, P.sigma_inf, P.varpi)
    psi, _ = psi_terms(sigma, sd, sdd)
    z1 = sg["z1"]
    S1 = sg["S1"]
    S2 = s2_error(z1, sg["qdot"] - sg["qdot_des"], psi)
    h = transform_gain(z1, sigma, P.k1, P.k2)
    V, Vdot, rhs = v2_decrease(S1, S2, h, P)
    causes = {"s != 0 (off the surface)": np.any(np.abs(sg["s"]) > s_tol, axis=1)}
    if "hbar" in sg:
        causes["hbar != 0"] = np.any(np.abs(sg["hbar"]) > hbar_tol, axis=1)
    causes["|S1| <= mu (phi polynomial)"] = np.any(np.abs(S1) <= P.mu, axis=1)
    return DecreaseCheck(name="V2: (37)", t=res.t, V=V, Vdot=Vdot, rhs=rhs, causes=causes,
                         fd_rel_error=fd_relative_error(res.t, V, Vdot))


def check_v3(res: RunResult, d: Derivatives, theta_star: float, tau_star: float,
             eps_star: float) -> DecreaseCheck:
    """(52) for V3 of (44) with given estimates of theta*, tau_d*, eps*.

    ``V3`` and ``V3_dot`` (45) are :func:`drake_fxt.math.lyapunov.v3_decrease`;
    the rhs is :meth:`Theorem3Constants.rhs`.  Cause of a violation: ``s^T f(Z)``
    not covered by (47) with these estimates, i.e. the estimates are too small;
    reported as unexplained.
    """
    P = law_of(res.config)
    n = P.n
    k = theorem3_constants(P, theta_star, tau_star, eps_star, n_networks=P.n)
    V, Vdot = v3_decrease(d.s, d.s_dot, d.x[:, 3 * n], d.xdot[:, 3 * n], d.x[:, 3 * n + 1],
                          d.xdot[:, 3 * n + 1], theta_star, tau_star, P.M0, P.kd)
    return DecreaseCheck(name="V3: (52)", t=res.t, V=V, Vdot=Vdot, rhs=k.rhs(V),
                         fd_rel_error=fd_relative_error(res.t, V, Vdot))
