"""3D worlds' obstacle model: merged cell boxes, exact and smooth distances, the endpoint rule."""

import json
import math
from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtraj as jt
from jaxtraj.ocp import RefinementSettings, dense_times
from jaxtraj.planning import plan
from jaxtraj.uav import CLEARANCE_TOLERANCE, clearance, keep_out_excess, quadrotor, smooth_box_distance, uav_problem
from jaxtraj.uav import _problem as uav
from jaxtraj.worlds import boxes, data_dir, load_world, world_from_dict

WORLDS_3D = ["forest", "orchard", "random_spheres"]


def brute_distance(points, world):
    """Exact distance from points (K, 3) to every occupied cell box (K, n), cell by cell."""
    centres = world.obstacle_centres
    q = np.abs(points[:, None, :] - centres[None]) - world.cell_size / 2
    return np.linalg.norm(np.maximum(q, 0.0), axis=2)


def hover_rows(problem, position):
    """The problem's box rows at a hover at ``position`` (the fixed endpoints' state), ``(n,)``."""
    x = jnp.asarray(quadrotor.hover_state(position))
    return np.asarray(problem.path_constraints(x, jnp.zeros(4), problem.params))


def cell_of_box(world):
    """Index of the box holding each occupied cell."""
    b = world.boxes
    cells = world.obstacle_cells
    inside = np.all((cells[:, None] >= b.lower_cells[None]) & (cells[:, None] <= b.upper_cells[None]), axis=2)
    assert np.all(inside.sum(axis=1) == 1)  # every cell in exactly one box
    return np.argmax(inside, axis=1)


@pytest.mark.parametrize("name", WORLDS_3D)
def test_merged_boxes_are_exactly_the_occupied_cells(name):
    world = load_world(name)
    b = world.boxes
    volume = np.prod(b.upper_cells - b.lower_cells + 1, axis=1).sum()
    assert volume == len(world.obstacle_cells)  # disjoint (each cell in one box) and covering
    cell_of_box(world)
    assert len(b) < len(world.obstacle_cells) / 1.4
    np.testing.assert_allclose(b.halves, ((b.upper_cells - b.lower_cells) / 2 + 0.5) * world.cell_size)


def test_merging_joins_runs_and_keeps_gaps():
    lower, upper = boxes.merge_cells([[0, 0, 0], [0, 0, 1], [0, 0, 2], [0, 0, 4], [1, 0, 0], [1, 0, 1], [1, 0, 2]])
    assert sorted(zip(lower.tolist(), upper.tolist())) == [([0, 0, 0], [1, 0, 2]), ([0, 0, 4], [0, 0, 4])]


@pytest.mark.parametrize("name", WORLDS_3D)
def test_box_clearance_is_exact(name, rng):
    world = load_world(name)
    lo, hi = world.position_bounds[:, 0], world.position_bounds[:, 1]
    points = lo + rng.random((3000, 3)) * (hi - lo)
    required = world.boxes.required[cell_of_box(world)]
    expected = (brute_distance(points, world) - required[None]).min(axis=1)
    np.testing.assert_allclose(clearance(world, points), expected, atol=1e-12)
    excess = np.maximum(required[None] - brute_distance(points, world), 0.0)
    # a box's excess is its nearest cell's: sum over boxes, not cells
    by_box = np.zeros((len(points), len(world.boxes)))
    np.maximum.at(by_box.T, cell_of_box(world), excess.T)
    np.testing.assert_allclose(keep_out_excess(world, points), by_box.sum(axis=1), atol=1e-12)


@pytest.mark.parametrize("halves", [[0.05, 0.05, 0.05], [0.05, 0.05, 0.5], [0.3, 0.05, 0.2]])
def test_smooth_distance_bounds_the_exact_one(halves, rng):
    centre = np.zeros((1, 3))
    h = np.array([halves])
    near_surface = np.sign(rng.normal(size=(20000, 3))) * (h + rng.uniform(-3e-3, 3e-3, (20000, 3)))
    near_surface *= rng.random((20000, 3)) < 0.7  # faces, edges and corners
    points = np.concatenate([rng.uniform(-0.8, 0.8, (20000, 3)), near_surface])
    f = jax.jit(jax.vmap(lambda p: smooth_box_distance(p, jnp.asarray(centre), jnp.asarray(h))[0]))
    smooth = np.asarray(f(points))
    q = np.abs(points) - h
    outside = q.max(axis=1) > 0
    exact = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    assert np.all(smooth[outside] <= exact[outside] + boxes.SMOOTHING_BOUND)
    assert np.all(smooth[outside] >= exact[outside] - 1e-6)
    assert np.mean(smooth[~outside] < 0) > 0.85  # signed: negative inside, except within eps of the surface
    inside = rng.uniform(-0.999, 0.999, (2000, 3)) * h
    grad = np.asarray(jax.vmap(jax.grad(lambda p: smooth_box_distance(p, jnp.asarray(centre), jnp.asarray(h))[0]))(
        jnp.asarray(inside)))  # fmt: skip
    # not flat inside, so IPOPT can push out (flat only within ~eps of a symmetry plane), and outwards
    assert np.quantile(np.linalg.norm(grad, axis=1), 0.01) > 0.5
    assert np.mean(np.sum(grad * inside, axis=1) > 0) > 0.99


@pytest.mark.parametrize("name", WORLDS_3D)
def test_satisfied_box_rows_keep_the_exact_clearance(name, rng):
    world = load_world(name)
    problem = uav_problem(world)
    lo, hi = world.position_bounds[:, 0], world.position_bounds[:, 1]
    x = np.zeros((20000, 13))
    x[:, :3] = lo + rng.random((20000, 3)) * (hi - lo)
    rows = np.asarray(jax.jit(jax.vmap(lambda xi: problem.path_constraints(xi, jnp.zeros(4), problem.params)))(x))
    ok = rows.min(axis=1) >= 0
    assert ok.sum() > 1000
    assert clearance(world, x[ok, :3]).min() >= -1e-12


def test_endpoint_rule_relaxes_only_cells_next_to_the_endpoints():
    for name, relaxed_ends in (("forest", {"goal"}), ("orchard", {"start", "goal"}), ("random_spheres", set())):
        world = load_world(name)
        b = world.boxes
        r = world.safe_radius
        ends = {"start": world.start, "goal": world.goal}
        assert {k for k, e in ends.items() if brute_distance(e[None], world).min() < r} == relaxed_ends
        for k in np.flatnonzero(b.relaxed):
            assert np.array_equal(b.lower_cells[k], b.upper_cells[k])  # a single cell
            own = [float(np.linalg.norm(np.maximum(np.abs(e - b.centres[k]) - b.halves[k], 0))) for e in ends.values()]
            assert b.required[k] == pytest.approx(min(own)) and min(own) < r
            reach = r + 1.5 * math.sqrt(3) * world.cell_size  # the neighbourhood the relaxation acts in
            assert min(np.linalg.norm(e - b.centres[k]) + np.linalg.norm(b.halves[k]) for e in ends.values()) <= reach
        assert np.all(b.required[~b.relaxed] == r)
        problem = uav_problem(world)  # not refused: the fixed endpoints satisfy every row
        for e in ends.values():
            assert hover_rows(problem, e).min() >= 0


@pytest.mark.parametrize("name", WORLDS_3D)
def test_backoff_keeps_the_endpoints_feasible_and_relaxes_nothing_else(name):
    world = load_world(name)
    problem = uav_problem(world)
    imposed = problem.path_imposed  # the padding rows have no bounds (test_padding_...)
    backoff = problem.path_backoff[imposed]
    # every row the endpoints clear by the backoff gets all of it; a relaxed box, whose row the
    # endpoint touches, gets none; and both fixed endpoints satisfy the tightened rows
    slack = np.minimum(hover_rows(problem, world.start), hover_rows(problem, world.goal))[imposed]
    lower = problem.nlp_path_bounds[0][imposed]
    assert np.all(slack >= lower - 1e-15)
    np.testing.assert_array_equal(backoff[slack >= uav.BOX_BACKOFF], uav.BOX_BACKOFF)
    own = own_boxes(problem)
    assert backoff[0] == uav.BOX_BACKOFF  # the shared row, whatever the endpoints
    assert np.all(backoff[1:][world.boxes.relaxed[own]] == 0.0)
    assert uav.BOX_BACKOFF == 3 * CLEARANCE_TOLERANCE
    # the dense check measures the required distance itself: the rows' bounds are not moved
    assert np.all(problem.path_lower[imposed] == 0.0)
    # 2D keeps the paper's rows exactly
    assert np.all(uav_problem(load_world("random_columns")).path_backoff == 0.0)


def own_boxes(problem):
    """The boxes with rows of their own (the padding rows left out)."""
    return np.asarray(problem.params["box_own"])[problem.path_imposed[1:]]


def box_excess(problem, positions, n):
    """``D_o - R_o`` of the first ``n`` boxes (the world's) at ``positions`` ``(K, 3)``, ``(K, n)`` (m)."""
    p = problem.params
    f = jax.vmap(lambda r: smooth_box_distance(r, p["box_centres"], p["box_halves"], p["box_smoothing"]))
    return (np.asarray(f(jnp.asarray(positions))) - np.asarray(p["box_radius"]))[:, :n]


def near_boxes(world, rng, k):
    """``k`` positions within about 10 cm of the boxes' surfaces (faces, edges and corners), ``(k, 3)``."""
    b = world.boxes
    pick = rng.integers(0, len(b), k)
    side = np.sign(rng.normal(size=(k, 3))) * (rng.random((k, 3)) < 0.7)
    return b.centres[pick] + side * b.halves[pick] + rng.uniform(-0.1, 0.1, (k, 3))


@pytest.mark.parametrize("name", WORLDS_3D)
def test_shared_row_is_a_safe_smooth_minimum_of_the_box_rows(name, rng):
    world = load_world(name)
    problem = uav_problem(world)
    own = own_boxes(problem)
    assert set(np.flatnonzero(world.boxes.relaxed)) == set(own.tolist())  # shipped worlds: relaxed boxes only
    assert problem.path_imposed.sum() == 1 + len(own)  # not one row per box
    positions = near_boxes(world, rng, 4000)
    x = np.zeros((len(positions), 13))
    x[:, :3] = positions
    rows = np.asarray(jax.jit(jax.vmap(lambda xi: problem.path_constraints(xi, jnp.zeros(4), problem.params)))(x))
    excess = box_excess(problem, positions, len(world.boxes))
    shared = np.delete(excess, own, axis=1)
    nearest = shared.min(axis=1)
    eps, n = boxes.SMOOTHING_M, shared.shape[1]
    np.testing.assert_allclose(rows[:, 1 : 1 + len(own)], excess[:, own], rtol=0, atol=1e-14)  # own rows: box rows
    assert np.all(rows[:, 0] <= nearest + 1e-15)  # never above the nearest box's row: satisfied => all are
    assert np.all(rows[:, 0] >= nearest - eps * math.log(n) - 1e-15)  # and at most eps log n below it
    second = np.sort(shared, axis=1)[:, 1]
    alone = second - nearest > 20 * eps  # one box clearly nearest: the row is that box's
    assert alone.sum() > 1000
    np.testing.assert_allclose(rows[alone, 0], nearest[alone], atol=n * math.exp(-20) * eps)
    tie = np.abs(second - nearest) < 0.1 * eps  # two boxes equally near: about eps log 2 below
    assert np.all(rows[tie, 0] <= nearest[tie] - 0.5 * eps * math.log(2))


@pytest.mark.parametrize("name", ["forest", "random_spheres"])
def test_shared_row_derivatives_match_finite_differences(name, rng):
    world = load_world(name)
    problem = uav_problem(world)
    row = lambda r: problem.path_constraints(jnp.concatenate([r, jnp.zeros(10)]), jnp.zeros(4), problem.params)[0]  # noqa: E731
    grad, hess = jax.jit(jax.grad(row)), jax.jit(jax.hessian(row))
    h = 1e-7
    for r in near_boxes(world, rng, 30):
        steps = h * np.eye(3)
        fd_grad = np.array([(row(r + e) - row(r - e)) / (2 * h) for e in steps])
        fd_hess = np.array([(np.asarray(grad(r + e)) - np.asarray(grad(r - e))) / (2 * h) for e in steps])
        np.testing.assert_allclose(grad(r), fd_grad, atol=1e-6)
        np.testing.assert_allclose(hess(r), fd_hess, atol=1e-4 * max(1.0, np.abs(fd_hess).max()))


def test_boxes_about_as_close_to_an_endpoint_as_their_radius_get_rows_of_their_own():
    r = 0.07
    eps = boxes.SMOOTHING_M
    start, goal = np.zeros(3), np.array([2.0, 0.0, 0.0])
    half = np.full(3, 0.05)
    # face distances from the start: 0.04 (relaxed), 2 mm beyond r + backoff (close, not
    # relaxed), 0.5 (far)
    gaps = [0.04, r + uav.BOX_BACKOFF + 2e-3, 0.5]
    centres = np.array([[0.0, g + 0.05, 0.0] for g in gaps] + [[2.0, -0.6, 0.0]])
    b = boxes.Boxes(lower_cells=np.zeros((4, 3), int), upper_cells=np.zeros((4, 3), int), centres=centres,
                    halves=np.tile(half, (4, 1)), required=np.array([0.04, r, r, r]),
                    relaxed=np.array([True, False, False, False]))  # fmt: skip
    params, lower, backoff = uav._box_params(b, [start, goal], 1e4)
    rows = uav._box_constraints
    # boxes padded to 8 by far boxes in the shared row, own rows to 8 by rows without bounds
    assert np.asarray(params["box_own"]).tolist() == [0, 1] + [4] * 6
    assert np.asarray(params["box_shared"]).tolist() == [0.0, 0.0, 1.0, 1.0] + [1.0] * 4
    own = np.asarray(smooth_box_distance(jnp.asarray(start), jnp.asarray(centres), jnp.asarray(b.halves)))
    slack = own - np.asarray(params["box_radius"])[:4]
    assert slack[0] == 0 and uav.BOX_BACKOFF < slack[1] < uav.BOX_BACKOFF + eps * math.log(4) < slack[2]
    np.testing.assert_allclose(backoff, [uav.BOX_BACKOFF, 0.0, uav.BOX_BACKOFF] + [0.0] * 6)
    np.testing.assert_array_equal(lower, [0.0] * 3 + [-np.inf] * 6)
    for end in (start, goal):
        value = np.asarray(rows(jnp.asarray(quadrotor.hover_state(end)), jnp.zeros(4), params))
        assert np.all(value >= lower + backoff - 1e-12)  # the endpoints satisfy every tightened row
    # every box its own row: the shared row (the padding boxes alone) has no bounds either
    relaxed_only = replace(b, centres=centres[:1], halves=b.halves[:1], required=b.required[:1], relaxed=b.relaxed[:1])
    params, lower, backoff = uav._box_params(relaxed_only, [start, goal], 1e4)
    np.testing.assert_array_equal(lower, [-np.inf, 0.0] + [-np.inf] * 7)
    assert backoff.tolist() == [0.0] * 9
    value = np.asarray(rows(jnp.asarray(quadrotor.hover_state(start)), jnp.zeros(4), params))
    assert np.isfinite(value).all() and value[1] == 0.0  # the relaxed box's row: the start's own distance


def test_random_spheres_obstacles_block_the_planner():
    world = load_world("random_spheres")
    assert not np.any(world.grid == 1) and world.blocked.sum() == len(world.obstacle_cells)
    path = plan(world)
    legs = np.diff(path.waypoints_m, axis=0)
    points = np.concatenate([a + np.linspace(0, 1, 200)[:, None] * d for a, d in zip(path.waypoints_m[:-1], legs)])
    assert brute_distance(points, world).min() > 0  # never through an obstacle cell


def pillar_world() -> dict:
    """A 3D world with a pillar of cells between start and goal, and two cells far from both."""
    data = json.loads((data_dir() / "random_spheres.json").read_text())
    cells = [[i, j, k] for i in (4, 5) for j in (3, 4, 5) for k in range(4)] + [[0, 9, 4], [9, 9, 4]]  # + far ones
    data.update(name="pillar", obstacles=cells, start=[1, 4, 1], goal=[8, 4, 1], lazy_theta_path=[[1, 4, 1], [8, 4, 1]],
                astar_path=[[1, 4, 1], [8, 4, 1]])  # fmt: skip
    data["metric"].update(start_m=[-1.6, -0.4, 0.4], goal_m=[1.2, -0.4, 0.4])
    return data


@pytest.mark.slow
def test_pillar_world_is_planned_clear_of_the_boxes_on_the_dense_trajectory():
    world = world_from_dict(pillar_world(), "pillar")
    result = jt.plan_trajectory(world, method=jt.PSM(), guess="position", settings=RefinementSettings(time_limit_s=120))
    assert result.success, result.refinement.stop_reason
    sol = result.solution
    t = dense_times(sol.mesh, sol.break_times, 200)
    gap = brute_distance(sol.state(t)[:, :3], world).min(axis=1) - world.safe_radius
    assert gap.min() >= -1e-3  # the stop rule's tolerance, on the exact cell boxes
    assert result.measures["min_clearance_dense"] == pytest.approx(gap.min(), abs=1e-6)
    assert result.measures["path_rows"] < sol.mesh.n_nodes * len(world.boxes)  # rows pruned


def test_signed_box_distance_is_the_depth_inside_and_the_distance_outside(rng):
    half = np.full(3, 0.5)
    points = np.array([[0.0, 0, 0], [0.2, 0, 0], [0.1, -0.4, 0.3], [1.5, 0, 0], [1.5, -1.5, 0], [0.5, 0, 0]])
    np.testing.assert_allclose(boxes.signed_distance(points, np.zeros(3), half),
                               [-0.5, -0.3, -0.1, 1.0, math.sqrt(2), 0.0], atol=1e-15)  # fmt: skip
    # the unsigned distance is its positive part, bit for bit the norm of the outside excess
    r = rng.normal(size=(500, 1, 3))
    centres, halves = rng.normal(size=(40, 3)), rng.uniform(0.01, 0.5, (40, 3))
    norm = np.linalg.norm(np.maximum(np.abs(r - centres) - halves, 0.0), axis=-1)
    np.testing.assert_array_equal(boxes.exact_distance(r, centres, halves), norm)


def test_smooth_and_exact_box_excess_differ_by_less_than_the_ranking_slack(rng):
    # what nearest_boxes relies on: D_o - d_o within [-eps / 2, 4.7 eps] (d_o the exact signed
    # distance), inside the boxes and out, for boxes of the smallest cell the smoothing allows
    eps = boxes.SMOOTHING_M
    for half in (np.full(3, boxes.MIN_CELL_M / 2), np.array([0.05, 0.05, 0.4])):
        r = rng.uniform(-1.0, 1.0, (20000, 3)) * (half + 0.05)
        exact = boxes.signed_distance(r, np.zeros(3), half)
        halves = jnp.asarray(half[None])
        smooth = np.asarray(jax.vmap(lambda p, h=halves: smooth_box_distance(p, jnp.zeros((1, 3)), h))(r))
        gap = smooth[:, 0] - exact
        assert gap.min() >= -eps / 2 - 1e-15 and gap.max() <= 4.7 * eps
    assert uav.BOX_ORDER_SLACK >= 4.7 * eps + eps / 2


@pytest.mark.parametrize("name", WORLDS_3D)
def test_nearest_boxes_leave_the_rows_and_their_derivatives_as_with_every_box(name, rng):
    from jaxtraj.ocp import _kernels as kernels

    world = load_world(name)
    problem = uav_problem(world)
    assert problem.path_locals is uav.nearest_boxes and len(problem.params["box_centres"]) > uav.BOX_NEAREST
    every = replace(problem, path_locals=None)
    w = np.zeros((600, 17))
    w[:, :3] = near_boxes(world, rng, 600)
    w[:, 6] = 1.0
    mu = rng.random((600, problem.n_path))
    local = uav.nearest_boxes(w, problem.params)
    assert local["box_near"].shape == (600, uav.BOX_NEAREST)
    assert local["box_bound"].max() < 1e-18  # the left-out boxes add nothing that rounding keeps
    for kernel, args in [(kernels.path_values, ()), (kernels.path_first, ()), (kernels.path_second, (mu,))]:
        ours = kernel(kernels.node_model(problem), w, *args, problem.params)
        theirs = kernel(kernels.node_model(every), w, *args, problem.params)
        np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-14 * max(1.0, np.abs(theirs).max()))


def test_many_boxes_equally_near_keep_the_shared_row_below_the_one_of_every_box():
    # the 48 images of one box under the cube's symmetries (axis permutations and sign flips): all
    # equally near the origin, three times as many as a point's shared row sums
    from itertools import permutations, product

    centres = np.array([np.multiply(p, s) for p in permutations([0.3, 0.2, 0.1]) for s in product([1, -1], repeat=3)])
    n = len(centres)
    assert n == 48 > 2 * uav.BOX_NEAREST
    b = boxes.Boxes(lower_cells=np.zeros((n, 3), int), upper_cells=np.zeros((n, 3), int), centres=centres,
                    halves=np.full((n, 3), 0.04), required=np.full(n, 0.07), relaxed=np.zeros(n, bool))  # fmt: skip
    params, _, _ = uav._box_params(b, [np.array([3.0, 0, 0]), np.array([-3.0, 0, 0])], 1e4)
    eps = boxes.SMOOTHING_M
    for position in (np.zeros(3), np.array([1e-4, -2e-4, 5e-5])):
        x = jnp.asarray(quadrotor.hover_state(position))
        local = uav.nearest_boxes(np.asarray(x)[None], params)
        assert local["box_bound"][0] > eps  # the boxes left out are as near as those chosen
        mine = uav._box_constraints(x, jnp.zeros(4), {**params, **{k: v[0] for k, v in local.items()}})
        every = uav._box_constraints(x, jnp.zeros(4), params)
        assert every[0] - local["box_bound"][0] - 1e-15 <= mine[0] <= every[0] + 1e-15  # never above it: safe
