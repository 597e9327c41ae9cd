"""Path planning on the worlds' grid maps: A* and Lazy Theta*, optionally clearance-aware.

:func:`plan` is the user-facing call: a world in, a :class:`GridPath` in cells and metres out.
With ``clearance=True`` every node and every leg keeps the UAV centre at least
``world.keep_out_radius`` from every obstacle centre (xy distance for columns, xyz for
spheres), the constraint the optimiser imposes; grid paths without it hug obstacle
corners (the stored Lazy Theta* paths pass 0.2 m from centres where 0.355–0.425 m is
required).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import KDTree

from ..worlds import World
from .grid import NEIGHBOURHOODS, GridMap, PlanningError
from .search import SearchResult, astar, lazy_theta_star

__all__ = ["ALGORITHMS", "GridMap", "NEIGHBOURHOODS", "GridPath", "PlanningError", "astar", "lazy_theta_star", "plan",
           "segment_clearance"]  # fmt: skip

ALGORITHMS = {"lazy-theta": lazy_theta_star, "astar": astar}


@dataclass(frozen=True)
class GridPath:
    """A planned path.

    Attributes:
        world, algorithm, neighbourhood, clearance: how it was planned.
        waypoints_cells: int ``(K, d)`` from start to goal cell.
        waypoints_m: ``(K, 3)`` metres (2D worlds at the flight altitude), with the exact
            metric start and goal as first and last points.
        length_m: polyline length in metres (of ``waypoints_m``).
        expansions: vertex expansions of the search; time_s: wall time of the whole
            :func:`plan` call (grid set-up, search and the clearance measure).
        min_clearance_m: smallest distance of any leg from an obstacle centre minus the
            keep-out radius (negative: the leg enters a keep-out disc/sphere).
    """

    world: str
    algorithm: str
    neighbourhood: int
    clearance: bool
    waypoints_cells: np.ndarray
    waypoints_m: np.ndarray
    length_m: float
    expansions: int
    time_s: float
    min_clearance_m: float

    def as_dict(self) -> dict:
        return {
            "world": self.world,
            "algorithm": self.algorithm,
            "neighbourhood": self.neighbourhood,
            "clearance": self.clearance,
            "waypoints_cells": self.waypoints_cells.tolist(),
            "waypoints_m": self.waypoints_m.tolist(),
            "length_m": self.length_m,
            "expansions": self.expansions,
            "time_s": self.time_s,
            "min_clearance_m": self.min_clearance_m,
        }


def segment_clearance(points: np.ndarray, centres: np.ndarray, radius: float) -> float:
    """Smallest distance from the polyline ``points`` ``(K, d)`` to ``centres`` ``(n, d)``, minus ``radius``.

    Exact, without all-pairs arrays (a 2000 x 2000 maze has millions of centres): a k-d tree
    bounds each leg's distance by its nearer endpoint's nearest centre, and only the centres
    within that bound of the leg are measured.
    """
    if len(centres) == 0:
        return float("inf")
    points = np.asarray(points, dtype=float)
    tree = KDTree(centres)
    ends, _ = tree.query(points)
    a, b = points[:-1], points[1:]
    half = 0.5 * np.linalg.norm(b - a, axis=1)
    reach = half + np.minimum(ends[:-1], ends[1:]) * (1.0 + 1e-12) + 1e-12
    best = float(ends.min())
    for k, near in enumerate(tree.query_ball_point(0.5 * (a + b), reach)):
        if not near:
            continue
        c = centres[near]
        ab = b[k] - a[k]
        t = np.clip((c - a[k]) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a[k] + t[:, None] * ab - c, axis=1).min()))
    return best - radius


def plan(
    world: World,
    algorithm: str = "lazy-theta",
    neighbourhood: int = 0,
    clearance: bool = False,
) -> GridPath:
    """Plan a path from the world's start cell to its goal cell.

    Args:
        world: the scenario; its grid cells with value 1 are blocked.
        algorithm: ``"lazy-theta"`` (any-angle) or ``"astar"``.
        neighbourhood: 4 or 8 (2D), 6 or 26 (3D); 0 means 8 / 26.
        clearance: keep every leg ``world.keep_out_radius`` away from the obstacle centres.

    Raises:
        PlanningError: unknown algorithm or neighbourhood, start/goal outside the grid or
            blocked, start/goal within the keep-out radius (with ``clearance``), or no path.
    """
    if algorithm not in ALGORITHMS:
        raise PlanningError(f"unknown algorithm {algorithm!r}; use one of {sorted(ALGORITHMS)}")
    t0 = time.perf_counter()
    grid = GridMap.from_grid(world.grid, neighbourhood)
    keep_out = None
    if clearance:
        keep_out = (world.metres_to_cells(world.obstacle_centres), world.keep_out_radius / world.cell_size)
        for label, cell in (("start", world.start_cell), ("goal", world.goal_cell)):
            if segment_clearance(np.array([cell, cell], float), *keep_out) < 0:
                raise PlanningError(
                    f"{label} cell {cell.tolist()} lies within the keep-out radius {world.keep_out_radius:.3f} m of an "
                    "obstacle: no clearance-keeping path exists; plan without clearance"
                )
    try:
        result: SearchResult = ALGORITHMS[algorithm](grid, world.start_cell, world.goal_cell, keep_out)
    except PlanningError as exc:
        if clearance:
            raise PlanningError(f"{exc}; plan without clearance") from None
        raise
    waypoints_m = world.with_altitude(world.cells_to_metres(result.cells))
    waypoints_m[0], waypoints_m[-1] = world.start, world.goal
    dim = world.dimension
    min_clearance = segment_clearance(waypoints_m[:, :dim], world.obstacle_centres, world.keep_out_radius)
    return GridPath(
        world=world.name,
        algorithm=algorithm,
        neighbourhood=grid.neighbourhood,
        clearance=clearance,
        waypoints_cells=result.cells,
        waypoints_m=waypoints_m,
        length_m=float(np.linalg.norm(np.diff(waypoints_m, axis=0), axis=1).sum()),
        expansions=result.expansions,
        time_s=time.perf_counter() - t0,
        min_clearance_m=min_clearance,
    )
