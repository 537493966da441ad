"""Fixed time, shown: settling time against the initial condition over many decades.

* The auxiliary system (24) alone, with u = v, is simulated as the Drake
  :class:`~drake_fxt.systems.AuxiliarySystem` with its inputs fixed, from
  ``hbar(0) = x0 d`` (d a fixed unit direction), until ``||hbar|| <= tol``.
  Each joint's component obeys a scalar ODE, so the exact settling time is also
  computed by quadrature as a cross-check.
* Both sweeps settle on the Euclidean norm, ``||x|| <= tol``
  (:func:`settled`), whatever the direction's split into components.
* The S1 dynamics on the surface (s = 0, hbar = 0), ``S1_dot = H S2`` with
  ``S2 = -Lambda1 Sig(S1) - Lambda2 phi(S1)`` (23), (29), are integrated with
  SciPy from ``S1(0) = x0 d`` until ``||S1|| <= tol``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from ..math.control import ControlParams
from ..math.envelope import performance_function, transform_gain_from_S1
from ..math.surface import phi, sig
from ..systems.paper_systems import AuxiliarySystem

DIRECTION = np.array([0.8, -0.6])


def _direction(n: int) -> np.ndarray:
    d = DIRECTION if n == 2 else np.linspace(1.0, -0.5, n)
    return d / np.linalg.norm(d)


def settled(x: np.ndarray, tol: float) -> bool:
    """The settling test of both sweeps: ``||x|| <= tol`` (Euclidean norm).

    A test on the norm does not depend on how the sweep's direction splits
    into components (a per-component tolerance ``tol |d_i|`` made a component
    of 0.07 settle to 7e-8, below the integrator's chatter).
    """
    return bool(np.linalg.norm(x) <= tol)


def aux_settling_time_drake(P: ControlParams, x0: float, tol: float = 1e-6,
                            t_max: float = 5.0, accuracy: float = 1e-6,
                            accuracy_above_1: float = 1e-4) -> float:
    """First time ``||hbar|| <= tol`` (:func:`settled`) for the Drake auxiliary system, u = v = 0.

    Infinite if it does not settle by ``t_max``.  The error-controlled RK3 runs
    at ``accuracy`` while ``||hbar|| <= 1`` and at ``accuracy_above_1`` above
    it (the monitor switches after every step).  Below 1 the integrator's error
    is absolute, so it must be well under ``tol``; above 1 it is relative to
    the state, and 1e-6 there made the starts from |x0| = 1e5 to 1e6 about 70 %
    of the sweep's steps: with 1e-4 above 1 the sweep of ``verify`` is 4x
    faster, its largest error to the exact times is unchanged, and from x0 >= 1
    it is the same on the paper's gains and 3.6e-3 against 2.6e-3 on the 3-link
    arm's (docs/records/bench_aux_sweep.json, docs/verification.md, section 5).
    """
    sys = AuxiliarySystem(P)
    ctx = sys.CreateDefaultContext()
    sys.GetInputPort("commanded_torque").FixValue(ctx, np.zeros(P.n))
    sys.GetInputPort("applied_torque").FixValue(ctx, np.zeros(P.n))
    ctx.SetContinuousState(x0 * _direction(P.n))
    sim = Simulator(sys, ctx)
    integ = sim.get_mutable_integrator()
    integ.set_maximum_step_size(0.01)
    hit: dict[str, float] = {}

    def set_accuracy(x: np.ndarray) -> None:
        integ.set_target_accuracy(accuracy_above_1 if np.linalg.norm(x) > 1.0 else accuracy)

    def monitor(c) -> EventStatus:
        x = c.get_continuous_state_vector().CopyToVector()
        if settled(x, tol):
            hit["t"] = c.get_time()
            return EventStatus.ReachedTermination(sys, "settled")
        set_accuracy(x)
        return EventStatus.Succeeded()

    set_accuracy(ctx.get_continuous_state_vector().CopyToVector())
    sim.set_monitor(monitor)
    sim.AdvanceTo(t_max)
    return hit.get("t", float("inf"))


#: Below ``tol`` times this, a component counts as 0 in the exact settling time
#: (its share of ``||x||^2`` is below 1e-24 of ``tol^2``).
_NEGLIGIBLE = 1e-12


def aux_settling_time_exact(P: ControlParams, x0: float, tol: float = 1e-6) -> float:
    """The same settling time, ``||hbar|| <= tol``, by quadrature of each component's ODE.

    ``|x_i|`` falls as ``-H1_i |x|^(m1/n1) - H2_i |x|^(p1/q1)``, so the time
    component i takes from ``x0 |d_i|`` down to ``y`` is
    ``T_i(y) = int_y^(x0 |d_i|) dx / (H1_i x^a + H2_i x^b)``, taken in ``u = ln x``,
    where the integrand ``1 / (H1_i e^((a-1)u) + H2_i e^((b-1)u))`` is smooth, so
    quadrature stays accurate over any number of decades.  ``|x_i(t)|`` is
    ``T_i``'s inverse (a root in u), and the answer is the root in t of
    ``||x(t)|| = tol``, bracketed by ``max_i T_i(tol)`` (every component is
    at most the norm) and ``max_i T_i(tol / sqrt(n))`` (then the norm is at
    most tol).  A component below ``1e-12 tol`` counts as 0.
    """
    d = np.abs(_direction(P.n))
    if x0 <= tol:
        return 0.0
    a, b = P.m1 / P.n1, P.p1 / P.q1
    start = x0 * d

    def time_to(i: int, y: float) -> float:
        """``T_i(y)``: the time component i takes from its start down to y (0 if below)."""
        if y >= start[i]:
            return 0.0
        h1, h2 = float(P.H1[i]), float(P.H2[i])
        val, _ = quad(lambda u: 1.0 / (h1 * math.exp((a - 1.0) * u)
                                       + h2 * math.exp((b - 1.0) * u)),
                      math.log(y), math.log(start[i]), limit=200)
        return val

    floor = math.log(_NEGLIGIBLE * tol)
    to_floor = [time_to(i, math.exp(floor)) for i in range(P.n)]  # once, not per level call

    def level(i: int, t: float) -> float:
        """``|x_i(t)|``: the inverse of :func:`time_to`."""
        if start[i] == 0.0 or to_floor[i] <= t:
            return 0.0
        if t <= 0.0:
            return float(start[i])
        u = brentq(lambda u: time_to(i, math.exp(u)) - t, floor, math.log(start[i]),
                   xtol=1e-13, rtol=1e-13)
        return math.exp(u)

    def excess(t: float) -> float:
        return math.sqrt(sum(level(i, t) ** 2 for i in range(P.n))) - tol

    lo = max(time_to(i, tol) for i in range(P.n))
    hi = max(time_to(i, tol / math.sqrt(P.n)) for i in range(P.n))
    if excess(lo) <= 0.0:
        return lo
    return brentq(excess, lo, hi, xtol=1e-12, rtol=1e-12)


def surface_settling_time(P: ControlParams, x0: float, tol: float = 1e-8,
                          t_max: float = 20.0, use_phi: bool = True) -> float:
    """First time ``||S1|| <= tol`` on the surface from ``S1(0) = x0 d``."""
    d = _direction(P.n)

    def rhs(t: float, S1: np.ndarray) -> np.ndarray:
        sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
        h = transform_gain_from_S1(S1, sigma, P.k1, P.k2)
        second = phi(S1, P.p2, P.q2, P.mu) if use_phi else sig(S1, P.p2 / P.q2)
        return h * (-P.Lambda1 * sig(S1, P.m2 / P.n2) - P.Lambda2 * second)

    def settled(t: float, S1: np.ndarray) -> float:
        return float(np.linalg.norm(S1) - tol)

    settled.terminal = True  # type: ignore[attr-defined]
    settled.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, t_max), x0 * d, method="LSODA", events=settled,
                    rtol=1e-8, atol=1e-12)
    return float(sol.t_events[0][0]) if sol.t_events[0].size else float("inf")


def _grid(decades: tuple[float, float], points_per_decade: int) -> np.ndarray:
    k = int(round((decades[1] - decades[0]) * points_per_decade)) + 1
    return np.logspace(decades[0], decades[1], k)


def aux_sweep(P: ControlParams, decades: tuple[float, float] = (-2.0, 6.0),
              points_per_decade: int = 2, tol: float = 1e-6) -> dict[str, Any]:
    """Settling times of the auxiliary system over the decades of |x0| (log10 range)."""
    x = _grid(decades, points_per_decade)
    return {"x0": x.tolist(), "tol": tol,
            "drake": [aux_settling_time_drake(P, v, tol) for v in x],
            "exact": [aux_settling_time_exact(P, v, tol) for v in x]}


def surface_sweep(P: ControlParams, decades: tuple[float, float] = (-6.0, 2.0),
                  points_per_decade: int = 2, tol: float = 1e-8) -> dict[str, Any]:
    """Settling times of S1 on the surface over the decades of |x0|, with phi and with Sig."""
    x = _grid(decades, points_per_decade)
    return {"x0": x.tolist(), "tol": tol,
            "phi": [surface_settling_time(P, v, tol) for v in x],
            "sig": [surface_settling_time(P, v, tol, use_phi=False) for v in x]}


def sweep(P: ControlParams, decades_aux: tuple[float, float] = (-2.0, 6.0),
          decades_surface: tuple[float, float] = (-6.0, 2.0), points_per_decade: int = 2,
          aux_tol: float = 1e-6, surface_tol: float = 1e-8) -> dict[str, Any]:
    """Both sweeps: ``{"aux": aux_sweep(...), "surface": surface_sweep(...)}``."""
    return {"aux": aux_sweep(P, decades_aux, points_per_decade, aux_tol),
            "surface": surface_sweep(P, decades_surface, points_per_decade, surface_tol)}
