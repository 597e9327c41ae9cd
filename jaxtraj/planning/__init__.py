"""Path planning on the worlds' grid maps: A* and Lazy Theta*, optionally clearance-aware.

:func:`plan` is the user-facing call: a world in, a :class:`GridPath` in cells and metres out.
With ``clearance=True`` every node and every leg of a 2D path keeps the UAV centre at least
``world.keep_out_radius`` from every column centre, the constraint the optimiser imposes; grid
paths without it hug obstacle corners (the stored Lazy Theta* paths pass 0.2 m from centres
where 0.355–0.425 m is required). A 3D path with ``clearance=True`` runs through sub-cells (a
third of a cell) whose centres keep each obstacle box's required distance
(:mod:`jaxtraj.worlds.boxes`).

Private modules: ``_grid`` (:class:`GridMap`), ``_search`` (the searches), ``_kernels`` (their
numba kernels) and ``_plan`` (:func:`plan`).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

#: public name -> the private module that defines it
_EXPORTS = {
    "GridMap": "_grid",
    "PlanningError": "_grid",
    "GridPath": "_plan",
    "plan": "_plan",
    "segment_clearance": "_plan",
    "astar": "_search",
    "lazy_theta_star": "_search",
}

__all__ = [
    "GridMap",
    "GridPath",
    "PlanningError",
    "astar",
    "lazy_theta_star",
    "plan",
    "segment_clearance",
]  # == sorted(_EXPORTS); tests/test_api.py checks it
if TYPE_CHECKING:  # the names for static analysis; at run time they load on first use
    from ._grid import GridMap, PlanningError
    from ._plan import GridPath, plan, segment_clearance
    from ._search import astar, lazy_theta_star

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
