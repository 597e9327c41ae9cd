"""A* and Lazy Theta* (Nash, Koenig, Tovey, AAAI 2010) on a :class:`GridMap`.

Both work in cell units and run as compiled loops (:mod:`jaxtraj.planning._kernels`);
:func:`jaxtraj.planning.plan` converts the result to metres for a world.

* A*: moves of the neighbourhood with their Euclidean lengths; octile (8/26) or Manhattan
  (4/6) heuristic, both admissible and consistent, so the path is a shortest grid path.
* Lazy Theta*: when a vertex is generated its parent is set to the expanding vertex's
  parent, assuming line of sight; the line of sight is checked only when the vertex is
  expanded (SetVertex), and if it fails the vertex takes the best closed neighbour as
  parent. Euclidean heuristic. One refinement over the 2010 paper: when that correction
  raises the vertex's key above the best key still open, the vertex is re-queued with its
  true key instead of being expanded out of order. Without it Lazy Theta* can return a
  path longer than A*'s (a 5x5x4 grid of ``tests/test_planning.py`` shows one); with it,
  every expanded vertex has ``g`` no greater than its shortest grid distance, so the
  any-angle path is never longer than the A* path of the same neighbourhood.

An optional clearance ``(centres, radius)`` in cells rejects every move and every line of
sight whose segment passes closer than ``radius`` to a centre.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import _kernels
from ._grid import GridMap, PlanningError

__all__ = ["SearchResult", "astar", "lazy_theta_star"]

Clearance = tuple[np.ndarray, float]
_NO_CENTRES = np.zeros((0, 2))


@dataclass(frozen=True)
class SearchResult:
    """Waypoints (cells, start to goal, ``(K, d)``), polyline length in cells, vertex expansions, wall time (s)."""

    cells: np.ndarray
    length_cells: float
    expansions: int
    time_s: float


def _search(grid: GridMap, start, goal, lazy_theta: bool, clearance: Clearance | None) -> SearchResult:
    t0 = time.perf_counter()
    s, g = grid.check_cell(start, "start"), grid.check_cell(goal, "goal")
    deltas, lengths, required, n_required = grid.moves()
    if clearance is None:
        centres, radius2 = _NO_CENTRES, -1.0
    else:
        centres = np.asarray(clearance[0], dtype=float).reshape(-1, grid.dimension) + 1.0  # padded coordinates
        radius2 = float(clearance[1]) ** 2
    heuristic = 0 if lazy_theta else grid.heuristic_kind
    start_f, goal_f = grid.flat(s), grid.flat(g)
    parent, expansions = _kernels.search(
        grid.padded, grid.strides, grid.dimension, start_f, goal_f, deltas, lengths, required, n_required,
        heuristic, lazy_theta, centres, radius2,
    )  # fmt: skip
    if parent[goal_f] < 0:
        hood = f"{grid.neighbourhood}-neighbourhood" + (" keeping the clearance" if clearance is not None else "")
        raise PlanningError(f"no path from {list(s)} to {list(g)}: they are not connected in the {hood}")
    chain = [goal_f]
    while parent[chain[-1]] != chain[-1]:
        chain.append(int(parent[chain[-1]]))
    cells = grid.unflat(np.array(chain[::-1]))
    length = float(np.linalg.norm(np.diff(cells, axis=0), axis=1).sum())
    return SearchResult(cells, length, int(expansions), time.perf_counter() - t0)


def astar(grid: GridMap, start, goal, clearance: Clearance | None = None) -> SearchResult:
    """Shortest grid path from ``start`` to ``goal`` (cells).

    Raises:
        PlanningError: start/goal outside the grid or blocked, or no path.
    """
    return _search(grid, start, goal, False, clearance)


def lazy_theta_star(grid: GridMap, start, goal, clearance: Clearance | None = None) -> SearchResult:
    """Any-angle path from ``start`` to ``goal`` (cells) by Lazy Theta*.

    Raises:
        PlanningError: start/goal outside the grid or blocked, or no path.
    """
    return _search(grid, start, goal, True, clearance)
