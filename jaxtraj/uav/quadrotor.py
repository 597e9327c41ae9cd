"""Crazyflie quadrotor: parameters of the paper (Table II, Section V) and dynamics (eqs. 1–6).

State ``x = [r (3), v (3), q (4), omega (3)]`` (13): position and velocity in the local
z-up frame (m, m/s), attitude quaternion scalar-first ``[w, x, y, z]`` rotating body
vectors into the local frame, body angular rate (rad/s).
Control ``u = [F_Tz, tau (3)]`` (4): collective thrust along body z (N) and body torque (N m).

Where we differ from the paper, and why:

* **Drag sign.** The paper writes ``F_A = -F_Tz K_D v^B`` with a *negative* ``K_D``,
  which makes the drag push *along* the body velocity. Physically drag opposes the
  velocity, so we use ``F_A = F_Tz K_D v^B`` with the paper's negative ``K_D``
  (equivalently ``-F_Tz |K_D| v^B``). ``tests/test_quadrotor.py`` checks that drag does
  negative work.
* **Rotation.** The paper writes ``F^L = q (x) F^B (x) q* = R(q)^T F^B`` with ``R`` "body to
  local"; the quaternion product is the body-to-local rotation, which is ``R(q) F^B`` for
  the standard Hamilton matrix below. We use the quaternion product.
* **Quaternion norm.** The rotation and the attitude criterion use ``q / |q|`` so that a
  drift of ``|q|`` in the discretisation cannot change the physics or be exploited by the
  optimiser (see :mod:`jaxtraj.uav`). The kinematics ``q' = 1/2 Gamma(q)^T omega`` are the
  paper's, linear in ``q``, and preserve ``|q|`` exactly in continuous time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np
from jax import Array

__all__ = [
    "N_STATES",
    "N_CONTROLS",
    "STATE_NAMES",
    "CONTROL_NAMES",
    "Crazyflie",
    "CRAZYFLIE",
    "quaternion_matrix",
    "rotation_matrix",
    "dynamics",
    "hover_state",
    "hover_control",
]

N_STATES = 13
N_CONTROLS = 4
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
CONTROL_NAMES = ("F_T", "tau_x", "tau_y", "tau_z")


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Crazyflie:
    """Crazyflie 2.1 model and problem parameters of the paper, SI units.

    Attributes:
        g: gravitational acceleration (m/s^2).
        mass: UAV mass (kg).
        arm_length: arm length ``l`` (m).
        propeller_diameter: propeller diameter ``d_p`` (m).
        inertia: principal moments of inertia ``(I_x, I_y, I_z)`` (kg m^2).
        drag: lumped drag matrix ``K_D`` (3x3, the paper's negative values).
        velocity_max: per-axis speed limit (m/s).
        thrust_min, thrust_max: collective thrust bounds (N).
        torque_max: per-axis torque limit (N m); bounds are ``[-torque_max, torque_max]``.
        tf_max: maximum flight time (s).
        Q: weights of ``[r, v, omega]`` deviations (9).
        Q_q: weight of the attitude deviation ``|1 - q^T q_f|``.
        R: weights of the control deviations ``[F_T, tau]`` (4).
    """

    g: float = 9.81305
    mass: float = 0.032
    arm_length: float = 0.0397
    propeller_diameter: float = 0.051
    inertia: np.ndarray = field(default_factory=lambda: _frozen([6.410179e-6, 6.410179e-6, 9.860228e-6]))
    drag: np.ndarray = field(
        default_factory=lambda: _frozen(
            -1e-7 * np.array([[10.2506, 0.3177, 0.4332], [0.3177, 10.2506, 0.4332], [7.7050, 7.7050, 7.5530]])
        )
    )
    velocity_max: float = 2.0
    thrust_min: float = 0.0
    thrust_max: float = 0.6
    torque_max: np.ndarray = field(default_factory=lambda: _frozen([5.955e-3, 5.955e-3, 1.82063e-3]))
    tf_max: float = 180.0
    Q: np.ndarray = field(default_factory=lambda: _frozen([1, 1, 1, 1, 1, 1, 0.328, 0.328, 0.328]))
    Q_q: float = 100.0
    R: np.ndarray = field(default_factory=lambda: _frozen([1.223e1, 2.820e4, 2.820e4, 3.017e5]))

    @property
    def safe_radius(self) -> float:
        """UAV safety radius ``r_safe = (l + d_p / 2) * 1.1`` (m)."""
        return (self.arm_length + self.propeller_diameter / 2.0) * 1.1

    @property
    def hover_thrust(self) -> float:
        """Thrust that balances gravity, ``m g`` (N)."""
        return self.mass * self.g

    def as_arrays(self) -> dict[str, Array]:
        """The parameters the dynamics need, as a pytree of JAX arrays."""
        return {
            "g": jnp.asarray(self.g),
            "mass": jnp.asarray(self.mass),
            "inertia": jnp.asarray(self.inertia),
            "drag": jnp.asarray(self.drag),
        }


CRAZYFLIE = Crazyflie()


def quaternion_matrix(q: Array) -> Array:
    """The paper's ``Gamma(q)`` (3x4), with ``q' = 1/2 Gamma(q)^T omega`` and ``Gamma Gamma^T = |q|^2 I``."""
    qw, qx, qy, qz = q
    return jnp.array(
        [
            [-qx, qw, qz, -qy],
            [-qy, -qz, qw, qx],
            [-qz, qy, -qx, qw],
        ]
    )


def rotation_matrix(q: Array) -> Array:
    """Body-to-local rotation matrix (3x3) of the quaternion ``q / |q|`` (scalar first)."""
    qw, qx, qy, qz = q / jnp.sqrt(jnp.dot(q, q))
    return jnp.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )


def dynamics(x: Array, u: Array, params: dict[str, Array]) -> Array:
    """Quadrotor dynamics ``x' = f(x, u)`` of the paper's eqs. (1)–(6), drag sign corrected.

    Args:
        x: state, shape ``(13,)``.
        u: control ``[F_Tz, tau_x, tau_y, tau_z]``, shape ``(4,)``.
        params: ``g``, ``mass``, ``inertia`` (3,), ``drag`` (3, 3), as from :meth:`Crazyflie.as_arrays`.

    Returns:
        ``x'``, shape ``(13,)``.
    """
    v, q, omega = x[3:6], x[6:10], x[10:13]
    thrust, torque = u[0], u[1:4]
    rot = rotation_matrix(q)
    v_body = rot.T @ v
    force_body = jnp.array([0.0, 0.0, thrust]) + thrust * (params["drag"] @ v_body)
    accel = rot @ force_body / params["mass"] - jnp.array([0.0, 0.0, params["g"]])
    q_dot = 0.5 * quaternion_matrix(q).T @ omega
    inertia = params["inertia"]
    omega_dot = (torque - jnp.cross(omega, inertia * omega)) / inertia
    return jnp.concatenate([v, accel, q_dot, omega_dot])


def hover_state(position) -> np.ndarray:
    """Hover state at ``position`` (3,): zero velocity and rate, identity attitude. Shape ``(13,)``."""
    x = np.zeros(N_STATES)
    x[0:3] = position
    x[6] = 1.0
    return x


def hover_control(model: Crazyflie = CRAZYFLIE) -> np.ndarray:
    """Hover control ``[m g, 0, 0, 0]``, shape ``(4,)``."""
    return np.array([model.hover_thrust, 0.0, 0.0, 0.0])
