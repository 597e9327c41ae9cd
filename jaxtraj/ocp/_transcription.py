"""OCP + Mesh -> NLP: Chebyshev pseudospectral (element) transcription with sparse derivatives.

Decision vector ``z = [w_0, ..., w_{M-1}, y_0, ..., y_{L-1}, theta]``: ``w_j = [x_j, u_j]`` at the
``M`` distinct nodes (consecutive segments share their junction node, so state and control are
continuous by construction), ``y_l`` the lifted variables of the ``L`` check locations, and
``theta`` the time variables, whose linear map gives the break times, ``T = B theta``:

* fixed fractions (default): ``T_k = F_k t_f``, as in GPOPS-II and dymos; with ``S > 1``
  segments ``theta = [h_1, ..., h_S, t_f]``, each duration tied to ``t_f`` by a linear row, so
  that no Jacobian column is dense;
* free break times (``Mesh(free_breaks=True)``): ``theta = [T_1, ..., T_S]``, each segment
  keeping ``min_fraction`` of the flight. Not the default: the optimiser collapses segments,
  which ill-conditions the differentiation matrices.

Rows of ``g(z)``, in order: (1) collocation defects ``sum_l D_k[i, l] x_{k,l} - h_k / 2 f``;
(2) path rows at the nodes of the row mask, within :attr:`OCP.nlp_path_bounds
<jaxtraj.OCP.nlp_path_bounds>`; (3) check rows ``h_r(y_l)`` between the nodes
(:mod:`jaxtraj.ocp._checks`); (4) lifting rows ``y_l - sum_j l_j(tau) w_{k,j}[lifted] = 0``, so a
check location's interpolation weights appear once, not once per check row; (5) bound rows on
the interpolant between the nodes, linear with constant entries; (6) for ``S > 1``, the time
rows. Objective: ``sum_k h_k / 2 sum_i w^{CC}_{k,i} L(x_{k,i}, u_{k,i}) + rho T_S``
(Clenshaw–Curtis weights).

Derivatives are exact (JAX, :mod:`jaxtraj.ocp._kernels`) and only their structural nonzeros
reach IPOPT; no dense Jacobian or Hessian is formed. Variables are scaled by powers of two
(exact), so fixed boundary values survive the scaling bit for bit. Only the per-node kernels are
compiled (once per problem); everything that depends on the mesh is NumPy here, so a new mesh
never compiles. Measurements: ``docs/design-decisions.md``, "The transcription".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import chebyshev
from ._checks import CheckPoints
from ._kernels import (
    BlockPatterns,
    NodeModel,
    block_patterns,
    node_first,
    node_model,
    node_second,
    node_values,
    path_first,
    path_second,
    path_values,
)
from ._mesh import Mesh
from ._problem import OCP

__all__ = ["NLP", "NLPArrays", "transcribe"]


@dataclass(frozen=True)
class NLPArrays:
    """The mesh-dependent constants of an :class:`NLP` (NumPy; built once per mesh by
    :func:`transcribe`). ``P`` collocation points, ``M`` nodes, ``S`` segments, ``C`` check rows.

    Attributes:
        point_segment: segment of each collocation point ``(P,)``.
        point_node: node of each collocation point ``(P,)``.
        quad_weight: Clenshaw–Curtis weight of each point in its segment ``(P,)``.
        diff: differentiation matrices, points x nodes, sparse ``(P, M)``.
        diff_diag: their diagonal ``(P,)`` (part of the dynamics block).
        diagonal: 1 where a dynamics-block entry is a diagonal one ``(n_dyn,)``.
        collect: sums per-point values into their nodes, sparse ``(M, P)``.
        diff_offdiag_values: the constant off-diagonal Jacobian entries of ``diff``.
        break_map: ``T_1..T_S = break_map @ theta`` ``(S, n_theta)``.
        duration_map: ``h = duration_map @ theta`` ``(S, n_theta)``.
        theta_map: ``theta = theta_map @ T_1..T_S`` ``(n_theta, S)`` (to pack a point).
        time_entry_point: point of each (point, time variable) Jacobian entry.
        time_entry_var: time variable of each such entry.
        time_entry_coef: ``d h / d theta`` of each such entry.
        time_rows: the linear rows of the time variables ``(R, n_theta)``: the segment shares
            (free break times) or the durations' ties to ``t_f`` (fixed fractions, ``S > 1``).
        time_rows_values: their nonzeros.
        path_entry_node: node of each node-path-row Jacobian entry.
        path_entry_row: path row of each such entry.
        path_entry_col: node variable of each such entry.
        check_interp: interpolation weights of the distinct check locations ``(L, M)``
            (several rows checked at one place share it, its lifted variables and one kernel
            evaluation).
        check_location: location of each check row ``(C,)``, an index into ``check_interp``.
        lifted: the node variables that the path rows read ``(n_y,)``, lifted at every location.
        check_entry: check row of each check-row Jacobian entry.
        check_entry_var: variable of each such entry, an index into the model's path variables
            (:attr:`~jaxtraj.ocp._kernels.NodeModel.path_indices`, which hold ``lifted``).
        lift_values: the constant Jacobian entries of the lifting rows.
        bound_entry_row: bound row of each bound-row Jacobian entry.
        bound_entry_col: node-variable column (into the flattened ``(M, n_w)`` nodes) of each.
        bound_values: the constant Jacobian entries (interpolation weights) of the bound rows.
        check_hess_entry: check location of each check-row Hessian entry.
        check_hess_a: first path-Hessian index of each such entry (into the path variables).
        check_hess_b: second path-Hessian index of each such entry.
        hess_target: Hessian nonzero that each raw Hessian value adds into.
        jac_scale: variable scale of each Jacobian nonzero's column.
        hess_scale: product of the variable scales of each Hessian nonzero.
    """

    point_segment: np.ndarray
    point_node: np.ndarray
    quad_weight: np.ndarray
    diff: sp.csr_matrix | sp.csr_array
    diff_diag: np.ndarray
    diagonal: np.ndarray
    collect: sp.csr_matrix
    diff_offdiag_values: np.ndarray
    break_map: np.ndarray
    duration_map: np.ndarray
    theta_map: np.ndarray
    time_entry_point: np.ndarray
    time_entry_var: np.ndarray
    time_entry_coef: np.ndarray
    time_rows: np.ndarray
    time_rows_values: np.ndarray
    path_entry_node: np.ndarray
    path_entry_row: np.ndarray
    path_entry_col: np.ndarray
    check_interp: np.ndarray
    check_location: np.ndarray
    lifted: np.ndarray
    check_entry: np.ndarray
    check_entry_var: np.ndarray
    lift_values: np.ndarray
    bound_entry_row: np.ndarray
    bound_entry_col: np.ndarray
    bound_values: np.ndarray
    check_hess_entry: np.ndarray
    check_hess_a: np.ndarray
    check_hess_b: np.ndarray
    hess_target: np.ndarray
    jac_scale: np.ndarray
    hess_scale: np.ndarray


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
        n_defects, n_path_rows, n_check_rows, n_lift_rows, n_bound_rows: sizes of the first five
            constraint blocks (the time rows follow).
        node_rows: the row mask ``(M, n_path)`` of the node path rows; checks: the check points;
        bound_checks: the bound rows' places (``row``: the node variable).
    """

    problem: OCP
    mesh: Mesh
    model: NodeModel
    patterns: BlockPatterns
    arrays: NLPArrays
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
    n_check_rows: int
    n_lift_rows: int
    node_rows: np.ndarray
    checks: CheckPoints
    n_bound_rows: int = 0
    bound_checks: CheckPoints = CheckPoints.empty()

    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes

    @property
    def tied_durations(self) -> bool:
        """The segment durations are variables, tied to ``t_f`` by the last ``S`` rows (fixed
        fractions, ``S > 1``)."""
        return self.arrays.theta_map.shape[0] > self.mesh.n_segments

    @property
    def theta_start(self) -> int:
        """Column of the first time variable (after the node variables and the lifted ones)."""
        return self.n_variables - self.arrays.theta_map.shape[0]

    def _split(self, z_hat: np.ndarray):
        """Node variables ``(M, n_w)``, time variables ``theta``, break times ``T_1..T_S`` ``(S,)``,
        half durations per point ``(P,)`` and the lifted variables ``(L, n_y)``."""
        a = self.arrays
        nw = self.problem.n_states + self.problem.n_controls
        z = np.asarray(z_hat, dtype=float) * self.z_scale
        w = z[: self.n_nodes * nw].reshape(self.n_nodes, nw)
        theta = z[self.theta_start :]
        durations = a.duration_map @ theta
        y = z[self.n_nodes * nw : self.theta_start].reshape(a.check_interp.shape[0], a.lifted.size)
        return w, theta, a.break_map @ theta, 0.5 * durations[a.point_segment], y

    def _located(self, w: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The variables at the check locations ``(L, n_w)`` (the interpolants', with the lifted
        entries the lifted variables ``y``) and the lifting rows' values ``(L, n_y)``."""
        a = self.arrays
        located = a.check_interp @ w
        lifting = y - located[:, a.lifted]
        located[:, a.lifted] = y
        return located, lifting

    # -- evaluation (scaled variables), NumPy in, NumPy out -------------------------------
    def objective_and_constraints(self, z_hat: np.ndarray) -> tuple[float, np.ndarray]:
        a = self.arrays
        w, theta, breaks, half_h, y = self._split(z_hat)
        f, cost, path = node_values(self.model, w, self.problem.params)
        node = a.point_node
        defects = a.diff @ w[:, : self.problem.n_states] - half_h[:, None] * f[node]
        objective = float(np.dot(half_h * a.quad_weight, cost[node])) + self.problem.time_weight * breaks[-1]
        rows = [defects.ravel(), path[self.node_rows]]
        if self.n_check_rows:
            located, lifting = self._located(w, y)
            check_path = path_values(self.model, located, self.problem.params)
            rows.append(check_path[a.check_location, self.checks.row])
            rows.append(lifting.ravel())
        if self.n_bound_rows:
            rows.append(
                np.bincount(a.bound_entry_row, a.bound_values * w.ravel()[a.bound_entry_col], self.n_bound_rows)
            )
        return objective, np.concatenate(rows + [a.time_rows @ theta])

    def gradient_and_jacobian(self, z_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, pat = self.arrays, self.patterns
        w, _, _, half_h, y = self._split(z_hat)
        f, jf, cost, grad_cost, jh = node_first(self.model, w, self.problem.params)
        seg, node, qw = a.point_segment, a.point_node, a.quad_weight
        grad_w = (a.collect @ (half_h * qw))[:, None] * grad_cost
        d_duration = np.bincount(seg, 0.5 * qw * cost[node], minlength=self.mesh.n_segments)
        d_theta = a.duration_map.T @ d_duration + self.problem.time_weight * a.break_map[-1]
        grad = np.concatenate([grad_w.ravel(), np.zeros(self.theta_start - w.size), d_theta]) * self.z_scale
        dyn = -half_h[:, None] * jf[node][:, pat.dyn_rows, pat.dyn_cols] + a.diff_diag[:, None] * a.diagonal
        f_points = f[node]
        values = np.concatenate(
            [
                a.diff_offdiag_values,
                dyn.ravel(),
                (-0.5 * a.time_entry_coef[:, None] * f_points[a.time_entry_point]).ravel(),
                jh[a.path_entry_node, a.path_entry_row, a.path_entry_col],
                self._check_jacobian(w, y),
                a.lift_values,
                a.bound_values,
                a.time_rows_values,
            ]
        )
        return grad, values * a.jac_scale

    def _check_jacobian(self, w: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Jacobian values of the check rows in their lifted variables, ``dh_r/dy`` per entry."""
        a = self.arrays
        if not self.n_check_rows:
            return np.zeros(0)
        jh = path_first(self.model, self._located(w, y)[0], self.problem.params)
        entry = a.check_entry
        return jh[a.check_location[entry], self.checks.row[entry], a.check_entry_var]

    def hessian(self, z_hat: np.ndarray, multipliers: np.ndarray, objective_factor: float) -> np.ndarray:
        a, pat = self.arrays, self.patterns
        nx = self.problem.n_states
        w, _, _, half_h, y = self._split(z_hat)
        lam = np.asarray(multipliers)[: self.n_defects].reshape(-1, nx)
        mu = np.zeros(self.node_rows.shape)
        mu[self.node_rows] = np.asarray(multipliers)[self.n_defects : self.n_defects + self.n_path_rows]
        node, qw = a.point_node, a.quad_weight
        cost_weight = objective_factor * (a.collect @ (half_h * qw))
        dyn_weight = a.collect @ (-half_h[:, None] * lam)
        hess, jf, grad_cost = node_second(self.model, w, cost_weight, dyn_weight, mu, self.problem.params)
        # d^2 / (d h_k d w_j) of h_k/2 (sigma q L - lam . f), times d h_k / d theta
        coupling = 0.5 * (objective_factor * qw[:, None] * grad_cost[node] - np.einsum("pc,pcw->pw", lam, jf[node]))
        coupling = coupling[:, pat.time_cols]
        raw = [
            hess[:, pat.hess_rows, pat.hess_cols].ravel(),
            (a.time_entry_coef[:, None] * coupling[a.time_entry_point]).ravel(),
        ]
        if self.n_check_rows:
            start = self.n_defects + self.n_path_rows
            nu = np.asarray(multipliers)[start : start + self.n_check_rows]
            n_places = a.check_interp.shape[0]
            weights = np.zeros((n_places, self.problem.n_path))
            np.add.at(weights, (a.check_location, self.checks.row), nu)
            located = self._located(w, y)[0]
            check_hess = path_second(self.model, located, weights, self.problem.params)
            raw.append(check_hess[a.check_hess_entry, a.check_hess_a, a.check_hess_b])
        values = np.bincount(a.hess_target, weights=np.concatenate(raw), minlength=self.hessian_rows.size)
        return values * a.hess_scale

    # -- conversion -----------------------------------------------------------------------
    def pack(self, states: np.ndarray, controls: np.ndarray, break_times: np.ndarray) -> np.ndarray:
        """Scaled decision vector from node states ``(M, n_x)``, controls ``(M, n_u)`` and ``T_1..T_S``
        (s; the time variables are ``theta_map @ T``: ``t_f``, and with fixed fractions and ``S > 1``
        the durations ``T_k - T_{k-1}`` before it)."""
        w = np.concatenate([np.asarray(states, float), np.asarray(controls, float)], axis=1)
        a = self.arrays
        lifted = (a.check_interp @ w)[:, a.lifted]  # the interpolants' values: the lifting rows hold
        z = np.concatenate([w.ravel(), lifted.ravel(), a.theta_map @ np.asarray(break_times, float)])
        return z / self.z_scale

    def unpack(self, z_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node states ``(M, n_x)``, controls ``(M, n_u)`` and break times ``(S + 1,)`` (with ``T_0 = 0``)."""
        w, _, breaks, _, _ = self._split(z_hat)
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


#: memory budget of one NLP (bytes), checked before anything is built (:func:`check_size`)
MAX_NLP_BYTES = 2 * 2**30


def _node_path_rows(problem: OCP, mesh: Mesh, node_rows: np.ndarray | None) -> int:
    """Path rows at the nodes: those of the mask ``node_rows``, or every imposed row at every node."""
    return problem.n_imposed * mesh.n_nodes if node_rows is None else int(np.sum(node_rows))


def nlp_bytes(problem: OCP, mesh: Mesh, *, node_rows: np.ndarray | None = None, check_rows: int = 0) -> int:
    """Estimated memory (bytes) of solving ``problem`` on ``mesh``, before anything is built.

    The dominant terms: the linear solver's fill of each segment's KKT block, which the dense
    differentiation matrix makes dense, ``8 (N_k n_w)^2`` per segment of ``N_k`` points, and the
    Jacobian triplets (16 bytes per nonzero): ``n_x N_k (N_k - 1)`` differentiation entries per
    segment, ``n_x n_w`` per collocation point, and at most ``n_w`` per node path row (those of the
    mask ``node_rows``; default every row at every node) and, as a bound, ``n_w`` per node of its
    segment for each of the ``check_rows`` (its location's lifting rows, were it the only row
    there, plus its own entries).
    """
    nx, nw = problem.n_states, problem.n_states + problem.n_controls
    jacobian = sum(nx * n * (n - 1) + n * nx * nw for n in mesh.points)
    jacobian += _node_path_rows(problem, mesh, node_rows) * nw + check_rows * nw * max(mesh.points)
    factor = sum((n * nw) ** 2 for n in mesh.points)
    return 8 * factor + 16 * jacobian


def check_size(problem: OCP, mesh: Mesh, *, node_rows: np.ndarray | None = None, check_rows: int = 0) -> None:
    """Raise ``ValueError`` when :func:`nlp_bytes` exceeds :data:`MAX_NLP_BYTES`, naming the mesh
    and the path rows, before any work (a 100 000-point segment would otherwise run for a minute
    and die allocating 75 GiB)."""
    need = nlp_bytes(problem, mesh, node_rows=node_rows, check_rows=check_rows)
    if need > MAX_NLP_BYTES:
        rows = _node_path_rows(problem, mesh, node_rows) + check_rows
        raise ValueError(
            f"the NLP would need about {need / 2**30:.3g} GiB (limit {MAX_NLP_BYTES / 2**30:g} GiB): "
            f"{mesh.n_segments} segment(s) of up to {max(mesh.points)} points, {rows} path rows "
            f"({problem.n_path} per node); use fewer points per segment (more segments) or fewer obstacles"
        )


def transcribe(
    problem: OCP,
    mesh: Mesh,
    time_scale: float = 1.0,
    patterns: BlockPatterns | None = None,
    min_fraction: float = 1e-4,
    node_rows: np.ndarray | None = None,
    checks: CheckPoints | None = None,
    bound_checks: CheckPoints | None = None,
) -> NLP:
    """Build the NLP of ``problem`` on ``mesh``: structure arrays, sparsity patterns, bounds.

    Args:
        problem: the OCP.
        mesh: segments and points.
        time_scale: typical final time (s), rounded to a power of two to scale the break times.
        patterns: per-node block patterns (detected with :func:`~jaxtraj.ocp._kernels.block_patterns` when ``None``).
        min_fraction: smallest share of ``t_f`` a segment may take (multi-segment meshes).
        node_rows: which path rows to impose at which node, boolean ``(M, n_path)``; ``None``: all.
        checks: path rows imposed between the nodes (:class:`~jaxtraj.ocp.CheckPoints`).
        bound_checks: state and control bounds imposed between the nodes
            (:class:`~jaxtraj.ocp.CheckPoints` whose ``row`` is the node variable ``i`` of ``w = [x, u]``).

    Rows without a finite bound (:attr:`~jaxtraj.ocp.OCP.path_imposed`) constrain nothing and are
    left out, of ``node_rows`` and ``checks`` alike.
    """
    checks = CheckPoints.empty() if checks is None else checks
    bound_checks = CheckPoints.empty() if bound_checks is None else bound_checks
    check_size(problem, mesh, node_rows=node_rows, check_rows=len(checks))
    if not 0.0 <= min_fraction * mesh.n_segments < 1.0:
        raise ValueError(f"min_fraction must be in [0, 1/S) for S = {mesh.n_segments} segments, got {min_fraction}")
    imposed = problem.path_imposed
    if node_rows is None:
        node_rows = np.ones((mesh.n_nodes, problem.n_path), dtype=bool)
    node_rows = np.asarray(node_rows, dtype=bool)
    if node_rows.shape != (mesh.n_nodes, problem.n_path):
        raise ValueError(f"node_rows must have shape ({mesh.n_nodes}, {problem.n_path}), got {node_rows.shape}")
    checks.validate(mesh, problem.n_path)
    bound_checks.validate(mesh, problem.n_states + problem.n_controls)
    keep = problem.bounded[bound_checks.row]  # a variable without a bound constrains nothing
    if not keep.all():
        bound_checks = CheckPoints(bound_checks.segment[keep], bound_checks.tau[keep], bound_checks.row[keep])
    node_rows = node_rows & imposed[None, :]
    keep = imposed[checks.row]
    if not keep.all():
        checks = CheckPoints(checks.segment[keep], checks.tau[keep], checks.row[keep])
    nx, nu = problem.n_states, problem.n_controls
    nw = nx + nu
    patterns = block_patterns(problem) if patterns is None else patterns
    n_seg, n_nodes, n_points = mesh.n_segments, mesh.n_nodes, mesh.n_points
    offsets = mesh.offsets

    # ---- collocation points ---------------------------------------------------------------
    point_segment, point_node = mesh.point_segment, mesh.point_node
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
    # time variables theta: T_1..T_S = break_map @ theta, durations = duration_map @ theta,
    # theta = theta_map @ T_1..T_S (for packing a point), linear time rows time_rows @ theta
    differences = np.eye(n_seg) - np.eye(n_seg, k=-1)  # h = differences @ T
    if mesh.free_breaks:
        break_map = np.eye(n_seg)
        theta_map = np.eye(n_seg)
    else:
        break_map = mesh.break_fractions()[1:, None]
        break_map[-1] = 1.0  # T_S = t_f exactly
        theta_map = np.eye(n_seg)[-1:]
    duration_map = differences @ break_map
    time_rows = np.zeros((0, break_map.shape[1]))
    if mesh.free_breaks and n_seg > 1:
        time_rows = duration_map - min_fraction * break_map[-1][None, :]
    elif n_seg > 1:  # segment durations as variables, tied to t_f by linear rows (see the docstring)
        shares = duration_map[:, 0]
        break_map = np.hstack([np.zeros((n_seg, n_seg)), break_map])
        duration_map = np.hstack([np.eye(n_seg), np.zeros((n_seg, 1))])
        theta_map = np.vstack([differences, np.eye(n_seg)[-1:]])
        time_rows = np.hstack([np.eye(n_seg), -shares[:, None]])
    n_theta = break_map.shape[1]
    # every (collocation point, time variable) that its duration depends on
    time_entry_point, time_entry_var = np.nonzero(duration_map[point_segment])
    time_entry_coef = duration_map[point_segment[time_entry_point], time_entry_var]
    # check locations: distinct (segment, tau); each holds the lifted node variables (those the
    # path rows read), after the node variables and before theta
    n_check = len(checks)
    places, check_location = np.unique(np.column_stack([checks.segment, checks.tau]), axis=0, return_inverse=True)
    check_location = check_location.reshape(-1).astype(np.int64)
    located = CheckPoints(places[:, 0].astype(np.int64), places[:, 1], np.zeros(len(places), np.int64))
    check_interp = located.interpolation(mesh)
    lifted = np.unique(patterns.path_cols).astype(np.int64)
    model = node_model(problem)
    path_vars = model.path_indices  # the check kernels' derivatives are in these entries alone
    if not np.isin(lifted, path_vars).all():
        raise ValueError("the block patterns' path columns are not all path variables of the problem's model")
    n_loc, n_y = len(located), lifted.size
    lift_of = np.full(nw, -1, dtype=np.int64)
    lift_of[lifted] = np.arange(n_y)
    lift_col = n_nodes * nw  # column of the first lifted variable
    break_col = lift_col + n_loc * n_y  # column of theta_0

    # ---- Jacobian pattern, in the order of ``NLP.gradient_and_jacobian`` -----------------
    rows = [np.concatenate(jac_r)]
    cols = [np.concatenate(jac_c)]
    rows.append((np.arange(n_points)[:, None] * nx + patterns.dyn_rows[None, :]).ravel())
    cols.append((point_node[:, None] * nw + patterns.dyn_cols[None, :]).ravel())
    rows.append((time_entry_point[:, None] * nx + np.arange(nx)[None, :]).ravel())
    cols.append(np.repeat(break_col + time_entry_var, nx))
    n_defects = n_points * nx
    n_path_rows = int(node_rows.sum())
    row_index = (np.cumsum(node_rows.ravel()) - 1).reshape(node_rows.shape)  # row of (node, r) in the block
    path_entry_node, entry = np.nonzero(node_rows[:, patterns.path_rows])
    path_entry_row, path_entry_col = patterns.path_rows[entry], patterns.path_cols[entry]
    rows.append(n_defects + row_index[path_entry_node, path_entry_row])
    cols.append(path_entry_node * nw + path_entry_col)
    # check rows: the path pattern of their row, in their location's lifted variables y; the
    # lifting rows y_(l,i) - sum_j l_j(tau_l) w_(j,i) = 0 tie each lifted variable to its
    # segment's interpolant (see the module docstring); the check rows' Hessian entries are
    # those of the path Hessian in y, once per location (of the rows' multiplier-weighted sum)
    row_of = patterns.path_rows[None, :] == checks.row[:, None]  # (C, path-pattern entries)
    check_entry, entry = np.nonzero(row_of)
    check_col = patterns.path_cols[entry].astype(np.int64)
    rows.append(n_defects + n_path_rows + check_entry)
    cols.append(lift_col + check_location[check_entry] * n_y + lift_of[check_col])
    lift_row0 = n_defects + n_path_rows + n_check
    n_lift_rows = n_loc * n_y
    lift_r, lift_c, lift_v = [np.arange(n_lift_rows)], [lift_col + np.arange(n_lift_rows)], [np.ones(n_lift_rows)]
    for c in range(n_loc):
        k = located.segment[c]
        nodes = offsets[k] + np.arange(mesh.points[k])
        lift_r.append(np.repeat(c * n_y + np.arange(n_y), nodes.size))
        lift_c.append((nodes[None, :] * nw + lifted[:, None]).ravel())
        lift_v.append(np.tile(-check_interp[c, nodes], n_y))
    rows.append(lift_row0 + np.concatenate(lift_r))
    cols.append(np.concatenate(lift_c))
    lift_values = np.concatenate(lift_v)
    pa, pb = patterns.path_hess_rows, patterns.path_hess_cols
    triangle = lift_of[pa] >= lift_of[pb]
    hc_entry = np.repeat(np.arange(n_loc), int(triangle.sum()))
    hc_a, hc_b = np.tile(pa[triangle], n_loc), np.tile(pb[triangle], n_loc)
    hc_row = lift_col + hc_entry * n_y + lift_of[hc_a]
    hc_col = lift_col + hc_entry * n_y + lift_of[hc_b]
    # bound rows: the interpolation weights of their segment's nodes, in their variable's column
    n_bound = len(bound_checks)
    bound_interp = bound_checks.interpolation(mesh)
    bound_entry_row, bound_node = np.nonzero(bound_interp)
    bound_entry_col = bound_node * nw + bound_checks.row[bound_entry_row]
    bound_row0 = lift_row0 + n_lift_rows
    rows.append(bound_row0 + bound_entry_row)
    cols.append(bound_entry_col)
    order_r, order_c = np.nonzero(time_rows)
    rows.append(bound_row0 + n_bound + order_r)
    cols.append(break_col + order_c)
    jacobian_rows = np.concatenate(rows).astype(np.int64)
    jacobian_cols = np.concatenate(cols).astype(np.int64)

    # ---- Hessian pattern (lower triangle), in the order of ``NLP.hessian`` --------------------
    h_rows = (np.arange(n_nodes)[:, None] * nw + patterns.hess_rows[None, :]).ravel()
    h_cols = (np.arange(n_nodes)[:, None] * nw + patterns.hess_cols[None, :]).ravel()
    tc = patterns.time_cols
    cross_r = np.repeat(break_col + time_entry_var, tc.size)
    cross_c = (point_node[time_entry_point][:, None] * nw + tc[None, :]).ravel()
    n_cols_total = break_col + n_theta
    raw_rows = np.concatenate([h_rows, cross_r, hc_row]).astype(np.int64)
    raw_cols = np.concatenate([h_cols, cross_c, hc_col]).astype(np.int64)
    hess_keys, hess_target = np.unique(raw_rows * n_cols_total + raw_cols, return_inverse=True)
    hessian_rows, hessian_cols = hess_keys // n_cols_total, hess_keys % n_cols_total

    # ---- scaling and bounds ------------------------------------------------------------
    w_scale = np.concatenate([problem.state_scale, problem.control_scale])
    t_scale = 2.0 ** np.round(np.log2(max(time_scale, 1e-12)))
    z_scale = np.concatenate([np.tile(w_scale, n_nodes), np.tile(w_scale[lifted], n_loc), np.full(n_theta, t_scale)])
    lower_w = np.tile(np.concatenate([problem.state_lower, problem.control_lower]), (n_nodes, 1))
    upper_w = np.tile(np.concatenate([problem.state_upper, problem.control_upper]), (n_nodes, 1))
    for node_idx, xs, us in (
        (0, problem.initial_state, problem.initial_control),
        (-1, problem.final_state, problem.final_control),
    ):
        fixed = np.concatenate([xs, us])
        mask = ~np.isnan(fixed)
        lower_w[node_idx, mask] = fixed[mask]
        upper_w[node_idx, mask] = fixed[mask]
    tf_min, tf_max = problem.tf_bounds
    lower_t = np.zeros(n_theta)
    upper_t = np.full(n_theta, tf_max)
    if theta_map.shape[0] > n_seg:  # durations as variables: free; their rows keep them t_f's shares
        lower_t[:n_seg], upper_t[:n_seg] = -np.inf, np.inf
    lower_t[-1] = tf_min  # theta's last entry is T_S = t_f
    free_y = np.full(n_loc * n_y, np.inf)  # the interpolant between the nodes is not bounded
    lower = np.concatenate([lower_w.ravel(), -free_y, lower_t]) / z_scale
    upper = np.concatenate([upper_w.ravel(), free_y, upper_t]) / z_scale
    n_time_rows = time_rows.shape[0]
    time_upper = np.full(n_time_rows, np.inf if mesh.free_breaks else 0.0)
    node_row_of = np.nonzero(node_rows)[1]
    lifts, defect_bounds = np.zeros(n_lift_rows), np.zeros(n_defects)
    path_lower, path_upper = problem.nlp_path_bounds
    var_lower, var_upper = problem.variable_lower[bound_checks.row], problem.variable_upper[bound_checks.row]
    constraint_lower = np.concatenate(
        [defect_bounds, path_lower[node_row_of], path_lower[checks.row], lifts, var_lower, np.zeros(n_time_rows)]
    )
    constraint_upper = np.concatenate(
        [defect_bounds, path_upper[node_row_of], path_upper[checks.row], lifts, var_upper, time_upper]
    )
    collect = sp.csr_matrix((np.ones(n_points), (point_node, np.arange(n_points))), shape=(n_nodes, n_points))
    arrays = NLPArrays(
        point_segment=point_segment,
        point_node=point_node,
        quad_weight=quad_weight,
        diff=diff,
        diff_diag=diff_diag,
        diagonal=(patterns.dyn_rows == patterns.dyn_cols).astype(float),
        collect=collect,  # sums per-point values into their nodes
        diff_offdiag_values=np.concatenate(jac_v),
        break_map=break_map,
        duration_map=duration_map,
        theta_map=theta_map,
        time_entry_point=time_entry_point,
        time_entry_var=time_entry_var,
        time_entry_coef=time_entry_coef,
        time_rows=time_rows,
        time_rows_values=time_rows[order_r, order_c],
        path_entry_node=path_entry_node,
        path_entry_row=path_entry_row,
        path_entry_col=path_entry_col,
        check_interp=check_interp,
        check_location=check_location,
        lifted=lifted,
        check_entry=check_entry,
        check_entry_var=np.searchsorted(path_vars, check_col),
        lift_values=lift_values,
        bound_entry_row=bound_entry_row,
        bound_entry_col=bound_entry_col,
        bound_values=bound_interp[bound_entry_row, bound_node],
        check_hess_entry=hc_entry,
        check_hess_a=np.searchsorted(path_vars, hc_a),
        check_hess_b=np.searchsorted(path_vars, hc_b),
        hess_target=hess_target.ravel(),
        jac_scale=z_scale[jacobian_cols],
        hess_scale=z_scale[hessian_rows] * z_scale[hessian_cols],
    )
    return NLP(
        problem=problem,
        mesh=mesh,
        model=model,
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
        n_check_rows=n_check,
        n_lift_rows=n_lift_rows,
        node_rows=node_rows,
        checks=checks,
        n_bound_rows=n_bound,
        bound_checks=bound_checks,
    )
