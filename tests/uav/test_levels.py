"""Initial-guess levels: analytic flat outputs, the path guess, the constrained guess."""

from dataclasses import replace
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtraj as jt
from jaxtraj.ocp import constrain
from jaxtraj.uav import (
    PATH_LEVELS,
    flat_outputs,
    make_guess,
    path_guess,
    position_spline,
    spline_outputs,
    waypoint_times,
)
from jaxtraj.uav import quadrotor as qd
from jaxtraj.uav._levels import _piecewise_cubic

M = jt.CRAZYFLIE
RADIUS, OMEGA, HEIGHT = 0.8, 1.5, 1.0  # arc of radius 0.8 m flown at 1.5 rad/s


def arc(t):
    return jnp.array([RADIUS * jnp.cos(OMEGA * t), RADIUS * jnp.sin(OMEGA * t), HEIGHT])


def arc_truth(t):
    """Analytic attitude, body rates and controls on the arc (shortest-arc attitude, yaw 0).

    Body z points along f = (sin th cos psi, sin th sin psi, cos th), tilted by
    th = atan(w^2 R / g) towards the centre (psi = w t + pi); with q = [cos th/2,
    -sin th/2 sin psi, sin th/2 cos psi, 0] one gets omega = -w (sin th cos psi,
    sin th sin psi, 1 - cos th) and omega' = -w^2 sin th (-sin psi, cos psi, 0).
    """
    th, psi = np.arctan(OMEGA**2 * RADIUS / M.g), OMEGA * t + np.pi
    q = np.stack([np.cos(th / 2) + 0 * t, -np.sin(th / 2) * np.sin(psi), np.sin(th / 2) * np.cos(psi), 0 * t], -1)
    omega = -OMEGA * np.stack([np.sin(th) * np.cos(psi), np.sin(th) * np.sin(psi), (1 - np.cos(th)) + 0 * t], -1)
    omega_dot = -(OMEGA**2) * np.sin(th) * np.stack([-np.sin(psi), np.cos(psi), 0 * t], -1)
    inertia = np.asarray(M.inertia)
    torque = inertia * omega_dot + np.cross(omega, inertia * omega)
    thrust = M.mass * np.hypot(OMEGA**2 * RADIUS, M.g) + 0 * t
    return q, omega, omega_dot, thrust, torque


def test_straight_constant_speed_path_is_level_flight_at_hover_thrust():
    velocity = np.array([0.7, -0.4, 0.2])
    out = flat_outputs(lambda t: jnp.array([0.1, 0.2, 0.3]) + t * velocity, np.linspace(0, 2, 7))
    np.testing.assert_allclose(out["velocity"], np.tile(velocity, (7, 1)), atol=1e-14)
    np.testing.assert_allclose(out["quaternion"], np.tile([1.0, 0, 0, 0], (7, 1)), atol=1e-14)
    np.testing.assert_allclose(out["rate"], 0.0, atol=1e-14)
    np.testing.assert_allclose(out["thrust"], M.mass * M.g, rtol=1e-14)
    np.testing.assert_allclose(out["torque"], 0.0, atol=1e-14)


def test_circular_arc_matches_the_analytic_attitude_rates_and_controls():
    t = np.linspace(0.0, 3.0, 11)
    out = flat_outputs(arc, t)
    q, omega, _, thrust, torque = arc_truth(t)
    np.testing.assert_allclose(
        out["velocity"][:, :2], RADIUS * OMEGA * np.stack([-np.sin(OMEGA * t), np.cos(OMEGA * t)], -1), atol=1e-13
    )
    np.testing.assert_allclose(out["quaternion"], q, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(out["quaternion"], axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(out["rate"], omega, atol=1e-12)
    np.testing.assert_allclose(out["thrust"], thrust, rtol=1e-13)
    np.testing.assert_allclose(out["torque"], torque, atol=1e-15)
    # body z is tilted by atan(w^2 R / g) towards the centre of the arc
    tilt = np.degrees(np.arccos(out["quaternion"][:, 0] ** 2 * 2 - 1))
    np.testing.assert_allclose(tilt, np.degrees(np.arctan(OMEGA**2 * RADIUS / M.g)), atol=1e-10)


def accel_at(t):
    return -(OMEGA**2) * RADIUS * np.array([np.cos(OMEGA * t), np.sin(OMEGA * t), 0.0])


def test_control_guess_reproduces_the_dynamics_without_drag():
    """With K_D = 0 the guess is a trajectory of the model: f(x, u) = x'. This fixes the torque
    sign (the paper's -I omega' would give omega' of the wrong sign) and the thrust."""
    model = replace(M, drag=np.zeros((3, 3)))
    t = np.linspace(0.0, 3.0, 9)
    out = flat_outputs(arc, t, model)
    q_truth, _, omega_dot, _, _ = arc_truth(t)
    for k in range(len(t)):
        x = np.concatenate([out["position"][k], out["velocity"][k], out["quaternion"][k], out["rate"][k]])
        u = np.concatenate([[out["thrust"][k]], out["torque"][k]])
        xdot = np.asarray(qd.dynamics(x, u, model.as_arrays()))
        q_dot = 0.5 * np.asarray(qd.quaternion_matrix(q_truth[k])).T @ out["rate"][k]
        np.testing.assert_allclose(xdot[3:6], accel_at(t[k]), atol=1e-12)
        np.testing.assert_allclose(xdot[10:13], omega_dot[k], atol=1e-9)
        np.testing.assert_allclose(xdot[6:10], q_dot, atol=1e-13)
    # with the paper's drag the residual is small but not zero (the guess ignores drag)
    x = np.concatenate([out["position"][0], out["velocity"][0], out["quaternion"][0], out["rate"][0]])
    u = np.concatenate([[out["thrust"][0]], out["torque"][0]])
    residual = np.asarray(qd.dynamics(x, u, M.as_arrays()))[3:6] - accel_at(0.0)
    rot = np.asarray(qd.rotation_matrix(x[6:10]))
    drag = rot @ (u[0] * np.asarray(M.drag) @ rot.T @ x[3:6]) / M.mass  # exactly the term the guess leaves out
    np.testing.assert_allclose(residual, drag, rtol=1e-6, atol=1e-15)
    assert 0 < np.linalg.norm(residual) < 1e-5 * M.g


def test_compiled_spline_outputs_equal_the_op_by_op_ones_for_any_number_of_times():
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 1.5], [0.5, 2.0]])
    knots, coefficients = position_spline(waypoints, np.array([0.0, 0.0, 1.0]), np.array([0.5, 2.0, 1.4]), 2.0)
    position = jax.jit(partial(_piecewise_cubic, jnp.asarray(knots), jnp.asarray(coefficients)))
    for n in (1, 64, 65):
        t = np.linspace(0.0, knots[-1], n)
        compiled, reference = spline_outputs(knots, coefficients, t), flat_outputs(position, t)
        for name in reference:
            np.testing.assert_allclose(compiled[name], reference[name], rtol=1e-12, atol=1e-14, err_msg=name)


def test_a_new_path_compiles_no_new_spline_kernel():
    from jaxtraj.uav import spline_compilation_count

    start, goal = np.array([0.0, 0.0, 1.0]), np.array([3.0, 2.0, 1.0])
    spline_outputs(*position_spline(np.array([[0.0, 0.0], [3.0, 2.0]]), start, goal, 2.0), np.linspace(0, 1.5, 7))
    compiled = spline_compilation_count()
    for k in (3, 5, 9, 17):  # paths of other lengths: the same kernel
        waypoints = np.column_stack([np.linspace(0, 3, k), np.linspace(0, 2, k) ** 1.5 / 2**0.5])
        knots, coefficients = position_spline(waypoints, start, goal, 2.0)
        out = spline_outputs(knots, coefficients, knots)
        np.testing.assert_allclose(out["position"][:, :2], waypoints, atol=1e-13)
    assert spline_compilation_count() == compiled


def test_spline_interpolates_the_waypoints_and_2d_paths_climb_linearly():
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 1.5], [0.5, 2.0]])
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([0.5, 2.0, 1.4])
    knots = waypoint_times(waypoints, M.velocity_max)
    np.testing.assert_allclose(np.diff(knots), [0.5, 0.5, 0.5])  # max axis |ds| / 2 m/s
    out = spline_outputs(*position_spline(waypoints, start, goal, M.velocity_max), knots)
    np.testing.assert_allclose(out["position"][:, :2], waypoints, atol=1e-14)
    np.testing.assert_allclose(out["position"][:, 2], 1.0 + 0.4 * knots / knots[-1], atol=1e-14)
    np.testing.assert_allclose(out["velocity"][[0, -1], :2], 0.0, atol=1e-14)  # clamped ends
    np.testing.assert_allclose(out["velocity"][:, 2], 0.4 / knots[-1], atol=1e-14)


@pytest.mark.parametrize("level", PATH_LEVELS)
def test_each_level_adds_its_part_of_the_state(level):
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 1.5]])
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([1.5, 1.5, 1.0])
    guess = path_guess(waypoints, start, goal, level=level)
    t = np.linspace(0.0, guess.tf, 40)
    x, u = guess.sample(t)
    full = spline_outputs(*position_spline(waypoints, start, goal, M.velocity_max), t)
    depth = PATH_LEVELS.index(level)
    np.testing.assert_allclose(x[:, 0:3], full["position"])
    np.testing.assert_allclose(x[:, 3:6], full["velocity"] if depth >= 1 else 0.0)
    np.testing.assert_allclose(x[:, 6:10], full["quaternion"] if depth >= 2 else np.tile([1.0, 0, 0, 0], (40, 1)))
    np.testing.assert_allclose(x[:, 10:13], full["rate"] if depth >= 3 else 0.0)
    np.testing.assert_allclose(u, np.tile(qd.hover_control(M), (40, 1)))
    assert guess.label == level
    if depth >= 1:  # velocity is the derivative of the position guess
        h = 1e-6
        tm = t[1:-1]
        fd = (guess.sample(tm + h)[0][:, 0:3] - guess.sample(tm - h)[0][:, 0:3]) / (2 * h)
        np.testing.assert_allclose(x[1:-1, 3:6], fd, atol=1e-6)
    if depth >= 3:  # omega = 2 Gamma(q) q' against a finite-difference q'
        h = 1e-6
        q_dot = (guess.sample(t + h)[0][:, 6:10] - guess.sample(t - h)[0][:, 6:10]) / (2 * h)
        omega = np.stack([2 * np.asarray(qd.quaternion_matrix(q)) @ qd_ for q, qd_ in zip(x[:, 6:10], q_dot)])
        inner = (t > 1e-5) & (t < guess.tf - 1e-5)
        np.testing.assert_allclose(x[inner, 10:13], omega[inner], atol=1e-5)


def test_control_guess_and_its_errors():
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 1.5]])
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([1.5, 1.5, 1.0])
    guess = path_guess(waypoints, start, goal, level="angular_rate", control=True)
    t = np.linspace(0.0, guess.tf, 25)
    out = spline_outputs(*position_spline(waypoints, start, goal, M.velocity_max), t)
    np.testing.assert_allclose(guess.sample(t)[1], np.column_stack([out["thrust"], out["torque"]]))
    assert guess.label == "angular_rate+control"
    with pytest.raises(ValueError, match="needs the attitude"):
        path_guess(waypoints, start, goal, level="velocity", control=True)
    with pytest.raises(ValueError, match="unknown guess level"):
        path_guess(waypoints, start, goal, level="torque")


def test_constrained_guess_respects_bounds_and_boundary_values():
    world = jt.load_world("random_columns")
    problem = jt.uav_problem(world)
    path = jt.planning.plan(world)
    raw = make_guess("angular_rate", world, path, problem, control=True, constraints=False)
    clipped = make_guess("angular_rate", world, path, problem, control=True)
    t = np.linspace(0.0, raw.tf, 200)
    x_raw, u_raw = raw.sample(t)
    x, u = clipped.sample(t)
    # the raw spline overshoots the 2 m/s speed limit and starts tilted: clipping matters
    assert np.abs(x_raw[:, 3:6]).max() > M.velocity_max and x_raw[0, 6] < 1.0
    for values, lower, upper in (
        (x, problem.state_lower, problem.state_upper),
        (u, problem.control_lower, problem.control_upper),
    ):
        assert np.all(values >= lower) and np.all(values <= upper)
    np.testing.assert_array_equal(x[0], problem.initial_state)
    np.testing.assert_array_equal(x[-1], problem.final_state)
    np.testing.assert_array_equal(u[0], problem.initial_control)
    np.testing.assert_array_equal(u[-1], problem.final_control)
    inside = np.all((x_raw >= problem.state_lower) & (x_raw <= problem.state_upper), axis=1)
    np.testing.assert_array_equal(x[1:-1][inside[1:-1]], x_raw[1:-1][inside[1:-1]])  # untouched where inside
    assert clipped.label == "angular_rate+control+constr"


def test_constrain_keeps_free_boundary_values_free():
    problem = jt.OCP(
        lambda x, u, p: jnp.array([x[1], u[0]]), lambda x, u, p: u[0] ** 2, 2, 1,
        initial_state=[0.0, np.nan], final_state=[1.0, 0.0], state_upper=[np.inf, 0.5], tf_bounds=(1, 1),
    )  # fmt: skip
    guess = constrain(jt.Guess.from_arrays([0, 1], [[0.3, 2.0], [0.7, 2.0]], [[1.0], [1.0]]), problem)
    x, _ = guess.sample(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_array_equal(x, [[0.0, 0.5], [0.5, 0.5], [1.0, 0.0]])


def test_make_guess_levels_and_errors():
    world = jt.load_world("simple2")
    problem, path = jt.uav_problem(world), jt.planning.plan(world)
    simple, raw = (
        make_guess("simple", world, path, problem),
        make_guess("simple", world, path, problem, constraints=False),
    )
    assert (simple.label, raw.label) == ("simple+constr", "simple")
    t = np.linspace(0.0, simple.tf, 7)
    np.testing.assert_array_equal(simple.sample(t)[0], raw.sample(t)[0])  # already inside bounds and BCs
    assert make_guess("orientation", world, path, problem).label == "orientation+constr"
    assert make_guess("orientation", world, path, problem, constraints=False).label == "orientation"
    with pytest.raises(ValueError, match="control=True needs a path level"):
        make_guess("simple", world, path, problem, control=True)
    with pytest.raises(ValueError, match="unknown guess level"):
        make_guess("torque", world, path, problem)
