import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

from jaxtraj.uav import quadrotor as qd

P = qd.CRAZYFLIE
PARAMS = P.as_arrays()
f_jax = jax.jit(lambda x, u: qd.dynamics(x, u, PARAMS))


# ---- an independent NumPy model: quaternion products instead of matrices -------------------
def quat_mul(a, b):
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def rotate(q, v):  # body -> local: q (x) [0, v] (x) q*
    q = q / np.linalg.norm(q)
    conj = q * np.array([1, -1, -1, -1])
    return quat_mul(quat_mul(q, np.concatenate([[0.0], v])), conj)[1:]


def f_numpy(x, u):
    v, q, w = x[3:6], x[6:10], x[10:13]
    thrust, tau = u[0], u[1:]
    v_body = rotate(q * np.array([1, -1, -1, -1]), v)  # local -> body
    drag_body = -thrust * (-P.drag) @ v_body  # opposes the body velocity (|K_D| = -K_D)
    accel = rotate(q, np.array([0, 0, thrust]) + drag_body) / P.mass - np.array([0, 0, P.g])
    q_dot = 0.5 * quat_mul(q, np.concatenate([[0.0], w]))  # body rates
    inertia = np.asarray(P.inertia)
    w_dot = (tau - np.cross(w, inertia * w)) / inertia
    return np.concatenate([v, accel, q_dot, w_dot])


def control(t):
    return np.array(
        [P.hover_thrust * (1 + 0.2 * np.sin(3 * t)), 1e-3 * np.sin(5 * t), -8e-4 * np.cos(4 * t), 5e-4 * np.sin(2 * t)]
    )


def test_parameters_of_the_paper():
    assert P.g == 9.81305 and P.mass == 0.032
    np.testing.assert_allclose(P.safe_radius, 0.07172, atol=1e-12)
    np.testing.assert_allclose(P.inertia, [6.410179e-6, 6.410179e-6, 9.860228e-6])
    np.testing.assert_allclose(P.R, [12.23, 2.82e4, 2.82e4, 3.017e5])
    assert P.tf_max == 180.0 and P.thrust_max == 0.6
    assert np.all(P.drag < 0)  # the paper's sign, corrected in the drag force


def test_hover_is_equilibrium():
    x = qd.hover_state([0.3, -1.0, 1.2])
    np.testing.assert_allclose(np.asarray(f_jax(x, qd.hover_control())), 0.0, atol=1e-15)


def test_pure_yaw_torque_spins_about_body_z():
    x = qd.hover_state([0, 0, 1])
    u = qd.hover_control() + np.array([0, 0, 0, 1e-3])
    xd = np.asarray(f_jax(x, u))
    np.testing.assert_allclose(xd[10:13], [0, 0, 1e-3 / P.inertia[2]], rtol=1e-14)
    # integrate: the attitude stays a rotation about z, position and tilt unchanged
    sol = solve_ivp(lambda t, y: np.asarray(f_jax(y, u)), (0, 0.5), x, rtol=1e-10, atol=1e-12)
    xe = sol.y[:, -1]
    yaw_rate = 1e-3 / P.inertia[2] * 0.5
    angle = 0.5 * yaw_rate * 0.5  # theta = 1/2 alpha t^2
    np.testing.assert_allclose(xe[6:10], [np.cos(angle / 2), 0, 0, np.sin(angle / 2)], atol=1e-8)
    np.testing.assert_allclose(xe[0:6], x[0:6], atol=1e-9)


def test_agrees_with_independent_numpy_model_along_integration():
    x0 = qd.hover_state([0.1, 0.2, 1.0])
    x0[3:6] = [0.5, -0.3, 0.2]
    x0[10:13] = [0.3, -0.2, 0.1]
    for x in (x0, np.concatenate([x0[:6], [0.9, 0.3, -0.2, 0.25], x0[10:]])):
        np.testing.assert_allclose(np.asarray(f_jax(x, control(0.3))), f_numpy(x, control(0.3)), rtol=1e-12, atol=1e-14)
    opts = dict(method="DOP853", rtol=1e-11, atol=1e-12, dense_output=False)
    a = solve_ivp(lambda t, y: np.asarray(f_jax(y, control(t))), (0, 2.0), x0, **opts)
    b = solve_ivp(lambda t, y: f_numpy(y, control(t)), (0, 2.0), x0, **opts)
    np.testing.assert_allclose(a.y[:, -1], b.y[:, -1], atol=1e-8)
    # the quaternion norm is preserved along the integration
    assert np.abs(np.linalg.norm(a.y[6:10], axis=0) - 1).max() < 1e-9


def test_drag_opposes_velocity():
    # drag alone: thrust-weighted body force F_A = F K_D v^B must do negative work
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        v = rng.standard_normal(3)
        x = np.concatenate([[0, 0, 1], v, q, [0, 0, 0]])
        u = np.array([0.3, 0, 0, 0])
        with_drag = np.asarray(f_jax(x, u))[3:6]
        no_drag = np.asarray(qd.dynamics(x, u, {**PARAMS, "drag": jnp.zeros((3, 3))}))[3:6]
        drag_force = (with_drag - no_drag) * P.mass
        assert drag_force @ v < 0


def test_rotation_matrix_orthonormal_and_scale_invariant():
    q = np.array([0.8, 0.2, -0.4, 0.3])
    r = np.asarray(qd.rotation_matrix(jnp.asarray(q)))
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(np.asarray(qd.rotation_matrix(jnp.asarray(3 * q))), r, atol=1e-14)
    np.testing.assert_allclose(r @ [0.1, 0.2, 0.3], rotate(q, np.array([0.1, 0.2, 0.3])), atol=1e-14)
    gamma = np.asarray(qd.quaternion_matrix(jnp.asarray(q)))
    np.testing.assert_allclose(gamma @ gamma.T, (q @ q) * np.eye(3), atol=1e-14)
    np.testing.assert_allclose(gamma @ q, 0, atol=1e-15)
