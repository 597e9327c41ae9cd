"""The generic solver on textbook OCPs with closed-form optima."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import double_integrator

from jaxtraj import OCP, Guess, Mesh, solve
from jaxtraj.ocp import DEFAULT_OPTIONS, MULTI_SEGMENT_OPTIONS, build_nlp, check_options, default_options


@pytest.mark.parametrize("mesh", [Mesh.single(5), Mesh.single(12), Mesh((4, 5, 6))], ids=["N5", "N12", "3seg"])
def test_minimum_energy_double_integrator_fixed_time(mesh):
    # min 1/2 int u^2, x: 0 -> 1 at rest, t_f = 1: u = 6 - 12 t, J = 6
    sol = solve(double_integrator(tf_bounds=(1.0, 1.0)), mesh)
    assert sol.success and sol.status == 0
    assert abs(sol.objective - 6.0) < 1e-6
    t = np.linspace(0, 1, 17)
    np.testing.assert_allclose(sol.control(t)[:, 0], 6 - 12 * t, atol=1e-6)
    np.testing.assert_allclose(sol.state(t)[:, 0], 3 * t**2 - 2 * t**3, atol=1e-8)
    assert sol.tf == 1.0


@pytest.mark.parametrize("mesh", [Mesh.single(8), Mesh((5, 6, 4))], ids=["psm", "psem"])
def test_free_final_time_double_integrator(mesh):
    # min int (1 + u^2/2): J(T) = T + 6/T^3 -> T* = 18^(1/4), J* = 4 T*/3
    sol = solve(double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0)), mesh)
    t_star = 18**0.25
    assert sol.success
    assert abs(sol.tf - t_star) < 1e-6
    assert abs(sol.objective - 4 * t_star / 3) < 1e-6
    # boundary conditions hold exactly (fixed variables)
    np.testing.assert_array_equal(sol.states[0], [0.0, 0.0])
    np.testing.assert_array_equal(sol.states[-1], [1.0, 0.0])
    assert sol.metrics.max_defect < 1e-8  # IPOPT's tol
    assert np.all(np.diff(sol.break_times) > 0)


def test_stats_report_what_the_solve_cost():
    """``Solution.stats``: IPOPT iterations, NLP sizes, timings and the callback counts that IPOPT
    made, one flat mapping; ``Refinement.stats`` sums the solves."""
    from jaxtraj import PSM, RefinementSettings, refine

    problem = double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0))
    sol = solve(problem, Mesh.single(8))
    stats = sol.stats
    assert stats["ipopt_iterations"] == sol.iterations > 0
    assert stats["variables"] == 8 * 3 + 1 and stats["constraints"] == 8 * 2  # w per node + t_f; defects
    for kind in ("objective", "constraints", "gradient", "jacobian"):
        assert stats[f"{kind}_calls"] >= sol.iterations  # at least one evaluation per iterate
    assert sol.iterations <= stats["hessian_calls"] <= stats["jacobian_calls"]  # exact Hessian: one per iterate
    assert 0 < stats["callback_s"] <= stats["solve_s"] <= stats["total_s"]
    smooth = OCP(  # a pendulum-like x'' = u - sin(3 x): its solution is no polynomial
        dynamics=lambda x, u, p: jnp.array([x[1], u[0] - jnp.sin(3 * x[0])]),
        running_cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2,
        n_states=2,
        n_controls=1,
        initial_state=[0.0, 0.0],
        final_state=[1.0, 0.0],
        tf_bounds=(0.1, 10.0),
    )
    result = refine(smooth, Mesh.single(5), "simple", method=PSM(), settings=RefinementSettings(tolerance=1e-9))
    assert result.iterations >= 2
    total = result.stats
    assert total["refinement_iterations"] == result.iterations
    for key in ("ipopt_iterations", "hessian_calls", "solve_s"):
        assert total[key] == sum(r.solution.stats[key] for r in result.history)
    assert result.solution is result.history[-1].solution and result.error is result.history[-1].error


def test_limited_memory_hessian_on_request():
    sol = solve(
        double_integrator(tf_bounds=(1.0, 1.0)), Mesh.single(8), options={"hessian_approximation": "limited-memory"}
    )
    assert sol.success and abs(sol.objective - 6.0) < 1e-6


def test_segmented_meshes_have_mumps_scale_every_matrix():
    # one segment keeps IPOPT's own MUMPS scaling; more than one gets MULTI_SEGMENT_OPTIONS
    # (tests/uav/test_linear_solver.py watches what it does to MUMPS's pivots)
    problem = double_integrator(tf_bounds=(1.0, 1.0))
    one, three = build_nlp(problem, Mesh.single(8)), build_nlp(problem, Mesh((5, 6, 4)))
    assert default_options(one) == DEFAULT_OPTIONS and "mumps_scaling" not in DEFAULT_OPTIONS
    assert default_options(three) == {**DEFAULT_OPTIONS, **MULTI_SEGMENT_OPTIONS}
    assert MULTI_SEGMENT_OPTIONS == {"mumps_scaling": 7}
    assert check_options(MULTI_SEGMENT_OPTIONS) == MULTI_SEGMENT_OPTIONS  # IPOPT takes it as it is
    for mesh, segments in ((Mesh.single(8), 1), (Mesh((5, 6, 4)), 3)):
        sol = solve(problem, mesh)  # and the solves converge to the analytic optimum either way
        assert sol.success and abs(sol.objective - 6.0) < 1e-6 and sol.mesh.n_segments == segments


def test_state_bound_and_path_constraint_respected():
    # Bryson-Denham (l = 1/9) on one segment: the bound holds at the nodes, and the
    # cost approaches the analytic 4/(9 l) = 4 from below as the mesh refines.
    ell = 1.0 / 9.0
    prob = OCP(
        dynamics=lambda x, u, p: jnp.array([x[1], u[0]]),
        running_cost=lambda x, u, p: 0.5 * u[0] ** 2,
        n_states=2,
        n_controls=1,
        initial_state=[0.0, 1.0],
        final_state=[0.0, -1.0],
        path_constraints=lambda x, u, p: jnp.array([ell - x[0]]),
        tf_bounds=(1.0, 1.0),
    )
    errors = []
    for n in (20, 40):
        sol = solve(prob, Mesh.single(n))
        assert sol.success
        assert sol.states[:, 0].max() <= ell + 1e-8
        assert sol.metrics.path_violation < 1e-8
        errors.append(4.0 - sol.objective)
    assert 0 < errors[1] < errors[0] < 0.05


def test_failure_is_reported_not_success():
    sol = solve(
        double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0)),
        Mesh.single(8),
        options={"max_iter": 2},
    )
    assert not sol.success
    assert sol.status == -1 and "maximum number of iterations" in sol.message.lower()
    assert sol.iterations == 2


def test_infeasible_problem_is_reported():
    # |u| <= 0.1 cannot bring the state to x = 1 in t_f = 1
    prob = double_integrator(control_lower=[-0.1], control_upper=[0.1], tf_bounds=(1.0, 1.0))
    sol = solve(prob, Mesh.single(8))
    assert not sol.success and sol.status in (-1, 1, 2)


def test_guess_from_arrays_is_interpolated_onto_the_mesh():
    t = np.linspace(0, 2.0, 5)
    guess = Guess.from_arrays(t, np.column_stack([t / 2, np.full(5, 0.5)]), np.zeros((5, 1)))
    x, u = guess.sample(np.array([0.0, 0.25, 2.0]))
    np.testing.assert_allclose(x, [[0, 0.5], [0.125, 0.5], [1.0, 0.5]])
    sol = solve(
        double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0)), Mesh.single(8), guess
    )
    assert sol.success and sol.guess_label == "arrays"


#: one path row, the position
ROW = lambda x, u, p: x[:1]  # noqa: E731


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(state_lower=[0, 0, 0]), "state_lower must have 2 entries"),
        (dict(state_lower=[1, 0], state_upper=[0, 1]), "state_lower > state_upper"),
        (dict(tf_bounds=(2.0, 1.0)), "tf_bounds"),
        (dict(state_upper=[0.5, np.inf]), "final_state lies outside its bounds"),
        (dict(state_scale=[0.0, 1.0]), "state_scale must be finite and positive"),
        (dict(path_constraints=ROW, path_backoff=-0.1), "path_backoff must be finite, >= 0"),
        (dict(path_constraints=ROW, path_backoff=np.inf), "path_backoff must be finite, >= 0"),
        (dict(path_constraints=ROW, path_backoff=[0.1, 0.1]), "path_backoff must have 1 entries"),
        (dict(path_constraints=ROW, path_upper=0.1, path_backoff=0.06), "keep path_lower \\+ backoff <= path_upper"),
        (dict(path_constraints=ROW, params={}, path_locals=3), "path_locals must be a function"),
        (dict(path_constraints=ROW, path_locals=lambda w, p: {}), "params a mapping"),
    ],
)
def test_bad_problem_definitions_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        double_integrator(**kwargs)


def test_bad_guess_and_mesh_raise():
    with pytest.raises(ValueError, match="start at 0"):
        Guess.from_arrays([1.0, 2.0], np.zeros((2, 2)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="one row per time"):
        Guess.from_arrays([0.0, 1.0], np.zeros((3, 2)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="unknown guess"):
        solve(double_integrator(tf_bounds=(1, 1)), Mesh.single(5), "spline")
    with pytest.raises(ValueError, match="points >= 3"):
        Mesh.single(2)
    with pytest.raises(ValueError, match="fractions must be finite and positive"):
        Mesh((5, 5), (1.0, -1.0))
    with pytest.raises(ValueError, match="returned states"):
        bad = Guess(1.0, lambda t: np.zeros((len(t), 3)), lambda t: np.zeros((len(t), 1)))
        solve(double_integrator(tf_bounds=(1, 1)), Mesh.single(5), bad)


def test_segments_share_their_junction_nodes():
    mesh = Mesh((4, 5, 6))
    assert [mesh.segment_nodes(k) for k in range(3)] == [slice(0, 4), slice(3, 8), slice(7, 13)]
    assert mesh.segment_nodes(2).stop == mesh.n_nodes


def test_path_locals_reach_the_rows_once_per_point_set():
    # a row reading a per-point parameter: h = x_0 - c, c = 0.25 shared, or per point from path_locals
    calls = []

    def locals_(w, p):
        calls.append(len(w))
        return {"c": np.full(len(w), 0.25)}

    row = lambda x, u, p: x[:1] - p["c"]  # noqa: E731
    plain = double_integrator(path_constraints=row, params={"c": jnp.asarray(0.25)}, path_lower=[-1.0])
    local = double_integrator(path_constraints=row, params={"c": jnp.asarray(0.25)}, path_lower=[-1.0],
                              path_locals=locals_)  # fmt: skip
    mesh = Mesh.single(7)
    ours, theirs = build_nlp(local, mesh, 2.0), build_nlp(plain, mesh, 2.0)
    z = np.linspace(0.1, 0.9, ours.n_variables)
    lam = np.linspace(-1.0, 1.0, ours.n_constraints)
    for a, b in zip(
        [*ours.objective_and_constraints(z), *ours.gradient_and_jacobian(z), ours.hessian(z, lam, 1.0)],
        [*theirs.objective_and_constraints(z), *theirs.gradient_and_jacobian(z), theirs.hessian(z, lam, 1.0)],
    ):
        np.testing.assert_array_equal(a, b)
    assert 7 in calls  # at the 7 nodes
    before = len(calls)
    ours.objective_and_constraints(z)
    ours.gradient_and_jacobian(z)
    assert len(calls) == before  # the same points: kept
    ours.objective_and_constraints(z + 0.01)
    assert len(calls) == before + 1  # new points: computed anew
