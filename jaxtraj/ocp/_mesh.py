"""Mesh: segments of Chebyshev–Gauss–Lobatto points on [0, t_f].

A mesh of ``S`` segments has ``points[k]`` CGL points in segment ``k`` and segment
lengths proportional to ``fractions[k]``. Consecutive segments share their junction
node, so the mesh has ``sum(points) - (S - 1)`` distinct nodes. PSM is ``S = 1``.

The fractions place the segments: the break times are ``T_k = F_k t_f`` with ``F_k`` the
cumulative fractions and ``t_f`` free. With ``free_breaks=True`` the fractions only place the
segments of the initial guess, and every break time is a decision variable (see
:mod:`jaxtraj.ocp._transcription` for why that is not the default).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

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
        free_breaks: the break times are free NLP variables (not fixed fractions of ``t_f``).
    """

    points: tuple[int, ...]
    fractions: tuple[float, ...]
    free_breaks: bool

    def __init__(
        self,
        points: Sequence[int] | int,
        fractions: Sequence[float] | np.ndarray | None = None,
        *,
        free_breaks: bool = False,
    ) -> None:
        pts = tuple(np.atleast_1d(points).tolist())  # a scalar of any number type is one segment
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
        object.__setattr__(self, "free_breaks", bool(free_breaks))

    @classmethod
    def single(cls, points: int) -> Mesh:
        """One segment of ``points`` CGL points (PSM)."""
        return cls((points,))

    @classmethod
    def uniform(cls, segments: int, points: int, *, free_breaks: bool = False) -> Mesh:
        """``segments`` equal segments of ``points`` points each (PSEM)."""
        if int(segments) != segments or segments < 1:
            raise ValueError(f"segments must be a positive integer, got {segments!r}")
        return cls((points,) * int(segments), free_breaks=free_breaks)

    def with_segments(self, points: Sequence[int], fractions: Sequence[float] | np.ndarray) -> Mesh:
        """A mesh of other segments with the same ``free_breaks`` setting."""
        return Mesh(points, fractions, free_breaks=self.free_breaks)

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

    def segment_nodes(self, k: int) -> slice:
        """Slice of segment ``k``'s nodes among the mesh's distinct nodes (its junctions included)."""
        off = int(self.offsets[k])
        return slice(off, off + self.points[k])

    def break_fractions(self) -> np.ndarray:
        """Segment boundaries in [0, 1], shape ``(S + 1,)``."""
        return np.concatenate([[0.0], np.cumsum(self.fractions)])

    def locate(self, times, break_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index ``(K,)`` and local coordinate ``tau`` in [-1, 1] ``(K,)`` of ``times`` (K,) (s),
        for break times ``(S + 1,)``; times outside ``[0, t_f]`` are clamped to the ends."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        break_times = np.asarray(break_times, dtype=float)
        seg = np.clip(np.searchsorted(break_times, t, side="right") - 1, 0, self.n_segments - 1)
        t0, t1 = break_times[seg], break_times[seg + 1]
        return seg, np.clip(2.0 * (t - t0) / (t1 - t0) - 1.0, -1.0, 1.0)

    @staticmethod
    def time_of(segment, tau, break_times: np.ndarray) -> np.ndarray:
        """Times (s) of local coordinates ``tau`` in [-1, 1] of segments ``segment`` (arrays of one
        shape), for break times ``(S + 1,)``: the map that :meth:`locate` inverts."""
        break_times = np.asarray(break_times, dtype=float)
        segment = np.asarray(segment)
        t0, t1 = break_times[segment], break_times[segment + 1]
        return t0 + (np.asarray(tau, dtype=float) + 1.0) * 0.5 * (t1 - t0)

    @property
    def point_segment(self) -> np.ndarray:
        """Segment of each collocation point, shape ``(n_points,)`` (junction nodes once per segment)."""
        return np.repeat(np.arange(self.n_segments), self.points)

    @property
    def point_node(self) -> np.ndarray:
        """Node of each collocation point, shape ``(n_points,)``."""
        return np.concatenate([off + np.arange(n) for off, n in zip(self.offsets, self.points, strict=True)])

    @property
    def point_tau(self) -> np.ndarray:
        """Local coordinate of each collocation point, shape ``(n_points,)``."""
        return np.concatenate([chebyshev.nodes(n) for n in self.points])

    def node_times(self, break_times: np.ndarray) -> np.ndarray:
        """Times of the distinct nodes, shape ``(n_nodes,)``, for break times of shape ``(S + 1,)``."""
        times = np.empty(self.n_nodes)
        times[self.point_node] = self.time_of(self.point_segment, self.point_tau, break_times)
        return times
