"""Chebyshev–Gauss–Lobatto (CGL) machinery on the reference interval [-1, 1].

Throughout the library "N points" means N nodes, i.e. a polynomial of degree N - 1
(the paper's "15 collocation points" is ``N = 15``). Nodes are in ascending order,
``tau_0 = -1 < ... < tau_{N-1} = 1``.

All functions here are plain NumPy: they build constant matrices once per mesh.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "nodes",
    "barycentric_weights",
    "differentiation_matrix",
    "clenshaw_curtis_weights",
    "interpolation_matrix",
    "interpolate",
    "interpolate_derivative",
]


def _check_points(n_points: int) -> int:
    if int(n_points) != n_points or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    return int(n_points)


def nodes(n_points: int) -> NDArray[np.float64]:
    """CGL nodes ``tau_j = -cos(pi j / (N-1))``, ascending, shape ``(N,)``.

    Computed as ``sin(pi (2j - n) / (2n))`` with ``n = N - 1``, which is exactly
    antisymmetric about 0 (Trefethen, *Spectral Methods in MATLAB*, ``chebfun``).
    """
    n = _check_points(n_points) - 1
    j = np.arange(n + 1)
    return np.sin(np.pi * (2 * j - n) / (2 * n))


def barycentric_weights(n_points: int) -> NDArray[np.float64]:
    """Barycentric weights of the CGL nodes, shape ``(N,)``: ``(-1)^j``, halved at the ends."""
    n = _check_points(n_points)
    w = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    w[0] *= 0.5
    w[-1] *= 0.5
    return w


def differentiation_matrix(n_points: int) -> NDArray[np.float64]:
    """Differentiation matrix ``D`` of shape ``(N, N)`` on the ascending CGL nodes.

    ``(D @ f)_i`` is the derivative at ``tau_i`` of the degree ``N-1`` interpolant of
    ``f``. Off-diagonal entries ``(w_j / w_i) / (tau_i - tau_j)`` use node differences
    computed from the trigonometric identity (no cancellation), and the diagonal is
    the negative row sum, so that ``D @ 1 = 0`` holds to rounding.
    """
    n = _check_points(n_points)
    theta = np.pi * np.arange(n) / (n - 1)
    # tau_k = -cos(theta_k), so tau_i - tau_j = 2 sin((theta_i+theta_j)/2) sin((theta_i-theta_j)/2)
    ti, tj = np.meshgrid(theta, theta, indexing="ij")
    diff = 2.0 * np.sin(0.5 * (ti + tj)) * np.sin(0.5 * (ti - tj))
    w = barycentric_weights(n)
    np.fill_diagonal(diff, 1.0)
    d = (w[None, :] / w[:, None]) / diff
    np.fill_diagonal(d, 0.0)
    np.fill_diagonal(d, -d.sum(axis=1))
    return d


def clenshaw_curtis_weights(n_points: int) -> NDArray[np.float64]:
    """Clenshaw–Curtis quadrature weights on the CGL nodes, shape ``(N,)``.

    ``weights @ f`` integrates the interpolant of ``f`` over [-1, 1] exactly; the
    weights sum to 2. Formula of Trefethen's ``clencurt`` (symmetric, so the node
    order does not matter).
    """
    n_pts = _check_points(n_points)
    n = n_pts - 1
    theta = np.pi * np.arange(n + 1) / n
    w = np.zeros(n + 1)
    interior = np.arange(1, n)
    v = np.ones(n - 1)
    if n % 2 == 0:
        w[0] = w[n] = 1.0 / (n**2 - 1)
        for k in range(1, n // 2):
            v -= 2.0 * np.cos(2 * k * theta[interior]) / (4 * k**2 - 1)
        v -= np.cos(n * theta[interior]) / (n**2 - 1)
    else:
        w[0] = w[n] = 1.0 / n**2
        for k in range(1, (n - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * theta[interior]) / (4 * k**2 - 1)
    w[interior] = 2.0 * v / n
    return w


def interpolation_matrix(n_points: int, tau: ArrayLike) -> NDArray[np.float64]:
    """Matrix ``P`` of shape ``(len(tau), N)`` with ``P @ f`` = interpolant at ``tau``.

    Barycentric formula of the second kind; rows for points that coincide with a
    node are the corresponding unit vectors. ``tau`` must lie in [-1, 1] (values
    outside extrapolate, which is allowed but ill-conditioned).
    """
    x = nodes(n_points)
    w = barycentric_weights(n_points)
    t = np.atleast_1d(np.asarray(tau, dtype=float))
    diff = t[:, None] - x[None, :]
    exact = diff == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = w[None, :] / diff
    hit = exact.any(axis=1)
    terms[hit] = exact[hit].astype(float)
    return terms / terms.sum(axis=1, keepdims=True)


def interpolate(values: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
    """Evaluate the interpolant of node values ``values`` (shape ``(N, ...)``) at ``tau`` (shape ``(K,)``).

    Returns shape ``(K, ...)``.
    """
    f = np.asarray(values, dtype=float)
    return np.tensordot(interpolation_matrix(f.shape[0], tau), f, axes=1)


def interpolate_derivative(values: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
    """Derivative with respect to ``tau`` of the interpolant of ``values`` at ``tau``.

    The derivative of the degree ``N-1`` interpolant is a polynomial of degree
    ``N-2`` whose node values are ``D @ values``; interpolating those is exact.
    """
    f = np.asarray(values, dtype=float)
    d = differentiation_matrix(f.shape[0])
    return interpolate(np.tensordot(d, f, axes=1), tau)
