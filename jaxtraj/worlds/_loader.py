"""Read and validate world files into :class:`World` objects; see :mod:`jaxtraj.worlds`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import KDTree

from .boxes import MIN_CELL_M, Boxes, exact_distance, make_boxes

#: the grid's values: free, blocked, start marker (free), goal marker (free)
GRID_VALUES = (0, 1, 2, 3)


class WorldError(ValueError):
    """A world file is unknown or malformed."""


def data_dir():
    """The directory of the built-in world files (``<name>.json``), a :mod:`importlib.resources` path."""
    return resources.files("jaxtraj.worlds") / "data"


def available_worlds() -> list[str]:
    """Names of the built-in worlds, sorted."""
    return sorted(p.name[:-5] for p in data_dir().iterdir() if p.name.endswith(".json"))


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
        source: where it was loaded from (a built-in name or a file path), for messages.
        boxes: 3D worlds: the occupied cells as merged boxes, the obstacle model of the
            optimiser and of every clearance measure (:mod:`jaxtraj.worlds.boxes`, which says why
            not the file's spheres); ``None`` in 2D, whose obstacles are the file's columns.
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
    source: str = ""
    boxes: Boxes | None = None

    @property
    def blocked(self) -> np.ndarray:
        """Cells the path planner may not enter, bool ``grid_shape``: the grid's blocked cells and
        every obstacle cell (random_spheres lists its obstacles only in ``obstacles``)."""
        blocked = self.grid == 1
        blocked[tuple(self.obstacle_cells.T)] = True
        return blocked

    def cells_to_metres(self, cells) -> np.ndarray:
        """Metric positions ``c * cell_size + origin`` of cell indices (..., dimension); no half-cell offset."""
        return np.asarray(cells, dtype=float) * self.cell_size + self.origin

    def metres_to_cells(self, points) -> np.ndarray:
        """Fractional cell coordinates of metric points (..., dimension)."""
        return (np.asarray(points, dtype=float)[..., : self.dimension] - self.origin) / self.cell_size

    def nearest_obstacle(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Distance (m) from each point ``(K, >= dimension)`` to the nearest obstacle centre (xy for
        columns, xyz for spheres) and that obstacle's index; ``+inf`` and ``-1`` without obstacles."""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, : self.dimension]
        if len(self.obstacle_centres) == 0:
            return np.full(len(p), np.inf), np.full(len(p), -1)
        distance, index = KDTree(self.obstacle_centres).query(p)
        return np.asarray(distance), np.asarray(index)

    def check_endpoints(self) -> None:
        """Raise :class:`WorldError` when the start or goal of a 2D world lies within the keep-out
        radius of a column: no trajectory from or to it can keep the clearance the optimiser
        imposes. (3D worlds relax the boxes next to an endpoint instead, and say so:
        :mod:`jaxtraj.worlds.boxes`.)"""
        if self.boxes is not None:
            return
        distance, nearest = self.nearest_obstacle([self.start, self.goal])
        for label, point, d, k in zip(("start", "goal"), (self.start, self.goal), distance, nearest):
            if d < self.keep_out_radius:
                raise WorldError(
                    f"world {self.source or self.name}: {label} {np.round(point, 6).tolist()} "
                    "lies within the keep-out radius "
                    f"{self.keep_out_radius:.3g} m of the obstacle at cell {self.obstacle_cells[k].tolist()} "
                    f"({d:.3g} m from its centre): no trajectory can start or end there"
                )

    def endpoint_notes(self) -> list[str]:
        """One line per endpoint of a 3D world that lies closer to an occupied cell than the UAV's
        radius, saying which cells are relaxed to its own distance (:mod:`jaxtraj.worlds.boxes`);
        empty when none is (and in 2D, where such an endpoint is refused)."""
        if self.boxes is None or not self.boxes.relaxed.any():
            return []
        b, notes = self.boxes, []
        reach = self.safe_radius + 1.5 * np.sqrt(3.0) * self.cell_size
        for label, point in (("start", self.start), ("goal", self.goal)):
            own = exact_distance(point, b.centres, b.halves)
            mine = b.relaxed & (own < self.safe_radius)
            if mine.any():
                k = int(np.argmin(np.where(mine, own, np.inf)))
                notes.append(
                    f"{label} {np.round(point, 6).tolist()} lies {own[k]:.3g} m from the occupied cell "
                    f"{b.lower_cells[k].tolist()}, closer than the UAV radius {self.safe_radius:.3g} m: "
                    f"{int(mine.sum())} cell(s) next to it keep only the {label}'s own distance "
                    f"(within {reach:.2f} m of it)"
                )
        return notes

    def with_altitude(self, points_xy) -> np.ndarray:
        """3D points from metric points of the world's dimension (2D worlds get the flight altitude)."""
        p = np.atleast_2d(np.asarray(points_xy, dtype=float))
        if self.dimension == 3:
            return p
        return np.column_stack([p, np.full(len(p), self.flight_altitude)])


def _get(data: dict, key: str, where: str, section: str = "") -> Any:
    if key not in data:
        raise WorldError(f"world {where}: missing field {section + key!r}")
    return data[key]


def _number(value: Any, label: str, where: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite JSON number (not a bool, a string or a list), or a WorldError naming ``label``."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
    ok = ok and not (positive and value <= 0) and not (nonnegative and value < 0)
    if not ok:
        kind = "positive" if positive else "non-negative" if nonnegative else ""
        raise WorldError(f"world {where}: {label!r} must be a finite {kind + ' ' if kind else ''}number, got {value!r}")
    return float(value)


def _numbers(value: Any, label: str, where: str, size: int) -> np.ndarray:
    """``size`` finite JSON numbers, or a WorldError naming ``label``."""
    if not isinstance(value, list) or len(value) != size:
        raise WorldError(f"world {where}: {label!r} must be a list of {size} numbers, got {value!r}")
    return np.array([_number(v, label, where) for v in value])


def _integers(value: Any, label: str, where: str) -> np.ndarray:
    """A rectangular array of integral JSON numbers (ints, or floats with no fraction)."""
    try:
        arr = np.asarray(value)
    except ValueError:
        arr = None
    if arr is None or arr.dtype.kind not in "iuf" or (arr.dtype.kind == "f" and not np.all(np.isfinite(arr))):
        raise WorldError(f"world {where}: {label!r} must be a rectangular array of integers")
    if arr.dtype.kind == "f":
        if np.any(arr != np.round(arr)):
            raise WorldError(f"world {where}: {label!r} has fractional entries; cells are integer indices")
        arr = arr.astype(np.int64)
    return arr.astype(np.int64, copy=False)


def world_from_dict(data: dict, where: str = "<dict>") -> World:
    """Validate a world's JSON content and build the :class:`World`.

    Every field is checked, and the error names it: types (numbers are finite JSON numbers,
    cells integer indices inside the grid, grid values 0 free, 1 blocked, 2 and 3 the start and
    goal markers), and meaning: the metric start and goal are the start and goal cells in metres
    (at the flight altitude in 2D), distinct, inside the position bounds and outside every
    obstacle. (Outside every keep-out zone too is what a trajectory needs; the optimiser's
    problem checks it, :meth:`World.check_endpoints`, as the shipped 3D worlds' endpoints lie
    within the keep-out radius of a neighbouring cell while a grid path still exists.)

    Raises:
        WorldError: naming the missing or inconsistent field.
    """
    if not isinstance(data, dict):
        raise WorldError(f"world {where}: expected a JSON object, got {type(data).__name__}")
    name = _get(data, "name", where)
    if not isinstance(name, str) or not name:
        raise WorldError(f"world {where}: 'name' must be a non-empty string, got {name!r}")
    dim = _get(data, "dimension", where)
    if isinstance(dim, bool) or dim not in (2, 3):
        raise WorldError(f"world {where}: 'dimension' must be 2 or 3, got {dim!r}")
    dim = int(dim)
    shape = _get(data, "grid_shape", where)
    if (not isinstance(shape, list) or len(shape) != dim
            or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in shape)):  # fmt: skip
        raise WorldError(f"world {where}: 'grid_shape' must be a list of {dim} positive integers, got {shape!r}")
    grid = _integers(_get(data, "grid", where), "grid", where)
    if grid.ndim != dim:
        raise WorldError(f"world {where}: 'grid' has {grid.ndim} dimensions, 'dimension' says {dim}")
    if list(grid.shape) != shape:
        raise WorldError(f"world {where}: 'grid' has shape {list(grid.shape)}, 'grid_shape' says {shape}")
    values = np.unique(grid)
    if not np.isin(values, GRID_VALUES).all():
        raise WorldError(f"world {where}: 'grid' values must be 0 (free), 1 (blocked), 2 (start) or 3 (goal), "
                         f"got {sorted(set(values.tolist()) - set(GRID_VALUES))}")  # fmt: skip
    metric = _get(data, "metric", where)
    if not isinstance(metric, dict):
        raise WorldError(f"world {where}: 'metric' must be a JSON object, got {type(metric).__name__}")
    cell_size = _number(_get(data, "cell_size_m", where), "cell_size_m", where, positive=True)
    origin = _numbers(_get(data, "origin_m", where), "origin_m", where, dim)
    if dim == 3 and cell_size < MIN_CELL_M:
        raise WorldError(f"world {where}: 'cell_size_m' {cell_size} is below {MIN_CELL_M:g} m, the smallest cell of a "
                         "3D world (the optimiser's smooth distance to the cells is accurate from there)")  # fmt: skip

    def cells(key: str, allow_empty: bool = False) -> np.ndarray:
        arr = _integers(_get(data, key, where), key, where)
        if arr.size == 0 and allow_empty:
            return np.zeros((0, dim), dtype=np.int64)
        if arr.size == 0 or arr.shape[-1] != dim or arr.ndim > 2:
            raise WorldError(f"world {where}: {key!r} must be a non-empty list of {dim}-component cells")
        arr = arr.reshape(-1, dim)
        if np.any(arr < 0) or np.any(arr >= np.asarray(grid.shape)):
            raise WorldError(f"world {where}: {key!r} has cells outside the grid {list(grid.shape)}")
        return arr

    def one_cell(key: str) -> np.ndarray:
        arr = cells(key)
        if len(arr) != 1:
            raise WorldError(f"world {where}: {key!r} must be one cell, got {len(arr)}")
        return arr[0]

    start_cell, goal_cell = one_cell("start"), one_cell("goal")
    if np.array_equal(start_cell, goal_cell):
        raise WorldError(f"world {where}: 'start' and 'goal' are the same cell {start_cell.tolist()}")
    for label, cell, marker in (("start", start_cell, 2), ("goal", goal_cell, 3)):
        if grid[tuple(cell)] == 1:
            raise WorldError(f"world {where}: {label} cell {cell.tolist()} is blocked")
        stray = np.argwhere(grid == marker)
        stray = stray[np.any(stray != cell, axis=1)]
        if len(stray):
            raise WorldError(f"world {where}: 'grid' has the {label} marker {marker} at {stray[0].tolist()}, "
                             f"not at the {label} cell {cell.tolist()}")  # fmt: skip
    obstacle_cells = np.unique(cells("obstacles", allow_empty=True), axis=0)
    if dim == 2:
        altitude = _number(_get(metric, "flight_altitude_m", where, "metric."), "metric.flight_altitude_m", where)
    else:
        altitude = None
    start = _numbers(_get(metric, "start_m", where, "metric."), "metric.start_m", where, 3)
    goal = _numbers(_get(metric, "goal_m", where, "metric."), "metric.goal_m", where, 3)
    for key, point, cell in (("start_m", start, start_cell), ("goal_m", goal, goal_cell)):
        expected = cell * cell_size + origin
        if altitude is not None:  # 2D: the flight altitude
            expected = np.append(expected, altitude)
        if not np.allclose(point, expected, rtol=0.0, atol=1e-6 * cell_size):
            raise WorldError(f"world {where}: metric.{key} {point.tolist()} is not the {key[:-2]} cell "
                             f"{cell.tolist()} in metres {np.round(expected, 9).tolist()}")  # fmt: skip
    bounds_d = _get(metric, "position_bounds_m", where, "metric.")
    if not isinstance(bounds_d, dict):
        raise WorldError(f"world {where}: 'metric.position_bounds_m' must be an object with x, y, z pairs")
    bounds = np.array([_numbers(_get(bounds_d, a, where, "metric.position_bounds_m."), f"metric.position_bounds_m.{a}",
                                where, 2) for a in "xyz"])  # fmt: skip
    if np.any(bounds[:, 0] >= bounds[:, 1]):
        raise WorldError(f"world {where}: metric.position_bounds_m must be increasing pairs, got {bounds.tolist()}")
    radius = _number(
        _get(metric, "obstacle_radius_m", where, "metric."), "metric.obstacle_radius_m", where, positive=True
    )
    safe = _number(
        _get(metric, "uav_safe_radius_m", where, "metric."), "metric.uav_safe_radius_m", where, nonnegative=True
    )
    keep_out = _number(_get(metric, "keep_out_radius_m", where, "metric."), "metric.keep_out_radius_m", where)
    if not np.isclose(keep_out, radius + safe):
        raise WorldError(f"world {where}: keep_out_radius_m {keep_out} != obstacle_radius_m + uav_safe_radius_m")
    centres = obstacle_cells * cell_size + origin
    for label, point in (("start", start), ("goal", goal)):
        if np.any(point < bounds[:, 0]) or np.any(point > bounds[:, 1]):
            raise WorldError(f"world {where}: {label} {point.tolist()} lies outside the position bounds")
    notes = data.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise WorldError(f"world {where}: 'notes' must be a list of strings")
    world = World(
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
        notes=tuple(notes),
        source=where,
        boxes=None if dim == 2 else make_boxes(obstacle_cells, cell_size, origin, safe, [start, goal]),
    )
    distance, nearest = world.nearest_obstacle([start, goal])
    for label, point, d, k in zip(("start", "goal"), (start, goal), distance, nearest):
        if d < radius:
            raise WorldError(
                f"world {where}: {label} {point.tolist()} lies inside the obstacle at cell "
                f"{obstacle_cells[k].tolist()} ({d:.3g} m from its centre, radius {radius:.3g} m)"
            )
    return world


def read_world(name_or_path: str | Path) -> tuple[dict, str]:
    """The JSON content of a built-in world (by name, see :func:`available_worlds`) or a file (by
    path), unchecked, and where it is from (for messages); :func:`load_world` checks it.

    Raises:
        WorldError: unknown name, unreadable file, or not JSON.
    """
    text = str(name_or_path)
    if text in available_worlds():
        source = data_dir() / f"{text}.json"
        where = text
    else:
        path = Path(text)
        if not path.suffix == ".json" or not path.is_file():
            raise WorldError(
                f"unknown world {text!r}: not a built-in world ({', '.join(available_worlds())}) nor a JSON file"
            )
        source, where = path, str(path)
    try:
        return json.loads(source.read_bytes().decode("utf-8")), where
    except UnicodeDecodeError as exc:
        raise WorldError(f"world {where}: not UTF-8 text (byte {exc.start}); a world file is JSON") from None
    except OSError as exc:
        raise WorldError(f"world {where}: cannot read the file ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise WorldError(f"world {where}: invalid JSON ({exc})") from None
    except RecursionError:
        raise WorldError(f"world {where}: invalid JSON (nested too deeply)") from None


def load_world(name_or_path: str | Path) -> World:
    """Load a built-in world by name (see :func:`available_worlds`) or a JSON file by path.

    Raises:
        WorldError: unknown name, unreadable file, or malformed content (naming the field).
    """
    return world_from_dict(*read_world(name_or_path))
