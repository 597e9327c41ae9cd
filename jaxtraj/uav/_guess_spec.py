"""Initial-guess levels, defined once: :class:`GuessSpec` (no JAX; the CLI checks specs with it
before anything heavy loads).

The levels are the paper's, in order of increasing physics: ``simple`` (straight line between
the boundary values, :func:`jaxtraj.ocp.simple_guess`), then the path levels of
:func:`jaxtraj.uav.path_guess` — ``position``, ``velocity``, ``orientation`` and
``angular_rate`` — each filling more of the state from the Lazy Theta* path. ``control`` adds
thrust and torque to a path level that has the attitude (``orientation`` and up). As a string a
spec reads ``LEVEL`` or ``LEVEL+control``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GuessSpec", "LEVELS", "PAPER_SPECS", "PATH_LEVELS"]

#: the path levels, in order (what :func:`jaxtraj.uav.path_guess` builds)
PATH_LEVELS = ("position", "velocity", "orientation", "angular_rate")
#: every level: the simple guess, then the path levels
LEVELS = ("simple", *PATH_LEVELS)


@dataclass(frozen=True)
class GuessSpec:
    """An initial-guess level and whether the guess includes the controls.

    Attributes:
        level: one of :data:`LEVELS`.
        control: also guess thrust and torque (path levels from ``orientation`` up).

    Raises:
        ValueError: an unknown level, or ``control`` on a level without the attitude.
    """

    level: str
    control: bool = False

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"unknown guess level {self.level!r}; use one of {LEVELS}")
        if self.control and self.level == "simple":
            raise ValueError("the simple guess interpolates the boundary controls; control=True needs a path level")
        if self.control and self.depth < PATH_LEVELS.index("orientation"):
            raise ValueError(f"a control guess needs the attitude: level 'orientation' or higher, not {self.level!r}")

    @classmethod
    def parse(cls, spec: str) -> GuessSpec:
        """``"angular_rate+control"`` -> ``GuessSpec("angular_rate", True)``; ``"position"`` ->
        ``GuessSpec("position")``; ``ValueError`` for anything else."""
        level, _, extra = str(spec).partition("+")
        if extra not in ("", "control"):
            raise ValueError(f"a guess spec is LEVEL or LEVEL+control, got {spec!r}")
        return cls(level, extra == "control")

    @property
    def spec(self) -> str:
        """The string form, ``LEVEL`` or ``LEVEL+control`` (:meth:`parse` reads it back)."""
        return self.level + ("+control" if self.control else "")

    @property
    def depth(self) -> int:
        """Index among :data:`PATH_LEVELS`; -1 for ``simple``."""
        return PATH_LEVELS.index(self.level) if self.level in PATH_LEVELS else -1


#: the paper's grid of guesses: every level, and the path's full state with the controls
PAPER_SPECS = (*LEVELS, GuessSpec("angular_rate", True).spec)
