"""Obstacles of voxel (3D) worlds: the occupied cells as axis-aligned boxes.

The paper's code models every occupied cell of a 3D world as a sphere of radius
``cell * sqrt(3) / 2`` (circumscribed) and keeps the UAV centre ``r_sphere + r_uav`` from its
centre. That is safe but not true to the geometry: a free cell beside an occupied one has its
centre one cell from the sphere's centre, inside the keep-out zone, so the shipped worlds'
start and goal cells are infeasible, and every gap between two trunks one cell wide is closed.

**The model here** is the occupied cells themselves: the UAV centre keeps the UAV's radius
from every occupied cell box (side ``cell_size``, centred on the cell's metric position).

* Adjacent cells are merged into larger boxes (runs along z, then equal runs along y, then
  along x: :func:`merge_cells`). The union is exactly the occupied cells, with a fifth of the
  rows (forest 554 cells -> 102 boxes, orchard 707 -> 110, random_spheres 150 -> 99, with
  the endpoint cells below kept single), and a
  trajectory sliding along a trunk touches one box, not a seam of two nearly parallel rows.
* :func:`box_distances` measures the exact Euclidean distance to boxes, through a k-d tree of
  the box centres (a box within ``d`` of a point has its centre within ``d`` plus its
  half-diagonal), so no all-pairs array is built.
* The optimiser's rows use a smooth signed distance (:mod:`jaxtraj.uav`), which never exceeds the
  exact one by more than :data:`SMOOTHING_BOUND`; its rows keep that much more.

**Endpoints near an obstacle.** Where the start or goal lies closer than the UAV's radius to an
occupied cell (forest's goal and both of orchard's endpoints lie 0.05 m from the face of a
neighbouring cell; the UAV's radius is 0.0717 m), no trajectory from or to it can keep the
radius. Rule: each cell box closer than ``safe_radius + SMOOTHING_BOUND`` to an endpoint is kept
as a single cell (not merged), and the distance required of it is the smaller endpoint's own
distance to it (``required``); every other box requires the UAV's radius. So the trajectory
is never closer to such a cell than the endpoint itself is, and since the cell is one cell
wide, the relaxation only acts within ``safe_radius + 1.5 sqrt(3) cell_size`` of the endpoint
(0.33 m in forest and orchard). :attr:`Boxes.relaxed` marks the relaxed boxes, and the plan
reports them (:func:`relaxation_notes`); nothing is relaxed silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import KDTree

__all__ = [
    "Boxes",
    "MIN_CELL_M",
    "SMOOTHING_M",
    "SMOOTHING_BOUND",
    "box_distances",
    "exact_distance",
    "signed_distance",
    "clearance",
    "make_boxes",
    "merge_cells",
]

#: ``eps`` (m) of the smooth excess ``s(y) = (y + sqrt(y^2 + eps^2)) / 2`` in the optimiser's rows
SMOOTHING_M = 1e-3
#: boxes' half-extents must be at least this many ``eps``
MIN_HALF_IN_EPS = 10.0
#: the smallest cell (m) of a 3D world: 2 cm
MIN_CELL_M = 2 * MIN_HALF_IN_EPS * SMOOTHING_M
#: the most (m) by which the smooth distance of :func:`jaxtraj.uav.smooth_box_distance` exceeds
#: the exact one: per axis ``s(v) - max(v, 0) <= eps / 2`` and the smoothed ``|y|`` adds at most
#: ``eps^2 / (2 h)`` where it matters (``|y| >= h``), over 3 axes, with ``h >= 10 eps``; the
#: rows' radius is the requirement plus this
SMOOTHING_BOUND = math.sqrt(3.0) * (SMOOTHING_M / 2 + SMOOTHING_M / (2 * MIN_HALF_IN_EPS))


@dataclass(frozen=True, eq=False)
class Boxes:
    """Axis-aligned obstacle boxes.

    Attributes:
        lower_cells, upper_cells: first and last occupied cell of each box per axis, int ``(n, 3)``.
        centres: box centres (m), ``(n, 3)``; halves: half-extents (m), ``(n, 3)``.
        required: the distance (m) the UAV centre must keep from each box, ``(n,)``: the UAV's
            radius, or a relaxed endpoint's own distance (module docstring).
        relaxed: which boxes are relaxed for an endpoint, bool ``(n,)``.
    """

    lower_cells: np.ndarray
    upper_cells: np.ndarray
    centres: np.ndarray
    halves: np.ndarray
    required: np.ndarray
    relaxed: np.ndarray

    def __len__(self) -> int:
        return len(self.centres)

    @cached_property
    def tree(self) -> KDTree:
        """k-d tree of the box centres (built once per world)."""
        return KDTree(self.centres.reshape(-1, 3))

    @cached_property
    def diagonal(self) -> float:
        """The largest half-diagonal (m): a box within ``d`` of a point has its centre within ``d`` plus this."""
        return float(np.linalg.norm(self.halves, axis=1).max()) if len(self) else 0.0


def merge_cells(cells) -> tuple[np.ndarray, np.ndarray]:
    """Merge integer cells ``(n, d)`` into boxes: runs along the last axis, then runs of equal
    boxes along each earlier axis. Returns the first and last cell of each box, ``(m, d)`` each;
    the boxes are disjoint and their union is exactly the cells (duplicates ignored)."""
    cells = np.unique(np.asarray(cells, dtype=np.int64).reshape(-1, np.shape(cells)[-1]), axis=0)
    dim = cells.shape[1]
    boxes: list[tuple[tuple[int, ...], tuple[int, ...]]] = []
    for axis in range(dim - 1, -1, -1):
        if axis == dim - 1:  # unit boxes, merged along the last axis below
            items = [(tuple(c), tuple(c)) for c in cells.tolist()]
        else:
            items = boxes
        groups: dict[tuple, list[tuple[tuple[int, ...], tuple[int, ...]]]] = {}
        for lo, hi in items:
            key = lo[:axis] + lo[axis + 1 :] + hi[:axis] + hi[axis + 1 :]
            groups.setdefault(key, []).append((lo, hi))
        boxes = []
        for group in groups.values():
            group.sort(key=lambda b: b[0][axis])
            lo, hi = group[0]
            for nlo, nhi in group[1:]:
                if nlo[axis] == hi[axis] + 1:
                    hi = hi[:axis] + (nhi[axis],) + hi[axis + 1 :]
                else:
                    boxes.append((lo, hi))
                    lo, hi = nlo, nhi
            boxes.append((lo, hi))
    boxes.sort()
    lower = np.array([b[0] for b in boxes], dtype=np.int64).reshape(-1, dim)
    upper = np.array([b[1] for b in boxes], dtype=np.int64).reshape(-1, dim)
    return lower, upper


def signed_distance(points, centres, halves) -> np.ndarray:
    """Exact signed distance (m) from points to boxes, broadcast over ``(..., 3)``: negative inside a
    box, by the depth to its nearest face. Computed one axis at a time: for 2000 points and 128
    boxes, 4x faster than on the ``(2000, 128, 3)`` array (the UAV rows rank their boxes by it at
    every call, :func:`jaxtraj.uav.nearest_boxes`)."""
    points, centres, halves = np.asarray(points, dtype=float), np.asarray(centres), np.asarray(halves)
    outside, inside = 0.0, -np.inf
    for axis in range(3):
        q = np.abs(points[..., axis] - centres[..., axis]) - halves[..., axis]
        outside = outside + np.maximum(q, 0.0) ** 2
        inside = np.maximum(inside, q)
    return np.sqrt(outside) + np.minimum(inside, 0.0)


def exact_distance(points, centres, halves) -> np.ndarray:
    """Exact distance (m) from points to boxes, broadcast over ``(..., 3)`` (0 inside a box)."""
    return np.maximum(signed_distance(points, centres, halves), 0.0)


def box_distances(boxes: Boxes, points, reach) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact distances from points ``(K, 3)`` to every box within ``reach`` (m; scalar or ``(K,)``).

    Returns ``(point, box, distance)``, three ``(P,)`` arrays of the pairs found. The boxes' k-d
    tree gives the candidates (centre within ``reach`` plus the largest half-diagonal).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))[:, :3]
    reach = np.broadcast_to(np.asarray(reach, dtype=float), (len(p),))
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    if len(boxes) == 0 or len(p) == 0:
        return empty
    near = boxes.tree.query_ball_point(p, reach + boxes.diagonal)
    counts = np.fromiter((len(n) for n in near), dtype=np.int64, count=len(p))
    if counts.sum() == 0:
        return empty
    point = np.repeat(np.arange(len(p)), counts)
    box = np.concatenate([np.asarray(n, dtype=np.int64) for n in near if n])
    distance = exact_distance(p[point], boxes.centres[box], boxes.halves[box])
    keep = distance <= reach[point]
    return point[keep], box[keep], distance[keep]


def clearance(boxes: Boxes, points) -> tuple[np.ndarray, np.ndarray]:
    """Smallest ``distance - required`` (m) over the boxes for points ``(K, 3)``, and its box.

    Exact: the box of the nearest centre bounds it, and only boxes that can beat that bound are
    measured. ``+inf`` and ``-1`` without boxes."""
    p = np.atleast_2d(np.asarray(points, dtype=float))[:, :3]
    best = np.full(len(p), np.inf)
    which = np.full(len(p), -1)
    if len(boxes) == 0:
        return best, which
    _, nearest = boxes.tree.query(p)
    bound = exact_distance(p, boxes.centres[nearest], boxes.halves[nearest])
    # d_j - req_j >= d_j - max(req), so a box farther than bound + max(req) cannot be the smallest
    point, box, distance = box_distances(boxes, p, bound + boxes.required.max() * (1 + 1e-12))
    gap = distance - boxes.required[box]
    order = np.lexsort((gap, point))
    first = np.unique(point[order], return_index=True)[1]
    best[point[order][first]] = gap[order][first]
    which[point[order][first]] = box[order][first]
    return best, which


def make_boxes(cells, cell_size: float, origin, safe_radius: float, endpoints) -> Boxes:
    """The :class:`Boxes` of occupied ``cells`` ``(n, 3)``, with the endpoint rule of the module
    docstring for the ``endpoints`` ``(2, 3)`` (m)."""
    if cell_size / 2 < MIN_HALF_IN_EPS * SMOOTHING_M:
        raise ValueError(f"cell_size_m {cell_size} is below {MIN_CELL_M} m, the smallest cell the smooth box "
                         "distance is accurate for")  # fmt: skip
    cells = np.unique(np.asarray(cells, dtype=np.int64).reshape(-1, 3), axis=0)
    origin = np.asarray(origin, dtype=float)
    half = np.full(3, cell_size / 2)
    ends = np.asarray(endpoints, dtype=float).reshape(-1, 3)
    centres = cells * cell_size + origin
    to_ends = exact_distance(ends[:, None], centres[None], half)  # (endpoints, cells)
    near = to_ends.min(axis=0) < safe_radius + SMOOTHING_BOUND
    merged_lower, merged_upper = merge_cells(cells[~near])
    own = np.minimum(to_ends[:, near].min(axis=0), safe_radius)  # the endpoints' own distances
    lower = np.concatenate([merged_lower, cells[near]])
    upper = np.concatenate([merged_upper, cells[near]])
    required = np.concatenate([np.full(len(merged_lower), safe_radius), own])
    return Boxes(
        lower_cells=lower,
        upper_cells=upper,
        centres=(lower + upper) / 2 * cell_size + origin,
        halves=((upper - lower) / 2 + 0.5) * cell_size,
        required=required,
        relaxed=required < safe_radius,
    )
