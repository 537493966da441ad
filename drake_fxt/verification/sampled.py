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

from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..math.auxiliary import hbar_dot
from ..math.control import ControlParams
from ..math.envelope import performance_function, transform_gain_from_S1
from ..math.surface import phi, sig
from .bounds import Rates, aux_rates, tight_settling_time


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
        tol = 1e-9 * (np.abs(self.Vdot) + np.abs(self.rhs))
        bad = margin > tol
        k = int(np.argmax(margin / np.maximum(np.abs(self.rhs), 1e-300)))
        return {"inequality": self.name, "samples": int(len(self.V)),
                "violation_fraction": float(bad.mean()),
                "worst_relative_margin": float(margin[k] / max(abs(self.rhs[k]), 1e-300)),
                "worst_V": float(self.V[k]), "worst_Vdot": float(self.Vdot[k]),
                "worst_rhs": float(self.rhs[k])}


def aux_pointwise(P: ControlParams, hb: np.ndarray, rates: Rates | None = None) -> PointwiseCheck:
    """(28) at sampled hbar with u = v: V1_dot = hbar^T hbar_dot (27)."""
    zero = np.zeros_like(hb)
    hd = hbar_dot(hb, zero, zero, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, P.U, P.sign_width)
    V = 0.5 * np.sum(hb * hb, axis=1)
    rates = aux_rates(P) if rates is None else rates
    return PointwiseCheck("V1: (28), u = v", V, np.sum(hb * hd, axis=1), rates.rhs(V))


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
    V = 0.5 * np.sum(S1 * S1, axis=1)
    Vdot = np.sum(S1 * h * S2, axis=1)
    a = (P.m2 + P.n2) / (2 * P.n2)
    b = (P.p2 + P.q2) / (2 * P.q2)
    alpha0 = np.min(h * P.Lambda1, axis=1)
    beta0 = np.min(h * P.Lambda2, axis=1)
    rhs = -alpha0 * P.n ** (1 - a) * 2 ** a * V ** a - beta0 * 2 ** b * V ** b
    name = "V2: (37), s = 0 with " + ("(34) Sig" if proof_form else "(29)-(30) phi")
    return PointwiseCheck(name, V, Vdot, rhs)


def fit_rates(V: np.ndarray, Vdot: np.ndarray, a: float, b: float,
              ref: tuple[float, float] = (1.0, 1.0)) -> dict[str, float]:
    """Largest (alpha, beta) with ``V_dot <= -alpha V^a - beta V^b`` on every sample (LP).

    Solved with cvxpy, lexicographically: first the largest ``t`` with
    ``alpha >= t ref[0]`` and ``beta >= t ref[1]`` (the paper's constants set
    the direction), then, at that ``t``, the largest ``alpha/ref[0] + beta/ref[1]``.
    Each constraint is divided by ``V^a + V^b`` to keep the LP well scaled over
    many decades of V.  ``scale = t``: above 1 the samples allow better
    constants than the paper's, below 1 the paper's do not hold on them.
    """
    V = np.asarray(V, float)
    keep = (V > 0) & np.isfinite(Vdot)
    V, Vdot = V[keep], np.asarray(Vdot, float)[keep]
    Va, Vb = V ** a, V ** b
    w = Va / (Va + Vb)
    g = Vdot / (Va + Vb)
    alpha = cp.Variable(nonneg=True)
    beta = cp.Variable(nonneg=True)
    t = cp.Variable()
    neg = g < 0  # rows with V_dot < 0, divided by |g|: alpha w/|g| + beta (1-w)/|g| <= 1
    fits = [cp.multiply(w[neg] / -g[neg], alpha) + cp.multiply((1 - w[neg]) / -g[neg], beta)
            <= 1.0]
    if (~neg).any():  # V_dot >= 0: only alpha = beta = 0 can satisfy these, if g == 0
        fits.append(g[~neg] + alpha * w[~neg] + beta * (1 - w[~neg]) <= 0)
    ray = [alpha >= t * ref[0], beta >= t * ref[1]]
    p1 = cp.Problem(cp.Maximize(t), fits + ray)
    p1.solve(solver=cp.CLARABEL)
    nan = float("nan")
    if p1.status not in ("optimal", "optimal_inaccurate"):
        return {"status": p1.status, "alpha": nan, "beta": nan, "scale": nan, "tight_bound": nan}
    t_star = float(t.value)
    p2 = cp.Problem(cp.Maximize(alpha / ref[0] + beta / ref[1]),
                    fits + [alpha >= t_star * ref[0] * (1 - 1e-7),
                            beta >= t_star * ref[1] * (1 - 1e-7)])
    p2.solve(solver=cp.CLARABEL)
    al, be = float(alpha.value), float(beta.value)
    tight = tight_settling_time(al, be, a, b) if al > 0 and be > 0 else float("inf")
    return {"status": p2.status, "alpha": al, "beta": be, "scale": t_star, "tight_bound": tight}
