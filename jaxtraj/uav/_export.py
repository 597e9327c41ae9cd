"""Trajectories a flight stack can load: time-sampled setpoints and the Crazyflie's polynomials.

* **Setpoints** (:func:`sample_setpoints`, :func:`write_setpoints`, :func:`read_setpoints`): the
  states and controls sampled at a fixed rate from the solution's interpolants, one CSV row per
  sample, SI units in the header (``x [m]``, ``F_T [N]``, ...).
* **Piecewise polynomials** (:func:`fit_polynomials`, :func:`write_polynomials`,
  :func:`read_polynomials`): the Crazyflie high-level commander's trajectory, pieces of
  7th-order polynomials in x, y, z and yaw of the piece's own time, in the CSV layout of the
  ``uav_trajectories`` tools that ``cflib`` uploads: ``Duration,x^0,...,x^7,y^0,...,yaw^7``.
  Each piece is the degree-7 Hermite interpolant of the solution's position (and yaw) with its
  first three derivatives at both ends, so consecutive pieces join with continuous position,
  velocity, acceleration and jerk. A piece whose position or velocity leaves the solution's by
  more than the tolerances (1 mm, 1 cm/s) at 1 kHz is halved until none does; more pieces than
  the firmware holds (:data:`CRAZYFLIE_MAX_PIECES`) is an error that says so.

The derivatives are the interpolants' own: the node values of each segment times the
Chebyshev differentiation matrix (exact for the polynomial), so the fit needs no finite
differences. Yaw is the quaternion's heading, unwrapped, interpolated on the nodes like a state.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._output import write_text
from ..ocp import Solution, chebyshev, piecewise
from . import quadrotor

__all__ = [
    "CRAZYFLIE_MAX_PIECES",
    "SETPOINT_UNITS",
    "PolynomialTrajectory",
    "fit_polynomials",
    "read_polynomials",
    "read_setpoints",
    "sample_setpoints",
    "write_polynomials",
    "write_setpoints",
]

#: pieces one Crazyflie trajectory holds: its trajectory memory is 4096 bytes and a piece
#: (``struct poly4d``: 4 x 8 float coefficients and a float duration) takes 132
CRAZYFLIE_MAX_PIECES = 4096 // (4 * 8 * 4 + 4)
#: the unit of every setpoint column
SETPOINT_UNITS = dict(
    t="s", x="m", y="m", z="m", vx="m/s", vy="m/s", vz="m/s", qw="1", qx="1", qy="1", qz="1",
    wx="rad/s", wy="rad/s", wz="rad/s", F_T="N", tau_x="N m", tau_y="N m", tau_z="N m",
)  # fmt: skip
#: sampling rate of the polynomial fit's error check (Hz)
CHECK_RATE_HZ = 1000.0
#: the polynomials' degree (the firmware's)
DEGREE = 7
_AXES = ("x", "y", "z", "yaw")


def _check_solution(solution: Solution) -> None:
    names = tuple(solution.problem.state_names or ()) + tuple(solution.problem.control_names or ())
    if names != quadrotor.STATE_NAMES + quadrotor.CONTROL_NAMES:
        raise ValueError("export needs a solution of the UAV problem (states x..wz, controls F_T..tau_z)")


def _sample_times(tf: float, rate_hz: float) -> np.ndarray:
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be a positive number of samples per second, got {rate_hz!r}")
    t = np.arange(int(math.floor(tf * rate_hz + 1e-9)) + 1) / rate_hz
    return t if math.isclose(t[-1], tf, rel_tol=0.0, abs_tol=1e-12) else np.append(t, tf)


def sample_setpoints(solution: Solution, *, rate_hz: float = 100.0) -> tuple[tuple[str, ...], np.ndarray]:
    """The states and controls at ``rate_hz`` samples per second from 0 to ``t_f`` (and ``t_f``
    itself): column names ``("t", "x", ..., "tau_z")`` and values ``(K, 18)`` in SI units
    (:data:`SETPOINT_UNITS`)."""
    _check_solution(solution)
    t = _sample_times(solution.tf, float(rate_hz))
    names = ("t",) + quadrotor.STATE_NAMES + quadrotor.CONTROL_NAMES
    return names, np.column_stack([t, solution.state(t), solution.control(t)])


def write_setpoints(solution: Solution, path: str | Path, *, rate_hz: float = 100.0) -> Path:
    """Write :func:`sample_setpoints` as CSV, the header ``t [s],x [m],...``; returns the path."""
    names, values = sample_setpoints(solution, rate_hz=rate_hz)
    lines = [",".join(f"{n} [{SETPOINT_UNITS[n]}]" for n in names)]
    lines += [",".join(repr(float(v)) for v in row) for row in values]
    return write_text(path, "\n".join(lines) + "\n")


def read_setpoints(path: str | Path) -> tuple[tuple[str, ...], np.ndarray]:
    """Read a setpoint CSV back: the column names (units stripped) and the values ``(K, C)``."""
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    names = tuple(h.split(" [")[0] for h in rows[0])
    return names, np.array(rows[1:], dtype=float).reshape(-1, len(names))


def _heading(quaternions: np.ndarray) -> np.ndarray:
    """Yaw (rad) of unit quaternions ``(K, 4)`` ``[qw, qx, qy, qz]``, unwrapped along ``K``."""
    w, x, y, z = quaternions.T
    return np.unwrap(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


@dataclass(frozen=True)
class PolynomialTrajectory:
    """Pieces of 7th-order polynomials in x, y, z (m) and yaw (rad) of each piece's own time.

    Attributes:
        durations: ``(P,)`` (s).
        coefficients: ``(P, 4, 8)``: piece, axis (x, y, z, yaw), power 0..7.
        position_error: the largest distance (m) from the solution's position at 1 kHz, and
        velocity_error: of the velocity (m/s); ``nan`` for a trajectory read from a file.
    """

    durations: np.ndarray
    coefficients: np.ndarray
    position_error: float = math.nan
    velocity_error: float = math.nan

    @property
    def duration(self) -> float:
        return float(np.sum(self.durations))

    def evaluate(self, t, derivative: int = 0) -> np.ndarray:
        """x, y, z, yaw (or their ``derivative``-th time derivative) at times ``t`` ``(K,)`` (s),
        clamped to the trajectory; shape ``(K, 4)``."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        starts = np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])
        piece = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.durations) - 1)
        s = t - starts[piece]
        powers = np.arange(DEGREE + 1)
        factor = np.array([math.perm(n, derivative) for n in powers], float)
        exponent = np.maximum(powers - derivative, 0)
        basis = factor[None, :] * s[:, None] ** exponent[None, :]  # (K, 8)
        return np.einsum("kn,kan->ka", basis, self.coefficients[piece])


def _hermite(duration: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Coefficients ``(A, 8)`` of the degree-7 polynomials of ``s in [0, duration]`` with value and
    first three derivatives ``start``/``end`` ``(4, A)`` at the ends."""
    rows = []
    for s in (0.0, duration):
        for k in range(4):
            rows.append([math.perm(n, k) * s ** (n - k) if n >= k else 0.0 for n in range(DEGREE + 1)])
    return np.linalg.solve(np.array(rows), np.concatenate([start, end], axis=0)).T


def fit_polynomials(
    solution: Solution,
    *,
    position_tolerance: float = 1e-3,
    velocity_tolerance: float = 1e-2,
    max_pieces: int = CRAZYFLIE_MAX_PIECES,
) -> PolynomialTrajectory:
    """The Crazyflie polynomial trajectory of a UAV ``solution`` (see the module docstring).

    Raises:
        ValueError: the tolerances need more than ``max_pieces`` pieces.
    """
    _check_solution(solution)
    if not (position_tolerance > 0 and velocity_tolerance > 0):
        raise ValueError("the position and velocity tolerances must be positive")
    mesh, breaks = solution.mesh, solution.break_times
    nodes = np.column_stack([solution.states[:, :3], _heading(solution.states[:, 6:10])])  # (M, 4)
    derivatives = [nodes]
    for _ in range(3):  # the interpolants' derivatives, node values per segment
        last, out = derivatives[-1], np.empty_like(nodes)
        for k, n in enumerate(mesh.points):
            sl = mesh.segment_nodes(k)
            out[sl] = chebyshev.differentiation_matrix(n) @ last[sl] * (2.0 / (breaks[k + 1] - breaks[k]))
        derivatives.append(out)

    def ends(t: float) -> np.ndarray:  # (4 derivatives, 4 axes)
        return np.stack([piecewise(mesh, breaks, d, [t])[0] for d in derivatives])

    check_t = _sample_times(solution.tf, CHECK_RATE_HZ)
    state = solution.state(check_t)
    position, velocity = state[:, :3], state[:, 3:6]
    knots = [0.0, solution.tf]
    while True:
        pieces = [(a, b, _hermite(b - a, ends(a), ends(b))) for a, b in zip(knots[:-1], knots[1:])]
        trajectory = PolynomialTrajectory(np.diff(knots), np.stack([c for _, _, c in pieces]))
        p_err = np.linalg.norm(trajectory.evaluate(check_t)[:, :3] - position, axis=1)
        v_err = np.linalg.norm(trajectory.evaluate(check_t, 1)[:, :3] - velocity, axis=1)
        bad = (p_err > position_tolerance) | (v_err > velocity_tolerance)
        if not bad.any():
            return PolynomialTrajectory(trajectory.durations, trajectory.coefficients, float(p_err.max()),
                                        float(v_err.max()))  # fmt: skip
        halve = np.unique(np.clip(np.searchsorted(knots, check_t[bad], side="right") - 1, 0, len(knots) - 2))
        knots = sorted(knots + [0.5 * (knots[i] + knots[i + 1]) for i in halve])
        if len(knots) - 1 > max_pieces:
            raise ValueError(
                f"the polynomial trajectory needs more than {max_pieces} pieces for {position_tolerance * 1e3:g} mm "
                f"and {velocity_tolerance * 1e2:g} cm/s (the Crazyflie holds {CRAZYFLIE_MAX_PIECES}); "
                f"worst now {p_err.max() * 1e3:.3g} mm, {v_err.max() * 1e2:.3g} cm/s"
            )


def write_polynomials(trajectory: PolynomialTrajectory, path: str | Path) -> Path:
    """Write ``trajectory`` in the ``uav_trajectories`` CSV layout; returns the path."""
    header = ["Duration"] + [f"{a}^{n}" for a in _AXES for n in range(DEGREE + 1)]
    lines = [",".join(header)]
    for duration, coefficients in zip(trajectory.durations, trajectory.coefficients):
        lines.append(",".join(repr(float(v)) for v in [duration, *coefficients.ravel()]))
    return write_text(path, "\n".join(lines) + "\n")


def read_polynomials(path: str | Path) -> PolynomialTrajectory:
    """Read a ``uav_trajectories`` CSV (``Duration,x^0,...,yaw^7``) back."""
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    expected = ["Duration"] + [f"{a}^{n}" for a in _AXES for n in range(DEGREE + 1)]
    if [h.strip() for h in rows[0]] != expected:
        raise ValueError(f"{path}: not a polynomial trajectory (its header is not Duration,x^0,...,yaw^7)")
    values = np.array(rows[1:], dtype=float).reshape(-1, len(expected))
    return PolynomialTrajectory(values[:, 0], values[:, 1:].reshape(-1, 4, DEGREE + 1))
