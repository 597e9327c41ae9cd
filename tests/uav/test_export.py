"""Export for a flight stack: setpoint CSVs and Crazyflie polynomials read back within 1 mm and
1 cm/s of the solution at 1 kHz (:mod:`jaxtraj.uav._export`)."""

from types import SimpleNamespace

import numpy as np
import pytest

from jaxtraj import Mesh, load_world, path_guess, solve, uav_problem
from jaxtraj.ocp import piecewise
from jaxtraj.uav import (
    CRAZYFLIE_MAX_PIECES,
    fit_polynomials,
    read_polynomials,
    read_setpoints,
    write_polynomials,
    write_setpoints,
)
from jaxtraj.uav import quadrotor as qd


@pytest.fixture(scope="module")
def planar():
    """A converged 2D solution (simple2, 15 points, from the stored Lazy Theta* path)."""
    world = load_world("simple2")
    guess = path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal)
    solution = solve(uav_problem(world), Mesh.single(15), guess)
    assert solution.success
    return solution


def helix(segments=(12, 12, 12), tf=6.0):  # equal segments (Mesh.uniform)
    """A 3D flight on a PSEM mesh: a climbing helix with the heading turning through 2 rad,
    interpolated from its node values like a solution."""
    mesh = Mesh.uniform(len(segments), segments[0])
    breaks = np.linspace(0.0, tf, len(segments) + 1)
    t = mesh.node_times(breaks)
    w = 1.3
    pos = np.column_stack([np.cos(w * t), np.sin(w * t), 0.5 + 0.1 * t])
    vel = np.column_stack([-w * np.sin(w * t), w * np.cos(w * t), np.full_like(t, 0.1)])
    yaw = t / 3.0
    quat = np.column_stack([np.cos(yaw / 2), np.zeros_like(t), np.zeros_like(t), np.sin(yaw / 2)])
    states = np.column_stack([pos, vel, quat, np.zeros((t.size, 3))])
    controls = np.tile(qd.hover_control(), (t.size, 1))
    problem = SimpleNamespace(state_names=qd.STATE_NAMES, control_names=qd.CONTROL_NAMES)
    return SimpleNamespace(
        problem=problem, mesh=mesh, break_times=breaks, states=states, controls=controls, tf=tf,
        state=lambda tt: piecewise(mesh, breaks, states, tt), control=lambda tt: piecewise(mesh, breaks, controls, tt),
    )  # fmt: skip


def _round_trip_errors(solution, path):
    fitted = fit_polynomials(solution)
    write_polynomials(fitted, path)
    back = read_polynomials(path)
    t = np.arange(0.0, solution.tf, 1e-3)
    state = solution.state(t)
    p_err = np.linalg.norm(back.evaluate(t)[:, :3] - state[:, :3], axis=1).max()
    v_err = np.linalg.norm(back.evaluate(t, 1)[:, :3] - state[:, 3:6], axis=1).max()
    return fitted, back, p_err, v_err


@pytest.mark.parametrize("which", ["planar", "helix"])
def test_polynomials_read_back_within_a_millimetre(which, planar, tmp_path):
    solution = planar if which == "planar" else helix()
    fitted, back, p_err, v_err = _round_trip_errors(solution, tmp_path / "traj.poly.csv")
    assert p_err <= 1e-3 and v_err <= 1e-2
    assert fitted.position_error <= 1e-3 and fitted.velocity_error <= 1e-2
    assert 1 <= len(back.durations) <= CRAZYFLIE_MAX_PIECES
    np.testing.assert_allclose(back.duration, solution.tf, rtol=1e-12)
    header = (tmp_path / "traj.poly.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["Duration", "x^0", "x^1"] and header[-1] == "yaw^7" and len(header) == 33
    # pieces join with continuous position, velocity, acceleration and jerk
    joints = np.cumsum(back.durations)[:-1]
    for k in range(4):
        left = [back.evaluate(t - 1e-9, k) for t in joints]
        right = [back.evaluate(t + 1e-9, k) for t in joints]
        np.testing.assert_allclose(left, right, atol=1e-5 * 10**k)


def test_helix_heading_is_the_quaternions(tmp_path):
    _, back, _, _ = _round_trip_errors(helix(), tmp_path / "h.poly.csv")
    t = np.linspace(0, 6, 101)
    np.testing.assert_allclose(back.evaluate(t)[:, 3], t / 3.0, atol=1e-4)


def test_setpoints_at_the_rate_with_units(planar, tmp_path):
    path = write_setpoints(planar, tmp_path / "sp.csv", rate_hz=50)
    header = path.read_text().splitlines()[0]
    assert header.startswith("t [s],x [m],y [m],z [m],vx [m/s]")
    assert header.endswith("F_T [N],tau_x [N m],tau_y [N m],tau_z [N m]")
    names, values = read_setpoints(path)
    assert names == ("t",) + qd.STATE_NAMES + qd.CONTROL_NAMES
    t = values[:, 0]
    np.testing.assert_allclose(np.diff(t)[:-1], 1 / 50, rtol=1e-9)
    assert t[0] == 0.0 and t[-1] == pytest.approx(planar.tf, abs=1e-12) and np.diff(t)[-1] <= 1 / 50 + 1e-12
    np.testing.assert_array_equal(values[:, 1:14], planar.state(t))
    np.testing.assert_array_equal(values[:, 14:], planar.control(t))


def test_too_many_pieces_and_bad_files_are_said(tmp_path):
    with pytest.raises(ValueError, match="needs more than 1 pieces for 0.001 mm"):
        fit_polynomials(helix(), position_tolerance=1e-6, max_pieces=1)
    with pytest.raises(ValueError, match="rate must be a positive number"):
        write_setpoints(helix(), tmp_path / "x.csv", rate_hz=0)
    bad = tmp_path / "bad.csv"
    bad.write_text("Duration,a,b\n1,2,3\n")
    with pytest.raises(ValueError, match="not a polynomial trajectory"):
        read_polynomials(bad)
    with pytest.raises(ValueError, match="export needs a solution of the UAV problem"):
        fit_polynomials(SimpleNamespace(problem=SimpleNamespace(state_names=("x",), control_names=())))
