"""Path-based initial-guess levels for the UAV problem (paper Section IV, Table I).

From a path's waypoints (metres), the time parameterisation of Section IV-A gives each
leg ``dt_i = max_axis |ds_i| / v_max`` and ``t_f = sum dt_i``; 2D paths (no altitude)
get ``z`` linear in time between the start and goal altitudes. A clamped cubic spline
(zero velocity at both ends) through the waypoints on that time grid is the position
``r(t)``; every other level is derived from it by differential flatness, each level
adding to the previous one (the rest of the state stays at hover):

=================  ==========================================================================
``position``       ``r(t)``; hover attitude, zero velocity and rates, hover control
``velocity``       ``+ v = r'``
``orientation``    ``+ q``: the shortest-arc rotation of body ``z`` onto the desired force
                   ``F_r = m (r'' + g e_z)`` (paper eq. for ``q`` with ``F_r^B = e_z``), so
                   yaw stays 0 (``q_z = 0``)
``angular_rate``   ``+ omega = 2 Gamma(q) q'`` (body rates)
``control=True``   ``+ F_T = (q^-1 (x) F_r (x) q)_z = |F_r|`` and ``tau = I omega' + omega x I omega``
=================  ==========================================================================

The derivatives ``r', r'', r'''`` and ``q', omega'`` are exact: the spline is evaluated in JAX
and differentiated with forward-mode AD (:func:`spline_outputs`, compiled); any smooth
position function (a test's analytic arc, say) gets the same treatment (:func:`flat_outputs`).

Where we differ from the paper:

* **Torque sign.** The paper writes ``tau = -I omega' + omega x I omega``; its own
  rotational dynamics ``omega' = I^-1 (tau - omega x I omega)`` (eq. 4) give
  ``tau = I omega' + omega x I omega``. We use the latter; ``tests/test_levels.py`` checks that
  the control guess reproduces ``omega'`` through :func:`jaxtraj.uav.quadrotor.dynamics`.
* The thrust and torque guesses ignore drag, as the paper's relations do (with the
  Crazyflie's drag the translational residual is about ``4e-6 g`` at 2 m/s per axis).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicSpline

from ..ocp import OCP, Guess, constrain, simple_guess
from . import quadrotor
from ._guess_spec import PATH_LEVELS, GuessSpec
from .quadrotor import CRAZYFLIE, Crazyflie

__all__ = [
    "spline_compilation_count",
    "SPLINE_CHUNK",
    "SPLINE_KNOTS",
    "waypoint_times",
    "position_spline",
    "flat_outputs",
    "spline_outputs",
    "path_guess",
    "make_guess",
]


PositionFunction = Callable[[jax.Array], jax.Array]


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


def position_spline(
    waypoints: np.ndarray, start: np.ndarray, goal: np.ndarray, velocity_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """The piecewise-cubic position ``r(t)`` through the waypoints on their time grid.

    Args:
        waypoints: path (m), ``(K, 2)`` or ``(K, 3)``; the first and last points are
            replaced by ``start`` and ``goal`` (3,).
        velocity_max: per-axis speed (m/s) of the time parameterisation.

    Returns:
        ``knots (K,)`` (s) and ``coefficients (4, K-1, 3)``: on ``[knots[i], knots[i+1]]``,
        ``r(t) = sum_k coefficients[k, i] (t - knots[i])^(3-k)`` (scipy's ``PPoly`` layout).
        x and y (and z of a 3D path) form a clamped cubic spline; z of a 2D path is linear in time.
    """
    wp = np.array(waypoints, dtype=float)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    d = wp.shape[1]
    wp[0], wp[-1] = start[:d], goal[:d]
    knots = waypoint_times(wp, velocity_max)
    coefficients = np.zeros((4, len(knots) - 1, 3))
    coefficients[:, :, :d] = CubicSpline(knots, wp, bc_type="clamped").c
    if d == 2:
        slope = (goal[2] - start[2]) / knots[-1]
        coefficients[2, :, 2] = slope
        coefficients[3, :, 2] = start[2] + slope * knots[:-1]
    return knots, coefficients


def _piecewise_cubic(knots: jax.Array, coefficients: jax.Array, t: jax.Array, n_knots=None) -> jax.Array:
    """``r(t)`` (3,) of a :func:`position_spline` at a scalar ``t``, differentiable in JAX; only the
    first ``n_knots`` knots are the spline's (default all; the rest pad it, see :func:`spline_outputs`)."""
    last = knots.size - 2 if n_knots is None else n_knots - 2
    i = jnp.clip(jnp.searchsorted(knots, t, side="right") - 1, 0, last)
    c, s = coefficients[:, i], t - knots[i]
    return ((c[0] * s + c[1]) * s + c[2]) * s + c[3]


def _align_body_z(force):
    """Unit quaternion (4,) of the shortest rotation of body ``e_z`` onto ``force`` (3,) (yaw 0)."""
    f = force / jnp.linalg.norm(force)
    cos = f[2]  # e_z . f
    # [1 + e_z.f, e_z x f] / sqrt(2 (1 + e_z.f)), with e_z x f = (-f_y, f_x, 0)
    return jnp.array([1.0 + cos, -f[1], f[0], 0.0]) / jnp.sqrt(2.0 * (1.0 + cos))


def _flat_at(position: PositionFunction, t, mass, g, inertia) -> dict[str, jax.Array]:
    """The flat outputs (see :func:`flat_outputs`) at a scalar time ``t``."""

    def velocity(t):
        return jax.jvp(position, (t,), (1.0,))[1]

    def force(t):
        return mass * (jax.jvp(velocity, (t,), (1.0,))[1] + jnp.array([0.0, 0.0, g]))

    def attitude(t):
        return _align_body_z(force(t))

    def rate(t):
        q, q_dot = jax.jvp(attitude, (t,), (1.0,))
        return 2.0 * quadrotor.quaternion_matrix(q) @ q_dot

    omega, omega_dot = jax.jvp(rate, (t,), (1.0,))
    return {
        "position": position(t),
        "velocity": velocity(t),
        "quaternion": attitude(t),
        "rate": omega,
        "thrust": jnp.linalg.norm(force(t)),
        "torque": inertia * omega_dot + jnp.cross(omega, inertia * omega),
    }


def flat_outputs(position: PositionFunction, times: np.ndarray, model: Crazyflie = CRAZYFLIE) -> dict[str, np.ndarray]:
    """Everything the guess levels derive from a position trajectory, at ``times`` (K,) (s).

    Args:
        position: ``t -> r(t)`` (3,) in m, a JAX-differentiable function of a scalar time.
        model: mass, gravity and inertia.

    Returns:
        ``position (K, 3)``, ``velocity (K, 3)``, ``quaternion (K, 4)`` (unit, ``q_z = 0``),
        ``rate (K, 3)`` (rad/s), ``thrust (K,)`` (N), ``torque (K, 3)`` (N m).

    The attitude is singular where the desired force ``m (r'' + g e_z)`` points straight down
    or vanishes (a fall at ``g`` or faster), which no guess of ours asks for. This runs op by
    op (each new ``K`` compiles its primitives); :func:`spline_outputs` is the compiled form.
    """
    inertia = jnp.asarray(model.inertia)
    values = jax.vmap(lambda t: _flat_at(position, t, model.mass, model.g, inertia))(
        jnp.asarray(np.atleast_1d(times), dtype=float)
    )
    return {name: np.asarray(v) for name, v in values.items()}


SPLINE_CHUNK = 64
#: knots of the compiled spline kernel: a path's knots are padded to this many (or the next power
#: of two above), so a new path compiles nothing
SPLINE_KNOTS = 64


@jax.jit
def _spline_chunk(knots, coefficients, n_knots, times, mass, g, inertia):
    position = partial(_piecewise_cubic, knots, coefficients, n_knots=n_knots)
    return jax.vmap(lambda t: _flat_at(position, t, mass, g, inertia))(times)


def spline_compilation_count() -> int:
    """Compiled variants of the guess spline kernel so far (for the no-recompilation rule: one
    per process, whatever the path's number of knots)."""
    return _spline_chunk._cache_size()  # pyright: ignore[reportAttributeAccessIssue]


def spline_outputs(
    knots: np.ndarray, coefficients: np.ndarray, times: np.ndarray, model: Crazyflie = CRAZYFLIE
) -> dict[str, np.ndarray]:
    """:func:`flat_outputs` of a :func:`position_spline` at ``times`` (K,), compiled once: the
    times go through in padded chunks of :data:`SPLINE_CHUNK`, and the knots are padded to
    :data:`SPLINE_KNOTS` (knots after ``t_f`` that no time in ``[0, t_f]`` reaches; the segment
    index is clipped to the path's own, so the values are those of the unpadded spline)."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    padded = np.resize(times, -(-times.size // SPLINE_CHUNK) * SPLINE_CHUNK)  # pad by repetition
    knots = np.asarray(knots, dtype=float)
    size = max(SPLINE_KNOTS, 1 << (knots.size - 1).bit_length())
    extra = size - knots.size
    knots_padded = np.concatenate([knots, knots[-1] + 1.0 + np.arange(extra)])
    coefficients_padded = np.concatenate([np.asarray(coefficients, float), np.zeros((4, extra, 3))], axis=1)
    args = jnp.asarray(knots_padded), jnp.asarray(coefficients_padded), jnp.asarray(knots.size)
    params = model.mass, model.g, jnp.asarray(model.inertia)
    chunks = [
        _spline_chunk(*args, jnp.asarray(padded[i : i + SPLINE_CHUNK]), *params)
        for i in range(0, padded.size, SPLINE_CHUNK)
    ]
    return {name: np.concatenate([np.asarray(c[name]) for c in chunks])[: times.size] for name in chunks[0]}


def path_guess(
    waypoints: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    level: str = "position",
    control: bool = False,
    model: Crazyflie = CRAZYFLIE,
) -> Guess:
    """The guess of ``level`` (one of :data:`~jaxtraj.uav.PATH_LEVELS`) from a path (see
    the module docstring).

    Args:
        waypoints: path in metres, ``(K, 2)`` (flown at altitude) or ``(K, 3)``; the first
            and last waypoints are replaced by ``start`` and ``goal`` (3,).
        start: initial position (m), shape ``(3,)``.
        goal: final position (m), shape ``(3,)``.
        level: how much of the state the guess fills.
        control: also guess thrust and torque (needs ``orientation`` or higher).
        model: speed limit, mass, inertia.

    Returns:
        A raw :class:`~jaxtraj.ocp.Guess` on ``[0, t_f]``, ``t_f`` the time parameterisation's;
        :func:`jaxtraj.ocp.constrain` clips it into an OCP's bounds and boundary values.
    """
    depth = GuessSpec(level, control).depth
    if depth < 0:
        raise ValueError(f"path_guess builds the path levels {PATH_LEVELS}, not {level!r}")
    knots, coefficients = position_spline(waypoints, start, goal, model.velocity_max)
    tf = float(knots[-1])
    hover_x, hover_u = quadrotor.hover_state(np.zeros(3)), quadrotor.hover_control(model)

    last: dict = {}  # Guess.sample asks state() and control() at the same times: evaluate once

    def outputs(t):
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, tf)
        if last.get("times") is None or not np.array_equal(last["times"], t):
            last.update(times=t, values=spline_outputs(knots, coefficients, t, model))
        return last["values"]

    def state(t):
        out = outputs(t)
        x = np.tile(hover_x, (len(out["position"]), 1))
        x[:, 0:3] = out["position"]
        if depth >= PATH_LEVELS.index("velocity"):
            x[:, 3:6] = out["velocity"]
        if depth >= PATH_LEVELS.index("orientation"):
            x[:, 6:10] = out["quaternion"]
        if depth >= PATH_LEVELS.index("angular_rate"):
            x[:, 10:13] = out["rate"]
        return x

    def control_fn(t):
        if not control:
            return np.tile(hover_u, (np.atleast_1d(t).size, 1))
        out = outputs(t)
        return np.column_stack([out["thrust"], out["torque"]])

    return Guess(tf, state, control_fn, label=level + ("+control" if control else ""))


def make_guess(
    level: str,
    world,
    path,
    problem: OCP,
    *,
    model: Crazyflie = CRAZYFLIE,
    control: bool = False,
    constraints: bool = True,
) -> Guess:
    """The initial guess of ``level`` (one of :data:`~jaxtraj.uav.LEVELS`) for ``world``
    (a :class:`~jaxtraj.worlds.World`) from ``path`` (a :class:`~jaxtraj.planning.GridPath`).

    ``control`` adds the thrust and torque guess (levels from ``orientation`` up);
    ``constraints`` clips the guess into the bounds and sets its ends to the boundary values
    (:func:`jaxtraj.ocp.constrain`; a no-op on the simple guess, which satisfies both already).
    """
    GuessSpec(level, control)  # checks the pair
    if level == "simple":
        guess = simple_guess(problem)
    else:
        guess = path_guess(path.waypoints_m, world.start, world.goal, level=level, control=control, model=model)
    return constrain(guess, problem) if constraints else guess
