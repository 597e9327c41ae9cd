"""Plan a world's grid path (:func:`plan`) and measure its clearance; see :mod:`jaxtraj.planning`."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import KDTree

from ..worlds import World, boxes
from ._grid import GridMap, PlanningError
from ._search import SearchResult, astar, lazy_theta_star

ALGORITHMS = {"lazy-theta": lazy_theta_star, "astar": astar}


@dataclass(frozen=True)
class GridPath:
    """A planned path.

    Attributes:
        world, algorithm, neighbourhood, clearance: how it was planned.
        waypoints_cells: ``(K, d)`` from start to goal cell (integers; a 3D clearance path's
            are sub-cell centres, in thirds of a cell).
        waypoints_m: ``(K, 3)`` metres (2D worlds at the flight altitude), with the exact
            metric start and goal as first and last points.
        length_m: polyline length in metres (of ``waypoints_m``).
        expansions: vertex expansions of the search; time_s: wall time of the whole
            :func:`plan` call (grid set-up, search and the clearance measure).
        min_clearance_m: the path's smallest clearance (:func:`path_clearance`; negative: a
            leg comes closer to an obstacle than the UAV may).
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


#: samples per cell length along a leg for the clearance of a 3D path (its boxes)
SAMPLES_PER_CELL = 20


def path_clearance(world: World, waypoints_m: np.ndarray) -> float:
    """Smallest clearance (m) of the polyline ``waypoints_m`` ``(K, 3)``: 2D, exact distance to
    the column centres minus the keep-out radius (:func:`segment_clearance`); 3D, the box
    clearance (:func:`jaxtraj.worlds.boxes.clearance`) sampled :data:`SAMPLES_PER_CELL` times per
    cell length along every leg."""
    if world.boxes is None:
        return segment_clearance(waypoints_m[:, :2], world.obstacle_centres, world.keep_out_radius)
    legs = np.diff(waypoints_m, axis=0)
    counts = np.maximum(np.ceil(np.linalg.norm(legs, axis=1) / world.cell_size * SAMPLES_PER_CELL), 1).astype(int)
    points = np.concatenate([a + np.linspace(0.0, 1.0, n + 1)[:, None] * d for a, d, n in
                             zip(waypoints_m[:-1], legs, counts)])  # fmt: skip
    return float(boxes.clearance(world.boxes, points)[0].min())


#: sub-cells per cell side of the grid that a 3D clearance path is planned on (odd, so that the
#: cell centres, where the endpoints lie, are sub-cell centres)
CLEARANCE_SUBCELLS = 3
#: the largest such refined grid (sub-cells); a larger world plans on its own cells
MAX_REFINED_CELLS = 2**24


def _subcells(world: World) -> int:
    """Sub-cells per cell side for a 3D clearance path: :data:`CLEARANCE_SUBCELLS`, or 1 where the
    refined grid would exceed :data:`MAX_REFINED_CELLS`."""
    k = CLEARANCE_SUBCELLS
    return k if np.prod(world.grid.shape) * k**3 <= MAX_REFINED_CELLS else 1


def _centre_subcell(cell: np.ndarray, k: int) -> np.ndarray:
    """The sub-cell at the centre of grid cell ``cell`` ``(d,)``, on the grid refined ``k`` times
    per side (``k`` odd)."""
    return np.asarray(cell) * k + (k - 1) // 2


def _inflated(world: World, k: int) -> np.ndarray:
    """The blocked sub-cells of a 3D world refined ``k`` times per side: those of occupied cells,
    and every sub-cell whose centre lies closer to an obstacle box than the box requires
    (:mod:`jaxtraj.worlds.boxes`; the endpoints' own distance for the relaxed boxes beside them),
    but the start's and the goal's. Each box marks only the sub-cells within its required
    distance, so no all-pairs array is built."""
    assert world.boxes is not None
    b, h = world.boxes, world.cell_size / k
    blocked = world.blocked.repeat(k, 0).repeat(k, 1).repeat(k, 2)
    first = world.cells_to_metres(np.zeros(3)) - (k - 1) / 2 * h  # centre of sub-cell (0, 0, 0)
    shape = np.array(blocked.shape)
    for centre, half, required in zip(b.centres, b.halves, b.required):
        lo = np.clip(np.floor((centre - half - required - first) / h).astype(int), 0, shape)
        hi = np.clip(np.ceil((centre + half + required - first) / h).astype(int) + 1, 0, shape)
        if np.any(hi <= lo):
            continue
        axes = [first[d] + h * np.arange(lo[d], hi[d]) for d in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        near = boxes.exact_distance(grid, centre, half) < required * (1 - 1e-9)
        blocked[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] |= near
    for cell in (world.start_cell, world.goal_cell):
        blocked[tuple(_centre_subcell(cell, k))] = False
    return blocked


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
        clearance: 2D, keep every leg ``world.keep_out_radius`` away from the column centres;
            3D, plan on sub-cells (:data:`CLEARANCE_SUBCELLS` per cell side) whose centres keep
            the boxes' required distance (the start and goal aside); legs between them are
            checked on that grid, so the path's clearance is within a sub-cell's half-diagonal
            of it (``min_clearance_m`` measures it). Sub-cells, because a gap of two cells
            (0.2 m in forest and orchard) is wider than the UAV (0.143 m) but has no cell centre
            at the UAV's radius from both sides: on whole cells orchard has no such path.

    Raises:
        PlanningError: unknown algorithm or neighbourhood, start/goal outside the grid or
            blocked, start/goal within the keep-out radius (with ``clearance``), or no path.
    """
    if algorithm not in ALGORITHMS:
        raise PlanningError(f"unknown algorithm {algorithm!r}; use one of {sorted(ALGORITHMS)}")
    t0 = time.perf_counter()
    keep_out, k = None, 1  # k: sub-cells per cell side of the grid searched
    if clearance and world.boxes is not None:
        k = _subcells(world)
        grid = GridMap(_inflated(world, k), neighbourhood)
    else:
        grid = GridMap(world.blocked, neighbourhood)
    if clearance and world.boxes is None:
        keep_out = (world.metres_to_cells(world.obstacle_centres), world.keep_out_radius / world.cell_size)
        for label, cell in (("start", world.start_cell), ("goal", world.goal_cell)):
            if segment_clearance(np.array([cell, cell], float), *keep_out) < 0:
                raise PlanningError(
                    f"{label} cell {cell.tolist()} lies within the keep-out radius {world.keep_out_radius:.3f} m of an "
                    "obstacle: no clearance-keeping path exists; plan without clearance"
                )
    try:
        result: SearchResult = ALGORITHMS[algorithm](
            grid, _centre_subcell(world.start_cell, k), _centre_subcell(world.goal_cell, k), keep_out
        )
    except PlanningError as exc:
        message = str(exc)
        if k > 1:
            message = (
                f"no path from {world.start_cell.tolist()} to {world.goal_cell.tolist()} keeps the boxes' required "
                f"distance (planned on sub-cells of 1/{k} cell)"
            )
        if clearance:
            raise PlanningError(f"{message}; plan without clearance") from None
        raise
    cells = (result.cells - (k - 1) // 2) / k if k > 1 else result.cells
    waypoints_m = world.with_altitude(world.cells_to_metres(cells))
    waypoints_m[0], waypoints_m[-1] = world.start, world.goal
    min_clearance = path_clearance(world, waypoints_m)
    return GridPath(
        world=world.name,
        algorithm=algorithm,
        neighbourhood=grid.neighbourhood,
        clearance=clearance,
        waypoints_cells=cells,
        waypoints_m=waypoints_m,
        length_m=float(np.linalg.norm(np.diff(waypoints_m, axis=0), axis=1).sum()),
        expansions=result.expansions,
        time_s=time.perf_counter() - t0,
        min_clearance_m=min_clearance,
    )
