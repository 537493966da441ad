"""Sig, the sign function, phi and the fixed-time sliding surface, eqs. (29)-(30)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def sig(x: ArrayLike, a: float) -> Array:
    """``Sig^a(x) = |x|^a sign(x)``, elementwise (Section 1.1, Notations).

    For a ratio of odd integers this is the real power ``x^a``; it is the
    form used for every fractional power in (24), (29), (41)-(43).
    """
    x = np.asarray(x, float)
    return np.abs(x) ** a * np.sign(x)


def sign(x: ArrayLike, width: float = 0.0) -> Array:
    """The sign function of (24), (41), optionally smoothed.

    ``width == 0`` gives the exact ``sign(x)`` (the paper); ``width > 0``
    gives ``tanh(x / width)``, a common boundary-layer substitute
    (docs/paper-notes.md).
    """
    x = np.asarray(x, float)
    if width > 0.0:
        return np.tanh(x / width)
    return np.sign(x)


def phi_coefficients(p2: int, q2: int, mu: float) -> tuple[float, float]:
    """l1 and l2 of the polynomial branch of (30).

    ``l1 = (2 - p2/q2) mu^(p2/q2 - 1)``, ``l2 = (p2/q2 - 1) mu^(p2/q2 - 2)``.
    They make phi continuous and continuously differentiable at ``|S1| = mu``.
    """
    r = p2 / q2
    return (2.0 - r) * mu ** (r - 1.0), (r - 1.0) * mu ** (r - 2.0)


def phi(S1: ArrayLike, p2: int, q2: int, mu: float) -> Array:
    """The switching function of eq. (30), elementwise.

    ``Sig^(p2/q2)(S1)`` for ``|S1| > mu`` and ``l1 S1 + l2 S1^2 sign(S1)`` for
    ``|S1| <= mu``.  The paper's extra condition on ``s1`` is dropped: the
    polynomial branch is taken iff ``|S1| <= mu`` (docs/paper-notes.md).
    """
    S1 = np.asarray(S1, float)
    l1, l2 = phi_coefficients(p2, q2, mu)
    a = np.abs(S1)
    return np.where(a <= mu, l1 * S1 + l2 * S1 * a, sig(S1, p2 / q2))


def phi_derivative(S1: ArrayLike, p2: int, q2: int, mu: float) -> Array:
    """D phi / d S1 of eq. (30), elementwise; finite everywhere.

    ``(p2/q2) |S1|^(p2/q2 - 1)`` for ``|S1| > mu`` and ``l1 + 2 l2 |S1|``
    otherwise.  Together with (23) it gives ``phi_dot = phi'(S1) H S2`` in (38).
    """
    S1 = np.asarray(S1, float)
    l1, l2 = phi_coefficients(p2, q2, mu)
    a = np.abs(S1)
    r = p2 / q2
    with np.errstate(divide="ignore"):
        outer = r * np.where(a > mu, a, mu) ** (r - 1.0)
    return np.where(a <= mu, l1 + 2.0 * l2 * a, outer)


def sliding_surface(
    S1: ArrayLike,
    S2: ArrayLike,
    hbar: ArrayLike,
    Lambda1: ArrayLike,
    Lambda2: ArrayLike,
    m2: int,
    n2: int,
    p2: int,
    q2: int,
    mu: float,
) -> Array:
    """The fixed-time sliding surface, eq. (29).

    ``s = S2 + Lambda1 Sig^(m2/n2)(S1) + Lambda2 phi(S1) - hbar`` with
    diagonal ``Lambda1``, ``Lambda2`` given by their diagonals.
    """
    return (
        np.asarray(S2, float)
        + np.asarray(Lambda1, float) * sig(S1, m2 / n2)
        + np.asarray(Lambda2, float) * phi(S1, p2, q2, mu)
        - np.asarray(hbar, float)
    )
