"""Mesh-refinement rules as objects (paper Section III-C): how a mesh above the tolerance changes.

* a **points rule** says how many points a segment of ``N`` points with error ``eps_a,max``
  gets: :class:`AlgebraicPoints` (the default: what an error decaying like ``N^-order`` needs,
  with a margin) or the paper's :class:`PaperPoints` (``N + P_k``,
  ``P_k = max(ceil(log_N(eps_a,max / eps)), 3)``, :func:`points_to_add`);
* a **mesh rule** is the method: :class:`PSM` (one segment, more points) or :class:`PSEM`
  (a segment split at its largest error deflection, or given more points), each with its points
  rule. Segments within tolerance stay.

Where we differ from the paper, and why: near the tolerance ``P_k`` is 3 points whatever the
error, while obstacle contacts make the error fall algebraically, so the paper's rule stalls
(simple2 PSM: ``eps_a,max = 0.0146`` after 10 iterations). PSEM also splits a segment where its
solution enters or leaves a bound (:func:`~jaxtraj.ocp.bound_junctions`), which no residual sees,
and splits a segment that would need more than ``max_segment_points`` into pieces of equal error,
so a boundary layer gets short segments. :meth:`MeshRule.confirm` (a quarter more points) and
:meth:`MeshRule.split` test whether the objective has settled.

``PSM(rule=PaperPoints())`` and ``PSEM(rule=PaperPoints(), max_segment_points=None,
split_junctions=False)`` are the paper's rules exactly (with ``RefinementSettings(settle=False)``,
its stop rule). A rule of one's own is any object with the methods of :class:`PointsRule` or
:class:`MeshRule`; :func:`method_named` and :func:`points_rule_named` turn the command line's
names into rules. Measurements: ``docs/design-decisions.md``, "Refinement rules".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from . import chebyshev
from ._error import ErrorReport
from ._mesh import Mesh
from ._problem import integer_at_least

__all__ = [
    "PointsRule",
    "MeshRule",
    "PaperPoints",
    "AlgebraicPoints",
    "PSM",
    "PSEM",
    "points_to_add",
    "method_named",
    "points_rule_named",
    "check_method",
    "METHOD_NAMES",
    "POINTS_RULE_NAMES",
]


#: the confirmation mesh's growth of a segment's points (at least MIN_CONFIRM_ADDED more)
CONFIRM_GROWTH = 1.25
MIN_CONFIRM_ADDED = 3
#: pieces of a segment split where its error is: ``sqrt(eps_a,max / eps)``, 2 to this many
MAX_PIECES = 8


def points_to_add(n_points: int, abs_max: float, tolerance: float) -> int:
    """The paper's ``P_k = max(ceil(log_{N_k}(eps_a,max / eps)), 3)``."""
    return max(math.ceil(math.log(abs_max / tolerance) / math.log(n_points)), 3)


@runtime_checkable
class PointsRule(Protocol):
    """How many points a segment above the tolerance gets."""

    name: ClassVar[str]

    def new_points(self, n_points: int, abs_max: float, tolerance: float) -> int:
        """Points for a segment of ``n_points`` with error ``abs_max`` > ``tolerance`` (uncapped)."""
        ...


@runtime_checkable
class MeshRule(Protocol):
    """How a mesh whose error is above the tolerance is refined (the method)."""

    name: ClassVar[str]

    def check_mesh(self, mesh: Mesh) -> None:
        """Raise ``ValueError`` if the rule cannot refine ``mesh``."""
        ...

    def refine(
        self,
        mesh: Mesh,
        report: ErrorReport,
        break_times: np.ndarray,
        *,
        tolerance: float,
        min_points: int,
        max_points: int,
        junctions: Sequence[np.ndarray] = (),
    ) -> Mesh | None:
        """The next mesh, or ``None`` when no segment above ``tolerance`` can be refined;
        ``junctions`` are the solution's bound junctions per segment (``tau``,
        :func:`~jaxtraj.ocp.bound_junctions`)."""
        ...

    def confirm(self, mesh: Mesh, break_times: np.ndarray, *, max_points: int) -> Mesh | None:
        """A finer mesh than ``mesh`` with the same segments, whose objective tests whether the
        solution's has settled (``RefinementSettings.objective_tolerance``), or ``None`` where
        every segment has ``max_points``."""
        ...

    def split(
        self, mesh: Mesh, break_times: np.ndarray, *, min_points: int, junctions: Sequence[np.ndarray]
    ) -> Mesh | None:
        """``mesh`` split at the ``junctions``, or ``None`` where there are none or the rule does
        not split (PSM)."""
        ...


@dataclass(frozen=True)
class PaperPoints:
    """The paper's rule: ``N + P_k`` points."""

    name: ClassVar[str] = "paper"

    def new_points(self, n_points: int, abs_max: float, tolerance: float) -> int:
        return n_points + points_to_add(n_points, abs_max, tolerance)


@dataclass(frozen=True)
class AlgebraicPoints:
    """Predict the points an error ``~ N^-order`` needs, times ``margin``; at least the paper's
    ``N + P_k``, at most ``growth N`` (see the module docstring).

    Attributes:
        order: assumed algebraic decay of ``eps_a,max`` with ``N`` (> 0).
        margin: factor on the predicted points (>= 1).
        growth: largest factor on ``N`` in one step (> 1).
    """

    order: float = 2.0
    margin: float = 1.1
    growth: float = 2.0
    name: ClassVar[str] = "algebraic"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.order) and self.order > 0):
            raise ValueError(f"order must be finite and positive, got {self.order}")
        if not (math.isfinite(self.margin) and self.margin >= 1):
            raise ValueError(f"margin must be finite and >= 1, got {self.margin}")
        if not (math.isfinite(self.growth) and self.growth > 1):
            raise ValueError(f"growth must be finite and > 1, got {self.growth}")

    def new_points(self, n_points: int, abs_max: float, tolerance: float) -> int:
        grown = n_points + points_to_add(n_points, abs_max, tolerance)
        predicted = math.ceil(self.margin * n_points * (abs_max / tolerance) ** (1.0 / self.order))
        return min(max(predicted, grown), math.floor(self.growth * n_points))


def _check_points_rule(rule: object) -> None:
    if not isinstance(rule, PointsRule):
        raise ValueError(f"rule must be a points rule such as AlgebraicPoints() or PaperPoints(), got {rule!r}")


@dataclass(frozen=True)
class PSM:
    """The pseudospectral method: one segment, which gets more points.

    Attributes:
        rule: the points rule.
    """

    rule: PointsRule = AlgebraicPoints()
    name: ClassVar[str] = "psm"

    def __post_init__(self) -> None:
        _check_points_rule(self.rule)

    def check_mesh(self, mesh: Mesh) -> None:
        if mesh.n_segments != 1:
            raise ValueError(f"PSM refines a single segment; the mesh has {mesh.n_segments}")

    def refine(
        self,
        mesh: Mesh,
        report: ErrorReport,
        break_times: np.ndarray,
        *,
        tolerance: float,
        min_points: int,
        max_points: int,
        junctions: Sequence[np.ndarray] = (),
    ) -> Mesh | None:
        n = mesh.points[0]
        if n >= max_points:
            return None
        return mesh.with_segments([min(self.rule.new_points(n, report.abs_max, tolerance), max_points)], [1.0])

    def confirm(self, mesh: Mesh, break_times: np.ndarray, *, max_points: int) -> Mesh | None:
        n = mesh.points[0]
        return None if n >= max_points else mesh.with_segments([_confirm_points(n, max_points)], [1.0])

    def split(
        self, mesh: Mesh, break_times: np.ndarray, *, min_points: int, junctions: Sequence[np.ndarray]
    ) -> Mesh | None:
        return None  # one segment


@dataclass(frozen=True)
class PSEM:
    """The pseudospectral element method: segments above the tolerance are split or get more points.

    Attributes:
        rule: the points rule of segments that are not split.
        relative_tolerance: a segment whose ``eps_r,max`` exceeds this is split (> 1).
        max_segment_points: a segment the points rule would give more points than this is split
            where its error is instead (see the module docstring); ``None``: never (the paper).
        split_junctions: split a segment at its bound junctions (see the module docstring);
            ``False``: never (the paper).
    """

    rule: PointsRule = AlgebraicPoints()
    relative_tolerance: float = 2.5
    max_segment_points: int | None = 40
    split_junctions: bool = True
    name: ClassVar[str] = "psem"

    def __post_init__(self) -> None:
        _check_points_rule(self.rule)
        if not self.relative_tolerance > 1:
            raise ValueError(f"relative_tolerance must exceed 1, got {self.relative_tolerance}")
        if self.max_segment_points is not None:
            integer_at_least("max_segment_points", self.max_segment_points, 3)
        if not isinstance(self.split_junctions, (bool, np.bool_)):
            raise ValueError(f"split_junctions must be True or False, got {self.split_junctions!r}")

    def check_mesh(self, mesh: Mesh) -> None:
        return None  # any mesh

    def refine(
        self,
        mesh: Mesh,
        report: ErrorReport,
        break_times: np.ndarray,
        *,
        tolerance: float,
        min_points: int,
        max_points: int,
        junctions: Sequence[np.ndarray] = (),
    ) -> Mesh | None:
        """One PSEM step on a solution with segment boundaries ``break_times`` ``(S + 1,)`` (s):
        a segment above ``tolerance`` with bound junctions (``junctions``, ``tau`` per segment) is
        split there."""
        durations = np.diff(break_times)
        points: list[int] = []
        fractions: list[float] = []
        changed = False
        for k, n in enumerate(mesh.points):
            step = self._step(k, n, report, junctions, tolerance=tolerance, max_points=max_points)
            if isinstance(step, int):  # the segment's new points
                points.append(step)
                fractions.append(durations[k])
                changed = changed or step != n
            else:  # where to cut it
                more, shares = _cut(n, durations[k], step, min_points)
                points += more
                fractions += shares
                changed = True
        return mesh.with_segments(points, fractions) if changed else None

    def _step(
        self, k: int, n: int, report: ErrorReport, junctions: Sequence[np.ndarray], *, tolerance: float, max_points: int
    ) -> int | np.ndarray:
        """Segment ``k``'s (of ``n`` points) next step: its points, or where to cut it (shares of
        its duration, increasing)."""
        abs_max, rel_max = report.absolute[k].max(), report.relative[k].max()
        if abs_max <= tolerance:
            return n
        if self.split_junctions and len(junctions) and len(junctions[k]):
            return (np.asarray(junctions[k]) + 1.0) / 2.0  # a bound arc starts or ends here
        if rel_max > self.relative_tolerance or n + points_to_add(n, abs_max, tolerance) > max_points:
            node = int(np.argmax(report.deflection[k])) + 1  # between intervals node-1 and node
            return np.array([(chebyshev.nodes(n)[node] + 1.0) / 2.0])
        grown = self.rule.new_points(n, abs_max, tolerance)
        if self.max_segment_points is not None and grown > self.max_segment_points:
            pieces = min(MAX_PIECES, max(2, math.ceil(math.sqrt(abs_max / tolerance))))
            return _error_shares(report.absolute[k], pieces)
        return min(grown, max_points) if n < max_points else n

    def confirm(self, mesh: Mesh, break_times: np.ndarray, *, max_points: int) -> Mesh | None:
        points = [_confirm_points(n, max_points) for n in mesh.points]
        return None if list(mesh.points) == points else mesh.with_segments(points, np.diff(break_times))

    def split(
        self, mesh: Mesh, break_times: np.ndarray, *, min_points: int, junctions: Sequence[np.ndarray]
    ) -> Mesh | None:
        if not (self.split_junctions and any(len(j) for j in junctions)):
            return None
        durations = np.diff(break_times)
        points, fractions = [], []
        for k, n in enumerate(mesh.points):
            more, shares = _cut(n, durations[k], (np.asarray(junctions[k]) + 1.0) / 2.0, min_points)
            points += more
            fractions += shares
        return mesh.with_segments(points, fractions)


def _cut(n: int, duration: float, cuts: np.ndarray, min_points: int) -> tuple[list[int], list[float]]:
    """The pieces of a segment of ``n`` points and ``duration`` (s) cut at ``cuts`` (shares of it,
    increasing): their points, ``max(min_points, ceil(n / 2))`` each (``n`` where there is no cut),
    and their durations."""
    shares = np.diff(np.concatenate([[0.0], cuts, [1.0]]))
    each = n if shares.size == 1 else max(min_points, math.ceil(n / 2))
    return [each] * shares.size, list(duration * shares)


def _confirm_points(n: int, max_points: int) -> int:
    """Points of a segment of ``n`` in a confirmation mesh (:meth:`MeshRule.confirm`)."""
    return min(max(n + MIN_CONFIRM_ADDED, math.ceil(CONFIRM_GROWTH * n)), max_points)


def _error_shares(errors: np.ndarray, pieces: int) -> np.ndarray:
    """Where to cut a segment (shares of its duration, ``(pieces - 1,)``, increasing) whose node
    intervals have the errors ``errors`` ``(N - 1,)``, so that every piece holds an equal share of
    ``sum sqrt(eps_a,i)`` (intervals as a fraction of the segment, by the CGL nodes)."""
    n = errors.size + 1
    edges = (chebyshev.nodes(n) + 1.0) / 2.0
    mass = np.concatenate([[0.0], np.cumsum(np.sqrt(np.maximum(errors, 0.0)))])
    if mass[-1] <= 0:
        return np.linspace(0.0, 1.0, pieces + 1)[1:-1]
    targets = mass[-1] * np.arange(1, pieces) / pieces
    cuts = np.interp(targets, mass, edges)
    return np.unique(np.clip(cuts, 1e-3, 1.0 - 1e-3))


METHOD_NAMES = ("psm", "psem")
POINTS_RULE_NAMES = ("algebraic", "paper")


def points_rule_named(name: str) -> PointsRule:
    """The points rule called ``name`` (one of :data:`POINTS_RULE_NAMES`), with its defaults."""
    rules: dict[str, PointsRule] = {"algebraic": AlgebraicPoints(), "paper": PaperPoints()}
    if name not in rules:
        raise ValueError(f"rule must be one of {POINTS_RULE_NAMES}, got {name!r}")
    return rules[name]


def method_named(name: str, rule: PointsRule | None = None) -> PSM | PSEM:
    """The method called ``name`` (one of :data:`METHOD_NAMES`) with points rule ``rule``
    (default :class:`AlgebraicPoints`)."""
    if name not in METHOD_NAMES:
        raise ValueError(f"method must be one of {METHOD_NAMES}, got {name!r}")
    rule = AlgebraicPoints() if rule is None else rule
    return PSM(rule=rule) if name == "psm" else PSEM(rule=rule)


def check_method(method: object) -> MeshRule:
    """``method`` if it is a mesh rule, else a one-line ``ValueError`` naming it."""
    if isinstance(method, str) or not isinstance(method, MeshRule):
        raise ValueError(f"method must be a refinement rule such as jaxtraj.PSM() or jaxtraj.PSEM(), got {method!r}")
    return method
