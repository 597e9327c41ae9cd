"""Mesh: segments of Chebyshev–Gauss–Lobatto points on [0, t_f].

A mesh of ``S`` segments has ``points[k]`` CGL points in segment ``k`` and segment
lengths proportional to ``fractions[k]``. Consecutive segments share their junction
node, so the mesh has ``sum(points) - (S - 1)`` distinct nodes. PSM is ``S = 1``.

The fractions only place the segments of the *initial guess*; in the NLP the break
times are decision variables.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import chebyshev

__all__ = ["Mesh"]

MIN_POINTS = 3


@dataclass(frozen=True)
class Mesh:
    """Segments of CGL points.

    Attributes:
        points: number of CGL points of each segment (each >= 3).
        fractions: relative segment lengths, positive; normalised to sum to 1.
    """

    points: tuple[int, ...]
    fractions: tuple[float, ...]

    def __init__(self, points: Sequence[int] | int, fractions: Sequence[float] | None = None) -> None:
        pts = (points,) if np.isscalar(points) else tuple(points)
        if not pts:
            raise ValueError("a mesh needs at least one segment")
        for n in pts:
            if int(n) != n or n < MIN_POINTS:
                raise ValueError(f"each segment needs an integer number of points >= {MIN_POINTS}, got {pts}")
        pts = tuple(int(n) for n in pts)
        if fractions is None:
            fr = np.full(len(pts), 1.0 / len(pts))
        else:
            fr = np.asarray(fractions, dtype=float)
            if fr.shape != (len(pts),):
                raise ValueError(f"fractions must have one entry per segment ({len(pts)}), got {len(fr)}")
            if np.any(~np.isfinite(fr) | (fr <= 0)):
                raise ValueError(f"fractions must be finite and positive, got {fr.tolist()}")
            fr = fr / fr.sum()
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "fractions", tuple(float(f) for f in fr))

    @classmethod
    def single(cls, points: int) -> "Mesh":
        """One segment of ``points`` CGL points (PSM)."""
        return cls((points,))

    @classmethod
    def uniform(cls, segments: int, points: int) -> "Mesh":
        """``segments`` equal segments of ``points`` points each (PSEM)."""
        if int(segments) != segments or segments < 1:
            raise ValueError(f"segments must be a positive integer, got {segments!r}")
        return cls((points,) * int(segments))

    @property
    def n_segments(self) -> int:
        return len(self.points)

    @property
    def n_nodes(self) -> int:
        """Distinct nodes (junction nodes counted once)."""
        return sum(self.points) - (self.n_segments - 1)

    @property
    def n_points(self) -> int:
        """Collocation points, junction nodes counted once per segment."""
        return sum(self.points)

    @property
    def offsets(self) -> np.ndarray:
        """Global index of the first node of each segment, shape ``(S,)``."""
        return np.concatenate([[0], np.cumsum(np.asarray(self.points[:-1]) - 1)]).astype(int)

    def break_fractions(self) -> np.ndarray:
        """Segment boundaries in [0, 1], shape ``(S + 1,)``."""
        return np.concatenate([[0.0], np.cumsum(self.fractions)])

    def node_times(self, break_times: np.ndarray) -> np.ndarray:
        """Times of the distinct nodes, shape ``(n_nodes,)``, for break times of shape ``(S + 1,)``."""
        break_times = np.asarray(break_times, dtype=float)
        times = np.empty(self.n_nodes)
        for k, (n, off) in enumerate(zip(self.points, self.offsets)):
            t0, t1 = break_times[k], break_times[k + 1]
            times[off : off + n] = t0 + (chebyshev.nodes(n) + 1.0) * 0.5 * (t1 - t0)
        return times
