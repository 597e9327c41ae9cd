"""OCP + Mesh -> NLP: Chebyshev pseudospectral (element) transcription with sparse derivatives.

Decision vector ``z = [w_0, ..., w_{M-1}, T_1, ..., T_S]`` where ``w_j = [x_j, u_j]`` are
the state and control at the ``M`` distinct nodes of the mesh and ``T_k`` the break times
(``T_0 = 0`` is not a variable, ``T_S = t_f``). Segment ``k`` spans ``[T_{k-1}, T_k]`` with
duration ``h_k = T_k - T_{k-1}``; consecutive segments share their junction node, so state
and control are continuous by construction and no linking rows are needed.

Constraints ``g(z)``, in this order:

1. collocation defects, one block per collocation point ``p = (k, i)`` (junction nodes are
   collocated by both of their segments): ``sum_l D_k[i, l] x_{k,l} - h_k / 2 f(x_{k,i}, u_{k,i})``;
2. path constraints ``h(x_j, u_j)`` at every node;
3. for ``S > 1``, every segment keeps a share of the flight: ``h_k - min_fraction * T_S >= 0``
   (linear rows; they keep the break times ordered and stop a segment from collapsing to
   zero length, where its points would all sit at one instant).

Objective: ``sum_k h_k / 2 sum_i w^{CC}_{k,i} L(x_{k,i}, u_{k,i})`` (Clenshaw–Curtis weights).

Derivatives are exact (JAX, :mod:`jaxtraj.nodes`) and structurally sparse. The Jacobian
pattern is the constant differentiation-matrix entries, per-point ``n_x x n_w`` dynamics
blocks, the time columns and per-node path blocks; the Hessian of the Lagrangian is block
diagonal per node (``n_w x n_w``) plus the rows of the break times. Only those nonzeros are
handed to IPOPT; no dense Jacobian or Hessian of the whole NLP is formed.

The NLP works in scaled variables ``z = s * z_hat`` with ``s`` powers of two (exact), so
that fixed boundary values survive the scaling bit for bit; IPOPT's gradient-based scaling
takes care of the rows.

**No recompilation per mesh.** The only compiled code is the per-node kernels of
:mod:`jaxtraj.nodes` (fixed chunk shape, compiled once per problem); everything that depends
on the mesh — differentiation matrices, quadrature weights, the time border, the sparsity
patterns — is NumPy here. A new mesh costs its construction (milliseconds), never a compile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import chebyshev
from .mesh import Mesh
from .nodes import BlockPatterns, NodeModel, block_patterns, node_first, node_model, node_second, node_values
from .ocp import OCP

__all__ = ["NLP", "transcribe"]


@dataclass
class NLP:
    """The transcribed NLP in scaled variables ``z_hat = z / z_scale``.

    Attributes:
        problem, mesh: what was transcribed.
        n_variables, n_constraints: sizes.
        z_scale: variable scales (powers of two), shape ``(n_variables,)``.
        lower, upper: scaled variable bounds; fixed boundary values have ``lower == upper``.
        constraint_lower, constraint_upper: bounds of ``g``.
        jacobian_rows, jacobian_cols: Jacobian pattern (COO, unique entries).
        hessian_rows, hessian_cols: lower-triangular Hessian pattern (COO, unique entries).
        n_defects, n_path_rows: sizes of the first two constraint blocks.
    """

    problem: OCP
    mesh: Mesh
    model: NodeModel
    patterns: BlockPatterns
    arrays: dict
    n_variables: int
    n_constraints: int
    z_scale: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    constraint_lower: np.ndarray
    constraint_upper: np.ndarray
    jacobian_rows: np.ndarray
    jacobian_cols: np.ndarray
    hessian_rows: np.ndarray
    hessian_cols: np.ndarray
    n_defects: int
    n_path_rows: int

    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes

    def _split(self, z_hat: np.ndarray):
        """Node variables ``(M, n_w)``, break times ``(S,)`` and half durations per point ``(P,)``."""
        nw = self.problem.n_states + self.problem.n_controls
        z = np.asarray(z_hat, dtype=float) * self.z_scale
        w = z[: self.n_nodes * nw].reshape(self.n_nodes, nw)
        breaks = z[self.n_nodes * nw :]
        durations = np.diff(breaks, prepend=0.0)
        return w, breaks, durations, 0.5 * durations[self.arrays["point_segment"]]

    # -- evaluation (scaled variables), NumPy in, NumPy out -------------------------------
    def objective_and_constraints(self, z_hat: np.ndarray) -> tuple[float, np.ndarray]:
        a = self.arrays
        w, breaks, _, half_h = self._split(z_hat)
        f, cost, path = node_values(self.model, w, self.problem.params)
        node = a["point_node"]
        defects = a["diff"] @ w[:, : self.problem.n_states] - half_h[:, None] * f[node]
        objective = float(np.dot(half_h * a["quad_weight"], cost[node]))
        return objective, np.concatenate([defects.ravel(), path.ravel(), a["ordering"] @ breaks])

    def gradient_and_jacobian(self, z_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, pat = self.arrays, self.patterns
        w, breaks, _, half_h = self._split(z_hat)
        f, jf, cost, grad_cost, jh = node_first(self.model, w, self.problem.params)
        seg, node, qw = a["point_segment"], a["point_node"], a["quad_weight"]
        grad_w = (a["collect"] @ (half_h * qw))[:, None] * grad_cost
        d_duration = np.bincount(seg, 0.5 * qw * cost[node], minlength=breaks.size)
        grad = np.concatenate([grad_w.ravel(), d_duration - np.append(d_duration[1:], 0.0)]) * self.z_scale
        dyn = -half_h[:, None] * jf[node][:, pat.dyn_rows, pat.dyn_cols] + a["diff_diag"][:, None] * a["diagonal"]
        f_points = f[node]
        values = np.concatenate(
            [
                a["diff_offdiag_values"],
                dyn.ravel(),
                (-0.5 * f_points).ravel(),
                (0.5 * f_points[a["later_points"]]).ravel(),
                jh[:, pat.path_rows, pat.path_cols].ravel(),
                a["ordering_values"],
            ]
        )
        return grad, values * a["jac_scale"]

    def hessian(self, z_hat: np.ndarray, multipliers: np.ndarray, objective_factor: float) -> np.ndarray:
        a, pat = self.arrays, self.patterns
        nx = self.problem.n_states
        w, _, _, half_h = self._split(z_hat)
        lam = np.asarray(multipliers)[: self.n_defects].reshape(-1, nx)
        mu = np.asarray(multipliers)[self.n_defects : self.n_defects + self.n_path_rows].reshape(self.n_nodes, -1)
        node, qw = a["point_node"], a["quad_weight"]
        cost_weight = objective_factor * (a["collect"] @ (half_h * qw))
        dyn_weight = a["collect"] @ (-half_h[:, None] * lam)
        hess, jf, grad_cost = node_second(self.model, w, cost_weight, dyn_weight, mu, self.problem.params)
        # d^2 / (d h_k d w_j) of h_k/2 (sigma q L - lam . f): to T_k (+) and T_{k-1} (-)
        coupling = 0.5 * (objective_factor * qw[:, None] * grad_cost[node] - np.einsum("pc,pcw->pw", lam, jf[node]))
        coupling = coupling[:, pat.time_cols]
        cross_values = np.concatenate([coupling.ravel(), -coupling[a["later_points"]].ravel()])
        cross = np.bincount(a["cross_target"], weights=cross_values, minlength=a["n_cross"])
        return np.concatenate([hess[:, pat.hess_rows, pat.hess_cols].ravel(), cross]) * a["hess_scale"]

    # -- conversion -----------------------------------------------------------------------
    def pack(self, states: np.ndarray, controls: np.ndarray, break_times: np.ndarray) -> np.ndarray:
        """Scaled decision vector from node states ``(M, n_x)``, controls ``(M, n_u)`` and ``T_1..T_S``."""
        w = np.concatenate([np.asarray(states, float), np.asarray(controls, float)], axis=1)
        z = np.concatenate([w.ravel(), np.asarray(break_times, float)])
        return z / self.z_scale

    def unpack(self, z_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node states ``(M, n_x)``, controls ``(M, n_u)`` and break times ``(S + 1,)`` (with ``T_0 = 0``)."""
        w, breaks, _, _ = self._split(z_hat)
        nx = self.problem.n_states
        return w[:, :nx].copy(), w[:, nx:].copy(), np.concatenate([[0.0], breaks])

    def defects(self, z_hat: np.ndarray) -> np.ndarray:
        """Collocation defects ``D x - h/2 f``, shape ``(n_points, n_x)`` (state units)."""
        _, g = self.objective_and_constraints(z_hat)
        return g[: self.n_defects].reshape(-1, self.problem.n_states)

    def warm_up(self, z_hat: np.ndarray, exact_hessian: bool = True) -> None:
        """Compile (or fetch from cache) every kernel by evaluating it once at ``z_hat``."""
        self.objective_and_constraints(z_hat)
        self.gradient_and_jacobian(z_hat)
        if exact_hessian:
            self.hessian(z_hat, np.zeros(self.n_constraints), 1.0)


def transcribe(
    problem: OCP,
    mesh: Mesh,
    time_scale: float = 1.0,
    patterns: BlockPatterns | None = None,
    min_fraction: float = 1e-4,
) -> NLP:
    """Build the NLP of ``problem`` on ``mesh``: structure arrays, sparsity patterns, bounds.

    Args:
        problem: the OCP.
        mesh: segments and points.
        time_scale: typical final time (s), rounded to a power of two to scale the break times.
        patterns: per-node block patterns (detected with :func:`~jaxtraj.nodes.block_patterns` when ``None``).
        min_fraction: smallest share of ``t_f`` a segment may take (multi-segment meshes).
    """
    if not 0.0 <= min_fraction * mesh.n_segments < 1.0:
        raise ValueError(f"min_fraction must be in [0, 1/S) for S = {mesh.n_segments} segments, got {min_fraction}")
    nx, nu = problem.n_states, problem.n_controls
    nw = nx + nu
    patterns = block_patterns(problem) if patterns is None else patterns
    n_seg, n_nodes, n_points = mesh.n_segments, mesh.n_nodes, mesh.n_points
    offsets = mesh.offsets

    # ---- collocation points ---------------------------------------------------------------
    point_segment = np.concatenate([np.full(n, k) for k, n in enumerate(mesh.points)])
    point_node = np.concatenate([off + np.arange(n) for off, n in zip(offsets, mesh.points)])
    quad_weight = np.concatenate([chebyshev.clenshaw_curtis_weights(n) for n in mesh.points])
    blocks = [chebyshev.differentiation_matrix(n) for n in mesh.points]
    diff = sp.lil_matrix((n_points, n_nodes))
    p = 0
    for d, off in zip(blocks, offsets):
        n = d.shape[0]
        diff[p : p + n, off : off + n] = d
        p += n
    diff = diff.tocsr()
    diff_diag = np.concatenate([np.diag(d) for d in blocks])
    jac_r, jac_c, jac_v = [], [], []  # constant D off-diagonal entries, per point and state
    p = 0
    for d, off in zip(blocks, offsets):
        n = d.shape[0]
        for i in range(n):
            others = np.delete(np.arange(n), i)
            jac_r.append(np.repeat((p + i) * nx + np.arange(nx), others.size))
            jac_c.append(((off + others)[None, :] * nw + np.arange(nx)[:, None]).ravel())
            jac_v.append(np.tile(d[i, others], nx))
        p += n
    later_points = np.flatnonzero(point_segment >= 1)
    break_col = n_nodes * nw  # column of T_1

    # ---- Jacobian pattern, in the order of ``NLP.gradient_and_jacobian`` -----------------
    rows = [np.concatenate(jac_r)]
    cols = [np.concatenate(jac_c)]
    rows.append((np.arange(n_points)[:, None] * nx + patterns.dyn_rows[None, :]).ravel())
    cols.append((point_node[:, None] * nw + patterns.dyn_cols[None, :]).ravel())
    rows.append((np.arange(n_points)[:, None] * nx + np.arange(nx)[None, :]).ravel())
    cols.append(np.repeat(break_col + point_segment, nx))
    rows.append((later_points[:, None] * nx + np.arange(nx)[None, :]).ravel())
    cols.append(np.repeat(break_col + point_segment[later_points] - 1, nx))
    n_defects = n_points * nx
    n_path_rows = n_nodes * problem.n_path
    rows.append((n_defects + np.arange(n_nodes)[:, None] * problem.n_path + patterns.path_rows[None, :]).ravel())
    cols.append((np.arange(n_nodes)[:, None] * nw + patterns.path_cols[None, :]).ravel())
    ordering = np.zeros((0, n_seg))
    if n_seg > 1:
        ordering = np.eye(n_seg) - np.eye(n_seg, k=-1)
        ordering[:, -1] -= min_fraction
    order_r, order_c = np.nonzero(ordering)
    rows.append(n_defects + n_path_rows + order_r)
    cols.append(break_col + order_c)
    jacobian_rows = np.concatenate(rows).astype(np.int64)
    jacobian_cols = np.concatenate(cols).astype(np.int64)

    # ---- Hessian pattern (lower triangle), in the order of ``NLP.hessian`` --------------------
    h_rows = (np.arange(n_nodes)[:, None] * nw + patterns.hess_rows[None, :]).ravel()
    h_cols = (np.arange(n_nodes)[:, None] * nw + patterns.hess_cols[None, :]).ravel()
    tc = patterns.time_cols
    cross_r = np.concatenate(
        [np.repeat(break_col + point_segment, tc.size), np.repeat(break_col + point_segment[later_points] - 1, tc.size)]
    )
    cross_c = np.concatenate(
        [(point_node[:, None] * nw + tc[None, :]).ravel(), (point_node[later_points][:, None] * nw + tc[None, :]).ravel()]
    )
    n_cols_total = n_nodes * nw + n_seg
    cross_keys, cross_target = np.unique(cross_r * n_cols_total + cross_c, return_inverse=True)
    hessian_rows = np.concatenate([h_rows, cross_keys // n_cols_total]).astype(np.int64)
    hessian_cols = np.concatenate([h_cols, cross_keys % n_cols_total]).astype(np.int64)

    # ---- scaling and bounds ------------------------------------------------------------
    w_scale = np.concatenate([problem.state_scale, problem.control_scale])
    t_scale = 2.0 ** np.round(np.log2(max(time_scale, 1e-12)))
    z_scale = np.concatenate([np.tile(w_scale, n_nodes), np.full(n_seg, t_scale)])
    lower_w = np.tile(np.concatenate([problem.state_lower, problem.control_lower]), (n_nodes, 1))
    upper_w = np.tile(np.concatenate([problem.state_upper, problem.control_upper]), (n_nodes, 1))
    for node_idx, xs, us in ((0, problem.initial_state, problem.initial_control), (-1, problem.final_state, problem.final_control)):
        fixed = np.concatenate([xs, us])
        mask = ~np.isnan(fixed)
        lower_w[node_idx, mask] = fixed[mask]
        upper_w[node_idx, mask] = fixed[mask]
    tf_min, tf_max = problem.tf_bounds
    lower_t = np.zeros(n_seg)
    upper_t = np.full(n_seg, tf_max)
    lower_t[-1] = tf_min
    lower = np.concatenate([lower_w.ravel(), lower_t]) / z_scale
    upper = np.concatenate([upper_w.ravel(), upper_t]) / z_scale
    n_order = ordering.shape[0]
    constraint_lower = np.concatenate([np.zeros(n_defects), np.tile(problem.path_lower, n_nodes), np.zeros(n_order)])
    constraint_upper = np.concatenate(
        [np.zeros(n_defects), np.tile(problem.path_upper, n_nodes), np.full(n_order, np.inf)]
    )
    collect = sp.csr_matrix((np.ones(n_points), (point_node, np.arange(n_points))), shape=(n_nodes, n_points))
    arrays = {
        "point_segment": point_segment,
        "point_node": point_node,
        "quad_weight": quad_weight,
        "diff": diff,
        "diff_diag": diff_diag,
        "diagonal": (patterns.dyn_rows == patterns.dyn_cols).astype(float),
        "collect": collect,  # sums per-point values into their nodes
        "diff_offdiag_values": np.concatenate(jac_v),
        "later_points": later_points,
        "ordering": ordering,
        "ordering_values": ordering[order_r, order_c],
        "cross_target": cross_target.ravel(),
        "n_cross": int(cross_keys.size),
        "jac_scale": z_scale[jacobian_cols],
        "hess_scale": z_scale[hessian_rows] * z_scale[hessian_cols],
    }
    return NLP(
        problem=problem,
        mesh=mesh,
        model=node_model(problem),
        patterns=patterns,
        arrays=arrays,
        n_variables=z_scale.size,
        n_constraints=constraint_lower.size,
        z_scale=z_scale,
        lower=lower,
        upper=upper,
        constraint_lower=constraint_lower,
        constraint_upper=constraint_upper,
        jacobian_rows=jacobian_rows,
        jacobian_cols=jacobian_cols,
        hessian_rows=hessian_rows,
        hessian_cols=hessian_cols,
        n_defects=n_defects,
        n_path_rows=n_path_rows,
    )
