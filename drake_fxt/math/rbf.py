"""Gaussian RBF network on a tensor grid, Section 2.3 eq. (14).

Only ``phi(Z)^T phi(Z)`` enters the controller (41) and the adaptive law (42).
For Gaussians ``phi_j(Z) = exp(-||Z - xi_j||^2 / eta^2)`` whose centres
``xi_j`` form a tensor grid ``C^d``, the sum of squares factorises exactly:

    sum_j phi_j(Z)^2 = prod_k sum_{c in C} exp(-2 (Z_k - c)^2 / eta^2)

which costs ``O(d |C|)`` instead of ``O(|C|^d)``.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def rbf_grid(centers_1d: ArrayLike, dim: int) -> Array:
    """All centres of the tensor grid ``centers_1d ** dim``, shape (|C|^dim, dim)."""
    c = np.asarray(centers_1d, float)
    return np.array(list(itertools.product(c, repeat=dim)), dtype=float)


def rbf_basis(Z: ArrayLike, centers: ArrayLike, eta: float) -> Array:
    """The basis vector phi(Z) of (14): ``exp(-||Z - xi_j||^2 / eta^2)`` for every centre.

    ``centers`` has shape (p, d).  This is the brute-force form, for tests
    and for controllers that need the whole vector.
    """
    d = np.asarray(centers, float) - np.asarray(Z, float)
    return np.exp(-np.sum(d * d, axis=-1) / (eta * eta))


def rbf_sq_norm_bruteforce(Z: ArrayLike, centers_1d: ArrayLike, eta: float) -> float:
    """``phi(Z)^T phi(Z)`` summed over every node of the grid (reference form)."""
    Z = np.asarray(Z, float)
    b = rbf_basis(Z, rbf_grid(centers_1d, Z.size), eta)
    return float(b @ b)


def rbf_sq_norm(Z: ArrayLike, centers_1d: ArrayLike, eta: ArrayLike) -> Array:
    """``phi(Z)^T phi(Z)`` by the exact factorisation, one value per width.

    Parameters
    ----------
    Z : array_like, shape (d,)
        Network input; here ``Z = [q; qdot]`` (docs/paper-notes.md).
    centers_1d : array_like, shape (c,)
        The 1-D centres whose ``d``-fold product is the grid.
    eta : float or array_like, shape (n,)
        Gaussian widths; joint ``i`` uses ``eta[i]``.

    Returns
    -------
    ndarray, shape like ``eta``
        ``prod_k sum_c exp(-2 (Z_k - c)^2 / eta^2)`` for each width.
    """
    Z = np.asarray(Z, float)
    c = np.asarray(centers_1d, float)
    eta = np.asarray(eta, float)
    d2 = (Z[:, None] - c[None, :]) ** 2  # (d, c)
    scale = -2.0 / (eta * eta)  # shape like eta
    terms = np.exp(np.multiply.outer(scale, d2))  # eta.shape + (d, c)
    return np.prod(np.sum(terms, axis=-1), axis=-1)
