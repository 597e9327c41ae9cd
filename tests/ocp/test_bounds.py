"""State and control bounds between the nodes, the stop rule's optimality evidence, bound
junctions, and the textbook suite against its published optima."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import jaxtraj as jt
from jaxtraj.ocp import (
    PSEM,
    PSM,
    TEXTBOOK,
    CheckPoints,
    DenseCheck,
    IterationRecord,
    Mesh,
    RefinementSettings,
    StopReason,
    bound_interval_checks,
    bound_junctions,
    build_nlp,
    chebyshev,
    dense_check,
    discretisation_error,
    next_mesh,
    refine,
    relative_bound_excess,
    solve,
    stop_rule,
)

#: the suite's settings (bench/bench_textbook.py): the landing's two junctions take 10-12 solves
SETTINGS = RefinementSettings(tolerance=1e-4, max_iterations=15)


def brute_force_bound_excess(solution, samples=20001):
    t = np.linspace(0, solution.tf, samples)
    w = np.concatenate([solution.state(t), solution.control(t)], axis=1)
    return relative_bound_excess(solution.problem, w).max()


def bang_bang_solution(points=15):
    """The minimum-time double integrator on one segment: its polynomial overshoots |u| <= 1."""
    return solve(TEXTBOOK["bang_bang"].build(), Mesh.single(points), "simple", options={"print_level": 0})


def test_bound_size_is_the_range_or_the_scale():
    problem = jt.OCP(
        lambda x, u, p: u, lambda x, u, p: u[0] ** 2, 2, 2,
        state_lower=[0.0, -np.inf], state_upper=[0.6, np.inf], control_lower=[-3.0, -np.inf], control_scale=[4.0, 1.0],
    )  # fmt: skip
    assert problem.bound_size.tolist() == [0.6, 1.0, 4.0, 1.0]
    assert problem.bounded.tolist() == [True, False, True, False]
    excess = relative_bound_excess(problem, np.array([[0.66, 5.0, -3.4, 9.0]]))
    assert excess[0, 0] == pytest.approx(0.1) and excess[0, 2] == pytest.approx(0.1)
    assert np.isneginf(excess[0, [1, 3]]).all()


def test_dense_check_finds_the_overshoot_between_the_nodes():
    sol = bang_bang_solution()
    assert sol.success and np.all(np.abs(sol.controls) <= 1 + 1e-8)  # the nodes keep |u| <= 1 ...
    check = dense_check(sol, per_interval=50)
    assert check.bound_excess > 1e-3  # ... the interpolant does not
    assert check.bound_excess == pytest.approx(brute_force_bound_excess(sol), rel=1e-3)
    worst = check.worst_bound
    assert worst.name == "u" and abs(worst.bound) == 1.0 and abs(worst.value) > 1.0
    assert worst.relative == pytest.approx((abs(worst.value) - 1.0) / 2.0)  # the bound's size is 2
    assert set(check.bound_vars.tolist()) == {2}  # the control, the third node variable


def test_bound_rows_are_linear_with_the_interpolation_weights():
    problem, mesh = TEXTBOOK["bang_bang"].build(), Mesh.uniform(2, 6)
    rows = CheckPoints([0, 1, 1], [0.3, -0.7, 0.1], [2, 2, 0])
    nlp = build_nlp(problem, mesh, 2.0, bound_checks=rows)
    assert nlp.n_bound_rows == 2  # x has no bound: its row constrains nothing and is left out
    rng = np.random.default_rng(5)
    z = rng.normal(size=nlp.n_variables)
    _, g = nlp.objective_and_constraints(z)
    first = nlp.n_constraints - mesh.n_segments - nlp.n_bound_rows
    w = (z * nlp.z_scale)[: mesh.n_nodes * 3].reshape(-1, 3)
    expected = [
        chebyshev.interpolation_matrix(6, [0.3])[0] @ w[:6, 2],
        chebyshev.interpolation_matrix(6, [-0.7])[0] @ w[5:, 2],
    ]
    np.testing.assert_allclose(g[first : first + 2], expected, atol=1e-12)
    np.testing.assert_array_equal(nlp.constraint_lower[first : first + 2], [-1.0, -1.0])
    np.testing.assert_array_equal(nlp.constraint_upper[first : first + 2], [1.0, 1.0])
    # the Jacobian's bound entries are constant and equal the finite difference of g
    _, values = nlp.gradient_and_jacobian(z)
    sel = (nlp.jacobian_rows >= first) & (nlp.jacobian_rows < first + 2)
    step = 1e-6
    for r, c, v in zip(nlp.jacobian_rows[sel], nlp.jacobian_cols[sel], values[sel]):
        dz = np.zeros_like(z)
        dz[c] = step
        fd = (nlp.objective_and_constraints(z + dz)[1][r] - nlp.objective_and_constraints(z - dz)[1][r]) / (2 * step)
        assert v == pytest.approx(fd, rel=1e-7, abs=1e-9)
    assert np.count_nonzero(sel) == 12  # six nodes of each row's segment


def test_bound_rows_hold_the_polynomial_inside_between_the_nodes():
    sol = bang_bang_solution()
    check = dense_check(sol, 50, -1e-2)
    seg, tau = sol.mesh.locate(check.bound_times, sol.break_times)
    held = solve(
        sol.problem, sol.mesh, "simple", options={"print_level": 0},
        bound_checks=CheckPoints(seg, tau, check.bound_vars).spaced(sol.mesh, 1 / 16),
    )  # fmt: skip
    assert held.success and held.nlp_size["bound_rows"] > 0
    assert dense_check(held, 50).bound_excess < check.bound_excess


def test_spaced_bound_rows_keep_apart_and_off_the_nodes():
    mesh = Mesh.single(5)  # nodes -1, -0.707, 0, 0.707, 1: interval widths 0.293, 0.707
    rows = CheckPoints([0, 0, 0, 0, 0], [0.01, 0.03, 0.5, 0.06, -0.7071], [1, 1, 1, 2, 1])
    spaced = rows.spaced(mesh, 1 / 16)
    # 0.01 lies within 1/32 of its interval's width (0.707) of the node at 0, 0.03 does not; 0.06
    # is another row's; 0.5 keeps its own place; -0.7071 sits on a node
    assert spaced.tau.tolist() == [0.03, 0.5, 0.06] and spaced.row.tolist() == [1, 1, 2]
    close = CheckPoints([0, 0], [0.2, 0.22], [1, 1]).spaced(mesh, 1 / 16)  # 0.02 < 0.707 / 16 apart
    assert close.tau.tolist() == [0.2]


def test_bound_checks_where_the_guess_nears_a_bound():
    problem = TEXTBOOK["bang_bang"].build()  # states x, v; control u in [-1, 1] (size 2)
    mesh = Mesh.single(5)
    nodes = chebyshev.nodes(5)
    mid = 0.5 * (nodes[:-1] + nodes[1:])

    def sample(t):  # u = 0.995 (0.25 % of the size inside) for t < 0.5, u = 0.9 after
        u = np.where(t < 0.5, 0.995, 0.9)
        return np.column_stack([np.zeros_like(t), np.zeros_like(t), u])

    breaks = np.array([0.0, 1.0])  # nodes at t = 0, 0.146, 0.5, 0.854, 1; midpoints 0.073, 0.323, ...
    found = bound_interval_checks(problem, mesh, breaks, sample, 1, 0.01)
    np.testing.assert_allclose(found.tau, mid[:2])  # near the bound at the midpoints 0.073 and 0.323
    assert found.row.tolist() == [2, 2]  # the control, w = [x, v, u]
    assert len(bound_interval_checks(problem, mesh, breaks, sample, 1, 0.002)) == 0  # 0.25 % > 0.2 %
    assert len(bound_interval_checks(problem, mesh, breaks, sample, 0, 0.01)) == 0


def test_junctions_lie_between_an_arc_and_its_neighbour():
    nodes = chebyshev.nodes(9)
    controls = np.array([-1, -1, -1, -1, -0.2, 0.4, 1, 1, 1.0])[:, None]
    problem = TEXTBOOK["bang_bang"].build()
    fake = SimpleNamespace(problem=problem, mesh=Mesh.single(9), states=np.zeros((9, 2)), controls=controls)
    (found,) = bound_junctions(fake)
    # a switch across two interior nodes: one junction, halfway between the arcs' end nodes
    np.testing.assert_allclose(found, [0.5 * (nodes[3] + nodes[6])])
    interior = np.array([-1, -1, -1, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95])[:, None]
    fake.controls = interior
    np.testing.assert_allclose(bound_junctions(fake)[0], [0.5 * (nodes[2] + nodes[3])])
    fake.controls = np.array([-0.5, -1, -1, -1, 0.0, 0.1, 0.2, 0.3, 0.4])[:, None]  # end node alone off it
    np.testing.assert_allclose(bound_junctions(fake)[0], [0.5 * (nodes[3] + nodes[4])])


def _record(solution, bound_excess=-1.0):
    report = discretisation_error(solution)
    check = DenseCheck(-np.inf, np.zeros(0), np.zeros(0, np.int64), bound_excess=bound_excess)
    return IterationRecord(solution=solution, error=report, check=check)


@pytest.fixture(scope="module")
def energy_records():
    problem = TEXTBOOK["energy"].build()
    return [_record(solve(problem, Mesh.single(n), "simple", options={"print_level": 0})) for n in (8, 10)]


def test_stop_rule_asks_for_a_settled_objective(energy_records):
    coarse, fine = energy_records
    assert stop_rule(coarse, [], SETTINGS, elapsed_s=0.0) is None  # no other mesh to compare with
    assert stop_rule(fine, [coarse], SETTINGS, elapsed_s=0.0) is StopReason.TOLERANCE
    assert stop_rule(coarse, [], RefinementSettings(settle=False), elapsed_s=0.0) is StopReason.TOLERANCE
    # an earlier record with a broken bound is no evidence, and neither is a record's own mesh
    broken = _record(coarse.solution, bound_excess=0.5)
    assert stop_rule(fine, [broken], SETTINGS, elapsed_s=0.0) is None
    assert stop_rule(coarse, [coarse], SETTINGS, elapsed_s=0.0) is None
    assert stop_rule(broken, [coarse], SETTINGS, elapsed_s=0.0) is None
    assert stop_rule(broken, [], RefinementSettings(time_limit_s=1.0), elapsed_s=2.0) is StopReason.TIME_LIMIT


def _fake(tf=4.0, objective=30.0, eps=1e-2, bound_excess=-1.0, success=True):
    """The fields of an IterationRecord that jt.ocp.divergence reads (t_f in [1, 180] s)."""
    check = SimpleNamespace(worst_bound=None)
    solution = SimpleNamespace(tf=tf, problem=SimpleNamespace(tf_bounds=(1.0, 180.0)))
    return SimpleNamespace(success=success, objective=objective, abs_error_max=eps, bound_excess=bound_excess,
                           solution=solution, check=check, nlp_iterations=10,
                           converged=lambda settings: False)  # fmt: skip


def test_divergence_sees_solves_that_leave_the_optimum():
    healthy = [_fake(tf=3.2, objective=33.0, eps=0.15), _fake(tf=3.6, objective=31.3, eps=0.05)]
    assert jt.ocp.divergence(_fake(tf=4.1, objective=30.5, eps=4e-3), healthy) is None
    assert jt.ocp.divergence(healthy[0], []) is None
    # t_f run to its upper bound from a converged 12 s, on two solves in a row: diverging
    stretched = [_fake(tf=12.0), _fake(tf=43.2), _fake(tf=179.7)]
    why = jt.ocp.divergence(_fake(tf=179.96, success=False), stretched)
    assert why == "t_f ran from 12 s to its upper bound 180 s and stayed there"
    assert jt.ocp.divergence(_fake(tf=179.96), stretched[:2]) is None  # once is not enough
    assert jt.ocp.divergence(_fake(tf=26.4), [_fake(tf=4.4)]) is None  # a jump alone is not either
    pinned = [_fake(tf=180.0), _fake(tf=180.0)]  # an optimum at the bound from the start
    assert jt.ocp.divergence(_fake(tf=180.0), pinned) is None
    # the objective 10x the best converged one, on two solves in a row (one is not enough)
    grown = [_fake(objective=30.0), _fake(objective=3030.0, success=False)]
    why = jt.ocp.divergence(_fake(objective=1.7e6, success=False), grown)
    assert why == "the objective grew from 30 to 3030 and 1.7e+06"
    assert jt.ocp.divergence(_fake(objective=1.7e6, success=False), grown[:1]) is None
    # a bound left by more than its size on two solves in a row
    left = [_fake(), _fake(bound_excess=1e11)]
    assert "leave a bound by more than its size" in jt.ocp.divergence(_fake(bound_excess=2.0), left)
    assert jt.ocp.divergence(_fake(bound_excess=0.5), left) is None
    # the stop rule ends the loop there unless divergence_stop is off
    record, earlier = _fake(objective=1.7e6, success=False), grown
    settings = RefinementSettings()
    assert stop_rule(record, earlier, settings, elapsed_s=0.0) is StopReason.DIVERGED
    stopped = jt.ocp.Refinement([*earlier, record], StopReason.DIVERGED)  # the detail the result reports
    assert stopped.detail == "the objective grew from 30 to 3030 and 1.7e+06"
    assert jt.ocp.Refinement([*earlier, record], StopReason.MAX_ITERATIONS).detail == ""
    off = RefinementSettings(divergence_stop=False)
    assert stop_rule(record, earlier, off, elapsed_s=0.0) is None
    assert StopReason.DIVERGED.message == "FAILED (diverging)" and not StopReason.DIVERGED.success


def test_next_mesh_confirms_a_feasible_mesh_and_resolves_a_broken_one(energy_records):
    coarse, _ = energy_records
    assert next_mesh(PSM(), coarse, [], SETTINGS).points == (11,)  # a quarter more points (at least 3)
    assert next_mesh(PSEM(), coarse, [], SETTINGS).points == (11,)  # no junction: more points too
    broken = _record(coarse.solution, bound_excess=0.5)
    assert next_mesh(PSM(), broken, [], SETTINGS).points == (8,)  # the same mesh, with bound rows


def test_psem_splits_a_bang_bang_segment_at_its_switch():
    # a feasible mesh is first grown (a quarter more points); where that did not settle the
    # objective either, PSEM splits at the bound junction, the switch
    coarse, fine = bang_bang_solution(15), bang_bang_solution(19)
    assert abs(coarse.objective - fine.objective) > SETTINGS.tolerance * fine.objective
    grown = next_mesh(PSEM(), _record(coarse), [], SETTINGS)
    assert grown.points == (19,)
    split = next_mesh(PSEM(), _record(fine), [_record(coarse)], SETTINGS)
    assert split.n_segments == 2
    switch = split.break_fractions()[1] * fine.tf
    assert switch == pytest.approx(1.0, abs=0.1)  # the analytic switch is at t = 1
    assert next_mesh(PSM(), _record(fine), [_record(coarse)], SETTINGS).points == (24,)  # PSM cannot split
    paper = PSEM(split_junctions=False)  # the paper's PSEM never splits there: it grows again
    assert next_mesh(paper, _record(fine), [_record(coarse)], SETTINGS).points == (24,)
    with pytest.raises(ValueError, match="split_junctions must be True or False"):
        PSEM(split_junctions="no")
    with pytest.raises(ValueError, match="max_segment_points must be an integer >= 3"):
        PSEM(max_segment_points=2)


def test_psem_splits_a_boundary_layer_where_the_error_is():
    problem = TEXTBOOK["hypersensitive"].build()
    sol = solve(problem, Mesh.single(15), "simple", options={"print_level": 0})
    report = discretisation_error(sol)
    rule = PSEM(max_segment_points=20)  # the default 40 first doubles the one segment to 30 points
    mesh = rule.refine(sol.mesh, report, sol.break_times, tolerance=1e-4, min_points=15, max_points=500)
    assert mesh is not None and mesh.n_segments >= 4
    shares = np.diff(mesh.break_fractions())
    assert shares[0] < 0.2 and shares[-1] < 0.2  # short segments at the layers


@pytest.mark.parametrize("name", list(TEXTBOOK))
def test_textbook_problem_ends_ok_at_its_published_optimum(name):
    entry = TEXTBOOK[name]
    result = refine(entry.build(), Mesh.single(15), "simple", method=PSEM(), settings=SETTINGS)
    assert result.success and result.stop_reason is StopReason.TOLERANCE
    assert entry.relative_error(result.solution.objective) <= 1e-3
    assert result.check.bound_excess <= SETTINGS.bound_tolerance
    assert brute_force_bound_excess(result.solution) <= SETTINGS.bound_tolerance


def test_success_is_never_farther_than_1e_3_from_the_optimum_on_the_paper_rule():
    # the paper's rule and stop rule stay available; where they report success, the suite
    # still says how far off they are (bench/results/textbook.md), and ours never is
    entry = TEXTBOOK["bang_bang"]
    rule = PSEM(rule=jt.PaperPoints(), max_segment_points=None, split_junctions=False)
    paper = refine(
        entry.build(), Mesh.single(15), "simple", method=rule, settings=RefinementSettings(tolerance=1e-4, settle=False)
    )
    ours = refine(entry.build(), Mesh.single(15), "simple", method=PSEM(), settings=SETTINGS)
    assert ours.success and entry.relative_error(ours.solution.objective) <= 1e-3
    if paper.success:
        assert entry.relative_error(paper.solution.objective) > entry.relative_error(ours.solution.objective)


def test_textbook_optima_are_the_published_ones():
    assert TEXTBOOK["brachistochrone"].optimum == pytest.approx(1.8016, abs=1e-4)  # dymos
    assert TEXTBOOK["landing"].optimum == pytest.approx(2 * math.sqrt(17))
    assert TEXTBOOK["hypersensitive"].optimum == pytest.approx(1.3308, abs=1e-4)
    with pytest.raises(ValueError, match="no textbook problem 'nope'"):
        jt.ocp.textbook_problem("nope")
