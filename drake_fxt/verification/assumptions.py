"""Checks of the paper's assumptions on a run: |u - v| <= U, and the RBF fit of f(Z) (14)-(15).

The ideal weights W* of (14) are estimated by a ridge-regularised
least-squares fit (cvxpy) of the lumped uncertainty f(Z) of (15) on the run's
samples, giving theta* (Remark 1) and eps*.  The dense fit is not applicable
above :data:`MAX_RBF_FEATURES` features (:func:`why_no_fit`).
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np

from ..math.control import ControlParams
from ..math.disturbance import disturbance
from ..math.rbf import rbf_basis, rbf_grid
from ..run import RunResult
from .applicability import law_of
from .trajectory import Derivatives

#: The most RBF features (columns of the dense fit) for which the fit is run.
#: Measured with OSQP on one core: 625 features (the paper's arm) take about
#: 3 s per joint and fitting set on the paper run's 2001 samples, 2401
#: features 91 s on 500 samples, and 15 625 (n = 3) did not finish in 15 min;
#: the cost grows faster than the matrix (docs/verification.md).
MAX_RBF_FEATURES = 2500


def rbf_features(P: ControlParams) -> int:
    """The number of RBF features of (14): ``|C|^(2n)``, the grid of centres over Z = [q; qdot]."""
    return len(P.rbf_centers) ** (2 * P.n)


def why_no_fit(P: ControlParams) -> str | None:
    """Why the dense RBF fit does not apply (too many features), or None if it does.

    Returns
    -------
    str or None
        For example ``"5^(2n) = 5^14 = 6103515625 RBF features exceed the dense fit's
        cap of 2500 (MAX_RBF_FEATURES)"``.
    """
    k = rbf_features(P)
    if k <= MAX_RBF_FEATURES:
        return None
    c = len(P.rbf_centers)
    return (f"{c}^(2n) = {c}^{2 * P.n} = {k} RBF features exceed the dense fit's cap of "
            f"{MAX_RBF_FEATURES} (MAX_RBF_FEATURES)")


def saturation_defect(res: RunResult, P: ControlParams) -> dict[str, Any]:
    """``max |u - v|`` per joint and the samples with ``||u - v|| > U`` (count, fraction).

    ``P`` holds the bound U of (2): the paper law's constants, also for a run of
    a controller without that law (:func:`.applicability.law_config`).
    """
    du = res.signals["u"] - res.signals["v"]
    norm = np.linalg.norm(du, axis=1)
    over = norm > P.U + 1e-12
    return {"U": P.U, "max_abs_u_minus_v": np.abs(du).max(axis=0).tolist(),
            "max_norm_u_minus_v": float(norm.max()), "samples": int(len(norm)),
            "samples_exceeding_U": int(over.sum()), "fraction_exceeding_U": float(over.mean())}


def lumped_uncertainty(res: RunResult, d: Derivatives) -> tuple[np.ndarray, np.ndarray]:
    """``(Z, f)`` at every sample: Z = [q; qdot] and f(Z) = M0 qddot - u - tau_d (15)."""
    cfg = res.config
    P = law_of(cfg)
    n = P.n
    qddot = d.xdot[:, n:2 * n]
    tau_d = disturbance(res.t, cfg.scenario.disturbance_amplitude)[:, None]
    f = P.M0 * qddot - res.signals["u"] - tau_d
    return d.x[:, :2 * n], f


def regressor_basis(Z: np.ndarray, P: ControlParams, i: int,
                    grid: np.ndarray | None = None) -> np.ndarray:
    """The controller's regressor of joint i as a vector: phi_i(Z) of (14), or phi_bar_i(Z).

    The paper's form is ``exp(-||Z - xi_j||^2 / eta_i^2)`` over the grid; the
    scaled form (``controller.paper.rbf.form: scaled``, docs/paper-notes.md) is the
    same network at ``Zhat = (Z - offset) / half_range`` divided by
    ``sqrt(kappa_i) = S_max(eta_i)^n``.  Its squared norm is the controller's
    :func:`drake_fxt.math.control.regressor_sq_norm` (tested), so the fit's
    weights are the W* (or W_bar*) of the controller's own network.  For the
    paper's form the map (0, 1) and the divisor 1 change no bit.

    Parameters
    ----------
    Z : numpy.ndarray, shape (2n,)
        One input ``[q; qdot]``.
    P : ControlParams
        The controller's constants (centres, widths, the scaled form's map).
    i : int
        The joint, whose width ``eta_i`` is used.
    grid : numpy.ndarray, optional
        ``rbf_grid(P.rbf_centers, 2n)``, to reuse across calls.

    Returns
    -------
    numpy.ndarray, shape (|C|^(2n),)
    """
    grid = rbf_grid(P.rbf_centers, Z.shape[-1]) if grid is None else grid
    Zhat = (np.asarray(Z, float) - np.asarray(P.rbf_offset, float)) \
        / np.asarray(P.rbf_half_range, float)
    root_kappa = float(np.broadcast_to(np.asarray(P.rbf_factor_max, float), (P.n,))[i]) ** P.n
    return rbf_basis(Zhat, grid, float(P.eta[i])) / root_kappa


def fit_weights(Z: np.ndarray, f: np.ndarray, P: ControlParams, ridge: float = 1e-6
                ) -> tuple[list[np.ndarray], np.ndarray]:
    """Least-squares RBF weights, one column per joint: ``min ||Phi w - f||^2 + ridge ||w||^2``.

    ``Phi``'s rows are :func:`regressor_basis` at the samples.  Returns the
    weight vectors and the (N, n) residuals on the fitting samples.

    Raises
    ------
    ValueError
        The grid has more than :data:`MAX_RBF_FEATURES` features.
    """
    k = len(P.rbf_centers) ** Z.shape[1]
    if k > MAX_RBF_FEATURES:
        raise ValueError(f"fit_weights: {k} RBF features exceed the cap of {MAX_RBF_FEATURES}")
    grid = rbf_grid(P.rbf_centers, Z.shape[1])
    weights, resid = [], np.empty_like(f)
    for i in range(f.shape[1]):
        Phi = np.stack([regressor_basis(z, P, i, grid) for z in Z])
        w = cp.Variable(Phi.shape[1])
        scale = max(float(np.abs(f[:, i]).max()), 1e-12)
        obj = cp.sum_squares(Phi @ w - f[:, i] / scale) + ridge * cp.sum_squares(w)
        cp.Problem(cp.Minimize(obj)).solve(solver=cp.OSQP)
        wi = np.asarray(w.value, float) * scale
        weights.append(wi)
        resid[:, i] = Phi @ wi - f[:, i]
    return weights, resid


def residual_norms(Z: np.ndarray, f: np.ndarray, weights: list[np.ndarray],
                   P: ControlParams) -> np.ndarray:
    """``||f(Z_k) - W^T phi(Z_k)||`` at every sample (:func:`regressor_basis`)."""
    grid = rbf_grid(P.rbf_centers, Z.shape[1])
    r = np.empty_like(f)
    for i, w in enumerate(weights):
        r[:, i] = np.array([regressor_basis(z, P, i, grid) @ w for z in Z]) - f[:, i]
    return np.linalg.norm(r, axis=1)


def estimate_constants(res: RunResult, d: Derivatives, stride: int = 10,
                       ridges: tuple[float, ...] = (1e-6, 1e-3, 1e-1)) -> dict[str, Any]:
    """theta* and eps* from fits on several sample sets, to show their sensitivity.

    Sets: every ``stride``-th sample; the first and the second half of the run;
    and the first set with each ridge weight in ``ridges``.  eps* is measured on
    all samples, so a fit that does not generalise shows a larger eps*.
    """
    P = law_of(res.config)
    Z, f = lumped_uncertainty(res, d)
    ok = np.all(np.isfinite(f), axis=1)
    Z, f, t = Z[ok], f[ok], res.t[ok]
    idx = np.arange(len(t))
    half = t[-1] / 2
    sets = {"every sample / stride": idx[::stride],
            "first half": idx[(t <= half)][::max(stride // 2, 1)],
            "second half": idx[(t > half)][::max(stride // 2, 1)]}
    fits = []
    for name, sel in sets.items():
        for ridge in (ridges if name == "every sample / stride" else ridges[:1]):
            w, _ = fit_weights(Z[sel], f[sel], P, ridge)
            eps = residual_norms(Z, f, w, P)
            fro2 = float(sum(wi @ wi for wi in w))
            fits.append({"set": name, "ridge": ridge, "samples": int(len(sel)),
                         "theta_star": fro2 / P.kN, "eps_star": float(eps.max()),
                         "eps_rms": float(np.sqrt(np.mean(eps ** 2)))})
    best = fits[0]
    thetas = [x["theta_star"] for x in fits]
    epss = [x["eps_star"] for x in fits]
    return {"fits": fits, "theta_star": best["theta_star"], "eps_star": best["eps_star"],
            "theta_star_range": [min(thetas), max(thetas)],
            "eps_star_range": [min(epss), max(epss)],
            "max_abs_f": np.abs(f).max(axis=0).tolist()}
