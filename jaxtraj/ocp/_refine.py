"""Mesh refinement (paper Section III-C): PSM adds points, PSEM splits segments.

The method is a rule object (:mod:`jaxtraj.ocp._rules`): :class:`~jaxtraj.ocp.PSM` adds points
to its one segment, :class:`~jaxtraj.ocp.PSEM` splits segments or gives them more points, each
with a points rule (:class:`~jaxtraj.ocp.AlgebraicPoints` by default, the paper's
:class:`~jaxtraj.ocp.PaperPoints` beside it).

Each new mesh keeps the previous solution's break times (splits add breaks at the split
nodes' times), and the previous solution's interpolant is the next initial guess. Its
multipliers are mapped onto the new mesh too (``dual_warm_start``, :mod:`jaxtraj.ocp._warmstart`):
defect and bound multipliers as densities, path-row multipliers as point masses. Measured on
walls, PSM from the position guess at 35 points: without them the re-solve after adding check
rows left the solution (``t_f`` 3.4 s -> 12.9 s -> 75 s) and the run hit the time limit; with
them it stayed and ended ok in 3 solves (``bench/bench_convergence.py``).

**Path constraints between the nodes** (see :mod:`jaxtraj.ocp._checks`). After every solve the
interpolants are sampled at ``dense_per_interval`` points per node interval. Wherever a path
row comes within ``NEAR x path_tolerance`` of its bound or beyond (the largest excess per node
interval and row), that row is required at that time from then on: on every later mesh it is
imposed there, as a check row between the nodes (or as the node's own row where the time falls
on a node). The loop stops with success only when

(a) ``eps_a,max <= tolerance``, (b) the last IPOPT solve converged, and (c) no path row is
exceeded by more than ``path_tolerance`` anywhere on the dense samples.

When (a) and (b) hold but (c) does not, the next iteration solves the same mesh again with the
new check rows (warm-started); when no new place can be added, or the iterations run out,
the loop stops with ``"collision"`` (the name says what it means for the UAV problem, whose
path rows are obstacles; for any OCP it is a path constraint violated between the nodes).
**Check points inside every node interval** (``interval_checks``, default 1: the midpoint).
A polynomial can pass through a keep-out zone between two nodes that both lie outside it; on a
coarse first mesh this is where the optimiser goes (walls at 15 points: through the middle of an
obstacle, row excess 0.09 of at most 0.097), and the refinement never recovered from that
topology. The first solve imposes every path row at every interval midpoint, as its guess may be
far from the solution; later solves impose the rows that their guess, the previous solution,
comes within ``check_margin`` (at most the row margin) of there, and the active rows. The
midpoints make the violation shallower (walls: 0.07) rather than impossible; with them the later
solves pull the trajectory out (walls, every path level, PSM and PSEM: ok in 3–4 solves).
Measured cost when they landed: a first NLP from a guess that runs through several obstacles is
harder (random_columns from the simple guess then ended at the time limit, and ended ok with
``interval_checks=0``; ``bench/results/guess_levels.md`` has how it ends now).
A problem may ask for more (``OCP.interval_checks``, which the setting overrides): the 3D
worlds' problems use 3 (:data:`~jaxtraj.uav._problem.BOX_INTERVAL_CHECKS` says why).
A problem may also have the NLP keep its rows inside their bounds by a margin
(``OCP.path_backoff``; the 3D worlds' problems do, :data:`~jaxtraj.uav._problem.BOX_BACKOFF`); the
dense check and condition (c) measure the bounds themselves, so the interpolant may bulge that
much more between the constraint points before a solve is repeated.

``row_margin`` prunes node rows (the 3D worlds' problems set it, ``OCP.path_margin``; 2D ones
impose every row): from the second solve on, a path row is imposed at a node only where the guess,
the previous solution, comes within ``row_margin`` of its bound there, plus the required places,
so far obstacles get no rows at all. A row that the dense check finds violated or nearly so
becomes *active*: imposed at every node and check point from then on, wherever the trajectory
moves (a required place alone is a time, and the trajectory's timing changes between solves).
The first solve imposes every row: its guess, a grid path, may be far from the solution, and
measured on forest with rows within 0.2 m of the grid path only, the first solution flew through
boxes that had no rows (57 % of its dense samples inside a keep-out zone); with every row it
ended ok in 4 solves.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _interrupt
from ._checks import CheckPoints, DenseCheck, RequiredRows, dense_check, interval_checks, near_rows
from ._error import SIMPSON_INTERVALS, ErrorReport, discretisation_error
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
]

#: points every segment gets when a mesh within tolerance fails to converge twice (P_k's minimum)
MIN_ADDED = 3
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

    def __post_init__(self) -> None:
        for name in ("tolerance", "time_limit_s", "path_tolerance", "check_margin", "row_margin"):
            value = getattr(self, name)
            if name == "row_margin" and value is None:
                continue  # the problem's own path_margin
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{name} must be a number, got {value!r}")
        for name in ("check_points", "dual_warm_start"):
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
        if not (math.isfinite(self.path_tolerance) and self.path_tolerance > 0):
            raise ValueError(f"path_tolerance must be finite and positive, got {self.path_tolerance}")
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
            "path_rows": self.path_rows,
            "check_rows": self.check_rows,
        }


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class Refinement:
    """Outcome of the refinement loop.

    Attributes:
        history: one :class:`IterationRecord` per solve, in order (never empty).
        stop_reason: a :class:`~jaxtraj.ocp.StopReason`: ``TOLERANCE`` (all three stop
            conditions met), ``COLLISION`` (converged within the error tolerance, but a path row
            is exceeded between the nodes and no check row can fix it), ``MAX_ITERATIONS``,
            ``TIME_LIMIT``, ``IPOPT_BUDGET`` (``settings.ipopt_budget`` spent), ``MAX_POINTS`` (no
            segment can be refined further) or
            ``INTERRUPTED`` (a stop was requested: Ctrl-C, :mod:`jaxtraj._interrupt`).

    The last record's ``solution``, ``error`` and ``check`` are the result's; ``success``: the
    last solve converged, the tolerance is met and the dense check passed.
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
    def iterations(self) -> int:
        """Refinement iterations (solves); IPOPT's are ``stats["ipopt_iterations"]``."""
        return len(self.history)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready): ``success``, ``stop_reason``, ``refinement_iterations`` and the
        ``history`` (:meth:`IterationRecord.as_dict` each); the solutions are not in it."""
        return {
            "success": self.success,
            "stop_reason": self.stop_reason,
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
    """Solve, evaluate the error, refine the mesh and warm-start, until ``eps_a,max <= tolerance``.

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
    required = RequiredRows.empty()
    active = np.zeros(problem.n_path, dtype=bool)  # rows a solution came near: imposed everywhere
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
        node_rows, checks = _path_rows(problem, mesh, guess, required, active, settings, first=previous is None)
        warm = previous if settings.dual_warm_start else None
        solution = solve(
            problem, mesh, guess, options=opts, warm_start=warm, node_rows=node_rows, checks=checks, monitor=monitor
        )
        report = discretisation_error(solution, settings.n_simpson)
        check = dense_check(solution, settings.dense_per_interval, -NEAR * settings.path_tolerance)
        clear = check.max_excess <= settings.path_tolerance
        record = IterationRecord(solution=solution, error=report, check=check)
        history.append(record)
        if progress is not None:
            progress(it, record)
        converged = solution.success and report.abs_max <= settings.tolerance
        if converged and clear:
            stop_reason = StopReason.TOLERANCE
            break
        if _interrupt.requested():
            stop_reason = StopReason.INTERRUPTED
            break
        grown = required.add(check.times, check.rows) if settings.check_points else required
        grown_active = active.copy()
        if pruned and settings.check_points:
            grown_active[check.rows] = True
        if converged and not _adds_rows(problem, mesh, solution, (required, active), (grown, grown_active), settings):
            stop_reason = StopReason.COLLISION  # no row left to add on this mesh
            break
        required, active = grown, grown_active
        if time.perf_counter() - start >= settings.time_limit_s:
            stop_reason = StopReason.TIME_LIMIT
            break
        if settings.ipopt_budget is not None and sum(r.nlp_iterations for r in history) >= settings.ipopt_budget:
            stop_reason = StopReason.IPOPT_BUDGET
            break
        if it == settings.max_iterations - 1:
            break
        failed_again = not solution.success and len(history) > 1 and not history[-2].success
        if report.abs_max <= settings.tolerance and not (failed_again and history[-2].points == mesh.points):
            # within tolerance: solve the same mesh again (with the new check rows, or once from
            # the unconverged point), its segments where the solution put them
            new_mesh = mesh.with_segments(mesh.points, np.diff(solution.break_times))
        elif report.abs_max <= settings.tolerance:
            # the same mesh failed twice: more points in every segment
            points = [min(n + MIN_ADDED, settings.max_points) for n in mesh.points]
            new_mesh = (
                None if list(mesh.points) == points else mesh.with_segments(points, np.diff(solution.break_times))
            )
        else:
            new_mesh = method.refine(
                mesh,
                report,
                solution.break_times,
                tolerance=settings.tolerance,
                min_points=settings.min_points,
                max_points=settings.max_points,
            )
        if new_mesh is None:
            stop_reason = StopReason.MAX_POINTS
            break
        mesh, guess, previous = new_mesh, Guess.from_solution(solution), solution
    if (
        stop_reason not in (StopReason.TOLERANCE, StopReason.INTERRUPTED)
        and solution.success
        and report.abs_max <= settings.tolerance
        and not clear
    ):
        stop_reason = StopReason.COLLISION
    return Refinement(history, stop_reason)


def _adds_rows(problem: OCP, mesh: Mesh, solution: Solution, rows, grown, settings) -> bool:
    """Whether ``grown`` gives the next solve of ``mesh`` from ``solution`` more path rows (node
    rows or check rows) than ``rows``; each is a pair of the required places and the active rows."""
    same_mesh = mesh.with_segments(mesh.points, np.diff(solution.break_times))
    guess = Guess.from_solution(solution)
    mask, before = _path_rows(problem, same_mesh, guess, rows[0], rows[1], settings)
    more_mask, after = _path_rows(problem, same_mesh, guess, grown[0], grown[1], settings)
    if mask is None or more_mask is None or before is None or after is None:
        return False  # no path rows at all
    return bool(more_mask.sum() > mask.sum() or len(after) > len(before))


def _row_margin(problem: OCP, settings: RefinementSettings) -> float:
    return problem.path_margin if settings.row_margin is None else settings.row_margin


def _path_rows(
    problem: OCP,
    mesh: Mesh,
    guess: Guess,
    required: RequiredRows,
    active: np.ndarray,
    settings: RefinementSettings,
    first: bool = False,
) -> tuple[np.ndarray | None, CheckPoints | None]:
    """The node-row mask and check points of the next solve: rows near the guess at each node
    (the row margin) and the ``active`` rows at every node, every required place, mapped onto
    ``mesh`` with the guess's break times, and the interval check points near the guess
    (``interval_checks``, ``check_margin``), with the active rows at every one."""
    if problem.n_path == 0:
        return None, None
    breaks = mesh.break_fractions() * guess.tf
    row_margin = math.inf if first else _row_margin(problem, settings)
    states, controls = guess.sample(mesh.node_times(breaks))
    mask = near_rows(problem, np.concatenate([states, controls], axis=1), row_margin, active)
    mask, checks = required.place(mesh, breaks, mask)
    sample = lambda t: np.concatenate(guess.sample(t), axis=1)  # noqa: E731
    margin = math.inf if first else min(settings.check_margin, row_margin)  # first: see the module docstring
    count = settings.checks_per_interval(problem) if settings.check_points else 0
    near = interval_checks(problem, mesh, breaks, sample, count, margin, active)
    return mask, checks.merge(near)
