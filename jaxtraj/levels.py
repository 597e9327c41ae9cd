"""Path-based initial-guess levels for the UAV problem (paper Section IV).

From a path's waypoints (metres), the time parameterisation of Section IV-A gives each
leg ``dt_i = max_axis |ds_i| / v_max`` and ``t_f = sum dt_i``; 2D paths (no altitude)
get ``z`` interpolated linearly in time between the start and goal altitudes.

Levels implemented here:

* ``position``: a cubic spline through the waypoints on that time grid (clamped: zero
  velocity at both ends), hover attitude, zero velocity and rates, hover control.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from . import quadrotor
from .guess import Guess
from .quadrotor import CRAZYFLIE, Crazyflie

__all__ = ["waypoint_times", "position_guess"]


def waypoint_times(waypoints: np.ndarray, velocity_max: float) -> np.ndarray:
    """Optimistic arrival times (s) at waypoints ``(K, d)``: cumulative ``max_axis |ds| / v_max``.

    Raises:
        ValueError: fewer than 2 waypoints, or two consecutive waypoints coincide.
    """
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or len(wp) < 2:
        raise ValueError(f"a path needs at least 2 waypoints of shape (K, d), got shape {wp.shape}")
    dt = np.max(np.abs(np.diff(wp, axis=0)), axis=1) / velocity_max
    if np.any(dt <= 0):
        raise ValueError(f"consecutive waypoints coincide at leg {np.flatnonzero(dt <= 0).tolist()}")
    return np.concatenate([[0.0], np.cumsum(dt)])


def _positions_3d(waypoints: np.ndarray, start: np.ndarray, goal: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Waypoints as 3D points; a 2D path gets ``z`` linear in time from ``start[2]`` to ``goal[2]``."""
    wp = np.asarray(waypoints, dtype=float)
    if wp.shape[1] == 3:
        return wp
    z = start[2] + times / times[-1] * (goal[2] - start[2])
    return np.column_stack([wp, z])


def position_guess(
    waypoints: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    model: Crazyflie = CRAZYFLIE,
) -> Guess:
    """The ``position`` level: cubic spline through the waypoints, everything else at hover.

    Args:
        waypoints: path in metres, ``(K, 2)`` (flown at altitude) or ``(K, 3)``; the first
            and last waypoints are replaced by ``start`` and ``goal`` (3,).
        start, goal: boundary positions (m), shape ``(3,)``.
        model: for the speed limit and the hover thrust.
    """
    wp = np.array(waypoints, dtype=float)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    wp[0], wp[-1] = start[: wp.shape[1]], goal[: wp.shape[1]]
    times = waypoint_times(wp, model.velocity_max)
    spline = CubicSpline(times, _positions_3d(wp, start, goal, times), bc_type="clamped")
    hover_x, hover_u = quadrotor.hover_state(np.zeros(3)), quadrotor.hover_control(model)

    def state(t):
        t = np.clip(np.atleast_1d(t), 0.0, times[-1])
        x = np.tile(hover_x, (t.size, 1))
        x[:, 0:3] = spline(t)
        return x

    def control(t):
        return np.tile(hover_u, (np.atleast_1d(t).size, 1))

    return Guess(float(times[-1]), state, control, label="position")
