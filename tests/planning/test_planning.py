"""Grid maps, line of sight, A* and Lazy Theta* against independent references."""

import itertools
import json
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from jaxtraj.cli import main
from jaxtraj.planning import GridMap, PlanningError, _kernels, astar, lazy_theta_star, plan, segment_clearance
from jaxtraj.planning._plan import CLEARANCE_SUBCELLS, _inflated
from jaxtraj.worlds import available_worlds, boxes, data_dir, load_world, world_from_dict

WORLDS = available_worlds()


# ---- independent references -----------------------------------------------------------------
def segment_touches_box(a, b, centre):
    """Exact (rational) slab test: does segment a-b meet the closed unit box around ``centre``?"""
    lo, hi = Fraction(0), Fraction(1)
    for ai, bi, ci in zip(a, b, centre):
        d = Fraction(bi - ai)
        box_lo, box_hi = Fraction(2 * ci - 1, 2), Fraction(2 * ci + 1, 2)
        if d == 0:
            if not box_lo <= ai <= box_hi:
                return False
            continue
        t1, t2 = (box_lo - ai) / d, (box_hi - ai) / d
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
        if lo > hi:
            return False
    return True


def reference_visible(blocked, a, b):
    ranges = [range(max(0, min(x, y) - 1), min(n, max(x, y) + 2)) for x, y, n in zip(a, b, blocked.shape)]
    return not any(blocked[c] and segment_touches_box(a, b, c) for c in itertools.product(*ranges))


def reference_graph(blocked, neighbourhood):
    """Edges of the grid graph built directly: a move is allowed iff its segment touches only free cells."""
    dim = blocked.ndim
    steps = [d for d in itertools.product((-1, 0, 1), repeat=dim) if any(d)]
    if neighbourhood in (4, 6):
        steps = [d for d in steps if sum(map(abs, d)) == 1]
    index = np.arange(blocked.size).reshape(blocked.shape)
    rows, cols, w = [], [], []
    for c in itertools.product(*map(range, blocked.shape)):
        if blocked[c]:
            continue
        for d in steps:
            n = tuple(x + y for x, y in zip(c, d))
            if all(0 <= v < s for v, s in zip(n, blocked.shape)) and reference_visible(blocked, c, n):
                rows.append(index[c])
                cols.append(index[n])
                w.append(np.sqrt(sum(x * x for x in d)))
    return coo_matrix((w, (rows, cols)), shape=(blocked.size, blocked.size)).tocsr(), index


def polyline_length(cells):
    return float(np.linalg.norm(np.diff(np.asarray(cells, float), axis=0), axis=1).sum())


def check_invariants(blocked, start, goal, neighbourhood):
    grid = GridMap(blocked, neighbourhood)
    graph, index = reference_graph(blocked, neighbourhood)
    _, labels = connected_components(graph, directed=False)
    connected = labels[index[start]] == labels[index[goal]]
    if not connected:
        for search in (astar, lazy_theta_star):
            with pytest.raises(PlanningError, match="no path"):
                search(grid, start, goal)
        return None
    a = astar(grid, start, goal)
    lt = lazy_theta_star(grid, start, goal)
    optimal = dijkstra(graph, indices=index[start])[index[goal]]
    assert a.length_cells == pytest.approx(optimal, abs=1e-9)
    assert lt.length_cells <= a.length_cells + 1e-9
    for p, q in zip(lt.cells[:-1], lt.cells[1:]):
        assert grid.line_of_sight(p, q) and reference_visible(blocked, tuple(p), tuple(q))
    for p, q in zip(a.cells[:-1], a.cells[1:]):
        assert np.abs(p - q).max() == 1
    assert tuple(lt.cells[0]) == tuple(start) and tuple(lt.cells[-1]) == tuple(goal)
    return a, lt


# ---- line of sight ----------------------------------------------------------------------------
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.sampled_from([(7, 9), (5, 4, 6)]))
def test_line_of_sight_is_exact_supercover_and_symmetric(seed, shape):
    rng = np.random.default_rng(seed)
    blocked = rng.random(shape) < 0.15
    grid = GridMap(blocked)
    for _ in range(15):
        a = tuple(int(rng.integers(n)) for n in shape)
        b = tuple(int(rng.integers(n)) for n in shape)
        expected = reference_visible(blocked, a, b)
        assert grid.line_of_sight(a, b) == expected
        assert grid.line_of_sight(b, a) == expected


def test_line_of_sight_through_a_corner_is_blocked():
    blocked = np.zeros((3, 3), bool)
    blocked[1, 0] = True  # touches the diagonal (0,0)-(1,1) only at the corner (0.5, 0.5)
    assert not GridMap(blocked).line_of_sight((0, 0), (1, 1))
    assert GridMap(blocked).line_of_sight((0, 0), (0, 2))
    blocked3 = np.zeros((3, 3, 3), bool)
    blocked3[1, 1, 0] = True  # shares only the vertex (0.5, 0.5, 0.5) with the segment's path
    assert not GridMap(blocked3).line_of_sight((0, 0, 0), (1, 1, 1))


@pytest.mark.parametrize("shape, hood, kind", [((6, 7), 8, 2), ((6, 7), 4, 1), ((4, 5, 3), 26, 2), ((4, 5, 3), 6, 1),
                                               ((6, 7), 8, 0), ((4, 5, 3), 26, 0)])  # fmt: skip
def test_heuristics_are_the_free_grid_distances(shape, hood, kind):
    # octile (kind 2) and Manhattan (kind 1): the exact shortest path on an empty grid, so A*
    # stays optimal and expands least; Euclidean (kind 0): the straight line
    graph, index = reference_graph(np.zeros(shape, bool), hood)
    grid = GridMap(np.zeros(shape, bool))  # its padded layout: flat cells and strides as the search sees them
    ca, cb = np.empty(len(shape), np.int64), np.empty(len(shape), np.int64)
    start = (1,) * len(shape)
    free = dijkstra(graph, indices=index[start])
    for cell in itertools.product(*map(range, shape)):
        value = _kernels._heuristic(grid.flat(start), grid.flat(cell), grid.strides, grid.dimension, kind, ca, cb)
        exact = np.linalg.norm(np.subtract(cell, start)) if kind == 0 else free[index[cell]]
        assert value == pytest.approx(exact, abs=1e-12)


# ---- search on the shipped worlds ---------------------------------------------------------------
@pytest.mark.parametrize("name", WORLDS)
def test_shipped_worlds(name):
    world = load_world(name)
    blocked = world.blocked  # the grid's blocked cells and every listed obstacle (random_spheres)
    neighbourhood = 8 if world.dimension == 2 else 26
    grid = GridMap(blocked, neighbourhood)
    a = astar(grid, world.start_cell, world.goal_cell)
    lt = lazy_theta_star(grid, world.start_cell, world.goal_cell)
    assert lt.length_cells <= a.length_cells + 1e-9
    for p, q in zip(lt.cells[:-1], lt.cells[1:]):
        assert grid.line_of_sight(p, q)
    stored = world.lazy_theta_path_cells
    if all(grid.line_of_sight(p, q) for p, q in zip(stored[:-1], stored[1:])):
        assert lt.length_cells <= polyline_length(stored) + 1e-9
    if blocked.size <= 400:  # the reference Dijkstra builds its graph in pure Python
        graph, index = reference_graph(blocked, neighbourhood)
        assert a.length_cells == pytest.approx(
            dijkstra(graph, indices=index[tuple(world.start_cell)])[index[tuple(world.goal_cell)]]
        )
    path = plan(world)
    np.testing.assert_allclose(path.waypoints_m[0], world.start)
    np.testing.assert_allclose(path.waypoints_m[-1], world.goal)
    assert path.length_m == pytest.approx(lt.length_cells * world.cell_size, rel=1e-9)


@pytest.mark.parametrize("name", ["simple", "simple2", "simple3", "columns", "walls", "random_columns"])
def test_clearance_paths_keep_the_keep_out_radius(name):
    world = load_world(name)
    for algorithm in ("lazy-theta", "astar"):
        path = plan(world, algorithm, clearance=True)
        assert path.min_clearance_m >= -1e-12
        assert segment_clearance(path.waypoints_m[:, :2], world.obstacle_centres, world.keep_out_radius) >= -1e-12


def test_stored_paths_do_not_keep_clearance():
    world = load_world("simple")
    stored = world.with_altitude(world.cells_to_metres(world.lazy_theta_path_cells))
    assert segment_clearance(stored[:, :2], world.obstacle_centres, world.keep_out_radius) < 0
    assert plan(world).min_clearance_m < 0 <= plan(world, clearance=True).min_clearance_m


@pytest.mark.parametrize("name", ["forest", "orchard", "random_spheres"])
def test_clearance_paths_in_3d_keep_away_from_the_boxes(name):
    """Planned on thirds of a cell, a 3D clearance path keeps the boxes' required distance to
    within a sub-cell's half-diagonal, where the plain path cuts the trees (orchard's two-cell
    gaps, wider than the UAV, have no whole cell at its radius from both sides)."""
    world = load_world(name)
    clear, plain = plan(world, clearance=True), plan(world)
    assert clear.min_clearance_m >= -np.sqrt(3) / 2 * world.cell_size / CLEARANCE_SUBCELLS
    assert plain.min_clearance_m < clear.min_clearance_m
    np.testing.assert_allclose(clear.waypoints_m[[0, -1]], [world.start, world.goal])
    np.testing.assert_allclose(world.cells_to_metres(clear.waypoints_cells), clear.waypoints_m, atol=1e-12)
    if name != "random_spheres":  # its cells are 5.6 UAV radii wide: the plain path keeps clear
        assert plain.min_clearance_m < -0.05


@pytest.mark.parametrize("name", ["forest", "orchard"])
def test_3d_sub_cells_are_blocked_exactly_where_a_box_is_too_close(name):
    """Each box marks the sub-cells within its reach; the result is the definition applied to
    every sub-cell centre (the boxes' exact clearance, the endpoints' sub-cells free)."""
    world = load_world(name)
    k = CLEARANCE_SUBCELLS
    blocked = _inflated(world, k)
    index = np.argwhere(np.ones(blocked.shape, dtype=bool))
    centres = world.cells_to_metres((index - (k - 1) / 2) / k)
    expected = (boxes.clearance(world.boxes, centres)[0] < -1e-9).reshape(blocked.shape)
    expected |= world.blocked.repeat(k, 0).repeat(k, 1).repeat(k, 2)
    for cell in (world.start_cell, world.goal_cell):
        expected[tuple(cell * k + (k - 1) // 2)] = False
    assert np.array_equal(blocked, expected)
    assert 0.1 < blocked.mean() < 0.9


def test_a_3d_world_without_a_clearance_path_says_so():
    data = json.loads((data_dir() / "forest.json").read_text())
    grid = np.array(data["grid"])
    grid[5] = 1  # a wall across the whole flight box
    data["grid"] = grid.tolist()
    data["obstacles"] = np.argwhere(grid == 1).tolist()
    with pytest.raises(PlanningError, match=r"keeps the boxes' required distance \(planned on sub-cells of 1/3 cell\)"):
        plan(world_from_dict(data), clearance=True)


# ---- randomised grids -------------------------------------------------------------------------
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 100_000),
    st.sampled_from([((9, 11), 8), ((9, 11), 4), ((5, 5, 4), 26), ((5, 5, 4), 6)]),
    st.floats(0.05, 0.45),
)
def test_random_grids(seed, shape_hood, density):
    shape, hood = shape_hood
    rng = np.random.default_rng(seed)
    blocked = rng.random(shape) < density
    start = tuple(int(rng.integers(n)) for n in shape)
    goal = tuple(int(rng.integers(n)) for n in shape)
    blocked[start] = blocked[goal] = False
    check_invariants(blocked, start, goal, hood)


def test_lazy_theta_never_longer_than_astar_regression():
    # a grid where Lazy Theta* as published returns 3 sqrt(2) = 4.24 while A* finds 4.0
    rng = np.random.default_rng(72)
    blocked = rng.random((5, 5, 4)) < 0.25
    start, goal = (4, 1, 1), (2, 1, 3)
    blocked[start] = blocked[goal] = False
    a, lt = check_invariants(blocked, start, goal, 26)
    assert a.length_cells == pytest.approx(4.0) and lt.length_cells == pytest.approx(4.0)


# ---- errors -------------------------------------------------------------------------------------
def test_bad_inputs_raise_planning_errors():
    grid = GridMap(np.array([[0, 0, 0], [1, 1, 1], [0, 0, 0]], bool))
    with pytest.raises(PlanningError, match="outside the grid"):
        astar(grid, (0, 0), (5, 0))
    with pytest.raises(PlanningError, match="inside an obstacle"):
        lazy_theta_star(grid, (1, 1), (0, 0))
    with pytest.raises(PlanningError, match="3 coordinates; the grid is 2D"):
        astar(grid, (0, 0, 0), (0, 1))
    with pytest.raises(PlanningError, match="no path"):
        lazy_theta_star(grid, (0, 0), (2, 2))
    with pytest.raises(PlanningError, match="neighbourhood 26 is not defined in 2D"):
        GridMap(np.zeros((3, 3)), 26)
    with pytest.raises(PlanningError, match="2D or 3D"):
        GridMap(np.zeros(4))
    with pytest.raises(PlanningError, match="unknown algorithm"):
        plan(load_world("simple"), "dijkstra")


def test_cli_path_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "p.json", tmp_path / "p.png"
    assert main(["path", "--world", "random_columns", "--json", str(out), "--plot", str(png)]) == 0
    data = json.loads(out.read_text())
    for key in (
        "world",
        "algorithm",
        "waypoints_cells",
        "waypoints_m",
        "length_m",
        "expansions",
        "time_s",
        "min_clearance_m",
    ):
        assert key in data
    assert data["world"] == "random_columns" and data["algorithm"] == "lazy-theta"
    assert png.stat().st_size > 10_000
    assert main(["path", "--world", "walls", "--neighbourhood", "26"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "jaxtraj: error: neighbourhood 26 is not defined in 2D; use one of (8, 4)"
