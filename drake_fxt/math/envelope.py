"""Prescribed performance: the envelope and the error transform, eqs. (16)-(23).

All functions are plain NumPy, vectorised over joints (and, where it makes
sense, over samples).  Nothing here knows about Drake.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def performance_function(
    t: ArrayLike, sigma0: ArrayLike, sigma_inf: ArrayLike, varpi: ArrayLike
) -> tuple[Array, Array, Array]:
    """Performance function sigma(t) and its first two time derivatives.

    Eq. (17), with the paper's Section 4 instance (56):
    ``sigma_i(t) = (sigma_i(0) - sigma_i(inf)) exp(-varpi_i t) + sigma_i(inf)``.

    Parameters
    ----------
    t : float or array
        Time in seconds.
    sigma0, sigma_inf, varpi : array_like, shape (n,)
        sigma_i(0), sigma_i(inf) and the decay rate varpi_i of each joint.

    Returns
    -------
    sigma, sigma_dot, sigma_ddot : ndarray
        Broadcast of ``t`` against the per-joint parameters.
    """
    t = np.asarray(t, dtype=float)[..., None] if np.ndim(t) else float(t)
    a = np.asarray(sigma0, float) - np.asarray(sigma_inf, float)
    w = np.asarray(varpi, float)
    e = a * np.exp(-w * t)
    return e + np.asarray(sigma_inf, float), -w * e, w * w * e


def envelope_bounds(sigma: ArrayLike, k1: ArrayLike, k2: ArrayLike) -> tuple[Array, Array]:
    """Lower and upper bounds of the prescribed envelope, eq. (16).

    ``-k1_i sigma_i(t) < z1_i < k2_i sigma_i(t)``; ``k1`` are the lower and
    ``k2`` the upper coefficients (see docs/paper-notes.md).
    """
    sigma = np.asarray(sigma, float)
    return -np.asarray(k1, float) * sigma, np.asarray(k2, float) * sigma


def inside_envelope(z1: ArrayLike, sigma: ArrayLike, k1: ArrayLike, k2: ArrayLike) -> Array:
    """Elementwise truth of the strict inequality (16)."""
    lo, hi = envelope_bounds(sigma, k1, k2)
    z1 = np.asarray(z1, float)
    return (z1 > lo) & (z1 < hi)


def error_transform(S1: ArrayLike, k1: ArrayLike, k2: ArrayLike) -> Array:
    """The smooth increasing map T(S1) of eq. (19), from (-k1, k2) to the reals' image.

    ``T(S1) = (k2 e^S1 - k1 e^-S1) / (e^S1 + e^-S1)``; with (18),
    ``z1 = sigma T(S1)``.
    """
    S1 = np.asarray(S1, float)
    k1 = np.asarray(k1, float)
    k2 = np.asarray(k2, float)
    return (k2 * np.exp(S1) - k1 * np.exp(-S1)) / (np.exp(S1) + np.exp(-S1))


def transformed_error(z1: ArrayLike, sigma: ArrayLike, k1: ArrayLike, k2: ArrayLike) -> Array:
    """Unconstrained error S1 = T^{-1}(z1 / sigma), eq. (20).

    Inverse of the transform (18)-(19).  Outside the envelope (16) the
    logarithm's argument is not positive and the result is NaN; callers that
    need a hard failure check :func:`inside_envelope` first.
    """
    r = np.asarray(z1, float) / np.asarray(sigma, float)
    k1 = np.asarray(k1, float)
    k2 = np.asarray(k2, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 0.5 * np.log((k1 + r) / (k2 - r))


def transform_gain(z1: ArrayLike, sigma: ArrayLike, k1: ArrayLike, k2: ArrayLike) -> Array:
    """The gain h_i = dS1_i / d(z1_i/sigma_i) / sigma_i of eq. (21).

    ``h_i = (k1_i + k2_i) / (2 sigma_i (k1_i + z1_i/sigma_i)(k2_i - z1_i/sigma_i))``,
    positive inside the envelope.
    """
    sigma = np.asarray(sigma, float)
    r = np.asarray(z1, float) / sigma
    k1 = np.asarray(k1, float)
    k2 = np.asarray(k2, float)
    return (k1 + k2) / (2.0 * sigma * (k1 + r) * (k2 - r))


def transform_gain_from_S1(S1: ArrayLike, sigma: ArrayLike, k1: ArrayLike,
                           k2: ArrayLike) -> Array:
    """h_i of (21) written in S1: ``h_i = 2 cosh^2(S1_i) / (sigma_i (k1_i + k2_i))``.

    With z1 = sigma T(S1) from (18)-(19), ``(k1 + r)(k2 - r) = (k1+k2)^2 / (4 cosh^2 S1)``.
    This form stays finite for large |S1|, where z1/sigma rounds to a bound;
    ``tests/math/test_math_envelope.py`` checks that it equals :func:`transform_gain`.
    It also shows ``h_i >= 2 / (sigma_i (k1_i + k2_i))``, with equality at S1 = 0.
    """
    c = np.cosh(np.asarray(S1, float))
    width = np.asarray(k1, float) + np.asarray(k2, float)
    return 2.0 * c * c / (np.asarray(sigma, float) * width)


def psi_terms(
    sigma: ArrayLike, sigma_dot: ArrayLike, sigma_ddot: ArrayLike
) -> tuple[Array, Array]:
    """Psi = sigma_dot / sigma of eq. (22) and its time derivative (23).

    Returns the diagonals ``(Psi, Psi_dot)`` with
    ``Psi_dot = sigma_ddot / sigma - (sigma_dot / sigma)**2``.
    """
    sigma = np.asarray(sigma, float)
    psi = np.asarray(sigma_dot, float) / sigma
    return psi, np.asarray(sigma_ddot, float) / sigma - psi * psi


def s2_error(z1: ArrayLike, z2: ArrayLike, psi: ArrayLike) -> Array:
    """S2 = z2 - Psi z1, defined after eq. (22)."""
    return np.asarray(z2, float) - np.asarray(psi, float) * np.asarray(z1, float)
