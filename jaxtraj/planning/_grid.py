"""Occupancy grids, neighbourhoods and a conservative, symmetric line-of-sight test.

Cells are addressed by integer indices; cell ``c`` is the closed unit box centred at ``c``
(the worlds put obstacle and cell centres at integer coordinates, no half-cell offset).
A cell is blocked iff its grid value is 1.

Line of sight between two cell centres holds iff no blocked cell's closed box touches
the segment (supercover: passing exactly through a corner or an edge touches every cell
that shares it). Boundary crossings are compared in exact integer arithmetic, so the
answer is the same from either end (see :mod:`jaxtraj.planning._kernels`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["GridMap", "NEIGHBOURHOODS", "PlanningError"]

#: allowed neighbourhoods per dimension; the first is the default
NEIGHBOURHOODS = {2: (8, 4), 3: (26, 6)}


class PlanningError(ValueError):
    """Planning is impossible for a stated reason (bad start/goal, no path, bad settings)."""


def _offsets(dimension: int, neighbourhood: int) -> np.ndarray:
    if neighbourhood not in NEIGHBOURHOODS[dimension]:
        raise PlanningError(
            f"neighbourhood {neighbourhood} is not defined in {dimension}D; use one of {NEIGHBOURHOODS[dimension]}"
        )
    steps = [d for d in itertools.product((-1, 0, 1), repeat=dimension) if any(d)]
    if neighbourhood in (4, 6):
        steps = [d for d in steps if sum(map(abs, d)) == 1]
    return np.array(steps, dtype=int)


@dataclass(frozen=True, eq=False)
class GridMap:
    """A 2D or 3D occupancy grid.

    Attributes:
        blocked: bool array, True where the cell is blocked.
        neighbourhood: 4 or 8 (2D), 6 or 26 (3D). A move to a neighbour is allowed iff the
            segment between the two centres has line of sight (so diagonal moves never cut
            a blocked corner).
    """

    blocked: np.ndarray
    neighbourhood: int = 0
    offsets: np.ndarray = field(init=False, repr=False)
    _padded: np.ndarray = field(init=False, repr=False)
    _strides: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        blocked = np.asarray(self.blocked, dtype=bool)
        if blocked.ndim not in (2, 3):
            raise PlanningError(f"a grid map must be 2D or 3D, got {blocked.ndim} dimensions")
        object.__setattr__(self, "blocked", blocked)
        hood = self.neighbourhood or NEIGHBOURHOODS[blocked.ndim][0]
        object.__setattr__(self, "neighbourhood", hood)
        object.__setattr__(self, "offsets", _offsets(blocked.ndim, hood))
        padded = np.pad(blocked, 1, constant_values=True)
        strides = np.array([int(np.prod(padded.shape[i + 1 :])) for i in range(blocked.ndim)], dtype=np.int64)
        object.__setattr__(self, "_padded", padded.ravel())
        object.__setattr__(self, "_strides", strides)

    @classmethod
    def from_grid(cls, grid, neighbourhood: int = 0) -> GridMap:
        """From a world's grid values (blocked iff == 1)."""
        return cls(np.asarray(grid) == 1, neighbourhood)

    @property
    def dimension(self) -> int:
        return self.blocked.ndim

    @property
    def shape(self) -> tuple[int, ...]:
        return self.blocked.shape

    def inside(self, cell) -> bool:
        c = tuple(int(v) for v in cell)
        return len(c) == self.dimension and all(0 <= v < n for v, n in zip(c, self.shape))

    def check_cell(self, cell, label: str) -> tuple[int, ...]:
        """``cell`` as a tuple; raises :class:`PlanningError` if it is outside the grid or blocked."""
        c = tuple(int(v) for v in np.asarray(cell).ravel())
        if len(c) != self.dimension:
            raise PlanningError(f"{label} {list(c)} has {len(c)} coordinates; the grid is {self.dimension}D")
        if not self.inside(c):
            raise PlanningError(f"{label} {list(c)} lies outside the grid of shape {list(self.shape)}")
        if self.blocked[c]:
            raise PlanningError(f"{label} {list(c)} lies inside an obstacle")
        return c

    # ---- flat, padded representation used by the compiled search ------------------------
    @property
    def padded(self) -> np.ndarray:
        """Flat bool occupancy of the grid with a border of blocked cells."""
        return self._padded

    @property
    def strides(self) -> np.ndarray:
        return self._strides

    def flat(self, cell) -> int:
        """Flat index in :attr:`padded` of a cell."""
        return int(np.dot(np.asarray(cell, dtype=np.int64) + 1, self._strides))

    def unflat(self, flat) -> np.ndarray:
        """Cells ``(K, d)`` of flat indices ``(K,)``."""
        flat = np.asarray(flat, dtype=np.int64)
        out = np.empty((flat.size, self.dimension), dtype=np.int64)
        rest = flat.copy()
        for i, s in enumerate(self._strides):
            out[:, i] = rest // s
            rest -= out[:, i] * s
        return out - 1

    def moves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(deltas, lengths, required, n_required)`` of the neighbourhood's moves.

        A move by offset ``o`` (flat delta ``deltas[k]``, length ``|o|`` cells) also needs
        the cells its segment touches on the way — for a diagonal move, every cell that
        shares the corner or edge it passes through (``cell + o`` restricted to a proper
        subset of its nonzero axes): ``required[k, :n_required[k]]`` (flat deltas).
        """
        deltas, lengths, required = [], [], []
        for off in self.offsets:
            axes = np.flatnonzero(off)
            extra = []
            for r in range(1, axes.size):
                for subset in itertools.combinations(axes, r):
                    o = np.zeros_like(off)
                    o[list(subset)] = off[list(subset)]
                    extra.append(int(o @ self._strides))
            deltas.append(int(off @ self._strides))
            lengths.append(math.sqrt(float(off @ off)))
            required.append(extra)
        width = max(1, max(len(r) for r in required))
        req = np.zeros((len(required), width), dtype=np.int64)
        for k, r in enumerate(required):
            req[k, : len(r)] = r
        return (np.array(deltas, np.int64), np.array(lengths), req, np.array([len(r) for r in required], np.int64))

    def line_of_sight(self, a, b) -> bool:
        """Whether the segment between the centres of cells ``a`` and ``b`` touches no blocked
        cell (exact supercover; symmetric)."""
        from ._kernels import line_of_sight

        for c in (a, b):
            if not self.inside(c):
                raise PlanningError(f"cell {list(c)} lies outside the grid of shape {list(self.shape)}")
        return bool(line_of_sight(self._padded, self._strides, self.dimension, self.flat(a), self.flat(b)))

    @property
    def heuristic_kind(self) -> int:
        """A* heuristic of the compiled search: 1 Manhattan (4/6-neighbourhood), 2 octile (8/26).
        Both are admissible and consistent for the neighbourhood's moves."""
        return 1 if self.neighbourhood in (4, 6) else 2
