"""Per-node JAX kernels: the only compiled code of the solver.

Everything the NLP needs from the problem's functions is per node: ``f``, ``L``, ``h`` and
their first and second derivatives with respect to ``w = [x, u]`` (``n_w`` entries). These
kernels are ``vmap``-ed over a **fixed chunk** of :data:`CHUNK` nodes and compiled once per
problem (per set of functions and parameter shapes; :func:`compile_kernels` does it up front);
a mesh of any size is evaluated chunk by chunk. So no mesh — and no step of a mesh
refinement — ever triggers a compilation; the mesh-level linear algebra (differentiation
matrices, quadrature, sparsity patterns) is NumPy in :mod:`jaxtraj.ocp._transcription`.

The kernels return dense per-node blocks (``n_x x n_w`` Jacobians, ``n_w x n_w`` Hessians);
the structural sparsity of those blocks is detected once per problem by evaluating them at
random points (:func:`block_patterns`) and only the structural nonzeros are handed on.

The path rows' derivatives are taken in the entries of ``w`` the rows depend on alone
(:attr:`NodeModel.path_vars`, detected the same way by :func:`node_model`): the UAV's obstacle
rows read the 2 or 3 position entries of the 17, so their Jacobian needs 3 forward passes
instead of 17 and their Hessian a 3 x 3 block. On forest (102 boxes per node) that took the
first-derivative kernel from 5.0 to 2.0 ms per 64 nodes and the second from 9.8 to 4.2 ms; orchard's
position-guess plans ran 13-18 % faster in the same IPOPT iterations.

The check locations between the nodes (:mod:`jaxtraj.ocp._checks`) carry path rows only, so
they have kernels of their own, :func:`path_values`, :func:`path_first` and :func:`path_second`:
no dynamics, no cost, and derivatives returned in the path variables alone (``n_path x n_pv``
and ``n_pv x n_pv`` per location, not ``n_w`` wide). In forest's PSM plan (213 check
locations at 33 nodes in its fourth solve) that took the check rows' share of the callbacks
from 5.1 to 3.6 s of a 161-iteration solve, in the same iterations.

A problem's path rows may take **per-point parameters** (:attr:`~jaxtraj.ocp.OCP.path_locals`):
NumPy computes them for each call's points (:meth:`NodeModel.locals_at`, which keeps the last
ones per shape), and every kernel maps them over the points beside ``w``. Their shapes past the
points' axis are fixed, so they compile nothing per mesh either. The UAV problem hands each
point its nearest boxes (:mod:`jaxtraj.uav`).
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ._problem import OCP

__all__ = ["CHUNK", "NodeModel", "node_model", "BlockPatterns", "block_patterns", "cached_block_patterns",
           "node_values", "node_first", "node_second", "path_values", "path_first", "path_second",
           "compilation_count", "compile_kernels"]  # fmt: skip

#: nodes per kernel call; a mesh of M nodes costs ceil(M / CHUNK) calls
CHUNK = 32


@dataclass(frozen=True)
class NodeModel:
    """The problem's node functions: the static (hashable) part of the compiled kernels."""

    dynamics: Callable
    running_cost: Callable
    path_constraints: Callable | None
    n_states: int
    n_controls: int
    n_path: int
    #: the entries of ``w`` the path rows depend on, ascending (``None``: all of them)
    path_vars: tuple[int, ...] | None = None
    #: per-point parameters of the path rows (:attr:`~jaxtraj.ocp.OCP.path_locals`), or ``None``
    path_locals: Callable | None = None

    def split(self, w):
        return w[: self.n_states], w[self.n_states :]

    def f(self, w, params):
        x, u = self.split(w)
        return self.dynamics(x, u, params)

    def cost(self, w, params):
        x, u = self.split(w)
        return self.running_cost(x, u, params)

    def path(self, w, params, local):
        """The path rows at one point, with its per-point parameters ``local`` (a dict, maybe empty)."""
        if self.path_constraints is None:
            return jnp.zeros((0,), dtype=w.dtype)
        x, u = self.split(w)
        return self.path_constraints(x, u, {**params, **local} if local else params)

    def locals_at(self, w: np.ndarray, params) -> dict:
        """Per-point parameters at ``w`` ``(M, n_w)``: arrays with a leading axis ``M`` (``{}``: none).

        The last result per shape of ``w`` is kept: IPOPT evaluates the values, the first and
        the second derivatives at the same points, and the nodes and the check locations in turn.
        """
        if self.path_locals is None or self.path_constraints is None:
            return {}
        key = (self.path_locals, w.shape)
        last = _LAST_LOCALS.get(key)
        if last is not None and last[1] is params and np.array_equal(last[0], w):
            return last[2]
        local = {k: np.asarray(v) for k, v in self.path_locals(w, params).items()}
        with _LOCALS_LOCK:  # solves in threads share the cache
            _LAST_LOCALS.pop(key, None)
            _LAST_LOCALS[key] = (w.copy(), params, local)
            while len(_LAST_LOCALS) > _KEPT_LOCALS:  # the oldest first
                del _LAST_LOCALS[next(iter(_LAST_LOCALS))]
        return local

    @property
    def path_indices(self) -> np.ndarray:
        """:attr:`path_vars` as an index array (every entry of ``w`` when it is ``None``)."""
        nw = self.n_states + self.n_controls
        return np.arange(nw) if self.path_vars is None else np.asarray(self.path_vars)

    def path_jacobian_in_vars(self, w, params, local):
        """``dh/dw`` in :attr:`path_indices` alone, ``(n_path, n_pv)``."""
        idx = self.path_indices
        return jax.jacfwd(lambda v: self.path(w.at[idx].set(v), params, local))(w[idx])

    def path_hessian_in_vars(self, w, mu, params, local):
        """The Hessian of ``mu . h`` in :attr:`path_indices` alone, ``(n_pv, n_pv)``."""
        idx = self.path_indices
        return jax.hessian(lambda v: mu @ self.path(w.at[idx].set(v), params, local))(w[idx])

    def path_jacobian(self, w, params, local):
        """``dh/dw`` ``(n_path, n_w)``: :meth:`path_jacobian_in_vars`, zero in the other entries."""
        sub = self.path_jacobian_in_vars(w, params, local)
        return jnp.zeros((self.n_path, w.shape[0]), w.dtype).at[:, self.path_indices].set(sub)

    def path_hessian(self, w, mu, params, local):
        """The Hessian ``(n_w, n_w)`` of ``mu . h``: :meth:`path_hessian_in_vars`, zero elsewhere."""
        idx = self.path_indices
        sub = self.path_hessian_in_vars(w, mu, params, local)
        return jnp.zeros((w.shape[0], w.shape[0]), w.dtype).at[np.ix_(idx, idx)].set(sub)


#: the last per-point parameters per (function, shape of ``w``): ``(w, params, local)``, at most
#: :data:`_KEPT_LOCALS` of them (a refinement loop meets many shapes)
_LAST_LOCALS: dict[tuple, tuple[np.ndarray, object, dict]] = {}
_KEPT_LOCALS = 8
_LOCALS_LOCK = threading.Lock()


def node_model(problem: OCP) -> NodeModel:
    """The problem's :class:`NodeModel`, with the ``w`` entries its path rows depend on."""
    full = NodeModel(
        problem.dynamics,
        problem.running_cost,
        problem.path_constraints,
        problem.n_states,
        problem.n_controls,
        problem.n_path,
        path_locals=problem.path_locals,
    )
    return replace(full, path_vars=_cached_path_vars(problem, full))


def _probe_points(problem: OCP, rng: np.random.Generator, n_probes: int) -> np.ndarray:
    """``n_probes`` random ``w`` ``(n_probes, n_w)``: standard normal times the variable scales."""
    scale = np.concatenate([problem.state_scale, problem.control_scale])
    return rng.standard_normal((n_probes, scale.size)) * scale


def _path_vars(problem: OCP, full: NodeModel, n_probes: int = 3, seed: int = 0) -> tuple[int, ...] | None:
    """The entries of ``w`` with a nonzero ``dh/dw`` of ``full`` (the model differentiated in all
    of them) at random points (:func:`_probe_points`, as :func:`block_patterns` probes), or
    ``None`` when that is all of them or there are no rows."""
    if problem.path_constraints is None or problem.n_path == 0:
        return None
    w = _probe_points(problem, np.random.default_rng(seed), n_probes)
    used = np.flatnonzero((path_first(full, w, problem.params) != 0).any(axis=(0, 1)))
    return None if used.size == w.shape[1] else tuple(int(k) for k in used)


_PATH_VARS: weakref.WeakKeyDictionary[OCP, tuple[int, ...] | None] = weakref.WeakKeyDictionary()


def _cached_path_vars(problem: OCP, full: NodeModel) -> tuple[int, ...] | None:
    if problem not in _PATH_VARS:
        _PATH_VARS[problem] = _path_vars(problem, full)
    return _PATH_VARS[problem]


@partial(jax.jit, static_argnums=0)
def _values(model: NodeModel, w, params, local):
    return (
        jax.vmap(model.f, in_axes=(0, None))(w, params),
        jax.vmap(model.cost, in_axes=(0, None))(w, params),
        jax.vmap(model.path, in_axes=(0, None, 0))(w, params, local),
    )


@partial(jax.jit, static_argnums=0)
def _first(model: NodeModel, w, params, local):
    f = jax.vmap(model.f, in_axes=(0, None))(w, params)
    jf = jax.vmap(jax.jacfwd(model.f), in_axes=(0, None))(w, params)
    cost, grad_cost = jax.vmap(jax.value_and_grad(model.cost), in_axes=(0, None))(w, params)
    jh = jax.vmap(model.path_jacobian, in_axes=(0, None, 0))(w, params, local)
    return f, jf, cost, grad_cost, jh


@partial(jax.jit, static_argnums=0)
def _second(model: NodeModel, w, cost_weight, dyn_weight, path_weight, params, local):
    def lagrangian(w_j, a_j, lam_j):
        return a_j * model.cost(w_j, params) + lam_j @ model.f(w_j, params)

    hess = jax.vmap(jax.hessian(lagrangian))(w, cost_weight, dyn_weight)
    hess = hess + jax.vmap(model.path_hessian, in_axes=(0, 0, None, 0))(w, path_weight, params, local)
    jf = jax.vmap(jax.jacfwd(model.f), in_axes=(0, None))(w, params)
    grad_cost = jax.vmap(jax.grad(model.cost), in_axes=(0, None))(w, params)
    return hess, jf, grad_cost


@partial(jax.jit, static_argnums=0)
def _path_values(model: NodeModel, w, params, local):
    return (jax.vmap(model.path, in_axes=(0, None, 0))(w, params, local),)


@partial(jax.jit, static_argnums=0)
def _path_first(model: NodeModel, w, params, local):
    return (jax.vmap(model.path_jacobian_in_vars, in_axes=(0, None, 0))(w, params, local),)


@partial(jax.jit, static_argnums=0)
def _path_second(model: NodeModel, w, path_weight, params, local):
    return (jax.vmap(model.path_hessian_in_vars, in_axes=(0, 0, None, 0))(w, path_weight, params, local),)


def _pad_rows(a: np.ndarray, n_pad: int) -> np.ndarray:
    """``a`` with its last row repeated ``n_pad`` times."""
    return np.concatenate([a, np.repeat(a[-1:], n_pad, axis=0)])


def _chunked(kernel, model: NodeModel, per_node: list[np.ndarray], params) -> list[np.ndarray]:
    """Evaluate ``kernel(model, *chunk, params, local)`` over all nodes, CHUNK at a time.

    The first array is ``w`` (padded by repeating its last row, always a valid point), and so
    are the path rows' per-point parameters ``local`` (:meth:`NodeModel.locals_at`); the other
    arrays are multipliers (padded with zeros).
    """
    n = per_node[0].shape[0]
    n_pad = -n % CHUNK
    padded = [_pad_rows(per_node[0], n_pad)]
    padded += [np.concatenate([a, np.zeros((n_pad,) + a.shape[1:])]) for a in per_node[1:]]
    local = {k: _pad_rows(v, n_pad) for k, v in model.locals_at(per_node[0], params).items()}
    pieces = []
    for start in range(0, n + n_pad, CHUNK):
        chunk = [a[start : start + CHUNK] for a in padded]  # NumPy straight into the compiled kernel
        local_chunk = {k: v[start : start + CHUNK] for k, v in local.items()}
        pieces.append([np.asarray(o) for o in kernel(model, *chunk, params, local_chunk)])
    return [np.concatenate(parts)[:n] for parts in zip(*pieces)]


def node_values(model: NodeModel, w: np.ndarray, params) -> list[np.ndarray]:
    """``f (M, n_x)``, ``L (M,)``, ``h (M, n_path)`` at node variables ``w (M, n_w)``."""
    return _chunked(_values, model, [w], params)


def node_first(model: NodeModel, w: np.ndarray, params) -> list[np.ndarray]:
    """``f``, ``df/dw (M, n_x, n_w)``, ``L``, ``dL/dw (M, n_w)``, ``dh/dw (M, n_path, n_w)``."""
    return _chunked(_first, model, [w], params)


def node_second(model: NodeModel, w, cost_weight, dyn_weight, path_weight, params) -> list[np.ndarray]:
    """Hessians ``(M, n_w, n_w)`` of ``a_j L + lam_j . f + mu_j . h`` per node, and ``df/dw``, ``dL/dw``."""
    return _chunked(_second, model, [w, cost_weight, dyn_weight, path_weight], params)


def path_values(model: NodeModel, w: np.ndarray, params) -> np.ndarray:
    """``h (M, n_path)`` at ``w (M, n_w)``, without the dynamics and the cost."""
    return _chunked(_path_values, model, [w], params)[0]


def path_first(model: NodeModel, w: np.ndarray, params) -> np.ndarray:
    """``dh/dw`` in the path variables :attr:`NodeModel.path_indices` alone, ``(M, n_path, n_pv)``."""
    return _chunked(_path_first, model, [w], params)[0]


def path_second(model: NodeModel, w: np.ndarray, path_weight: np.ndarray, params) -> np.ndarray:
    """Hessians of ``mu_j . h`` in the path variables alone, ``(M, n_pv, n_pv)``, for ``mu (M, n_path)``."""
    return _chunked(_path_second, model, [w, path_weight], params)[0]


def compilation_count() -> int:
    """Compiled variants of the node kernels so far (for tests of the no-recompilation rule)."""
    kernels = (_values, _first, _second, _path_values, _path_first, _path_second)
    return sum(k._cache_size() for k in kernels)  # pyright: ignore[reportAttributeAccessIssue]


@dataclass(frozen=True)
class BlockPatterns:
    """Structural nonzeros of the per-node derivative blocks (index arrays into ``w``)."""

    dyn_rows: np.ndarray  # (n,) row (state component) of each nonzero of df/dw, plus the D diagonal
    dyn_cols: np.ndarray
    path_rows: np.ndarray  # nonzeros of dh/dw
    path_cols: np.ndarray
    hess_rows: np.ndarray  # lower-triangular nonzeros of the per-node Lagrangian Hessian
    hess_cols: np.ndarray
    time_cols: np.ndarray  # entries of w coupled to the break times in the Hessian
    path_hess_rows: np.ndarray  # nonzeros (both triangles) of the Hessian of mu . h alone
    path_hess_cols: np.ndarray


def block_patterns(problem: OCP, n_probes: int = 3, seed: int = 0) -> BlockPatterns:
    """Detect the structural sparsity of the per-node blocks by random probing.

    The kernels are evaluated at ``n_probes`` random ``(x, u)`` (standard normal, times the
    variable scales) with random multipliers; the union of their nonzeros is the pattern.
    Problems whose node functions branch (``jnp.where``) may need more probes.
    """
    model = node_model(problem)
    nx, nw = problem.n_states, problem.n_states + problem.n_controls
    rng = np.random.default_rng(seed)
    w = _probe_points(problem, rng, n_probes)
    _, jf, _, grad_cost, jh = node_first(model, w, problem.params)
    hess, _, _ = node_second(
        model,
        w,
        rng.standard_normal(n_probes),
        rng.standard_normal((n_probes, nx)),
        rng.standard_normal((n_probes, problem.n_path)),
        problem.params,
    )
    path_hess, _, _ = node_second(
        model, w, np.zeros(n_probes), np.zeros((n_probes, nx)), rng.standard_normal((n_probes, problem.n_path)),
        problem.params,
    )  # fmt: skip
    jf, jh, grad_l, hess, path_hess = ((np.asarray(a) != 0).any(axis=0) for a in (jf, jh, grad_cost, hess, path_hess))
    time_cols = np.flatnonzero(grad_l | jf.any(axis=0))
    jf[np.arange(nx), np.arange(nx)] = True  # the differentiation matrix diagonal lands here
    dyn_rows, dyn_cols = np.nonzero(jf)
    path_rows, path_cols = np.nonzero(jh.reshape(problem.n_path, nw))
    hess_rows, hess_cols = np.nonzero(np.tril(hess | hess.T))
    path_hess_rows, path_hess_cols = np.nonzero(path_hess | path_hess.T)
    return BlockPatterns(
        dyn_rows, dyn_cols, path_rows, path_cols, hess_rows, hess_cols, time_cols, path_hess_rows, path_hess_cols
    )


# Block patterns depend only on the problem's functions; detecting them compiles and runs the
# node kernels at random points, so keep them per problem (saves time only, never changes a result).
_PATTERNS: weakref.WeakKeyDictionary[OCP, BlockPatterns] = weakref.WeakKeyDictionary()


def cached_block_patterns(problem: OCP) -> tuple[BlockPatterns, float]:
    """The problem's block patterns and the seconds spent detecting them now (0 when cached)."""
    if problem in _PATTERNS:
        return _PATTERNS[problem], 0.0
    start = time.perf_counter()
    _PATTERNS[problem] = block_patterns(problem)
    return _PATTERNS[problem], time.perf_counter() - start


_COMPILED: weakref.WeakKeyDictionary[OCP, bool] = weakref.WeakKeyDictionary()


def compile_kernels(problem: OCP) -> float:
    """Compile (or load from the persistent cache) every node kernel of ``problem``, so that no
    solve of it on any mesh compiles anything: the values and the first and second derivatives
    at the nodes (the latter two through :func:`cached_block_patterns`, whose detection runs
    them), and with path rows the check locations' three kernels. Returns the seconds it took
    now (0 when done before for ``problem``).

    It may run in a thread beside other work: :func:`jaxtraj.uav.plan_trajectory` runs it
    beside the path's planning, whose first call compiles numba kernels. On a fresh machine each
    takes seconds; side by side, although both trace in Python under the interpreter lock, the
    first plan's process took 0.92x the time (``bench/results/README.md``, "startup")."""
    if problem in _COMPILED:
        return 0.0
    start = time.perf_counter()
    model = node_model(problem)
    cached_block_patterns(problem)
    w = _probe_points(problem, np.random.default_rng(0), 1)
    node_values(model, w, problem.params)
    if problem.n_path:
        path_values(model, w, problem.params)
        path_first(model, w, problem.params)
        path_second(model, w, np.ones((1, problem.n_path)), problem.params)
    _COMPILED[problem] = True
    return time.perf_counter() - start
