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

Derivatives are exact (JAX) and structurally sparse. The Jacobian pattern is the constant
differentiation-matrix entries, per-point ``n_x x n_w`` dynamics blocks, the time columns and
per-node path blocks; the Hessian of the Lagrangian is block diagonal per node (``n_w x n_w``)
plus the rows of the break times. The sparsity of the per-node blocks is detected once per
problem by evaluating the block derivatives at random points (an entry that is zero at
several random points of an analytic function is structurally zero). Only those nonzeros
are ever computed; no dense Jacobian or Hessian of the whole NLP is formed.

The NLP works in scaled variables ``z = s * z_hat`` with ``s`` powers of two (exact), so
that fixed boundary values survive the scaling bit for bit; IPOPT's gradient-based scaling
takes care of the rows.

**No recompilation per mesh.** The compiled kernels see every mesh-dependent array as an
argument, padded to *bucket* sizes (powers of two: nodes, collocation points, segments and
points per segment). Padding points carry zero weights and zero multipliers and are sliced
away, padding nodes copy the last node, so results are exactly those of the unpadded NLP,
while every mesh of the same buckets — most steps of a mesh refinement — reuses the same
compiled code. The parts whose size is the exact mesh (constant differentiation-matrix
entries, the break-time border, scatter into the unique Hessian pattern) are done in NumPy
around the kernels.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import chebyshev
from .mesh import Mesh
from .ocp import OCP

__all__ = ["NLP", "transcribe", "block_patterns", "BlockPatterns", "bucket"]


@dataclass(frozen=True)
class _Model:
    """The problem's node functions: the static (hashable) part of the compiled kernels."""

    dynamics: Callable
    running_cost: Callable
    path_constraints: Callable | None
    n_states: int
    n_controls: int
    n_path: int

    def split(self, w):
        return w[: self.n_states], w[self.n_states :]

    def f(self, w, params):
        x, u = self.split(w)
        return self.dynamics(x, u, params)

    def cost(self, w, params):
        x, u = self.split(w)
        return self.running_cost(x, u, params)

    def path(self, w, params):
        if self.path_constraints is None:
            return jnp.zeros((0,), dtype=w.dtype)
        x, u = self.split(w)
        return self.path_constraints(x, u, params)


@dataclass(frozen=True)
class BlockPatterns:
    """Structural nonzeros of the per-node derivative blocks (index arrays into ``w``)."""

    dyn_rows: np.ndarray  # (n,) row (state component) of each nonzero of df/dw, with the D diagonal
    dyn_cols: np.ndarray
    path_rows: np.ndarray  # nonzeros of dh/dw
    path_cols: np.ndarray
    hess_rows: np.ndarray  # lower-triangular nonzeros of the per-node Lagrangian Hessian
    hess_cols: np.ndarray
    time_cols: np.ndarray  # entries of w coupled to the break times in the Hessian


def block_patterns(problem: OCP, n_probes: int = 3, seed: int = 0) -> BlockPatterns:
    """Detect the structural sparsity of the per-node blocks by random probing.

    The derivatives are evaluated at ``n_probes`` random ``(x, u)`` (standard normal,
    times the variable scales) with random multipliers; the union of their nonzeros is
    the pattern. Problems whose node functions branch (``jnp.where``) may need more probes.
    """
    model = _model(problem)
    nx, nw = problem.n_states, problem.n_states + problem.n_controls
    rng = np.random.default_rng(seed)
    scale = np.concatenate([problem.state_scale, problem.control_scale])
    w = rng.standard_normal((n_probes, nw)) * scale
    lam = rng.standard_normal((n_probes, nx))
    mu = rng.standard_normal((n_probes, problem.n_path))
    jf, jh, grad_l, hess = (np.asarray(a) != 0 for a in _probe(model, w, lam, mu, problem.params))
    jf, jh, grad_l, hess = jf.any(0), jh.any(0).reshape(problem.n_path, nw), grad_l.any(0), hess.any(0)
    time_cols = np.flatnonzero(grad_l | jf.any(axis=0))
    jf[np.arange(nx), np.arange(nx)] = True  # the differentiation matrix diagonal lands here
    dyn_rows, dyn_cols = np.nonzero(jf)
    path_rows, path_cols = np.nonzero(jh)
    hess_rows, hess_cols = np.nonzero(np.tril(hess | hess.T))
    return BlockPatterns(dyn_rows, dyn_cols, path_rows, path_cols, hess_rows, hess_cols, time_cols)


@partial(jax.jit, static_argnums=0)
def _probe(model: "_Model", w, lam, mu, params):
    """Per-node derivative blocks at a batch of points (for :func:`block_patterns`)."""

    def one(w_, lam_, mu_):
        def lagrangian(v):
            return model.cost(v, params) + lam_ @ model.f(v, params) + mu_ @ model.path(v, params)

        return (
            jax.jacfwd(model.f)(w_, params),
            jax.jacfwd(model.path)(w_, params),
            jax.grad(model.cost)(w_, params),
            jax.hessian(lagrangian)(w_),
        )

    return jax.vmap(one)(w, lam, mu)


def _model(problem: OCP) -> _Model:
    return _Model(
        problem.dynamics,
        problem.running_cost,
        problem.path_constraints,
        problem.n_states,
        problem.n_controls,
        problem.n_path,
    )


# ----------------------------------------------------------------------------------------
# Kernels: pure functions of padded arrays; ``model`` is static, everything else traced.
# ``st`` is the dict of padded structure arrays built by ``transcribe``. They take the
# unscaled ``z`` (padded) and return padded blocks; ``NLP`` slices and scales them.
# ----------------------------------------------------------------------------------------


def bucket(n: int, minimum: int = 1) -> int:
    """Smallest power of two >= max(n, minimum): the padded size of a mesh dimension."""
    return 1 << (max(int(n), int(minimum), 1) - 1).bit_length()


def _unpack(model: _Model, z, st):
    """Node variables ``(M_b, n_w)``, break times ``(S_b,)`` and durations ``(S_b,)``."""
    n_seg = st["segment_ids"].shape[0]
    nw = model.n_states + model.n_controls
    n_nodes = (z.shape[0] - n_seg) // nw
    w = z[: n_nodes * nw].reshape(n_nodes, nw)
    breaks = z[n_nodes * nw :]
    durations = breaks - jnp.concatenate([jnp.zeros(1, z.dtype), breaks[:-1]])
    return w, breaks, durations


def _segment_sum(values, index, n):
    return jax.ops.segment_sum(values, index, num_segments=n)


@partial(jax.jit, static_argnums=0)
def _values_kernel(model: _Model, z, st, params):
    w, _, durations = _unpack(model, z, st)
    f = jax.vmap(model.f, in_axes=(0, None))(w, params)
    cost = jax.vmap(model.cost, in_axes=(0, None))(w, params)
    path = jax.vmap(model.path, in_axes=(0, None))(w, params)
    half_h = 0.5 * durations[st["point_segment"]]
    x = w[:, : model.n_states]
    dx = jnp.einsum("pl,plc->pc", st["diff_rows"], x[st["diff_index"]])
    defects = dx - half_h[:, None] * f[st["point_node"]]
    objective = jnp.sum(half_h * st["quad_weight"] * cost[st["point_node"]])
    return objective, defects, path


@partial(jax.jit, static_argnums=0)
def _derivatives_kernel(model: _Model, z, st, params):
    w, breaks, durations = _unpack(model, z, st)
    n_nodes, n_seg = w.shape[0], breaks.shape[0]
    f = jax.vmap(model.f, in_axes=(0, None))(w, params)
    jf = jax.vmap(jax.jacfwd(model.f), in_axes=(0, None))(w, params)
    cost, grad_cost = jax.vmap(jax.value_and_grad(model.cost), in_axes=(0, None))(w, params)
    jh = jax.vmap(jax.jacfwd(model.path), in_axes=(0, None))(w, params)
    seg, node, qw = st["point_segment"], st["point_node"], st["quad_weight"]
    half_h = 0.5 * durations[seg]

    node_weight = _segment_sum(half_h * qw, node, n_nodes)
    grad_w = node_weight[:, None] * grad_cost
    d_duration = _segment_sum(0.5 * qw * cost[node], seg, n_seg)
    grad_breaks = d_duration - jnp.concatenate([d_duration[1:], jnp.zeros(1, z.dtype)])

    diagonal = (st["dyn_rows"] == st["dyn_cols"]).astype(z.dtype)
    dyn_block = -half_h[:, None] * jf[node][:, st["dyn_rows"], st["dyn_cols"]] + st["diff_diag"][:, None] * diagonal
    return grad_w, grad_breaks, dyn_block, f[node], jh[:, st["path_rows"], st["path_cols"]]


@partial(jax.jit, static_argnums=0)
def _hessian_kernel(model: _Model, z, sigma, lam, mu, st, params):
    """Per-node Lagrangian Hessian blocks ``(M_b, n_hess)`` and break-time couplings ``(P_b, n_time)``."""
    w, _, durations = _unpack(model, z, st)
    n_nodes = w.shape[0]
    seg, node, qw = st["point_segment"], st["point_node"], st["quad_weight"]
    half_h = 0.5 * durations[seg]
    cost_weight = sigma * _segment_sum(half_h * qw, node, n_nodes)
    dyn_weight = _segment_sum(-half_h[:, None] * lam, node, n_nodes)

    def node_lagrangian(w_j, a_j, lam_j, mu_j):
        return a_j * model.cost(w_j, params) + lam_j @ model.f(w_j, params) + mu_j @ model.path(w_j, params)

    hess = jax.vmap(jax.hessian(node_lagrangian))(w, cost_weight, dyn_weight, mu)
    # d^2 / (d h_k d w_j) of h_k/2 (sigma q L - lam . f): T_k (+), T_{k-1} (-), mapped in NLP.hessian
    grad_cost = jax.vmap(jax.grad(model.cost), in_axes=(0, None))(w, params)[node]
    jf = jax.vmap(jax.jacfwd(model.f), in_axes=(0, None))(w, params)[node]
    coupling = 0.5 * (sigma * qw[:, None] * grad_cost - jnp.einsum("pc,pcw->pw", lam, jf))
    return hess[:, st["hess_rows"], st["hess_cols"]], coupling[:, st["time_cols"]]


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
        padded_sizes: ``(nodes, points, segments, points per segment)`` the kernels see.
    """

    problem: OCP
    mesh: Mesh
    model: _Model
    structure: dict[str, Any]
    constants: dict[str, np.ndarray]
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
    padded_sizes: tuple[int, int, int, int]

    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes

    # -- padding ----------------------------------------------------------------------------
    def _padded_z(self, z_hat: np.ndarray) -> jax.Array:
        nw = self.problem.n_states + self.problem.n_controls
        m, s = self.n_nodes, self.mesh.n_segments
        m_b, _, s_b, _ = self.padded_sizes
        z = np.asarray(z_hat, dtype=float) * self.z_scale
        w = z[: m * nw].reshape(m, nw)
        breaks = z[m * nw :]
        padded = np.concatenate(
            [w.ravel(), np.tile(w[-1], m_b - m), breaks, np.full(s_b - s, breaks[-1])]
        )
        return jnp.asarray(padded)

    def _padded_multipliers(self, multipliers: np.ndarray) -> tuple[jax.Array, jax.Array]:
        nx, n_path = self.problem.n_states, self.problem.n_path
        m_b, p_b, _, _ = self.padded_sizes
        lam = np.zeros((p_b, nx))
        lam[: self.mesh.n_points] = multipliers[: self.n_defects].reshape(-1, nx)
        mu = np.zeros((m_b, n_path))
        mu[: self.n_nodes] = multipliers[self.n_defects : self.n_defects + self.n_path_rows].reshape(self.n_nodes, n_path)
        return jnp.asarray(lam), jnp.asarray(mu)

    # -- evaluation (scaled variables), NumPy in, NumPy out -------------------------------
    def objective_and_constraints(self, z_hat: np.ndarray) -> tuple[float, np.ndarray]:
        z = self._padded_z(z_hat)
        obj, defects, path = _values_kernel(self.model, z, self.structure, self.problem.params)
        breaks = np.asarray(z_hat[self.n_nodes * (self.problem.n_states + self.problem.n_controls) :]) * self.z_scale[
            -self.mesh.n_segments :
        ]
        g = np.concatenate(
            [
                np.asarray(defects)[: self.mesh.n_points].ravel(),
                np.asarray(path)[: self.n_nodes].ravel(),
                self.constants["ordering_matrix"] @ breaks,
            ]
        )
        return float(obj), g

    def gradient_and_jacobian(self, z_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.constants
        grad_w, grad_breaks, dyn_block, f_points, jh = (
            np.asarray(a) for a in _derivatives_kernel(self.model, self._padded_z(z_hat), self.structure, self.problem.params)
        )
        p, m, s = self.mesh.n_points, self.n_nodes, self.mesh.n_segments
        grad = np.concatenate([grad_w[:m].ravel(), grad_breaks[:s]]) * self.z_scale
        f_points = f_points[:p]
        values = np.concatenate(
            [
                c["diff_offdiag_values"],
                dyn_block[:p].ravel(),
                (-0.5 * f_points).ravel(),
                (0.5 * f_points[c["later_points"]]).ravel(),
                jh[:m].ravel(),
                c["ordering_values"],
            ]
        )
        return grad, values * c["jac_scale"]

    def hessian(self, z_hat: np.ndarray, multipliers: np.ndarray, objective_factor: float) -> np.ndarray:
        c = self.constants
        lam, mu = self._padded_multipliers(np.asarray(multipliers))
        blocks, coupling = _hessian_kernel(
            self.model,
            self._padded_z(z_hat),
            jnp.asarray(objective_factor, dtype=float),
            lam,
            mu,
            self.structure,
            self.problem.params,
        )
        coupling = np.asarray(coupling)[: self.mesh.n_points]
        cross_values = np.concatenate([coupling.ravel(), -coupling[c["later_points"]].ravel()])
        cross = np.bincount(c["cross_target"], weights=cross_values, minlength=c["n_cross"])
        return np.concatenate([np.asarray(blocks)[: self.n_nodes].ravel(), cross]) * c["hess_scale"]

    # -- conversion -----------------------------------------------------------------------
    def pack(self, states: np.ndarray, controls: np.ndarray, break_times: np.ndarray) -> np.ndarray:
        """Scaled decision vector from node states ``(M, n_x)``, controls ``(M, n_u)`` and ``T_1..T_S``."""
        w = np.concatenate([np.asarray(states, float), np.asarray(controls, float)], axis=1)
        z = np.concatenate([w.ravel(), np.asarray(break_times, float)])
        return z / self.z_scale

    def unpack(self, z_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node states ``(M, n_x)``, controls ``(M, n_u)`` and break times ``(S + 1,)`` (with ``T_0 = 0``)."""
        z = np.asarray(z_hat) * self.z_scale
        nx, nw = self.problem.n_states, self.problem.n_states + self.problem.n_controls
        w = z[: self.n_nodes * nw].reshape(self.n_nodes, nw)
        return w[:, :nx].copy(), w[:, nx:].copy(), np.concatenate([[0.0], z[self.n_nodes * nw :]])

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
        patterns: per-node block patterns (detected with :func:`block_patterns` when ``None``).
        min_fraction: smallest share of ``t_f`` a segment may take (multi-segment meshes).
    """
    if not 0.0 <= min_fraction * mesh.n_segments < 1.0:
        raise ValueError(f"min_fraction must be in [0, 1/S) for S = {mesh.n_segments} segments, got {min_fraction}")
    nx, nu = problem.n_states, problem.n_controls
    nw = nx + nu
    patterns = block_patterns(problem) if patterns is None else patterns
    n_seg, n_nodes, n_points = mesh.n_segments, mesh.n_nodes, mesh.n_points
    offsets = mesh.offsets
    m_b, p_b, s_b, n_b = bucket(n_nodes, 16), bucket(n_points, 16), bucket(n_seg), bucket(max(mesh.points), 16)

    # ---- collocation points (padded: extra points have zero weights and rows) -----------
    point_segment = np.zeros(p_b, dtype=np.int64)
    point_node = np.full(p_b, n_nodes - 1, dtype=np.int64)
    quad_weight = np.zeros(p_b)
    diff_rows = np.zeros((p_b, n_b))
    diff_index = np.repeat(point_node[:, None], n_b, axis=1)
    diff_diag = np.zeros(p_b)
    jac_r, jac_c, jac_v = [], [], []  # constant D off-diagonal entries
    p = 0
    for k, (n, off) in enumerate(zip(mesh.points, offsets)):
        d = chebyshev.differentiation_matrix(n)
        point_segment[p : p + n] = k
        point_node[p : p + n] = off + np.arange(n)
        quad_weight[p : p + n] = chebyshev.clenshaw_curtis_weights(n)
        diff_rows[p : p + n, :n] = d
        diff_index[p : p + n, :n] = off + np.arange(n)
        diff_index[p : p + n, n:] = (off + np.arange(n))[:, None]
        diff_diag[p : p + n] = np.diag(d)
        for i in range(n):
            others = np.delete(np.arange(n), i)
            for c in range(nx):
                jac_r.append(np.full(others.size, (p + i) * nx + c))
                jac_c.append((off + others) * nw + c)
                jac_v.append(d[i, others])
        p += n
    seg_real, node_real = point_segment[:n_points], point_node[:n_points]
    later_points = np.flatnonzero(seg_real >= 1)
    break_col = n_nodes * nw  # column of T_1

    # ---- Jacobian pattern, in the order of ``NLP.gradient_and_jacobian`` -----------------
    rows = [np.concatenate(jac_r)]
    cols = [np.concatenate(jac_c)]
    rows.append((np.arange(n_points)[:, None] * nx + patterns.dyn_rows[None, :]).ravel())
    cols.append((node_real[:, None] * nw + patterns.dyn_cols[None, :]).ravel())
    rows.append((np.arange(n_points)[:, None] * nx + np.arange(nx)[None, :]).ravel())
    cols.append(np.repeat(break_col + seg_real, nx))
    rows.append((later_points[:, None] * nx + np.arange(nx)[None, :]).ravel())
    cols.append(np.repeat(break_col + seg_real[later_points] - 1, nx))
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
    # break-time couplings: point p couples T_{k(p)} (+) and, for k >= 1, T_{k(p)-1} (-) to w_{node(p)}
    tc = patterns.time_cols
    cross_r = np.concatenate(
        [np.repeat(break_col + seg_real, tc.size), np.repeat(break_col + seg_real[later_points] - 1, tc.size)]
    )
    cross_c = np.concatenate(
        [(node_real[:, None] * nw + tc[None, :]).ravel(), (node_real[later_points][:, None] * nw + tc[None, :]).ravel()]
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

    structure = {
        "point_segment": point_segment,
        "point_node": point_node,
        "segment_ids": np.arange(s_b),
        "quad_weight": quad_weight,
        "diff_rows": diff_rows,
        "diff_index": diff_index,
        "diff_diag": diff_diag,
        "dyn_rows": patterns.dyn_rows,
        "dyn_cols": patterns.dyn_cols,
        "path_rows": patterns.path_rows,
        "path_cols": patterns.path_cols,
        "hess_rows": patterns.hess_rows,
        "hess_cols": patterns.hess_cols,
        "time_cols": tc,
    }
    constants = {
        "diff_offdiag_values": np.concatenate(jac_v),
        "later_points": later_points,
        "ordering_matrix": ordering,
        "ordering_values": ordering[order_r, order_c],
        "cross_target": cross_target.ravel(),
        "n_cross": int(cross_keys.size),
        "jac_scale": z_scale[jacobian_cols],
        "hess_scale": z_scale[hessian_rows] * z_scale[hessian_cols],
    }
    return NLP(
        problem=problem,
        mesh=mesh,
        model=_model(problem),
        structure={k: jnp.asarray(v) for k, v in structure.items()},
        constants=constants,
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
        padded_sizes=(m_b, p_b, s_b, n_b),
    )
