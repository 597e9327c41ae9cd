"""Initial guesses: trajectories on [0, t_f] that the solver samples at the mesh nodes.

A :class:`Guess` is a final time and two functions of time. It can come from arrays on
any time grid (linear interpolation), from an earlier solution (its own polynomial
interpolant: the warm start of mesh refinement), or from a named level. The only level
that needs nothing but the OCP is ``"simple"`` (the paper's straight-line interpolation
between the boundary values); the path-based levels are in :mod:`jaxtraj.uav._levels`.
:func:`constrain` makes any guess respect an OCP's bounds and boundary values (the paper
tables' "Constr." column).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._problem import OCP

__all__ = ["Guess", "simple_guess", "constrain", "resolve_guess"]

TimeFunction = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Guess:
    """An initial guess.

    Attributes:
        tf: final time of the guess (s); the mesh's break times are ``fractions * tf``.
        state: ``times (K,) -> states (K, n_x)``.
        control: ``times (K,) -> controls (K, n_u)``.
        label: what it is, for reports.
    """

    tf: float
    state: TimeFunction
    control: TimeFunction
    label: str = "arrays"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tf) and self.tf > 0):
            raise ValueError(f"a guess needs a finite positive final time, got tf={self.tf!r}")

    @classmethod
    def from_arrays(cls, t, x, u, label: str = "arrays") -> Guess:
        """Guess from samples: times ``t`` (K,), states ``x`` (K, n_x), controls ``u`` (K, n_u).

        Times must be strictly increasing and start at 0; values in between are linearly
        interpolated and held constant beyond the ends.
        """
        t = np.asarray(t, dtype=float)
        x = np.atleast_2d(np.asarray(x, dtype=float))
        u = np.atleast_2d(np.asarray(u, dtype=float))
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"guess times must be a vector of at least 2 samples, got shape {t.shape}")
        if abs(t[0]) > 0 or np.any(np.diff(t) <= 0):
            raise ValueError("guess times must start at 0 and increase strictly")
        for name, arr in (("states", x), ("controls", u)):
            if arr.shape[0] != t.size:
                raise ValueError(f"guess {name} need one row per time ({t.size}), got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"guess {name} contain non-finite values")

        def linear(values):
            return lambda times: np.stack(
                [np.interp(np.asarray(times, float), t, values[:, c]) for c in range(values.shape[1])], axis=-1
            )

        return cls(float(t[-1]), linear(x), linear(u), label)

    @classmethod
    def from_solution(cls, solution, label: str = "warm start") -> Guess:
        """The polynomial interpolant of an earlier :class:`~jaxtraj.ocp.Solution`
        (the warm start of mesh refinement)."""
        return cls(solution.tf, solution.state, solution.control, label)

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States ``(K, n_x)`` and controls ``(K, n_u)`` at ``times`` (K,)."""
        times = np.asarray(times, dtype=float)
        return np.asarray(self.state(times), float), np.asarray(self.control(times), float)


def _fill_free(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Replace NaN (free) boundary values by the middle of finite bounds, else a finite bound, else 0."""
    lo, hi = np.isfinite(lower), np.isfinite(upper)
    mid = np.zeros_like(values)
    both = lo & hi
    mid[both] = 0.5 * (lower[both] + upper[both])
    mid[lo & ~hi] = np.maximum(lower[lo & ~hi], 0.0)
    mid[hi & ~lo] = np.minimum(upper[hi & ~lo], 0.0)
    return np.where(np.isnan(values), mid, values)


def simple_guess(problem: OCP, tf: float | None = None) -> Guess:
    """The paper's simple guess: straight lines between the boundary states and controls.

    Free boundary values are replaced by the middle of their bounds (or 0). ``tf`` defaults to
    the problem's ``tf_guess``. Where we differ from the paper, and why: the paper's simple guess
    takes ``t_f = (tf_min + tf_max) / 2``, 90 s for the UAV problem, whose flights take 2–6 s. The
    UAV problem's ``tf_guess`` is the straight line at half the speed limit, the scale of the
    solutions (:func:`jaxtraj.uav.uav_problem`); ``simple_guess(problem, tf=90.0)`` is the
    paper's guess. Measured on fixed meshes (PSM 15, PSM 30, PSEM 2x15 on the six 2D worlds,
    each from the guess and from 9 starts perturbed by 1e-6, ``bench/results/vs_casadi_simple.md``),
    neither converges more reliably: 122 of 180 solves with ours, 117 with the paper's. Nor does
    another multiple of the lower bound (2, 3, 4, 6, 8, 12 or 20 times it: 46 to 53 of 72 solves
    from 4 starts each). From a straight line through the obstacles the outcome is decided by the
    iteration path.
    """
    tf = problem.tf_guess if tf is None else float(tf)
    x0 = _fill_free(problem.initial_state, problem.state_lower, problem.state_upper)
    xf = _fill_free(problem.final_state, problem.state_lower, problem.state_upper)
    u0 = _fill_free(problem.initial_control, problem.control_lower, problem.control_upper)
    uf = _fill_free(problem.final_control, problem.control_lower, problem.control_upper)
    return Guess.from_arrays([0.0, tf], np.stack([x0, xf]), np.stack([u0, uf]), label="simple")


def constrain(guess: Guess, problem: OCP) -> Guess:
    """``guess`` clipped into the problem's state and control bounds, with its values at
    ``t <= 0`` and ``t >= tf`` replaced by the fixed (non-NaN) initial and final boundary values."""
    tf = guess.tf

    def clipped(fn, lower, upper, first, last):
        def values(t):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            v = np.clip(np.asarray(fn(t), dtype=float), lower, upper)
            for at_end, fixed in ((t <= 0.0, first), (t >= tf, last)):
                mask = at_end[:, None] & ~np.isnan(fixed)[None, :]
                v = np.where(mask, np.nan_to_num(fixed)[None, :], v)
            return v

        return values

    return Guess(
        tf,
        clipped(guess.state, problem.state_lower, problem.state_upper, problem.initial_state, problem.final_state),
        clipped(
            guess.control, problem.control_lower, problem.control_upper, problem.initial_control, problem.final_control
        ),
        label=guess.label + "+constr",
    )


def resolve_guess(problem: OCP, guess: Guess | str) -> Guess:
    """A :class:`Guess` as given, or the named generic level (``"simple"``)."""
    if isinstance(guess, Guess):
        return guess
    if guess == "simple":
        return simple_guess(problem)
    raise ValueError(f"unknown guess {guess!r}: pass a Guess or 'simple'")
