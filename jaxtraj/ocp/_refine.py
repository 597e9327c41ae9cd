"""Mesh refinement (paper Section III-C): PSM adds points, PSEM splits segments.

The method is a rule object (:mod:`jaxtraj.ocp._rules`). Each new mesh keeps the previous
solution's break times, starts from its interpolant and its multipliers mapped onto the new
mesh (``dual_warm_start``, :mod:`jaxtraj.ocp._warmstart`).

After every solve the interpolants are sampled at ``dense_per_interval`` points per node
interval. A path row or a state or control bound that comes within ``NEAR`` times its tolerance
of being broken is imposed at that time from then on, as a check row or a bound row between the
nodes (:mod:`jaxtraj.ocp._checks`; linear in the node values, so no kernel). Every solve also
imposes the rows and bounds its guess nears at ``interval_checks`` points inside every node
interval, and ``row_margin`` prunes node rows far from their bounds.

:func:`stop_rule` ends the loop with success only when (a) ``eps_a,max <= tolerance``, (b) IPOPT
converged, (c) no path row is exceeded by more than ``path_tolerance`` on the dense samples,
(d) no bound by more than ``bound_tolerance`` of its size, and (e) the objective has settled
against an earlier feasible solution on another mesh (:func:`objective_settled`). When (a) and
(b) hold but not (c) or (d), the same mesh is solved again with the new rows; when (a)-(d) hold
but not (e), the next mesh is the rule's :meth:`~jaxtraj.ocp.MeshRule.confirm`.
:func:`next_mesh` chooses the mesh otherwise.

Where we differ from the paper, and why: (d) and (e) are ours. The paper's error is the
residual of the dynamics, which vanishes on any mesh where the dynamics are linear in the
interpolated variables, so it cannot see a badly approximated control or a bound broken
between the nodes. ``settle=False`` with the paper's rules is the paper's stop rule. The
measurements behind each choice: ``docs/design-decisions.md``, "Mesh refinement".
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _interrupt
from ._checks import (
    CheckPoints,
    DenseCheck,
    RequiredRows,
    bound_interval_checks,
    dense_check,
    interval_checks,
    near_rows,
)
from ._error import SIMPSON_INTERVALS, ErrorReport, bound_junctions, discretisation_error
from ._guess import Guess, resolve_guess
from ._ipopt import DEFAULT_OPTIONS, IpoptIterate
from ._mesh import Mesh
from ._problem import OCP, integer_at_least
from ._results import StopReason
from ._rules import PSEM, MeshRule, check_method
from ._solution import Solution
from ._solve import solve

__all__ = [
    "RefinementSettings",
    "IterationRecord",
    "Refinement",
    "refine",
    "stop_rule",
    "next_mesh",
    "objective_settled",
    "divergence",
]

#: points every segment gets when a mesh within tolerance fails to converge twice (P_k's minimum)
MIN_ADDED = 3
#: closest two bound rows of one variable, in node-interval widths (:meth:`~jaxtraj.ocp.CheckPoints.spaced`)
BOUND_GAP = 1.0 / 32.0
#: ``t_f`` within this share of its upper bound, on two solves in a row, after a converged solve
#: under half of it, has run away from the optimum the loop was refining (:func:`divergence`)
DIVERGENCE_TF_BAND = 1e-2
#: an objective this many times the best converged one so far, on two solves in a row, is divergence
DIVERGENCE_OBJECTIVE_FACTOR = 10.0
#: a dense bound excess above this (relative to the bound's size), on two solves in a row, is divergence
DIVERGENCE_BOUND_EXCESS = 1.0
#: places within NEAR x path_tolerance of violating a row get it too (a row only where the
#: dense check finds a violation moves the violation to the next interval, solve after solve)
NEAR = 10.0


@dataclass(frozen=True)
class RefinementSettings:
    """Tolerances and limits of the refinement loop.

    Attributes:
        tolerance: ``eps`` on ``eps_a,max``.
        min_points, max_points: points per segment (a PSEM split gives each half at least
            ``min_points``; :func:`~jaxtraj.plan_trajectory` starts from ``min_points``).
        max_iterations: NLP solves at most.
        time_limit_s: wall-clock budget of the loop (also passed to IPOPT as ``max_wall_time``).
            Where it ends a run depends on the machine's speed.
        ipopt_budget: IPOPT iterations of all the loop's solves together (``None``: no budget);
            each solve gets what is left as ``max_iter`` (at most its own), and the loop stops
            with ``ipopt_budget`` once it is spent. Unlike the wall clock, it ends a run at the
            same iterate on every machine, so a study capped by it gives the same rows anywhere.
        n_simpson: Simpson sub-intervals of the error evaluator.
        dense_per_interval: samples per node interval of the dense path-constraint check.
        path_tolerance: largest path-row excess (constraint units) the stop rule accepts on the
            dense samples; for the UAV problem's obstacle rows 1e-3 is exactly 1 mm of clearance.
        check_points: add check rows where the dense check finds a violation, and the interval
            check points; ``False`` keeps the constraints at the nodes only (a violation between
            them then ends the loop).
        row_margin: from the second solve on, impose a node's path row only where the guess is
            within this distance (constraint units) of the row's bound, or the row is active (see
            the module docstring); ``inf`` imposes every row at every node; ``None`` (default):
            the problem's own ``path_margin`` (``inf`` unless it sets one).
        interval_checks: check points inside every node interval on every solve, with the path
            rows the guess comes within ``check_margin`` (constraint units; at most the row margin)
            of there, all of them on the first solve (see the module docstring); 0: none;
            ``None`` (default): the problem's own ``interval_checks`` (1 unless it sets one).
        dual_warm_start: start every solve after the first from the previous solution's
            multipliers, mapped onto the new mesh (:mod:`jaxtraj.ocp._warmstart`), not only its primal.
        bound_tolerance: largest state or control bound excess the stop rule accepts on the
            dense samples, relative to the bound's size (:attr:`~jaxtraj.ocp.OCP.bound_size`:
            ``upper - lower``, or the variable's scale for a one-sided bound); 1e-3 of the UAV's
            thrust range [0, 0.6] N is 0.6 mN.
        settle: the stop rule also asks for evidence that the optimum has converged, which the
            residual cannot give (a linear problem's residual vanishes on any mesh): the
            objective differs from that of the last earlier solution on another mesh which
            converged and passed the dense check by at most ``objective_tolerance``, relative to
            the larger of the two in magnitude; where no such solution exists yet, the mesh is
            refined once more to test it (:meth:`~jaxtraj.ocp.MeshRule.confirm`). ``False``: no
            such condition (the paper's stop rule, with :class:`~jaxtraj.ocp.PaperPoints`).
        objective_tolerance: that relative tolerance; ``None`` (default): ``tolerance`` (the
            UAV's 1e-2: the objective to 1 %; the check rows' placement alone moves a UAV
            plan's objective by up to 0.3 % on one mesh).
        divergence_stop: end the loop with ``DIVERGED`` as soon as :func:`divergence` finds the
            solves moving away from an optimum, rather than refining on to a limit.
    """

    tolerance: float = 1e-2
    min_points: int = 15
    max_points: int = 500
    max_iterations: int = 10
    time_limit_s: float = math.inf
    ipopt_budget: int | None = None
    n_simpson: int = SIMPSON_INTERVALS
    dense_per_interval: int = 50
    path_tolerance: float = 1e-3
    check_points: bool = True
    row_margin: float | None = None
    interval_checks: int | None = None
    check_margin: float = 2.0
    dual_warm_start: bool = True
    bound_tolerance: float = 1e-3
    objective_tolerance: float | None = None
    settle: bool = True
    divergence_stop: bool = True

    def __post_init__(self) -> None:
        for name in (
            "tolerance",
            "time_limit_s",
            "path_tolerance",
            "check_margin",
            "row_margin",
            "bound_tolerance",
            "objective_tolerance",
        ):
            value = getattr(self, name)
            if name in ("row_margin", "objective_tolerance") and value is None:
                continue  # the problem's own path_margin; the error tolerance
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{name} must be a number, got {value!r}")
        for name in ("check_points", "dual_warm_start", "settle", "divergence_stop"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"tolerance must be finite and positive, got {self.tolerance}")
        low = integer_at_least("min_points", self.min_points, 3)
        if low > integer_at_least("max_points", self.max_points, 3):
            raise ValueError(f"need 3 <= min_points <= max_points, got {self.min_points}, {self.max_points}")
        integer_at_least("max_iterations", self.max_iterations, 1)
        if not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")
        if self.ipopt_budget is not None:
            integer_at_least("ipopt_budget", self.ipopt_budget, 1)
        if integer_at_least("n_simpson", self.n_simpson, 2) % 2:
            raise ValueError(f"n_simpson must be even (Simpson's rule), got {self.n_simpson}")
        integer_at_least("dense_per_interval", self.dense_per_interval, 2)
        for name in ("path_tolerance", "bound_tolerance", "objective_tolerance"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and positive, got {value}")
        if self.interval_checks is not None:
            integer_at_least("interval_checks", self.interval_checks, 0)
        if not self.check_margin > 0:
            raise ValueError(f"check_margin must be positive, got {self.check_margin}")
        if self.row_margin is not None and not self.row_margin > 0:
            raise ValueError(f"row_margin must be positive, got {self.row_margin}")

    def checks_per_interval(self, problem: OCP) -> int:
        """The interval check points of every solve of ``problem``: :attr:`interval_checks`, or
        the problem's own ``interval_checks`` where that is ``None``."""
        return problem.interval_checks if self.interval_checks is None else int(self.interval_checks)


@dataclass(frozen=True, eq=False)
class IterationRecord:
    """One refinement iteration: the solution of its mesh, the solution's error and its dense
    path check; the table fields below are read from them.

    Attributes:
        solution: the solve (its mesh, IPOPT status, timings, :attr:`~jaxtraj.Solution.stats`).
        error: its :class:`~jaxtraj.ocp.ErrorReport`.
        check: its dense path-constraint check (:func:`~jaxtraj.ocp.dense_check`).
    """

    solution: Solution = field(repr=False)
    error: ErrorReport = field(repr=False)
    check: DenseCheck = field(repr=False)

    @property
    def points(self) -> tuple[int, ...]:
        return self.solution.mesh.points

    @property
    def segments(self) -> int:
        return self.solution.mesh.n_segments

    @property
    def abs_error_max(self) -> float:
        return self.error.abs_max

    @property
    def rel_error_max(self) -> float:
        return self.error.rel_max

    @property
    def objective(self) -> float:
        return self.solution.objective

    @property
    def nlp_iterations(self) -> int:
        return self.solution.iterations

    @property
    def status(self) -> int:
        return self.solution.status

    @property
    def message(self) -> str:
        return self.solution.message

    @property
    def success(self) -> bool:
        return self.solution.success

    @property
    def compile_s(self) -> float:
        return self.solution.timings.compile_s

    @property
    def solve_s(self) -> float:
        return self.solution.timings.solve_s

    @property
    def total_s(self) -> float:
        return self.solution.timings.total_s

    @property
    def path_excess(self) -> float:
        """Largest path-row excess on the dense samples (constraint units)."""
        return self.check.max_excess

    @property
    def bound_excess(self) -> float:
        """Largest state or control bound excess on the dense samples, relative to the bound's size."""
        return self.check.bound_excess

    @property
    def bound_rows(self) -> int:
        return self.solution.nlp_size["bound_rows"]

    @property
    def path_rows(self) -> int:
        return self.solution.nlp_size["path_rows"]

    @property
    def check_rows(self) -> int:
        return self.solution.nlp_size["check_rows"]

    def __repr__(self) -> str:
        return (
            f"IterationRecord(points={self.points}, abs_error_max={self.abs_error_max:.3g}, "
            f"success={self.success}, nlp_iterations={self.nlp_iterations})"
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "points": list(self.points),
            "segments": self.segments,
            "abs_error_max": self.abs_error_max,
            "rel_error_max": self.rel_error_max,
            "objective": self.objective,
            "nlp_iterations": self.nlp_iterations,
            "status": self.status,
            "message": self.message,
            "success": self.success,
            "compile_s": self.compile_s,
            "solve_s": self.solve_s,
            "total_s": self.total_s,
            "path_excess_dense": _finite_or_none(self.path_excess),
            "bound_excess_dense": _finite_or_none(self.bound_excess),
            "path_rows": self.path_rows,
            "check_rows": self.check_rows,
            "bound_rows": self.bound_rows,
        }

    def converged(self, settings: RefinementSettings) -> bool:
        """IPOPT converged and ``eps_a,max <= tolerance``."""
        return self.solution.success and self.error.abs_max <= settings.tolerance

    def clear(self, settings: RefinementSettings) -> bool:
        """No path row is exceeded by more than ``path_tolerance`` on the dense samples."""
        return self.check.max_excess <= settings.path_tolerance

    def within_bounds(self, settings: RefinementSettings) -> bool:
        """No state or control bound is exceeded by more than ``bound_tolerance`` (relative) on
        the dense samples."""
        return self.check.bound_excess <= settings.bound_tolerance

    def feasible(self, settings: RefinementSettings) -> bool:
        """IPOPT converged, and every path row and bound holds on the dense samples."""
        return self.solution.success and self.clear(settings) and self.within_bounds(settings)


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class Refinement:
    """Outcome of the refinement loop.

    Attributes:
        history: one :class:`IterationRecord` per solve, in order (never empty).
        stop_reason: a :class:`~jaxtraj.ocp.StopReason`: ``TOLERANCE`` (every stop condition
            met, :func:`stop_rule`), ``COLLISION`` (converged within the error tolerance, but a
            path row is exceeded between the nodes and no check row can fix it), ``BOUNDS`` (the
            same for a state or control bound), ``MAX_ITERATIONS``, ``TIME_LIMIT``,
            ``IPOPT_BUDGET`` (``settings.ipopt_budget`` spent), ``MAX_POINTS`` (no segment can be
            refined further), ``DIVERGED`` (:func:`divergence`) or ``INTERRUPTED`` (a stop was
            requested: Ctrl-C, :mod:`jaxtraj._interrupt`).

    The last record's ``solution``, ``error`` and ``check`` are the result's; ``success``: the
    stop rule's every condition held.
    """

    history: list[IterationRecord]
    stop_reason: StopReason

    @property
    def solution(self) -> Solution:
        return self.history[-1].solution

    @property
    def error(self) -> ErrorReport:
        return self.history[-1].error

    @property
    def check(self) -> DenseCheck:
        return self.history[-1].check

    @property
    def success(self) -> bool:
        return self.solution.success and self.stop_reason is StopReason.TOLERANCE

    @property
    def detail(self) -> str:
        """Why the loop stopped, in one line, where the reason needs it (``DIVERGED``:
        :func:`divergence` of the last record); empty otherwise."""
        if self.stop_reason is not StopReason.DIVERGED:
            return ""
        return divergence(self.history[-1], self.history[:-1]) or ""

    @property
    def iterations(self) -> int:
        """Refinement iterations (solves); IPOPT's are ``stats["ipopt_iterations"]``."""
        return len(self.history)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready): ``success``, ``stop_reason``, ``stop_detail``,
        ``refinement_iterations`` and the ``history`` (:meth:`IterationRecord.as_dict` each); the
        solutions are not in it."""
        return {
            "success": self.success,
            "stop_reason": self.stop_reason,
            "stop_detail": self.detail,
            "refinement_iterations": self.iterations,
            "history": [r.as_dict() for r in self.history],
        }

    @property
    def stats(self) -> dict[str, Any]:
        """What the loop cost, summed over its solves: ``refinement_iterations``,
        ``ipopt_iterations``, ``compile_s``, ``solve_s``, ``total_s``, ``callback_s`` (s) and the
        ``<kind>_calls`` of :attr:`Solution.stats <jaxtraj.Solution.stats>`; the last NLP's
        sizes are in ``solution.stats``."""
        per_solve = [r.solution.stats for r in self.history]
        summed = [k for k in per_solve[0] if k == "ipopt_iterations" or k.endswith(("_s", "_calls"))]
        return {"refinement_iterations": self.iterations, **{k: sum(s[k] for s in per_solve) for k in summed}}


def refine(
    problem: OCP,
    mesh: Mesh,
    guess: Guess | str,
    *,
    method: MeshRule = PSEM(),
    settings: RefinementSettings = RefinementSettings(),
    options: Mapping[str, Any] | None = None,
    progress: Callable[[int, IterationRecord], None] | None = None,
    monitor: Callable[[IpoptIterate], None] | None = None,
) -> Refinement:
    """Solve, evaluate the error, refine the mesh and warm-start, until the stop rule holds
    (:func:`stop_rule`); the next mesh is :func:`next_mesh`'s.

    Args:
        problem: the OCP.
        mesh: the first mesh (PSM: one segment).
        guess: first initial guess (a :class:`Guess` or ``"simple"``).
        method: the refinement rule, :class:`~jaxtraj.ocp.PSM` or :class:`~jaxtraj.ocp.PSEM`
            (with their points rule), or any :class:`~jaxtraj.ocp.MeshRule`.
        settings: tolerances and limits.
        options: IPOPT options for every solve.
        progress: called after every iteration with its index and record.
        monitor: called after every IPOPT iteration (:func:`jaxtraj.ocp.run_ipopt`).
    """
    check_method(method).check_mesh(mesh)
    start = time.perf_counter()
    history: list[IterationRecord] = []
    rows = _Rows.empty(problem)
    pruned = math.isfinite(_row_margin(problem, settings))
    stop_reason = StopReason.MAX_ITERATIONS
    previous: Solution | None = None
    for it in range(settings.max_iterations):
        remaining = settings.time_limit_s - (time.perf_counter() - start)
        opts = dict(options or {})
        if math.isfinite(remaining):
            opts["max_wall_time"] = max(remaining, 1e-3)
        if settings.ipopt_budget is not None:
            left = settings.ipopt_budget - sum(r.nlp_iterations for r in history)
            opts["max_iter"] = min(left, int(opts.get("max_iter", DEFAULT_OPTIONS["max_iter"])))
        guess = resolve_guess(problem, guess)
        node_rows, checks, bounds = _nlp_rows(problem, mesh, guess, rows, settings, first=previous is None)
        warm = previous if settings.dual_warm_start else None
        solution = solve(
            problem,
            mesh,
            guess,
            options=opts,
            warm_start=warm,
            node_rows=node_rows,
            checks=checks,
            bound_checks=bounds,
            monitor=monitor,
        )
        report = discretisation_error(solution, settings.n_simpson)
        check = dense_check(
            solution,
            settings.dense_per_interval,
            -NEAR * settings.path_tolerance,
            bound_threshold=-NEAR * settings.bound_tolerance,
        )
        record = IterationRecord(solution=solution, error=report, check=check)
        history.append(record)
        if progress is not None:
            progress(it, record)
        reason = stop_rule(record, history[:-1], settings, elapsed_s=time.perf_counter() - start)
        if reason is not None:
            stop_reason = reason
            break
        grown = rows.grown(check, settings, pruned)
        broken = record.converged(settings) and not record.feasible(settings)
        more_path, more_bounds = _adds_rows(problem, mesh, solution, rows, grown, settings) if broken else (True, True)
        if broken and not record.clear(settings) and not (more_path or more_bounds):
            stop_reason = StopReason.COLLISION  # converged within tolerance, collides, and no row left to add
            break
        rows = grown
        if it == settings.max_iterations - 1:
            break
        stuck = broken and not record.within_bounds(settings) and not more_bounds
        new_mesh = next_mesh(method, record, history[:-1], settings, grow=stuck)
        if new_mesh is None:
            stop_reason = StopReason.MAX_POINTS
            break
        mesh, guess, previous = new_mesh, Guess.from_solution(solution), solution
    last = history[-1]
    if stop_reason not in (StopReason.TOLERANCE, StopReason.INTERRUPTED, StopReason.DIVERGED) and last.converged(
        settings
    ):
        if not last.clear(settings):
            stop_reason = StopReason.COLLISION
        elif not last.within_bounds(settings):
            stop_reason = StopReason.BOUNDS
    return Refinement(history, stop_reason)


def objective_settled(
    record: IterationRecord, earlier: Sequence[IterationRecord], settings: RefinementSettings
) -> bool:
    """Whether ``record``'s objective agrees with the last of the ``earlier`` records on another
    mesh that was feasible (:meth:`IterationRecord.feasible`), to ``objective_tolerance`` relative
    (``tolerance`` where that is ``None``); always true where ``settle`` is off."""
    if not settings.settle:
        return True
    tolerance = settings.tolerance if settings.objective_tolerance is None else settings.objective_tolerance
    for other in reversed(earlier):
        if _same_mesh(other.solution, record.solution) or not other.feasible(settings):
            continue
        a, b = record.objective, other.objective
        return abs(a - b) <= tolerance * max(abs(a), abs(b), np.finfo(float).tiny)
    return False


def stop_rule(
    record: IterationRecord, earlier: Sequence[IterationRecord], settings: RefinementSettings, *, elapsed_s: float
) -> StopReason | None:
    """How the loop ends after ``record`` (``earlier``: the records before it), or ``None`` to go on.

    ``TOLERANCE`` when IPOPT converged, ``eps_a,max <= tolerance``, every path row and bound holds
    on the dense samples (``path_tolerance``, ``bound_tolerance``) and the objective has settled
    (:func:`objective_settled`); else ``INTERRUPTED`` on a stop request, ``TIME_LIMIT`` once
    ``elapsed_s`` passes ``time_limit_s``, ``IPOPT_BUDGET`` once it is spent. The loop's other
    ends (no row or point left to add, the iteration limit) are where it stands: see :func:`refine`.
    """
    if record.converged(settings) and record.feasible(settings) and objective_settled(record, earlier, settings):
        return StopReason.TOLERANCE
    if _interrupt.requested():
        return StopReason.INTERRUPTED
    if elapsed_s >= settings.time_limit_s:
        return StopReason.TIME_LIMIT
    spent = record.nlp_iterations + sum(r.nlp_iterations for r in earlier)
    if settings.ipopt_budget is not None and spent >= settings.ipopt_budget:
        return StopReason.IPOPT_BUDGET
    if settings.divergence_stop and divergence(record, earlier) is not None:
        return StopReason.DIVERGED
    return None


def divergence(record: IterationRecord, earlier: Sequence[IterationRecord]) -> str | None:
    """Why the loop is moving away from an optimum after ``record`` (``earlier``: the records
    before it), in one line; ``None`` where it is not.

    Refining a mesh corrects the last solution; it does not move the optimum it approximates.
    Three signs that the solves have left it, each of a run that would otherwise grind to a limit:

    * ``t_f`` is within :data:`DIVERGENCE_TF_BAND` of its upper bound on this solve and the one
      before, where an earlier converged solve had it under half of that bound (a UAV plan of
      4 s stretched to the vehicle's 180 s limit, hovering). A jump alone is not enough: on the
      convergence grid, plans of the simple world whose ``t_f`` more than tripled on one mesh
      ended ``ok`` at 11 s;
    * the objective is more than :data:`DIVERGENCE_OBJECTIVE_FACTOR` times the smallest
      positive objective of an earlier converged solve, on this solve and the one before;
    * the dense bound excess is above :data:`DIVERGENCE_BOUND_EXCESS` of the bound's size on
      this solve and the one before (the polynomials have left the box).
    """
    if not earlier:
        return None
    previous, converged = earlier[-1], [r for r in earlier if r.success]
    tf_max = float(record.solution.problem.tf_bounds[1])
    pinned = min(record.solution.tf, previous.solution.tf) >= (1.0 - DIVERGENCE_TF_BAND) * tf_max
    if pinned and any(r.solution.tf < 0.5 * tf_max for r in converged):
        start = next(r.solution.tf for r in converged if r.solution.tf < 0.5 * tf_max)
        return f"t_f ran from {start:.3g} s to its upper bound {tf_max:.3g} s and stayed there"
    best = min((r.objective for r in converged if r.objective > 0), default=math.inf)
    if min(record.objective, previous.objective) > DIVERGENCE_OBJECTIVE_FACTOR * best:
        return f"the objective grew from {best:.4g} to {previous.objective:.4g} and {record.objective:.4g}"
    if min(record.bound_excess, previous.bound_excess) > DIVERGENCE_BOUND_EXCESS:
        worst = record.check.worst_bound
        return "two solves in a row leave a bound by more than its size" + (f" ({worst})" if worst else "")
    return None


def next_mesh(
    method: MeshRule,
    record: IterationRecord,
    earlier: Sequence[IterationRecord],
    settings: RefinementSettings,
    *,
    grow: bool = False,
) -> Mesh | None:
    """The mesh of the solve after ``record`` (``earlier``: the records before it), or ``None``
    when no segment can be refined further.

    * Above the tolerance: ``method.refine`` (PSEM splits segments at their bound junctions,
      :func:`~jaxtraj.ocp.bound_junctions`, or where the error is).
    * Within it, but IPOPT did not converge or a row is broken between the nodes: the same mesh
      again, with the new rows (a mesh that failed twice gets :data:`MIN_ADDED` more points in
      every segment). Where a broken bound can get no new row there (``grow``: every place
      beside it has one, :data:`BOUND_GAP`), the mesh is too coarse there: ``method.confirm``.
    * Within it and feasible, but the objective has not settled: ``method.confirm``, a finer mesh
      whose objective tests the last one's; where the last change of mesh was such a growth
      and did not settle it, ``method.split`` at the bound junctions (PSEM) instead.

    Every new mesh keeps the solution's break times (as segment fractions)."""
    solution, report = record.solution, record.error
    mesh = solution.mesh
    durations = np.diff(solution.break_times)
    if report.abs_max > settings.tolerance:
        return method.refine(
            mesh,
            report,
            solution.break_times,
            tolerance=settings.tolerance,
            min_points=settings.min_points,
            max_points=settings.max_points,
            junctions=bound_junctions(solution),
        )
    if grow:
        return method.confirm(mesh, solution.break_times, max_points=settings.max_points)
    if not record.feasible(settings):
        failed_again = not solution.success and earlier and not earlier[-1].success
        if not (failed_again and earlier[-1].points == mesh.points):
            return mesh.with_segments(mesh.points, durations)
        points = [min(n + MIN_ADDED, settings.max_points) for n in mesh.points]
        return None if list(mesh.points) == points else mesh.with_segments(points, durations)
    if _grew_last(mesh, earlier):  # more points did not settle it: split at the junctions, if any
        junctions = bound_junctions(solution)
        split = method.split(mesh, solution.break_times, min_points=settings.min_points, junctions=junctions)
        if split is not None:
            return split
    return method.confirm(mesh, solution.break_times, max_points=settings.max_points)


def _grew_last(mesh: Mesh, earlier: Sequence[IterationRecord]) -> bool:
    """Whether the last change of mesh before ``mesh`` gave its segments more points (the same
    segment fractions), rather than splitting them; false on the first mesh."""
    for other in reversed(earlier):
        old = other.solution.mesh
        if old.points == mesh.points:
            continue  # a re-solve of the same mesh
        return old.n_segments == mesh.n_segments and _same_fractions(old.break_fractions(), mesh.break_fractions())
    return False


def _same_mesh(a: Solution, b: Solution) -> bool:
    """Whether two solutions share their discretisation: the points per segment and the segment
    fractions."""
    return a.mesh.points == b.mesh.points and _same_fractions(a.break_times / a.tf, b.break_times / b.tf)


def _same_fractions(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two break-fraction vectors ``(S + 1,)`` are the same (to 1e-9)."""
    return bool(np.allclose(a, b, rtol=0.0, atol=1e-9))


@dataclass(frozen=True)
class _Rows:
    """What the loop has learnt about where rows are needed: the required path-row places, the
    active path rows (imposed everywhere) and the required bound-row places (``rows``: variables)."""

    required: RequiredRows
    active: np.ndarray
    bounds: RequiredRows

    @classmethod
    def empty(cls, problem: OCP) -> _Rows:
        return cls(RequiredRows.empty(), np.zeros(problem.n_path, dtype=bool), RequiredRows.empty())

    def grown(self, check: DenseCheck, settings: RefinementSettings, pruned: bool) -> _Rows:
        """These rows with the places of the dense ``check`` (none where ``check_points`` is off)."""
        if not settings.check_points:
            return self
        active = self.active.copy()
        if pruned:
            active[check.rows] = True
        return _Rows(
            self.required.add(check.times, check.rows), active, self.bounds.add(check.bound_times, check.bound_vars)
        )


def _adds_rows(problem: OCP, mesh: Mesh, solution: Solution, rows: _Rows, grown: _Rows, settings) -> tuple[bool, bool]:
    """Whether ``grown`` gives the next solve of ``mesh`` from ``solution`` more path rows (node
    rows or check rows) than ``rows``, and whether it gives it more bound rows."""
    same_mesh = mesh.with_segments(mesh.points, np.diff(solution.break_times))
    guess = Guess.from_solution(solution)
    mask, before, bounds = _nlp_rows(problem, same_mesh, guess, rows, settings)
    more_mask, after, more_bounds = _nlp_rows(problem, same_mesh, guess, grown, settings)
    more = len(more_bounds) > len(bounds)
    if mask is None or more_mask is None or before is None or after is None:
        return False, more
    return bool(more_mask.sum() > mask.sum() or len(after) > len(before)), more


def _row_margin(problem: OCP, settings: RefinementSettings) -> float:
    return problem.path_margin if settings.row_margin is None else settings.row_margin


def _nlp_rows(
    problem: OCP, mesh: Mesh, guess: Guess, rows: _Rows, settings: RefinementSettings, first: bool = False
) -> tuple[np.ndarray | None, CheckPoints | None, CheckPoints]:
    """The node-row mask, path check points and bound check points of the next solve: path rows
    near the guess at each node (the row margin) and the active rows at every node, every
    required place, mapped onto ``mesh`` with the guess's break times, the interval check points
    near the guess (``interval_checks``, ``check_margin``), with the active rows at every one, and
    the bound places: the required ones that fall between the nodes and the interval check points
    where the guess is within ``NEAR x bound_tolerance`` of a bound, kept ``BOUND_GAP`` apart."""
    breaks = mesh.break_fractions() * guess.tf
    n_w = problem.n_states + problem.n_controls
    sample = lambda t: np.concatenate(guess.sample(t), axis=1)  # noqa: E731
    count = settings.checks_per_interval(problem) if settings.check_points else 0
    required = rows.bounds.place(mesh, breaks, np.zeros((mesh.n_nodes, n_w), dtype=bool))[1]
    near_bounds = bound_interval_checks(problem, mesh, breaks, sample, count, NEAR * settings.bound_tolerance)
    bounds = required.merge(near_bounds).spaced(mesh, BOUND_GAP)
    if problem.n_path == 0:
        return None, None, bounds
    row_margin = math.inf if first else _row_margin(problem, settings)
    states, controls = guess.sample(mesh.node_times(breaks))
    mask = near_rows(problem, np.concatenate([states, controls], axis=1), row_margin, rows.active)
    mask, checks = rows.required.place(mesh, breaks, mask)
    margin = math.inf if first else min(settings.check_margin, row_margin)  # first: see the module docstring
    near = interval_checks(problem, mesh, breaks, sample, count, margin, rows.active)
    return mask, checks.merge(near), bounds
