"""The paper's UAV problem: criterion, quaternion-norm treatment, solves on the paper's worlds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtraj import Mesh, load_world, path_guess, solve, uav_problem
from jaxtraj.ocp import chebyshev, dense_times
from jaxtraj.uav import clearance, quaternion_norm_error, running_cost
from jaxtraj.uav import quadrotor as qd


def stored_path_guess(world):
    return path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal)


@pytest.fixture(scope="module")
def simple2():
    return load_world("simple2")


@pytest.fixture(scope="module")
def simple2_solution(simple2):
    return solve(uav_problem(simple2), Mesh.single(15), stored_path_guess(simple2))


def test_attitude_term_is_the_papers_and_smooth(simple2):
    p = uav_problem(simple2).params
    hover_u = jnp.asarray(qd.hover_control())
    x = jnp.asarray(qd.hover_state(simple2.goal))
    assert float(running_cost(x, hover_u, p)) == 0.0
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.standard_normal(4)
        q[0] = abs(q[0])
        q /= np.linalg.norm(q)
        xq = x.at[6:10].set(q)
        paper = 100 * abs(1 - q @ np.array([1.0, 0, 0, 0]))
        np.testing.assert_allclose(float(running_cost(xq, hover_u, p)), paper, rtol=1e-12)
        # invariant to the scale of q: |q| growth cannot lower the criterion
        np.testing.assert_allclose(float(running_cost(x.at[6:10].set(3 * q), hover_u, p)), paper, rtol=1e-12)
    # differentiable at q_f (the paper's |.| is not): gradient exists and vanishes there
    grad = jax.grad(running_cost)(x, hover_u, p)
    assert np.all(np.isfinite(grad)) and np.abs(grad).max() == 0.0


def test_bounds_drop_what_a_unit_norm_implies(simple2):
    ours = uav_problem(simple2)
    literal = uav_problem(simple2, literal_quaternion_norm=True)
    assert ours.state_lower[6] == 0.0 and np.isinf(ours.state_upper[6:10]).all()
    assert literal.state_upper[6] == 1.0 and literal.n_path == ours.n_path + 1


def test_simple2_converges_with_exact_boundary_conditions(simple2, simple2_solution):
    sol = simple2_solution
    prob = sol.problem
    assert sol.success, sol.message
    np.testing.assert_array_equal(sol.states[0], qd.hover_state(simple2.start))
    np.testing.assert_array_equal(sol.states[-1], qd.hover_state(simple2.goal))
    np.testing.assert_array_equal(sol.controls[0], qd.hover_control())
    np.testing.assert_array_equal(sol.controls[-1], qd.hover_control())
    assert sol.metrics.max_defect < 1e-8
    assert clearance(simple2, sol.states[:, :3]).min() > -1e-7  # obstacles at nodes, to IPOPT tolerance
    assert sol.metrics.sum_violation < 1e-6
    assert np.all(sol.controls[:, 0] <= prob.control_upper[0] + 1e-8)
    assert np.all(np.abs(sol.states[:, 3:6]) <= 2.0 * (1 + 1e-7))  # IPOPT relaxes bounds by 1e-8 (scaled)
    assert 0 < sol.tf < 180
    # the norm is free between the fixed ends; it stays close to 1 and is reported
    assert quaternion_norm_error(sol.states) < 0.05
    assert quaternion_norm_error(sol.state(dense_times(sol.mesh, sol.break_times))) < 0.05


def test_collocation_implies_stationary_norm_at_every_node(simple2_solution):
    # the identity behind the infeasibility of the literal NLP: q_j^T (D q)_j = 0 at all nodes
    sol = simple2_solution
    q = sol.states[:, 6:10]
    dq = chebyshev.differentiation_matrix(len(q)) @ q
    assert np.abs(np.sum(q * dq, axis=1)).max() < 1e-8
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() > 1e-6  # yet |q| is not pinned to 1


@pytest.mark.slow
def test_literal_paper_nlp_fails_where_ours_converges(simple2, simple2_solution):
    literal = uav_problem(simple2, literal_quaternion_norm=True)
    sol = solve(literal, Mesh.single(15), stored_path_guess(simple2), options={"max_iter": 300})
    assert simple2_solution.success
    assert not sol.success
    assert sol.status in (-1, 2)  # maximum iterations or local infeasibility


@pytest.mark.slow
def test_random_columns_simple_guess_converges():
    world = load_world("random_columns")
    sol = solve(uav_problem(world), Mesh.single(15), "simple")
    assert sol.success, sol.message
    assert sol.guess_label == "simple"
    assert clearance(world, sol.states[:, :3]).min() > -1e-7
    assert 10 < sol.objective < 40  # the paper's single-segment runs report 16-24


def test_clearance_signs(simple2):
    centre = simple2.obstacle_centres[0]
    inside = np.array([[*centre, 1.0]])
    far = np.array([[1.9, -1.9, 1.0]])
    assert clearance(simple2, inside)[0] == pytest.approx(-simple2.keep_out_radius)
    assert clearance(simple2, far)[0] > 0
