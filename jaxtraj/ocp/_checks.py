"""Path constraints and bounds between the nodes: check points, row selection and the dense check.

Collocation imposes a path constraint ``h_lower <= h(x, u) <= h_upper`` only at the nodes; the
interpolating polynomials between them can leave the feasible set (a trajectory that cuts the
corner of an obstacle between two nodes). Three pieces close that gap:

* :class:`CheckPoints` are extra NLP rows ``h_r(w(tau_c))`` at points ``tau_c`` *between* the
  nodes of a segment, on its interpolant ``w(tau) = sum_j l_j(tau) w_j``. The interpolation
  weights ``l_j`` are constants of the mesh; the NLP holds the interpolant's value at each
  check location as lifted variables tied to the nodes by linear rows
  (:mod:`jaxtraj.ocp._transcription`), so each row has exact, sparse derivatives in those
  variables only, from path-only kernels (:func:`~jaxtraj.ocp._kernels.path_first`: no dynamics).
* A **row mask** ``(M, n_path)`` says which path rows the NLP imposes at which node, so rows far
  from their bound (an obstacle far from the trajectory) need not be in the NLP at all
  (:func:`near_rows`).
* :func:`dense_check` samples a solution's interpolants densely (``per_interval`` points per
  interval between nodes, with a local search around every sampled maximum), measures the
  largest excess of every row, and returns the places ``(t, row)`` where it exceeds a tolerance;
  the refinement loop imposes rows there and solves again (:mod:`jaxtraj.ocp._refine`). It
  checks the state and control bounds on the same samples (:func:`relative_bound_excess`, relative
  to each bound's size), and returns their places too: the loop imposes them as bound rows,
  :class:`CheckPoints` whose ``row`` is a node variable (:mod:`jaxtraj.ocp._transcription`).

Required rows live as ``(time, row)`` pairs (:class:`RequiredRows`), which carry over from one
mesh to the next; :meth:`RequiredRows.place` maps them onto a mesh, as a node row where a time
falls on a node (one row per place: a check point on a node would duplicate the node row and make
the constraint Jacobian rank deficient) and as a check point elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import chebyshev
from ._kernels import node_model, path_values
from ._mesh import Mesh
from ._problem import OCP
from ._solution import Solution, dense_times

__all__ = [
    "CheckPoints",
    "RequiredRows",
    "BoundExcess",
    "DenseCheck",
    "bound_interval_checks",
    "dense_check",
    "describe_bound",
    "interval_checks",
    "near_rows",
    "path_excess",
    "relative_bound_excess",
]

#: |tau - tau_node| below which a required time is taken to be that node
NODE_TOLERANCE = 1e-9
#: points of the local search around each sampled maximum (over +-1 sample spacing)
LOCAL_POINTS = 21
#: where in a node interval rows are placed besides at the maximum, when it exceeds the threshold
INTERVAL_FRACTIONS = (0.25, 0.5, 0.75)


@dataclass(frozen=True)
class CheckPoints:
    """Path-constraint rows imposed between nodes.

    Attributes:
        segment: segment of each check point, shape ``(C,)``.
        tau: its position in the segment, in ``(-1, 1)``, shape ``(C,)``.
        row: the path-constraint row (index into ``h``) imposed there, shape ``(C,)``.
    """

    segment: np.ndarray
    tau: np.ndarray
    row: np.ndarray

    def __post_init__(self) -> None:
        seg = np.asarray(self.segment, dtype=np.int64).reshape(-1)
        tau = np.asarray(self.tau, dtype=float).reshape(-1)
        row = np.asarray(self.row, dtype=np.int64).reshape(-1)
        if not seg.shape == tau.shape == row.shape:
            raise ValueError(f"check points need equal lengths, got {seg.shape}, {tau.shape}, {row.shape}")
        if np.any(~np.isfinite(tau) | (np.abs(tau) > 1.0)):
            raise ValueError("check point tau must lie in [-1, 1]")
        for name, value in (("segment", seg), ("tau", tau), ("row", row)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def empty(cls) -> CheckPoints:
        return cls(np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64))

    def __len__(self) -> int:
        return int(self.segment.size)

    def times(self, break_times: np.ndarray) -> np.ndarray:
        """Times (s) of the check points, shape ``(C,)``, for break times ``(S + 1,)``."""
        return Mesh.time_of(self.segment, self.tau, break_times)

    def merge(self, other: CheckPoints) -> CheckPoints:
        """These check points and ``other``'s, duplicates (same segment, ``tau`` and row) once."""
        seg = np.concatenate([self.segment, other.segment])
        tau = np.concatenate([self.tau, other.tau])
        row = np.concatenate([self.row, other.row])
        _, keep = np.unique(np.column_stack([seg, np.round(tau, 12), row]), axis=0, return_index=True)
        keep.sort()
        return CheckPoints(seg[keep], tau[keep], row[keep])

    def validate(self, mesh: Mesh, n_path: int) -> None:
        """Raise ``ValueError`` unless every segment and row index exists."""
        if len(self) and (self.segment.min() < 0 or self.segment.max() >= mesh.n_segments):
            raise ValueError(f"check point segments must be in [0, {mesh.n_segments}), got {self.segment.tolist()}")
        if len(self) and (self.row.min() < 0 or self.row.max() >= n_path):
            raise ValueError(f"check point rows must be in [0, {n_path}), got {self.row.tolist()}")

    def spaced(self, mesh: Mesh, gap: float) -> CheckPoints:
        """These check points less those within ``gap`` of an earlier one of the same row, or
        within ``gap / 2`` of a node, measured in widths of their node interval: rows beside each
        other or beside a node (where the node's own bound holds) make the active constraints
        degenerate, and the polynomial cannot bulge between them."""
        if not len(self):
            return self
        position = np.zeros(len(self))  # node interval index + the share of it
        for k in np.unique(self.segment):
            sel = np.flatnonzero(self.segment == k)
            nodes = chebyshev.nodes(mesh.points[k])
            i = np.clip(np.searchsorted(nodes, self.tau[sel], side="right") - 1, 0, nodes.size - 2)
            position[sel] = i + (self.tau[sel] - nodes[i]) / (nodes[i + 1] - nodes[i])
        share = position - np.floor(position)
        keep = np.flatnonzero((share >= gap / 2) & (share <= 1.0 - gap / 2))
        kept: list[int] = []
        for j in keep:
            same = [m for m in kept if self.segment[m] == self.segment[j] and self.row[m] == self.row[j]]
            if all(abs(position[m] - position[j]) >= gap for m in same):
                kept.append(int(j))
        kept_idx = np.asarray(kept, dtype=np.int64)
        return CheckPoints(self.segment[kept_idx], self.tau[kept_idx], self.row[kept_idx])

    def interpolation(self, mesh: Mesh) -> np.ndarray:
        """Interpolation weights ``(C, M)`` from the node values to the check points (zero outside
        each check's segment)."""
        out = np.zeros((len(self), mesh.n_nodes))
        for k in np.unique(self.segment):
            sel = np.flatnonzero(self.segment == k)
            n, off = mesh.points[k], mesh.offsets[k]
            out[sel, off : off + n] = chebyshev.interpolation_matrix(n, self.tau[sel])
        return out


@dataclass(frozen=True)
class RequiredRows:
    """Path rows that must be imposed at given times: ``times (R,)`` (s) and ``rows (R,)``."""

    times: np.ndarray
    rows: np.ndarray

    @classmethod
    def empty(cls) -> RequiredRows:
        return cls(np.zeros(0), np.zeros(0, np.int64))

    def __len__(self) -> int:
        return int(self.times.size)

    def add(self, times, rows) -> RequiredRows:
        """These rows together with ``(times, rows)``, duplicates removed."""
        t = np.concatenate([self.times, np.asarray(times, float).reshape(-1)])
        r = np.concatenate([self.rows, np.asarray(rows, np.int64).reshape(-1)])
        _, keep = np.unique(np.column_stack([np.round(t, 12), r]), axis=0, return_index=True)
        keep.sort()
        return RequiredRows(t[keep], r[keep])

    def place(self, mesh: Mesh, break_times: np.ndarray, node_mask: np.ndarray) -> tuple[np.ndarray, CheckPoints]:
        """Map onto ``mesh`` with ``break_times`` ``(S + 1,)``: the node mask ``(M, n_path)`` with the
        rows that fall on nodes switched on, and the check points of the others."""
        mask = np.array(node_mask, dtype=bool, copy=True)
        seg, tau = mesh.locate(self.times, break_times)
        on_node = np.zeros(len(self), dtype=bool)
        for k in np.unique(seg):
            sel = np.flatnonzero(seg == k)
            nodes = chebyshev.nodes(mesh.points[k])
            gap = np.abs(tau[sel, None] - nodes[None, :])
            nearest = gap.argmin(axis=1)
            hit = gap[np.arange(sel.size), nearest] < NODE_TOLERANCE
            mask[mesh.offsets[k] + nearest[hit], self.rows[sel[hit]]] = True
            on_node[sel[hit]] = True
        keys = np.column_stack([seg[~on_node], np.round(tau[~on_node], 12), self.rows[~on_node]])
        _, keep = np.unique(keys, axis=0, return_index=True)
        keep = np.flatnonzero(~on_node)[np.sort(keep)]
        return mask, CheckPoints(seg[keep], tau[keep], self.rows[keep])


def path_excess(problem: OCP, w: np.ndarray) -> np.ndarray:
    """How far each path row leaves its bounds at node variables ``w (K, n_w)``: shape ``(K, n_path)``,
    positive outside (constraint units), negative inside (minus the distance to the nearer bound)."""
    h = path_values(node_model(problem), np.asarray(w, float), problem.params)
    return np.maximum(problem.path_lower - h, h - problem.path_upper)


def interval_checks(
    problem: OCP,
    mesh: Mesh,
    break_times: np.ndarray,
    sample: Callable[[np.ndarray], np.ndarray],
    count: int,
    margin: float,
    always: np.ndarray | None = None,
) -> CheckPoints:
    """``count`` check points inside every node interval of ``mesh`` (equally spaced in ``tau``),
    each with the rows that ``sample`` comes within ``margin`` of their bound there (:func:`near_rows`).

    Args:
        problem: the OCP.
        mesh: the mesh.
        break_times: its break times ``(S + 1,)`` (s).
        sample: ``times (K,) -> node variables (K, n_w)``, e.g. the guess of the solve.
        count: points per interval (0: none).
        margin: constraint units.
        always: rows imposed at every check point whatever the margin, bool ``(n_path,)``.
    """
    if problem.n_path == 0:
        return CheckPoints.empty()
    return _near_checks(mesh, break_times, sample, count, lambda w: near_rows(problem, w, margin, always))


def bound_interval_checks(
    problem: OCP,
    mesh: Mesh,
    break_times: np.ndarray,
    sample: Callable[[np.ndarray], np.ndarray],
    count: int,
    margin: float,
) -> CheckPoints:
    """``count`` bound check points inside every node interval of ``mesh``, each with the
    variables (``row``: index into ``w = [x, u]``) that ``sample`` comes within ``margin`` of a
    bound there, relative to the bound's size (:func:`relative_bound_excess`)."""
    return _near_checks(mesh, break_times, sample, count, lambda w: relative_bound_excess(problem, w) > -margin)


def _near_checks(mesh: Mesh, break_times: np.ndarray, sample, count: int, near) -> CheckPoints:
    """The check points of :func:`interval_checks` and :func:`bound_interval_checks`: ``count``
    points inside every node interval, each with the rows that ``near(w (K, n_w)) -> bool (K, R)``
    picks there."""
    if count == 0:
        return CheckPoints.empty()
    inner = np.arange(1, count + 1) / (count + 1)
    segment, tau = [], []
    for k, n in enumerate(mesh.points):
        nodes = chebyshev.nodes(n)
        tau.append((nodes[:-1, None] + inner[None, :] * np.diff(nodes)[:, None]).ravel())
        segment.append(np.full(tau[-1].size, k))
    inside = CheckPoints(np.concatenate(segment), np.concatenate(tau), np.zeros(sum(map(len, tau)), np.int64))
    point, row = np.nonzero(near(sample(inside.times(break_times))))
    return CheckPoints(inside.segment[point], inside.tau[point], row)


def near_rows(problem: OCP, w: np.ndarray, margin: float, always=None) -> np.ndarray:
    """Row mask ``(K, n_path)``: rows within ``margin`` (constraint units) of a bound at ``w (K, n_w)``,
    or beyond it. Equality rows and the rows ``always`` (bool ``(n_path,)``) are always on;
    ``margin = inf`` switches every row on, except the rows without a finite bound (padding,
    :attr:`~jaxtraj.ocp.OCP.path_imposed`), which are always off."""
    imposed = problem.path_imposed
    if np.isinf(margin):
        return np.tile(imposed, (len(w), 1))
    on = problem.path_lower == problem.path_upper
    if always is not None:
        on = on | np.asarray(always, dtype=bool)
    return ((path_excess(problem, w) > -margin) | on[None, :]) & imposed[None, :]


@dataclass(frozen=True)
class BoundExcess:
    """The worst bound excess of a solution's interpolants.

    Attributes:
        variable: index into the node variables ``w = [x, u]``; name: its name.
        time: where (s); value: the interpolant's value there; bound: the bound it passes.
        relative: the excess over the bound's size (:attr:`~jaxtraj.ocp.OCP.bound_size`);
            negative: every bound holds by that much.
    """

    variable: int
    name: str
    time: float
    value: float
    bound: float
    relative: float

    def as_dict(self) -> dict[str, float | int | str]:
        return {
            "variable": self.name,
            "time": self.time,
            "value": self.value,
            "bound": self.bound,
            "relative": self.relative,
        }

    def __str__(self) -> str:
        return describe_bound(self.as_dict())


def describe_bound(worst: Mapping[str, Any]) -> str:
    """A worst bound excess in words, from :meth:`BoundExcess.as_dict` (as the JSON holds it)."""
    side = "<" if worst["value"] < worst["bound"] else ">"
    return (
        f"{worst['variable']} = {worst['value']:.4g} {side} {worst['bound']:.4g} at t = {worst['time']:.3g} s "
        f"({worst['relative']:+.2%} of its bound's size)"
    )


@dataclass(frozen=True)
class DenseCheck:
    """The dense check of one solution.

    Attributes:
        max_excess: largest path-row excess found on the interpolants (constraint units; <= 0
            means every row holds everywhere sampled); ``-inf`` without path constraints.
        times, rows: where rows exceeding the threshold should be imposed: per interval and
            row, at the largest excess and at :data:`INTERVAL_FRACTIONS` of the interval.
        bound_excess: largest state or control bound excess on the interpolants, relative to
            each bound's size (:attr:`~jaxtraj.ocp.OCP.bound_size`); ``-inf`` without bounds.
        bound_times, bound_vars: where bound rows should be imposed (s; node-variable indices),
            chosen as ``times`` and ``rows`` are.
        worst_bound: the largest bound excess itself (:class:`BoundExcess`), ``None`` without bounds.
    """

    max_excess: float
    times: np.ndarray
    rows: np.ndarray
    bound_excess: float = -np.inf
    bound_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_vars: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    worst_bound: BoundExcess | None = None


def relative_bound_excess(problem: OCP, w: np.ndarray) -> np.ndarray:
    """How far each node variable leaves its bounds at ``w (K, n_w)``, relative to the bound's
    size (:attr:`~jaxtraj.ocp.OCP.bound_size`): shape ``(K, n_w)``, positive outside, negative
    inside, ``-inf`` for variables without a finite bound."""
    w = np.asarray(w, float)
    with np.errstate(invalid="ignore"):  # inf - inf of an unbounded side
        excess = np.maximum(problem.variable_lower - w, w - problem.variable_upper)
    return np.where(problem.bounded[None, :], excess / problem.bound_size[None, :], -np.inf)


def _scan(solution, excess_at, per_interval: int, threshold: float):
    """The dense scan of one kind of row: ``excess_at(t (K,)) -> (K, R)``. Returns the largest
    excess, the places ``(times, rows)`` above ``threshold``, and the time and row of the maximum
    (see :func:`dense_check`)."""
    times = dense_times(solution.mesh, solution.break_times, per_interval)
    excess = excess_at(times)
    n_intervals = solution.mesh.n_points - solution.mesh.n_segments  # sum over segments of N_k - 1
    # sample index (n_intervals, R) of the largest excess per interval and row; the final
    # point t_f belongs to the last interval
    per = excess[:-1].reshape(n_intervals, per_interval, -1)
    best = per.argmax(axis=1) + (np.arange(n_intervals) * per_interval)[:, None]
    best[-1] = np.where(excess[-1] > excess[best[-1], np.arange(excess.shape[1])], times.size - 1, best[-1])
    best_excess = np.take_along_axis(excess, best, axis=0)
    # local search around each interval's largest excess and every sample above the threshold
    spacing = np.diff(times, append=times[-1])
    candidate = best_excess > threshold
    candidate[np.arange(n_intervals), best_excess.argmax(axis=1)] = True
    cand_i, cand_r = np.nonzero(candidate)
    found_t = times[best[cand_i, cand_r]]
    found_x = best_excess[cand_i, cand_r]
    width = np.maximum(spacing[best[cand_i, cand_r]], spacing[np.maximum(best[cand_i, cand_r] - 1, 0)])
    local_t = np.clip(
        found_t[:, None] + np.linspace(-1.0, 1.0, LOCAL_POINTS)[None, :] * width[:, None], 0.0, solution.tf
    )
    local_x = excess_at(local_t.ravel()).reshape(cand_i.size, LOCAL_POINTS, -1)[np.arange(cand_i.size), :, cand_r]
    pick = local_x.argmax(axis=1)
    local_best = local_x[np.arange(cand_i.size), pick]
    found_t = np.where(local_best > found_x, local_t[np.arange(cand_i.size), pick], found_t)
    found_x = np.maximum(found_x, local_best)
    top = int(np.argmax(found_x))
    max_excess = float(max(best_excess.max(), found_x[top]))
    hit = found_x > threshold
    # the maximum itself, and INTERVAL_FRACTIONS of its interval (one row where the maximum is
    # moves the bulge beside it on the next solve)
    starts, ends = times[cand_i[hit] * per_interval], times[(cand_i[hit] + 1) * per_interval]
    spread = starts[:, None] + np.asarray(INTERVAL_FRACTIONS)[None, :] * (ends - starts)[:, None]
    place_t = np.concatenate([found_t[hit], spread.ravel()])
    place_r = np.concatenate([cand_r[hit], np.repeat(cand_r[hit], len(INTERVAL_FRACTIONS))]).astype(np.int64)
    return max_excess, place_t, place_r, float(found_t[top]), int(cand_r[top])


def dense_check(
    solution: Solution,
    per_interval: int = 50,
    threshold: float = 0.0,
    bound_threshold: float | None = None,
    *,
    paths: bool = True,
) -> DenseCheck:
    """Sample ``solution``'s interpolants and find where its path rows and its state and control
    bounds are violated.

    Every interval between consecutive nodes gets ``per_interval`` equally spaced points. Around
    each interval's largest sampled excess, and around every sample above the threshold,
    :data:`LOCAL_POINTS` more points over one sample spacing either side locate the maximum
    itself. The rows (bounded variables) whose maximum exceeds the threshold are returned as
    ``(time, row)`` places: the maximum and :data:`INTERVAL_FRACTIONS` of its node interval.

    Args:
        solution: a :class:`~jaxtraj.ocp.Solution`.
        per_interval: samples per node interval (>= 2).
        threshold: path-row excess (constraint units) above which a place is returned.
        bound_threshold: bound excess (relative to the bound's size) above which a place is
            returned; ``None``: ``threshold``.
        paths: scan the path rows; ``False``: the bounds alone (``max_excess`` is then ``-inf``
            and no path places are returned), for a report that needs only them.
    """
    if per_interval < 2:
        raise ValueError(f"per_interval must be >= 2, got {per_interval}")
    problem = solution.problem
    bound_threshold = threshold if bound_threshold is None else bound_threshold

    def located(t: np.ndarray) -> np.ndarray:
        return np.concatenate([solution.state(t), solution.control(t)], axis=1)

    if paths and problem.n_path:
        max_excess, times, rows, _, _ = _scan(
            solution, lambda t: path_excess(problem, located(t)), per_interval, threshold
        )
    else:
        max_excess, times, rows = -np.inf, np.zeros(0), np.zeros(0, np.int64)
    bounded = np.flatnonzero(problem.bounded)
    if bounded.size == 0:
        return DenseCheck(max_excess, times, rows)
    b_max, b_times, b_rows, worst_t, worst_r = _scan(
        solution, lambda t: relative_bound_excess(problem, located(t))[:, bounded], per_interval, bound_threshold
    )
    var = int(bounded[worst_r])
    value = float(located(np.array([worst_t]))[0, var])
    lower, upper = problem.variable_lower[var], problem.variable_upper[var]
    bound = lower if abs(value - lower) < abs(value - upper) else upper
    worst = BoundExcess(var, problem.variable_names[var], worst_t, value, float(bound), b_max)
    return DenseCheck(max_excess, times, rows, b_max, b_times, bounded[b_rows], worst)
