"""Path constraints between the nodes: check rows, the dense check and the collision-aware stop rule."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxtraj as jt
from jaxtraj.ocp import RefinementSettings, RequiredRows, method_named, path_excess, refine
from jaxtraj.uav import CLEARANCE_TOLERANCE, clearance, plan_trajectory

CENTRE = np.array([1.0, -0.05])  # just off the straight line, so that the way round is unique
RADIUS = 0.3


def planar_problem(**kw):
    """A planar double integrator from (0, 0) to (2, 0) in 1 s (free velocities), minimum energy,
    past a disc (keywords go to :class:`~jaxtraj.OCP`)."""

    def dynamics(x, u, p):
        return jnp.concatenate([x[2:], u])

    def disc(x, u, p):
        d = x[:2] - p["centre"]
        return jnp.array([d @ d - p["radius"] ** 2])

    return jt.OCP(
        dynamics, lambda x, u, p: u @ u, 4, 2, params={"centre": jnp.asarray(CENTRE), "radius": RADIUS},
        initial_state=[0, 0, np.nan, np.nan], final_state=[2, 0, np.nan, np.nan], path_constraints=disc,
        tf_bounds=(1, 1), **kw,
    )  # fmt: skip


def straight_guess():
    return jt.Guess.from_arrays([0, 1], [[0, 0, 2, 0], [2, 0, 2, 0]], [[0, 0], [0, 0]])


def brute_force_excess(solution, samples=20001):
    t = np.linspace(0, solution.tf, samples)
    w = np.concatenate([solution.state(t), solution.control(t)], axis=1)
    return path_excess(solution.problem, w).max()


def test_crafted_crossing_between_nodes_is_detected_and_fixed():
    # 4 CGL nodes at t = 0, 0.25, 0.75, 1: the straight flight keeps the disc at every node but
    # crosses it between the two middle ones
    problem, mesh = planar_problem(), jt.Mesh.single(4)
    node_only = jt.solve(problem, mesh, straight_guess())
    assert node_only.success and node_only.metrics.path_violation < 1e-8  # the nodes are clear
    check = jt.dense_check(node_only, per_interval=50)
    assert check.max_excess > 0.05  # ... the interpolant is not
    assert check.max_excess == pytest.approx(brute_force_excess(node_only), abs=1e-6)
    assert check.times.size and np.all((check.times > 0.25) & (check.times < 0.75))

    settings = RefinementSettings(tolerance=1e-6, check_points=False)
    stopped = refine(problem, mesh, straight_guess(), method=jt.PSM(), settings=settings)
    assert stopped.stop_reason == "collision" and not stopped.success

    # the objective to 1e-4 (the default, the error tolerance 1e-6, asks for many more meshes)
    settings = RefinementSettings(tolerance=1e-6, objective_tolerance=1e-4)
    fixed = refine(problem, mesh, straight_guess(), method=jt.PSM(), settings=settings)
    assert fixed.success and fixed.stop_reason == "tolerance"
    assert fixed.history[-1].check_rows > 0
    assert brute_force_excess(fixed.solution) <= settings.path_tolerance
    assert fixed.check.max_excess == pytest.approx(brute_force_excess(fixed.solution), abs=1e-6)


def test_backoff_tightens_the_nlp_rows_not_the_dense_check():
    # the disc row is active at the solution: without a backoff it touches the bound at a node,
    # with one it keeps the backoff there; the metrics and the dense check measure the bound itself
    mesh, backoff = jt.Mesh.single(8), 0.05
    plain = jt.solve(planar_problem(), mesh, straight_guess())
    backed = jt.solve(planar_problem(path_backoff=backoff), mesh, straight_guess())
    assert plain.success and backed.success
    lower, upper = backed.problem.nlp_path_bounds
    assert lower.tolist() == [backoff] and upper.tolist() == [np.inf]

    def node_rows(solution):
        return -path_excess(solution.problem, np.concatenate([solution.states, solution.controls], axis=1))

    assert node_rows(plain).min() == pytest.approx(0.0, abs=1e-7)
    assert node_rows(backed).min() == pytest.approx(backoff, abs=1e-7)
    assert backed.metrics.path_violation == 0.0
    for solution in (plain, backed):
        assert jt.dense_check(solution).max_excess == pytest.approx(brute_force_excess(solution), abs=1e-6)
    # the same bulge between the nodes, measured from the bound: the backoff is the margin it gains
    assert brute_force_excess(backed) < brute_force_excess(plain) - 0.5 * backoff


def test_required_rows_fall_on_nodes_or_between_them():
    mesh = jt.Mesh((5, 4), (0.5, 0.5))
    breaks = np.array([0.0, 1.0, 2.0])
    node_times = mesh.node_times(breaks)
    required = RequiredRows.empty().add([node_times[2], 0.3, 1.5, 0.3], [1, 0, 2, 0])  # 0.3 twice
    assert len(required) == 3
    mask, checks = required.place(mesh, breaks, np.zeros((mesh.n_nodes, 3), bool))
    assert np.argwhere(mask).tolist() == [[2, 1]]
    assert checks.segment.tolist() == [0, 1] and checks.row.tolist() == [0, 2]
    np.testing.assert_allclose(checks.tau, [2 * 0.3 - 1, 2 * 0.5 - 1])


@pytest.mark.slow
def test_time_weight_zero_is_the_integral_criterion():
    world = jt.load_world("simple2")
    path = jt.planning.plan(world)
    guess = jt.path_guess(path.waypoints_m, world.start, world.goal, level="position")
    mesh = jt.Mesh.single(12)
    paper = jt.solve(jt.uav_problem(world, time_weight=0.0), mesh, guess)
    weighted = jt.solve(jt.uav_problem(world, time_weight=0.2), mesh, guess)
    assert paper.criterion == paper.objective  # rho = 0: the objective is the paper's J
    assert weighted.criterion == pytest.approx(weighted.objective - 0.2 * weighted.tf, rel=1e-14)
    # the weight shortens the hover at the goal
    assert weighted.tf < paper.tf


def test_obstacle_rows_read_in_metres_at_the_tolerance():
    world = jt.load_world("simple2")
    problem = jt.uav_problem(world)
    centre, radius = world.obstacle_centres[0], world.keep_out_radius
    x = np.zeros((2, problem.n_states + problem.n_controls))
    x[:, :2] = centre + np.array([[radius - CLEARANCE_TOLERANCE, 0.0], [radius + 0.2, 0.0]])
    excess = path_excess(problem, x)[:, 0]
    assert excess[0] == pytest.approx(CLEARANCE_TOLERANCE, rel=1e-12)  # 1 mm inside: excess 1e-3
    assert excess[1] < -0.2  # outside: negative, at least the distance


@pytest.mark.slow
@pytest.mark.parametrize(
    "world_name, method, guess, init",
    [
        ("simple", "psm", "position", "single"),
        ("simple3", "psem", "orientation", "single"),
        ("walls", "psem", "position", "multi"),
        ("columns", "psm", "angular_rate", "single"),
    ],
)
def test_stop_rule_never_reports_success_with_a_collision(world_name, method, guess, init):
    world = jt.load_world(world_name)
    for check_points in (False, True):
        settings = RefinementSettings(max_iterations=6, time_limit_s=60, check_points=check_points)
        result = plan_trajectory(world, method=method_named(method), guess=guess, init=init, settings=settings)
        sol = result.solution
        gap = clearance(world, sol.state(jt.dense_times(sol.mesh, sol.break_times, 200))[:, :3]).min()
        if result.success:
            assert result.refinement.stop_reason == "tolerance"
            assert gap >= -CLEARANCE_TOLERANCE and result.measures["min_clearance_dense"] >= -CLEARANCE_TOLERANCE
        elif sol.success and result.measures["abs_error"] <= settings.tolerance and gap < -CLEARANCE_TOLERANCE:
            assert result.refinement.stop_reason == "collision"
        elif sol.success and result.measures["abs_error"] <= settings.tolerance:  # failed for another reason
            assert result.refinement.stop_reason in ("bounds", "max_iterations", "time_limit")


def test_a_bounds_only_check_is_the_full_checks_bound_part():
    problem = planar_problem(control_lower=[-3.0, -3.0], control_upper=[3.0, 3.0])
    sol = jt.solve(problem, jt.Mesh.single(4), straight_guess())
    full, bounds = jt.dense_check(sol, 50, -0.01), jt.dense_check(sol, 50, -0.01, paths=False)
    assert full.max_excess > 0.05 and bounds.max_excess == -np.inf and bounds.times.size == 0
    assert bounds.bound_excess == full.bound_excess and bounds.worst_bound == full.worst_bound
    np.testing.assert_array_equal(bounds.bound_times, full.bound_times)
    assert str(full.worst_bound) == jt.ocp.describe_bound(full.worst_bound.as_dict())
