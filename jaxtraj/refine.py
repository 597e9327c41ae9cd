"""Mesh refinement (paper Section III-C): PSM adds points, PSEM splits segments.

Rules, with ``eps`` the tolerance and ``P_k = max(ceil(log_{N_k}(eps_a,max / eps)), 3)``:

* PSM: while ``eps_a,max > eps``, the segment gets ``P_k`` more points.
* PSEM: each segment whose ``eps_a,max > eps`` is split at the node of largest deflection
  ``eps_r,i+1 - eps_r,i`` into two segments of ``max(min_points, ceil(N_k / 2))`` points,
  if its ``eps_r,max`` exceeds the relative tolerance or ``N_k + P_k`` would pass the maximum;
  otherwise it gets ``P_k`` more points. Segments within tolerance stay as they are.

Each new mesh keeps the previous solution's break times (splits add breaks at the split
nodes' times), and the previous solution's interpolant is the next initial guess
(primal warm start; the multipliers do not carry over between meshes of different sizes).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from . import chebyshev
from .error import SIMPSON_INTERVALS, ErrorReport, discretisation_error
from .guess import Guess
from .mesh import Mesh
from .ocp import OCP
from .solution import Solution
from .solver import solve

__all__ = ["RefinementSettings", "IterationRecord", "Refinement", "points_to_add", "refine_psm", "refine_psem", "refine"]

METHODS = ("psm", "psem")


@dataclass(frozen=True)
class RefinementSettings:
    """Tolerances and limits of the refinement loop.

    Attributes:
        tolerance: ``eps`` on ``eps_a,max``.
        relative_tolerance: PSEM splits a segment whose ``eps_r,max`` exceeds this.
        min_points, max_points: points per segment.
        max_iterations: NLP solves at most.
        time_limit_s: wall-clock budget of the loop (also passed to IPOPT as ``max_wall_time``).
        n_simpson: Simpson sub-intervals of the error evaluator.
    """

    tolerance: float = 1e-2
    relative_tolerance: float = 2.5
    min_points: int = 15
    max_points: int = 500
    max_iterations: int = 10
    time_limit_s: float = math.inf
    n_simpson: int = SIMPSON_INTERVALS

    def __post_init__(self) -> None:
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be positive, got {self.tolerance}")
        if not self.relative_tolerance > 1:
            raise ValueError(f"relative_tolerance must exceed 1, got {self.relative_tolerance}")
        if not 3 <= self.min_points <= self.max_points:
            raise ValueError(f"need 3 <= min_points <= max_points, got {self.min_points}, {self.max_points}")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")


def points_to_add(n_points: int, abs_max: float, tolerance: float) -> int:
    """``P_k = max(ceil(log_{N_k}(eps_a,max / eps)), 3)``."""
    return max(math.ceil(math.log(abs_max / tolerance) / math.log(n_points)), 3)


def refine_psm(mesh: Mesh, report: ErrorReport, settings: RefinementSettings) -> Mesh | None:
    """One PSM step: ``N + P_k`` points, capped at ``max_points``; ``None`` if already there."""
    n = mesh.points[0]
    if n >= settings.max_points:
        return None
    return Mesh.single(min(n + points_to_add(n, report.abs_max, settings.tolerance), settings.max_points))


def refine_psem(mesh: Mesh, report: ErrorReport, break_times: np.ndarray, settings: RefinementSettings) -> Mesh | None:
    """One PSEM step on a solution with segment boundaries ``break_times`` ``(S + 1,)``.

    Returns ``None`` when no segment above tolerance can be refined (all at ``max_points``
    and too short to split).
    """
    durations = np.diff(break_times)
    points: list[int] = []
    fractions: list[float] = []
    changed = False
    for k, n in enumerate(mesh.points):
        abs_max, rel_max = report.absolute[k].max(), report.relative[k].max()
        if abs_max <= settings.tolerance:
            points.append(n)
            fractions.append(durations[k])
            continue
        add = points_to_add(n, abs_max, settings.tolerance)
        if rel_max > settings.relative_tolerance or n + add > settings.max_points:
            node = int(np.argmax(report.deflection[k])) + 1  # between intervals node-1 and node
            share = (chebyshev.nodes(n)[node] + 1.0) / 2.0
            child = max(settings.min_points, math.ceil(n / 2))
            points += [child, child]
            fractions += [durations[k] * share, durations[k] * (1.0 - share)]
            changed = True
        elif n < settings.max_points:
            points.append(min(n + add, settings.max_points))
            fractions.append(durations[k])
            changed = True
        else:
            points.append(n)
            fractions.append(durations[k])
    return Mesh(points, fractions) if changed else None


@dataclass(frozen=True)
class IterationRecord:
    """One refinement iteration: the mesh solved, its error, and what the solve cost.

    ``solution`` is the solution the error was evaluated on (not in :meth:`as_dict`)."""

    points: tuple[int, ...]
    abs_error_max: float
    rel_error_max: float
    objective: float
    nlp_iterations: int
    status: int
    message: str
    success: bool
    compile_s: float
    solve_s: float
    total_s: float
    solution: Solution = field(repr=False, compare=False)

    @property
    def segments(self) -> int:
        return len(self.points)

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
        }


@dataclass(frozen=True)
class Refinement:
    """Outcome of the refinement loop.

    Attributes:
        solution: the last solution; error: its :class:`~jaxtraj.error.ErrorReport`.
        history: one :class:`IterationRecord` per solve.
        stop_reason: ``"tolerance"`` (met), ``"max_iterations"``, ``"time_limit"`` or
            ``"max_points"`` (no segment can be refined further).
        success: the last solve converged and the tolerance is met.
    """

    solution: Solution
    error: ErrorReport
    history: list[IterationRecord]
    stop_reason: str

    @property
    def success(self) -> bool:
        return self.solution.success and self.stop_reason == "tolerance"

    @property
    def iterations(self) -> int:
        return len(self.history)


def refine(
    problem: OCP,
    mesh: Mesh,
    guess: Guess | str,
    method: str = "psem",
    settings: RefinementSettings = RefinementSettings(),
    options: Mapping[str, Any] | None = None,
    progress: Callable[[int, IterationRecord], None] | None = None,
) -> Refinement:
    """Solve, evaluate the error, refine the mesh and warm-start, until ``eps_a,max <= tolerance``.

    Args:
        problem: the OCP.
        mesh: the first mesh (PSM: one segment).
        guess: first initial guess (a :class:`Guess` or ``"simple"``).
        method: ``"psm"`` or ``"psem"``.
        settings: tolerances and limits.
        options: IPOPT options for every solve.
        progress: called after every iteration with its index and record.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if method == "psm" and mesh.n_segments != 1:
        raise ValueError(f"PSM refines a single segment; the mesh has {mesh.n_segments}")
    start = time.perf_counter()
    history: list[IterationRecord] = []
    stop_reason = "max_iterations"
    for it in range(settings.max_iterations):
        remaining = settings.time_limit_s - (time.perf_counter() - start)
        opts = dict(options or {})
        if math.isfinite(remaining):
            opts["max_wall_time"] = max(remaining, 1e-3)
        solution = solve(problem, mesh, guess, opts)
        report = discretisation_error(solution, settings.n_simpson)
        record = IterationRecord(
            points=mesh.points,
            abs_error_max=report.abs_max,
            rel_error_max=report.rel_max,
            objective=solution.objective,
            nlp_iterations=solution.iterations,
            status=solution.status,
            message=solution.message,
            success=solution.success,
            compile_s=solution.timings.compile_s,
            solve_s=solution.timings.solve_s,
            total_s=solution.timings.total_s,
            solution=solution,
        )
        history.append(record)
        if progress is not None:
            progress(it, record)
        if solution.success and report.abs_max <= settings.tolerance:
            stop_reason = "tolerance"
            break
        if time.perf_counter() - start >= settings.time_limit_s:
            stop_reason = "time_limit"
            break
        if it == settings.max_iterations - 1:
            break
        if report.abs_max <= settings.tolerance:
            new_mesh = mesh  # within tolerance but the solve did not converge: resolve from here
        elif method == "psm":
            new_mesh = refine_psm(mesh, report, settings)
        else:
            new_mesh = refine_psem(mesh, report, solution.break_times, settings)
        if new_mesh is None:
            stop_reason = "max_points"
            break
        mesh, guess = new_mesh, Guess.from_solution(solution)
    return Refinement(solution, report, history, stop_reason)
