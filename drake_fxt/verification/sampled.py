"""Decrease checks on sampled states (not one trajectory), and the cvxpy fit of (a, b).

Sample sets (documented in docs/verification.md):

* **auxiliary system** (Theorem 1): hbar in the box ``[-B, B]^n``, half drawn
  uniformly and half with log-uniform magnitudes in ``[1e-6 B, B]`` and random
  signs, so that both terms of (28) are exercised; ``u = v`` (no saturation),
  the case in which (28) is claimed.
* **surface** (Theorem 2): t uniform in ``[0, T]`` and S1 with log-uniform
  magnitudes in ``[1e-6, S_max]`` (S_max = 5 puts z1 within
  5e-5 of a bound, relative to the envelope's width) and random signs; z1 = sigma T(S1) is then
  strictly inside the envelope (16) by construction.  On the surface with
  ``hbar = 0`` the real surface (29) gives ``S2 = -Lambda1 Sig(S1) - Lambda2 phi(S1)``;
  the proof's (34) uses ``Sig^(p2/q2)`` in place of phi, and both are checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..math.auxiliary import hbar_dot
from ..math.control import ControlParams
from ..math.envelope import performance_function, transform_gain_from_S1
from ..math.lyapunov import v1_decrease, v2_decrease
from ..math.surface import phi, sig
from .bounds import Rates, aux_rates, tight_settling_time, violates


def _log_uniform_signed(rng: np.random.Generator, shape: tuple[int, ...], lo: float,
                        hi: float) -> np.ndarray:
    mag = 10.0 ** rng.uniform(np.log10(lo), np.log10(hi), shape)
    return mag * rng.choice([-1.0, 1.0], shape)


def sample_hbar(rng: np.random.Generator, n_samples: int, n: int, box: float) -> np.ndarray:
    """Samples of hbar: half uniform in [-box, box]^n, half log-uniform magnitudes."""
    half = n_samples // 2
    return np.vstack([rng.uniform(-box, box, (half, n)),
                      _log_uniform_signed(rng, (n_samples - half, n), 1e-6 * box, box)])


@dataclass
class PointwiseCheck:
    """``V_dot <= rhs`` on sampled states."""

    name: str
    V: np.ndarray
    Vdot: np.ndarray
    rhs: np.ndarray

    def summary(self) -> dict[str, Any]:
        """Samples, violation fraction and the worst case found."""
        margin = self.Vdot - self.rhs
        bad = violates(self.Vdot, self.rhs)
        k = int(np.argmax(margin / np.maximum(np.abs(self.rhs), 1e-300)))
        return {"inequality": self.name, "samples": int(len(self.V)),
                "violations": int(bad.sum()), "violation_fraction": float(bad.mean()),
                "worst_relative_margin": float(margin[k] / max(abs(self.rhs[k]), 1e-300)),
                "worst_V": float(self.V[k]), "worst_Vdot": float(self.Vdot[k]),
                "worst_rhs": float(self.rhs[k])}


def aux_pointwise(P: ControlParams, hb: np.ndarray, rates: Rates | None = None) -> PointwiseCheck:
    """(28) at sampled hbar with u = v: V1_dot = hbar^T hbar_dot (27)."""
    zero = np.zeros_like(hb)
    hd = hbar_dot(hb, zero, zero, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, P.U, P.sign_width)
    V, Vdot = v1_decrease(hb, hd)
    rates = aux_rates(P) if rates is None else rates
    return PointwiseCheck("V1: (28), u = v", V, Vdot, rates.rhs(V))


def surface_samples(P: ControlParams, rng: np.random.Generator, n_samples: int,
                    t_max: float = 20.0, s_max: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """(t, S1) samples on the surface (see the module docstring)."""
    t = rng.uniform(0.0, t_max, n_samples)
    S1 = _log_uniform_signed(rng, (n_samples, P.n), 1e-6, s_max)
    return t, S1


def surface_pointwise(P: ControlParams, t: np.ndarray, S1: np.ndarray,
                      proof_form: bool = False) -> PointwiseCheck:
    """(37) at sampled (t, S1) on s = 0, hbar = 0; ``proof_form`` uses (34) instead of (29)."""
    sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
    h = transform_gain_from_S1(S1, sigma[..., None] if sigma.ndim < S1.ndim else sigma,
                               P.k1, P.k2)
    second = sig(S1, P.p2 / P.q2) if proof_form else phi(S1, P.p2, P.q2, P.mu)
    S2 = -P.Lambda1 * sig(S1, P.m2 / P.n2) - P.Lambda2 * second
    V, Vdot, rhs = v2_decrease(S1, S2, h, P)
    name = "V2: (37), s = 0 with " + ("(34) Sig" if proof_form else "(29)-(30) phi")
    return PointwiseCheck(name, V, Vdot, rhs)


def fit_rates(V: np.ndarray, Vdot: np.ndarray, a: float, b: float,
              ref: tuple[float, float] = (1.0, 1.0)) -> dict[str, float]:
    """Largest (alpha, beta) with ``V_dot <= -alpha V^a - beta V^b`` on every sample (LP).

    Solved with cvxpy.  The paper's constants ``ref`` set the direction: first the
    largest ``t`` with ``(alpha, beta) = t ref`` feasible (``scale``; above 1 the
    samples allow better constants than the paper's, below 1 the paper's do not
    hold on them); then, from that point, the largest beta at that alpha and the
    largest alpha at that beta.  Each constraint is divided by ``V^a + V^b`` and
    by ``|V_dot|``, so the LP stays well scaled over many decades of V.
    """
    V = np.asarray(V, float)
    keep = (V > 0) & np.isfinite(Vdot)
    V, Vdot = V[keep], np.asarray(Vdot, float)[keep]
    Va, Vb = V ** a, V ** b
    w = Va / (Va + Vb)
    g = Vdot / (Va + Vb)
    nan = float("nan")
    if np.any(g >= 0):  # V_dot >= 0 somewhere: no positive (alpha, beta) can hold there
        return {"status": "infeasible", "alpha": 0.0, "beta": 0.0, "scale": 0.0,
                "beta_max_at_alpha": 0.0, "alpha_max_at_beta": 0.0, "tight_bound": math.inf}
    c_a, c_b = w / -g, (1 - w) / -g  # rows: c_a alpha + c_b beta <= 1

    def largest(objective_var: cp.Variable, expr: cp.Expression) -> tuple[str, float]:
        prob = cp.Problem(cp.Maximize(objective_var), [expr <= 1.0, objective_var >= 0])
        prob.solve(solver=cp.CLARABEL)
        return prob.status, (float(objective_var.value) if objective_var.value is not None
                             else nan)

    t = cp.Variable()
    status, t_star = largest(t, t * (c_a * ref[0] + c_b * ref[1]))
    if status not in ("optimal", "optimal_inaccurate"):
        return {"status": status, "alpha": nan, "beta": nan, "scale": nan,
                "beta_max_at_alpha": nan, "alpha_max_at_beta": nan, "tight_bound": nan}
    # a relative 1e-5 below the solver's t*, so that the point is feasible despite the
    # interior-point tolerance (~1e-6)
    al, be = t_star * (1 - 1e-5) * ref[0], t_star * (1 - 1e-5) * ref[1]
    x = cp.Variable()
    _, be_max = largest(x, c_a * al + c_b * x)
    y = cp.Variable()
    _, al_max = largest(y, c_a * y + c_b * be)
    tight = tight_settling_time(al, be, a, b) if al > 0 and be > 0 else math.inf
    return {"status": status, "alpha": al, "beta": be, "scale": t_star,
            "beta_max_at_alpha": be_max, "alpha_max_at_beta": al_max, "tight_bound": tight}
