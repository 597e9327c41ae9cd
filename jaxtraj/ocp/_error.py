"""Discretisation error of a solution between its nodes (paper Section III-C), vectorised in JAX.

For every interval ``[t_i, t_{i+1}]`` between consecutive nodes of every segment, the
absolute error is

    eps_a,i = max_c  integral_{t_i}^{t_{i+1}} | d p_x,c / dt - f_c(p_x(t), p_u(t)) | dt

with ``p_x``, ``p_u`` the segment's interpolating polynomials (barycentric, from
:mod:`jaxtraj.ocp.chebyshev`), integrated by composite Simpson's rule. The paper's
``N_simp = 10`` is read as 10 sub-intervals (11 points): composite Simpson needs an even
number of sub-intervals. The relative error of an interval is ``eps_a,i`` divided by the
mean ``eps_a`` of its segment (1 for a segment with no error at all), and the deflection is
``eps_r,i+1 - eps_r,i``, located at the node between the two intervals.

All intervals of all segments are evaluated at once: the interpolation and differentiation
weights of every Simpson point are one sparse matrix per mesh, and ``f`` runs through the
compiled per-node kernel of :mod:`jaxtraj.ocp._kernels` (no compilation per mesh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import chebyshev
from ._kernels import node_model, node_values
from ._mesh import Mesh
from ._solution import Solution

__all__ = ["ErrorReport", "SIMPSON_INTERVALS", "simpson_weights", "discretisation_error"]

SIMPSON_INTERVALS = 10


def simpson_weights(n_intervals: int) -> np.ndarray:
    """Composite Simpson weights on [0, 1] for ``n_intervals`` (even) sub-intervals, shape ``(n + 1,)``."""
    if n_intervals < 2 or n_intervals % 2:
        raise ValueError(f"composite Simpson needs an even number of sub-intervals >= 2, got {n_intervals}")
    w = np.ones(n_intervals + 1)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return w / (3.0 * n_intervals)


@dataclass(frozen=True)
class ErrorReport:
    """Per-interval errors of a solution.

    Attributes:
        absolute: per segment, ``eps_a`` of its ``N_k - 1`` intervals (state units x s).
        relative: per segment, ``eps_a / mean(eps_a)`` of its intervals.
        deflection: per segment, ``relative[i+1] - relative[i]`` (``N_k - 2``), at node ``i + 1``.
        interval_times: per segment, the ``(N_k - 1, 2)`` start and end times of its intervals (s).
        samples: times ``(K,)``, states ``(K, n_x)``, controls ``(K, n_u)`` at the Simpson points
            and their integration weights ``(K,)`` (s): ``weights @ g(samples)`` integrates g over [0, t_f].
    """

    absolute: list[np.ndarray]
    relative: list[np.ndarray]
    deflection: list[np.ndarray]
    interval_times: list[np.ndarray]
    sample_times: np.ndarray
    sample_states: np.ndarray
    sample_controls: np.ndarray
    sample_weights: np.ndarray

    @property
    def abs_max(self) -> float:
        """``eps_a,max`` over all intervals."""
        return float(max(a.max() for a in self.absolute))

    @property
    def rel_max(self) -> float:
        """``eps_r,max`` over all intervals."""
        return float(max(r.max() for r in self.relative))


def _sampling(mesh: Mesh, n_sub: int):
    """Sparse interpolation and d/dtau matrices ``(K, M)`` from node values to the Simpson points,
    each point's segment, interval index, tau, and Simpson weight in tau units (``dt = h/2 dtau``)."""
    frac = np.linspace(0.0, 1.0, n_sub + 1)
    s_w = simpson_weights(n_sub)
    interp, deriv, segment, interval, tau, weight = [], [], [], [], [], []
    first_interval = 0
    for k, (n, off) in enumerate(zip(mesh.points, mesh.offsets)):
        nodes = chebyshev.nodes(n)
        dtau = np.diff(nodes)
        t = (nodes[:-1, None] + frac[None, :] * dtau[:, None]).ravel()
        p = chebyshev.interpolation_matrix(n, t)
        block = np.zeros((t.size, mesh.n_nodes))
        block[:, off : off + n] = p
        interp.append(sp.csr_matrix(block))
        block[:, off : off + n] = p @ chebyshev.differentiation_matrix(n)
        deriv.append(sp.csr_matrix(block))
        segment.append(np.full(t.size, k))
        interval.append(first_interval + np.repeat(np.arange(n - 1), n_sub + 1))
        tau.append(t)
        weight.append((s_w[None, :] * dtau[:, None] / 2.0).ravel())
        first_interval += n - 1
    cat = np.concatenate
    return sp.vstack(interp).tocsr(), sp.vstack(deriv).tocsr(), cat(segment), cat(interval), cat(tau), cat(weight)


def discretisation_error(solution: Solution, n_simpson: int = SIMPSON_INTERVALS) -> ErrorReport:
    """The error evaluator of the paper on ``solution``'s interpolating polynomials.

    Args:
        solution: any solution (PSM or PSEM).
        n_simpson: Simpson sub-intervals per interval between nodes (even).
    """
    mesh, problem = solution.mesh, solution.problem
    nx = problem.n_states
    interp, deriv, seg, interval, tau, weight = _sampling(mesh, n_simpson)
    w = np.concatenate([solution.states, solution.controls], axis=1)
    h = np.diff(solution.break_times)[seg]
    samples = interp @ w
    dx = (deriv @ solution.states) * (2.0 / h)[:, None]
    f = node_values(node_model(problem), samples, problem.params)[0]
    sample_weights = weight * h
    integrand = np.abs(dx - f) * sample_weights[:, None]
    n_intervals = int(interval[-1]) + 1
    per_interval = np.zeros((n_intervals, nx))
    np.add.at(per_interval, interval, integrand)
    eps = per_interval.max(axis=1)
    node_times = mesh.node_times(solution.break_times)
    absolute, relative, deflection, interval_times = [], [], [], []
    start = 0
    for k, n in enumerate(mesh.points):
        a = eps[start : start + n - 1]
        mean = a.mean()
        r = a / mean if mean > 0 else np.ones_like(a)
        times = node_times[mesh.segment_nodes(k)]
        absolute.append(a)
        relative.append(r)
        deflection.append(np.diff(r))
        interval_times.append(np.column_stack([times[:-1], times[1:]]))
        start += n - 1
    sample_times = mesh.time_of(seg, tau, solution.break_times)
    return ErrorReport(
        absolute, relative, deflection, interval_times, sample_times, samples[:, :nx], samples[:, nx:], sample_weights
    )
