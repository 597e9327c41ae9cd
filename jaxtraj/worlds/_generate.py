"""Seeded random worlds in the paper's format: column fields, mazes (2D) and voxel fields (3D).

:func:`generate_world` draws one world from a family and a seed and returns its JSON content
(the fields of ``data/README.md``), which :func:`jaxtraj.worlds.world_from_dict` loads exactly
like a shipped world's file; :func:`write_world` writes it. The same family, parameters and seed
give the same content, byte for byte, on every machine: the draws come from NumPy's
``default_rng`` seeded with ``(seed, family)``, and nothing else enters (no wall times: the
file's ``planning_time_s`` is left out).

Families (``size`` cells per side, fitted into the flight box [-2, 2] x [-2, 2] x [0, 2] m as
``random_columns``: ``cell_size_m = 4 / size``):

* ``columns``: 2D, ``size`` x ``size`` cells, a fraction ``density`` of them single-cell columns
  at random (``random_columns`` is size 10, density 0.3).
* ``maze``: 2D, a maze of ``size`` (odd) cells per side: walls one cell thick on the even rows
  and columns, carved by a randomised depth-first search into a perfect maze, then a fraction
  ``density`` of the remaining inner walls knocked out, which adds loops.
* ``spheres``: 3D, ``size`` x ``size`` x ``size // 2`` voxels (the flight box is half as high),
  a fraction ``density`` of them occupied. Unlike the shipped ``random_spheres``, the grid marks
  the occupied cells, so the planner sees them.

**Start and goal** are placed feasibly: outside every keep-out zone (2D: at least
``keep_out_radius`` from every column centre; 3D: the UAV's radius from every occupied cell
box, so no endpoint relaxation applies, :mod:`jaxtraj.worlds.boxes`), at least half the grid's
diagonal apart, and connected by a clearance-keeping Lazy Theta* path
(:func:`jaxtraj.planning.plan` with ``clearance=True``). A draw without such a pair is redrawn,
up to :data:`ATTEMPTS` times. The stored ``lazy_theta_path`` and ``astar_path`` are the ones the
pipeline plans itself (default neighbourhood, no clearance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._output import to_json, write_text
from ._loader import World, world_from_dict
from .boxes import clearance

__all__ = ["ATTEMPTS", "FAMILIES", "SUITES", "Family", "Suite", "generate_world", "parse_seeds", "suite_worlds",
           "write_world"]  # fmt: skip

#: draws of a family's obstacles (each with up to :data:`PAIRS` endpoint pairs) before giving up
ATTEMPTS = 20
#: endpoint pairs tried per draw
PAIRS = 20
#: UAV safety radius (l + d_p/2) * 1.1 of the Crazyflie (m), as in the shipped worlds
SAFE_RADIUS_M = 0.07172
FLIGHT_ALTITUDE_M = 1.0
BOX_M = 4.0  # side of the flight box in x and y


@dataclass(frozen=True)
class Family:
    """A family of generated worlds: its dimension, default size and density, and their ranges."""

    dimension: int
    size: int
    density: float
    min_size: int
    max_size: int
    max_density: float


FAMILIES = {
    "columns": Family(dimension=2, size=10, density=0.25, min_size=4, max_size=64, max_density=0.5),
    "maze": Family(dimension=2, size=9, density=0.2, min_size=5, max_size=15, max_density=1.0),
    "spheres": Family(dimension=3, size=10, density=0.15, min_size=4, max_size=32, max_density=0.4),
}


def _check(family: str, seed: int, size: int | None, density: float | None) -> tuple[Family, int, float]:
    if family not in FAMILIES:
        raise ValueError(f"unknown world family {family!r}; use one of {sorted(FAMILIES)}")
    spec = FAMILIES[family]
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    size = spec.size if size is None else size
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not spec.min_size <= size <= spec.max_size:
        raise ValueError(f"{family} size must be an integer in [{spec.min_size}, {spec.max_size}], got {size!r}")
    if family == "maze" and size % 2 == 0:
        raise ValueError(f"maze size must be odd (walls on the even rows and columns), got {size}")
    density = spec.density if density is None else float(density)
    if not (math.isfinite(density) and 0.0 <= density <= spec.max_density):
        raise ValueError(f"{family} density must be in [0, {spec.max_density:g}], got {density!r}")
    return spec, int(size), density


def _maze(size: int, density: float, rng: np.random.Generator) -> np.ndarray:
    """Walls (1) of a ``size`` x ``size`` maze: a perfect maze by randomised depth-first search
    on the odd cells, then ``density`` of the remaining inner walls between two corridors removed."""
    grid = np.ones((size, size), dtype=np.int64)
    rooms = size // 2
    grid[1::2, 1::2] = 0
    seen = np.zeros((rooms, rooms), dtype=bool)
    stack = [(int(rng.integers(rooms)), int(rng.integers(rooms)))]
    seen[stack[0]] = True
    while stack:
        i, j = stack[-1]
        options = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= i + di < rooms and 0 <= j + dj < rooms and not seen[i + di, j + dj]]  # fmt: skip
        if not options:
            stack.pop()
            continue
        a, b = options[int(rng.integers(len(options)))]
        grid[i + a + 1, j + b + 1] = 0  # the wall between room (i, j) and (a, b)
        seen[a, b] = True
        stack.append((a, b))
    inner = np.argwhere(grid[1:-1, 1:-1] == 1) + 1
    # a wall between two corridors: odd on one axis, even on the other
    between = inner[(inner[:, 0] % 2) != (inner[:, 1] % 2)]
    knock = between[rng.random(len(between)) < density]
    grid[tuple(knock.T)] = 0
    return grid


def _obstacles(family: str, spec: Family, size: int, density: float, rng: np.random.Generator) -> np.ndarray:
    """The occupancy grid of one draw (1 occupied)."""
    if family == "maze":
        return _maze(size, density, rng)
    shape = (size, size) if spec.dimension == 2 else (size, size, max(size // 2, 2))
    n_cells = int(np.prod(shape))
    grid = np.zeros(n_cells, dtype=np.int64)
    grid[rng.choice(n_cells, size=int(round(density * n_cells)), replace=False)] = 1
    return grid.reshape(shape)


def _content(name: str, grid: np.ndarray, start, goal, paths=None) -> dict:
    """The world's JSON content (paths: ``(lazy_theta, astar)`` cells; ``None``: start to goal)."""
    dim = grid.ndim
    cell = BOX_M / grid.shape[0]
    origin = [-BOX_M / 2, -BOX_M / 2] + ([0.0] if dim == 3 else [])
    obstacles = np.argwhere(grid == 1)
    radius = cell * math.sqrt(dim) / 2
    start, goal = np.asarray(start), np.asarray(goal)

    def metres(cells) -> list:
        return (np.asarray(cells, dtype=float) * cell + np.asarray(origin)).tolist()

    def point(c) -> list:
        p = metres(c)
        return p + [FLIGHT_ALTITUDE_M] if dim == 2 else p

    lazy, astar = paths if paths is not None else ([start, goal], [start, goal])
    lazy_m = np.asarray(metres(lazy))
    legs = np.abs(np.diff(lazy_m, axis=0)).max(axis=1) / 2.0 if len(lazy_m) > 1 else np.zeros(0)
    extent = {"x_min": 0, "x_max": grid.shape[0], "y_min": 0, "y_max": grid.shape[1]}
    if dim == 3:
        extent.update(z_min=0, z_max=grid.shape[2])
    metric = {
        "start_m": point(start),
        "goal_m": point(goal),
        **({"flight_altitude_m": FLIGHT_ALTITUDE_M} if dim == 2 else {}),
        "obstacle_centres_m": metres(obstacles),
        "obstacle_shape": "column" if dim == 2 else "sphere",
        "obstacle_radius_m": radius,
        "uav_safe_radius_m": SAFE_RADIUS_M,
        "keep_out_radius_m": radius + SAFE_RADIUS_M,
        "position_bounds_m": {"x": [-2.0, 2.0], "y": [-2.0, 2.0], "z": [0.0, 2.0]},
        "lazy_theta_path_m": lazy_m.tolist(),
        "astar_path_m": metres(astar),
        "lazy_theta_waypoint_times_s": np.concatenate([[0.0], np.cumsum(legs)]).tolist(),
    }
    return {
        "name": name,
        "dimension": dim,
        "units": "cells are integer indices into grid; p = c * cell_size_m + origin_m per axis (see data/README.md)",
        "grid_shape": list(grid.shape),
        "grid": grid.tolist(),
        "grid_values": {"0": "free", "1": "obstacle"},
        "obstacles": obstacles.tolist(),
        "n_obstacles": len(obstacles),
        "n_unique_obstacles": len(obstacles),
        "n_occupied_grid_cells": len(obstacles),
        "start": start.tolist(),
        "goal": goal.tolist(),
        "space": 1,
        "extent_cells": extent,
        "cell_size_m": cell,
        "origin_m": origin,
        "metric": metric,
        "lazy_theta_path": np.asarray(lazy).tolist(),
        "astar_path": np.asarray(astar).tolist(),
        "planner_settings": {
            "neighbourhood": "8-connected (2D) / 26-connected (3D)",
            "heuristic": "Euclidean distance",
            "blocked_cell_value": 1,
        },  # fmt: skip
        "notes": [],
    }


def _feasible_cells(world: World) -> np.ndarray:
    """Free cells outside every keep-out zone (2D) or keeping the UAV's radius from every box (3D)."""
    free = np.argwhere(~world.blocked)
    points = world.cells_to_metres(free)
    if world.boxes is None:
        ok = world.nearest_obstacle(points)[0] >= world.keep_out_radius
    else:
        ok = clearance(world.boxes, points)[0] >= 0.0
    return free[ok]


def generate_world(
    family: str, *, seed: int, size: int | None = None, density: float | None = None, name: str | None = None
) -> dict:
    """One seeded world of ``family`` as JSON content (see the module docstring).

    Args:
        family: ``"columns"``, ``"maze"`` or ``"spheres"`` (:data:`FAMILIES`).
        seed: non-negative integer; the same arguments give the same world.
        size: cells per side (default per family; odd for ``maze``).
        density: occupied fraction (``columns``, ``spheres``) or fraction of inner walls
            knocked out (``maze``); default per family.
        name: the world's name; default ``"{family}-{size}-{density}-s{seed}"``.

    Raises:
        ValueError: a bad argument (before anything is drawn), or no feasible, connected
            start and goal in :data:`ATTEMPTS` draws (the density is too high).
    """
    from ..planning import PlanningError, plan

    spec, size, density = _check(family, seed, size, density)
    name = name or f"{family}-{size}-{density:g}-s{seed}"
    rng = np.random.default_rng([int(seed), sorted(FAMILIES).index(family)])
    for _ in range(ATTEMPTS):
        grid = _obstacles(family, spec, size, density, rng)
        probe = world_from_dict(_content(name, grid, *np.argwhere(grid == 0)[[0, -1]]))
        cells = _feasible_cells(probe)
        if len(cells) < 2:
            continue
        min_apart = 0.5 * math.sqrt(sum(n * n for n in grid.shape))
        for _ in range(PAIRS):
            start, goal = cells[rng.choice(len(cells), size=2, replace=False)]
            if np.linalg.norm(goal - start) < min_apart:
                continue
            world = world_from_dict(_content(name, grid, start, goal))
            if world.endpoint_notes():  # a 3D endpoint closer to a box than the UAV's radius
                continue
            try:
                plan(world, "lazy-theta", clearance=True)
            except PlanningError:
                continue
            paths = (plan(world, "lazy-theta").waypoints_cells, plan(world, "astar").waypoints_cells)
            content = _content(name, grid, start, goal, paths)
            content["generator"] = {"family": family, "seed": int(seed), "size": size, "density": density}
            content["notes"] = [f"generated by jaxtraj.worlds._generate: family {family}, size {size}, "
                                f"density {density:g}, seed {seed}"]  # fmt: skip
            world_from_dict(content)  # the content loads as it is
            return content
    raise ValueError(
        f"no feasible, connected start and goal in {ATTEMPTS} draws of {family} size {size} density {density:g} "
        f"(seed {seed}); lower the density"
    )


def write_world(content: dict, path: str | Path) -> Path:
    """Write world content (:func:`generate_world`) as a JSON file that :func:`jaxtraj.worlds.load_world` reads."""
    return write_text(path, to_json(content) + "\n")


@dataclass(frozen=True)
class Suite:
    """A named scenario suite: one family with fixed parameters; its worlds are the seeds'."""

    family: str
    size: int | None = None
    density: float | None = None


#: the built-in suites (``jaxtraj study --suite NAME``)
SUITES = {
    "columns": Suite("columns"),
    "dense-columns": Suite("columns", density=0.35),
    "maze": Suite("maze"),
    "spheres": Suite("spheres"),
}


def parse_seeds(text: str) -> range:
    """``"0:100"`` -> ``range(0, 100)``; ``"7"`` -> ``range(7, 8)``; ``ValueError`` otherwise."""
    first, colon, last = str(text).partition(":")
    try:
        seeds = range(int(first), int(last)) if colon else range(int(first), int(first) + 1)
    except ValueError:
        raise ValueError(f"seeds must be START:STOP or one seed, non-negative integers, got {text!r}") from None
    if seeds.start < 0 or len(seeds) == 0:
        raise ValueError(f"seeds must be START:STOP with 0 <= START < STOP, got {text!r}")
    return seeds


def suite_worlds(name: str, seeds: range | list[int]) -> dict[str, dict]:
    """The worlds of suite ``name`` (:data:`SUITES`) for ``seeds``: world name -> JSON content."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; use one of {sorted(SUITES)}")
    suite = SUITES[name]
    _check(suite.family, 0, suite.size, suite.density)
    worlds = (generate_world(suite.family, seed=s, size=suite.size, density=suite.density) for s in seeds)
    return {w["name"]: w for w in worlds}
