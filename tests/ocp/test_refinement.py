"""Error evaluator, refinement rules and the full pipeline."""

import json
import math
import re
from dataclasses import replace

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import double_integrator as shared_double_integrator
from scipy.integrate import quad

import jaxtraj as jt
from jaxtraj.cli import main
from jaxtraj.ocp import (
    MeshRule,
    RefinementSettings,
    chebyshev,
    compilation_count,
    discretisation_error,
    method_named,
    points_rule_named,
    points_to_add,
    refine,
    simpson_weights,
)
from jaxtraj.uav import clearance, plan_trajectory
from jaxtraj.uav import quadrotor as qd


def double_integrator():
    return shared_double_integrator(tf_bounds=(1, 1))


def with_nodes(solution, problem, mesh, tf, states):
    t = mesh.node_times(np.array([0.0, tf]))
    controls = np.zeros((len(t), problem.n_controls))
    return replace(
        solution, problem=problem, mesh=mesh, break_times=np.array([0.0, tf]), times=t, states=states, controls=controls
    )


def test_simpson_weights():
    w = simpson_weights(10)
    x = np.linspace(0, 1, 11)
    assert w.sum() == pytest.approx(1.0)
    assert w @ x**3 == pytest.approx(0.25, abs=1e-15)
    with pytest.raises(ValueError, match="even number"):
        simpson_weights(9)


@pytest.mark.parametrize("mesh", [jt.Mesh.single(6), jt.Mesh((5, 4, 6))], ids=["psm", "psem"])
def test_zero_error_for_exact_polynomial_solution(mesh):
    # the optimum of the double integrator is a cubic: the interpolant solves x' = f exactly
    sol = jt.solve(double_integrator(), mesh)
    report = discretisation_error(sol)
    assert report.abs_max < 1e-12
    assert [a.shape for a in report.absolute] == [(n - 1,) for n in mesh.points]
    assert report.sample_weights.sum() == pytest.approx(1.0)  # integrates dt over [0, t_f]


def test_error_converges_to_quadrature():
    # nodes of exp(t) on [0, 2] under x' = x: the interpolant's residual |p' - p| per interval
    base = jt.solve(double_integrator(), jt.Mesh.single(5))
    prob = jt.OCP(lambda x, u, p: jnp.array([x[0]]), lambda x, u, p: u[0] ** 2, 1, 1, tf_bounds=(2, 2))
    mesh = jt.Mesh.single(5)
    sol = with_nodes(base, prob, mesh, 2.0, np.exp(mesh.node_times(np.array([0.0, 2.0])))[:, None])
    exact = np.array(
        [
            quad(lambda t: abs(sol.state_derivative(t)[0, 0] - sol.state(t)[0, 0]), a, b, epsabs=1e-14, limit=200)[0]
            for a, b in discretisation_error(sol).interval_times[0]
        ]  # fmt: skip
    )
    coarse = discretisation_error(sol, 10).absolute[0]
    fine = discretisation_error(sol, 200).absolute[0]
    assert np.abs(coarse - exact).max() < 0.02 * exact.max()
    assert np.abs(fine - exact).max() < np.abs(coarse - exact).max() / 20


def _psm_step(mesh, abs_max, rule=jt.PSM(), max_points=500):
    report = type("R", (), {"abs_max": abs_max})()
    return rule.refine(mesh, report, np.array([0.0, 1.0]), tolerance=1e-2, min_points=15, max_points=max_points)


def test_psm_rule():
    assert points_to_add(15, 0.02, 1e-2) == 3  # log_15(2) < 1 -> at least 3
    assert points_to_add(15, 1e3, 1e-2) == 5  # ceil(log_15(1e5)) = ceil(4.25)
    paper = jt.PSM(rule=jt.PaperPoints())
    assert _psm_step(jt.Mesh.single(15), 1e3, paper).points == (20,)
    assert _psm_step(jt.Mesh.single(498), 1e3, paper).points == (500,)
    assert _psm_step(jt.Mesh.single(500), 1e3, paper) is None
    # the default predicts N for an error ~ N^-2, with 10 % margin, at least N + P_k, at most 2N
    assert _psm_step(jt.Mesh.single(15), 0.02).points == (math.ceil(1.1 * 15 * 2**0.5),)  # 24
    assert _psm_step(jt.Mesh.single(15), 1e3).points == (30,)  # capped at 2N
    assert _psm_step(jt.Mesh.single(40), 0.0101).points == (45,)  # ceil(1.1 * 40 * 1.005)
    # the rule's constants are its parameters: error ~ N^-1 and no margin
    linear = jt.PSM(rule=jt.AlgebraicPoints(order=1.0, margin=1.0, growth=3.0))
    assert _psm_step(jt.Mesh.single(20), 0.05, linear).points == (60,)  # 20 * 5, capped at 3N
    assert _psm_step(jt.Mesh.single(20), 0.02, linear).points == (40,)


def test_rules_are_objects_and_names_only_name_them():
    assert method_named("psm") == jt.PSM() and method_named("psem", jt.PaperPoints()) == jt.PSEM(rule=jt.PaperPoints())
    assert points_rule_named("paper") == jt.PaperPoints() and isinstance(jt.PSEM(), MeshRule)
    with pytest.raises(ValueError, match="rule must be one of"):
        points_rule_named("hp")
    with pytest.raises(ValueError, match="method must be one of"):
        method_named("gauss")
    with pytest.raises(ValueError, match="rule must be a points rule"):
        jt.PSEM(rule="paper")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="relative_tolerance must exceed 1"):
        jt.PSEM(relative_tolerance=0.5)
    for bad in (dict(order=0.0), dict(margin=0.9), dict(growth=1.0), dict(order=math.inf)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            jt.AlgebraicPoints(**bad)
    with pytest.raises(ValueError, match="PSM refines a single segment; the mesh has 2"):
        jt.PSM().check_mesh(jt.Mesh.uniform(2, 15))


def crafted_report(absolute):
    from jaxtraj.ocp import ErrorReport

    rel = [a / a.mean() for a in absolute]
    return ErrorReport(absolute, rel, [np.diff(r) for r in rel], [None] * len(absolute), None, None, None, None)


def test_psem_split_where_the_rule_says():
    rule = jt.PSEM(rule=jt.PaperPoints(), relative_tolerance=2.5)
    spike = np.full(14, 1e-3)
    spike[9] = 0.5  # interval 9 dominates: eps_r,max = 0.5 / mean >> 2.5; largest jump between intervals 8 and 9
    calm = np.full(14, 5e-3)  # within tolerance: unchanged
    flat = np.full(14, 0.02)  # above tolerance, eps_r = 1: more points
    breaks = np.array([0.0, 1.0, 3.0, 4.0])
    report = crafted_report([spike, calm, flat])
    mesh = rule.refine(jt.Mesh((15, 15, 15)), report, breaks, tolerance=1e-2, min_points=15, max_points=500)
    node = 9  # deflection index 8 -> node 9
    share = (chebyshev.nodes(15)[node] + 1) / 2
    assert mesh.points == (15, 15, 15, 18)
    np.testing.assert_allclose(np.array(mesh.fractions) * 4.0, [share, 1 - share, 2.0, 1.0])
    # a segment at the maximum is split even with a flat profile
    capped = jt.PSEM().refine(jt.Mesh((20,)), crafted_report([np.full(19, 0.05)]), np.array([0.0, 1.0]),
                              tolerance=1e-2, min_points=15, max_points=21)  # fmt: skip
    assert capped.n_segments == 2


@pytest.fixture(scope="module")
def simple2():
    return jt.load_world("simple2")


@pytest.mark.parametrize(
    "world_name, method, guess, iterations",
    [  # random_columns: the quick tier's end-to-end plans, one per method
        ("random_columns", "psm", "position", 10),
        ("random_columns", "psem", "position", 10),
        pytest.param("simple2", "psem", "position", 10, marks=pytest.mark.slow),
        # the paper's P_k rule needs 13 iterations (51 points)
        pytest.param("simple2", "psm", "position", 10, marks=pytest.mark.slow),
    ],
)
def test_pipeline_end_to_end(world_name, method, guess, iterations):
    world = jt.load_world(world_name)
    before = compilation_count()
    settings = RefinementSettings(max_iterations=iterations, time_limit_s=240)
    result = plan_trajectory(world, method=method_named(method), guess=guess, settings=settings)
    assert result.success and result.refinement.stop_reason == "tolerance"
    sol = result.solution
    assert result.measures["abs_error"] <= 1e-2
    np.testing.assert_array_equal(sol.states[0], qd.hover_state(world.start))
    np.testing.assert_array_equal(sol.states[-1], qd.hover_state(world.goal))
    np.testing.assert_array_equal(sol.controls[[0, -1]], np.tile(qd.hover_control(), (2, 1)))
    # flyable: the dense trajectory keeps every keep-out zone to within 1 mm, between the nodes too
    t = jt.dense_times(sol.mesh, sol.break_times, 200)
    assert clearance(world, sol.state(t)[:, :3]).min() >= -1e-3
    assert result.measures["min_clearance_dense"] >= -1e-3
    assert sol.metrics.max_defect < 1e-7
    for record in result.refinement.history:  # no stale values
        assert record.abs_error_max == discretisation_error(record.solution).abs_max
        assert record.points == record.solution.mesh.points
    if method == "psm":
        assert all(r.segments == 1 for r in result.refinement.history)
    # the paper's table measures are consistent with the dense check
    assert (result.measures["obstacle_violation"] > 0) <= (result.measures["min_clearance_dense"] < 0)
    # no compilation during refinement: at most the first solve of a new problem compiles, once
    # per kernel (three at the nodes, three path-row kernels at the check locations) and once
    # for the path-variable probe (the path-row Jacobian kernel with the full model)
    assert compilation_count() - before <= 7


def test_refinement_stops_at_max_iterations_and_says_so(simple2):
    result = plan_trajectory(
        simple2,
        method=jt.PSM(rule=jt.PaperPoints()),
        guess="position",
        settings=RefinementSettings(max_iterations=2),
    )
    assert result.refinement.stop_reason == "max_iterations" and not result.success
    assert [r.points for r in result.refinement.history] == [(15,), (18,)]


def test_ipopt_budget_caps_the_loop_at_the_same_iterate(simple2):
    """A budget of IPOPT iterations over the whole loop: the solves together use exactly the
    budget, the stop says so, and a second run ends at the same point, bit for bit."""
    settings = RefinementSettings(ipopt_budget=60)
    runs = [plan_trajectory(simple2, method=jt.PSM(), guess="position", settings=settings) for _ in range(2)]
    for result in runs:
        assert result.refinement.stop_reason == "ipopt_budget" and not result.success
        assert sum(r.nlp_iterations for r in result.refinement.history) == 60
    a, b = (r.solution for r in runs)
    assert np.array_equal(a.states, b.states) and a.objective == b.objective
    with pytest.raises(ValueError, match="ipopt_budget must be an integer >= 1"):
        RefinementSettings(ipopt_budget=0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_iterations": 2.5}, "max_iterations must be an integer >= 1, got 2.5"),
        ({"min_points": 3.5}, "min_points must be an integer >= 3"),
        ({"max_points": "a"}, "max_points must be an integer >= 3, got 'a'"),
        ({"min_points": 20, "max_points": 16}, "need 3 <= min_points <= max_points"),
        ({"n_simpson": 3}, "n_simpson must be even"),
        ({"n_simpson": 2.0}, "n_simpson must be an integer >= 2"),
        ({"dense_per_interval": 10.5}, "dense_per_interval must be an integer >= 2"),
        ({"interval_checks": 2.0}, "interval_checks must be an integer >= 0"),
        ({"ipopt_budget": 5.0}, "ipopt_budget must be an integer >= 1"),
        ({"tolerance": "x"}, "tolerance must be a number, got 'x'"),
        ({"time_limit_s": True}, "time_limit_s must be a number"),
        ({"row_margin": "a"}, "row_margin must be a number"),
        ({"check_points": "no"}, "check_points must be True or False, got 'no'"),
        ({"dual_warm_start": None}, "dual_warm_start must be True or False"),
    ],
)
def test_bad_refinement_settings_are_refused_in_one_line(kwargs, message):
    """Each field is checked for its type as well as its range: a float where a count belongs
    would have failed at the loop's first ``range`` (a traceback), and a string for a flag would
    have been taken as true."""
    with pytest.raises(ValueError, match=re.escape(message)):
        RefinementSettings(**kwargs)


def test_bad_pipeline_arguments(simple2):
    with pytest.raises(ValueError, match="PSM solves a single segment"):
        plan_trajectory(simple2, method=jt.PSM(), guess="position", init="multi")
    with pytest.raises(ValueError, match="unknown guess level"):
        plan_trajectory(simple2, method=jt.PSEM(), guess="torque")
    with pytest.raises(ValueError, match="method must be a refinement rule such as jaxtraj.PSM"):
        refine(jt.uav_problem(simple2), jt.Mesh.single(15), "simple", method="psm")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="method must be a refinement rule"):
        plan_trajectory(simple2, method="psem")  # type: ignore[arg-type]


def test_multi_segment_init_follows_the_path_legs(simple2):
    path = jt.planning.plan(simple2)
    from jaxtraj.uav import initial_mesh

    mesh = initial_mesh(path, "multi", 15)
    assert mesh.n_segments == len(path.waypoints_m) - 1 and set(mesh.points) == {15}


def test_cli_plan(tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    rc = main(["plan", "--world", "random_columns", "--method", "psm", "--max-iterations", "2", "--json", str(out),
               "--plot", str(png), "--no-cache"])  # fmt: skip
    assert png.stat().st_size > 50_000
    report = json.loads(out.read_text())
    assert rc == (0 if report["success"] else 1)
    for key in ("refinement_iterations", "abs_error_max", "rel_error_max", "stop_reason", "history", "criterion",
                "sum_violation", "obstacle_violation", "min_clearance_dense", "trajectory", "path"):  # fmt: skip
        assert key in report
    assert set(report["time"]) == {"path_s", "guess_s", "compile_s", "solve_s", "total_s"}
    assert len(report["history"]) == report["refinement_iterations"] <= 2
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("[")]
    assert len(lines) == report["refinement_iterations"]
    main(["plan", "--world", "random_columns", "--method", "psm", "--max-iterations", "1", "--quiet", "--no-cache"])
    assert not [line for line in capsys.readouterr().out.splitlines() if line.startswith("[")]
