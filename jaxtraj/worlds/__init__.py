"""Built-in scenario worlds of the paper and their loader.

The JSON files in ``data/`` are the paper's scenarios (format: ``data/README.md``).
:func:`load_world` turns one into a :class:`World`: grid, obstacles and boundary states
in metres, ready for the planner and the trajectory optimiser.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["World", "WorldError", "available_worlds", "load_world", "world_from_dict"]


class WorldError(ValueError):
    """A world file is unknown or malformed."""


def _data_dir():
    return resources.files(__package__) / "data"


def available_worlds() -> list[str]:
    """Names of the built-in worlds, sorted."""
    return sorted(p.name[:-5] for p in _data_dir().iterdir() if p.name.endswith(".json"))


@dataclass(frozen=True, eq=False)
class World:
    """A scenario in metres (local z-up frame) and grid cells.

    Attributes:
        name: world name; dimension: 2 (columns) or 3 (spheres).
        grid: occupancy, int array of shape ``grid_shape``; a cell is blocked iff it is 1.
        cell_size: metres per cell; origin: metric position of cell index 0 per axis (2 or 3,).
        start_cell, goal_cell: grid indices (2 or 3,).
        start, goal: start and goal positions in metres (3,) (2D worlds at the flight altitude).
        flight_altitude: altitude of 2D worlds (m); ``None`` for 3D.
        obstacle_cells: unique obstacle cells, int (n, dimension).
        obstacle_centres: unique obstacle centres in metres (n, dimension).
        obstacle_radius: radius of each column / sphere (m).
        safe_radius: UAV safety radius (m).
        keep_out_radius: minimum allowed distance of the UAV centre from an obstacle centre (m).
        position_bounds: ``[[x_min, x_max], [y_min, y_max], [z_min, z_max]]`` (m), shape (3, 2).
        lazy_theta_path_cells, astar_path_cells: stored paths (cells).
        notes: remarks of the world file.
    """

    name: str
    dimension: int
    grid: np.ndarray
    cell_size: float
    origin: np.ndarray
    start_cell: np.ndarray
    goal_cell: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    flight_altitude: float | None
    obstacle_cells: np.ndarray
    obstacle_centres: np.ndarray
    obstacle_radius: float
    safe_radius: float
    keep_out_radius: float
    position_bounds: np.ndarray
    lazy_theta_path_cells: np.ndarray
    astar_path_cells: np.ndarray
    notes: tuple[str, ...] = ()

    def cells_to_metres(self, cells) -> np.ndarray:
        """Metric positions ``c * cell_size + origin`` of cell indices (..., dimension); no half-cell offset."""
        return np.asarray(cells, dtype=float) * self.cell_size + self.origin

    def metres_to_cells(self, points) -> np.ndarray:
        """Fractional cell coordinates of metric points (..., dimension)."""
        return (np.asarray(points, dtype=float)[..., : self.dimension] - self.origin) / self.cell_size

    def with_altitude(self, points_xy) -> np.ndarray:
        """3D points from metric points of the world's dimension (2D worlds get the flight altitude)."""
        p = np.atleast_2d(np.asarray(points_xy, dtype=float))
        if self.dimension == 3:
            return p
        return np.column_stack([p, np.full(len(p), self.flight_altitude)])


def _get(data: dict, key: str, where: str) -> Any:
    if key not in data:
        raise WorldError(f"world {where}: missing field {key!r}")
    return data[key]


def world_from_dict(data: dict, where: str = "<dict>") -> World:
    """Validate a world's JSON content and build the :class:`World`.

    Raises:
        WorldError: naming the missing or inconsistent field.
    """
    if not isinstance(data, dict):
        raise WorldError(f"world {where}: expected a JSON object, got {type(data).__name__}")
    name = str(_get(data, "name", where))
    dim = _get(data, "dimension", where)
    if dim not in (2, 3):
        raise WorldError(f"world {where}: 'dimension' must be 2 or 3, got {dim!r}")
    try:
        grid = np.asarray(_get(data, "grid", where), dtype=int)
    except (TypeError, ValueError) as exc:
        raise WorldError(f"world {where}: 'grid' is not a rectangular array of integers ({exc})") from None
    if grid.ndim != dim:
        raise WorldError(f"world {where}: 'grid' has {grid.ndim} dimensions, 'dimension' says {dim}")
    shape = list(_get(data, "grid_shape", where))
    if list(grid.shape) != shape:
        raise WorldError(f"world {where}: 'grid' has shape {list(grid.shape)}, 'grid_shape' says {shape}")
    metric = _get(data, "metric", where)
    cell_size = float(_get(data, "cell_size_m", where))
    if not cell_size > 0:
        raise WorldError(f"world {where}: 'cell_size_m' must be positive, got {cell_size}")
    origin = np.asarray(_get(data, "origin_m", where), dtype=float)
    if origin.shape != (dim,):
        raise WorldError(f"world {where}: 'origin_m' must have {dim} entries, got {origin.tolist()}")

    def cells(key: str, allow_empty: bool = False) -> np.ndarray:
        try:
            arr = np.asarray(_get(data, key, where), dtype=int).reshape(-1, dim)
        except (TypeError, ValueError):
            raise WorldError(f"world {where}: {key!r} must be a list of {dim}-component cells") from None
        if arr.size == 0 and not allow_empty:
            raise WorldError(f"world {where}: {key!r} is empty")
        if np.any(arr < 0) or np.any(arr >= np.asarray(grid.shape)):
            raise WorldError(f"world {where}: {key!r} has cells outside the grid {list(grid.shape)}")
        return arr

    start_cell = cells("start")[0]
    goal_cell = cells("goal")[0]
    for label, cell in (("start", start_cell), ("goal", goal_cell)):
        if grid[tuple(cell)] == 1:
            raise WorldError(f"world {where}: {label} cell {cell.tolist()} is blocked")
    obstacle_cells = np.unique(cells("obstacles", allow_empty=True), axis=0)
    start = np.asarray(_get(metric, "start_m", where + " metric"), dtype=float)
    goal = np.asarray(_get(metric, "goal_m", where + " metric"), dtype=float)
    for key, value in (("start_m", start), ("goal_m", goal)):
        if value.shape != (3,):
            raise WorldError(f"world {where}: metric.{key} must have 3 entries, got {value.tolist()}")
    bounds_d = _get(metric, "position_bounds_m", where + " metric")
    try:
        bounds = np.array([bounds_d[a] for a in "xyz"], dtype=float)
    except (KeyError, TypeError) as exc:
        raise WorldError(f"world {where}: metric.position_bounds_m needs x, y, z pairs ({exc})") from None
    if bounds.shape != (3, 2) or np.any(bounds[:, 0] >= bounds[:, 1]):
        raise WorldError(f"world {where}: metric.position_bounds_m must be increasing pairs, got {bounds.tolist()}")
    radius = float(_get(metric, "obstacle_radius_m", where + " metric"))
    safe = float(_get(metric, "uav_safe_radius_m", where + " metric"))
    keep_out = float(_get(metric, "keep_out_radius_m", where + " metric"))
    if not np.isclose(keep_out, radius + safe):
        raise WorldError(f"world {where}: keep_out_radius_m {keep_out} != obstacle_radius_m + uav_safe_radius_m")
    centres = obstacle_cells * cell_size + origin
    for label, point in (("start", start), ("goal", goal)):
        if np.any(point < bounds[:, 0]) or np.any(point > bounds[:, 1]):
            raise WorldError(f"world {where}: {label} {point.tolist()} lies outside the position bounds")
    altitude = float(metric["flight_altitude_m"]) if dim == 2 else None
    return World(
        name=name,
        dimension=dim,
        grid=grid,
        cell_size=cell_size,
        origin=origin,
        start_cell=start_cell,
        goal_cell=goal_cell,
        start=start,
        goal=goal,
        flight_altitude=altitude,
        obstacle_cells=obstacle_cells,
        obstacle_centres=centres,
        obstacle_radius=radius,
        safe_radius=safe,
        keep_out_radius=keep_out,
        position_bounds=bounds,
        lazy_theta_path_cells=cells("lazy_theta_path"),
        astar_path_cells=cells("astar_path"),
        notes=tuple(data.get("notes", ())),
    )


def load_world(name_or_path: str | Path) -> World:
    """Load a built-in world by name (see :func:`available_worlds`) or a JSON file by path.

    Raises:
        WorldError: unknown name, unreadable file, or malformed content (naming the field).
    """
    text = str(name_or_path)
    if text in available_worlds():
        source = _data_dir() / f"{text}.json"
        where = text
    else:
        path = Path(text)
        if not path.suffix == ".json" or not path.is_file():
            raise WorldError(f"unknown world {text!r}: not a built-in world ({', '.join(available_worlds())}) nor a JSON file")
        source, where = path, str(path)
    try:
        data = json.loads(source.read_text())
    except json.JSONDecodeError as exc:
        raise WorldError(f"world {where}: invalid JSON ({exc})") from None
    return world_from_dict(data, where)
