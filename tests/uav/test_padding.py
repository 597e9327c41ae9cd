"""The UAV problem's obstacle padding: inert rows, and no compilation for a new world."""

from dataclasses import replace

import numpy as np
import pytest

from jaxtraj import Mesh, load_world, path_guess, solve, uav_problem
from jaxtraj.ocp import CheckPoints, build_nlp, compilation_count
from jaxtraj.uav import _problem as uav


def unpadded(problem, world):
    """The same problem built without padding: the world's obstacles and rows alone."""
    p = dict(problem.params)
    imposed = problem.path_imposed
    if world.boxes is None:
        n = len(world.obstacle_centres)
        p["obstacle_centres"] = p["obstacle_centres"][:n]
    else:
        n = len(world.boxes)
        for key in ("box_centres", "box_halves", "box_radius", "box_shared"):
            p[key] = p[key][:n]
        p["box_own"] = p["box_own"][imposed[1:]]
    return replace(
        problem,
        params=p,
        path_lower=problem.path_lower[imposed],
        path_upper=problem.path_upper[imposed],
        path_backoff=problem.path_backoff[imposed],
    )


@pytest.mark.parametrize("name, rows, padded", [("walls", 7, 8), ("columns", 20, 32), ("forest", 6, 9),
                                                 ("random_spheres", 1, 9)])  # fmt: skip
def test_padding_rows_are_inert_and_the_nlp_is_the_unpadded_one(name, rows, padded, rng):
    world = load_world(name)
    problem = uav_problem(world)
    assert (problem.n_path, int(problem.path_imposed.sum()), problem.n_imposed) == (padded, rows, rows)
    pad = ~problem.path_imposed
    assert np.all(np.isinf(problem.path_lower[pad]) & np.isinf(problem.path_upper[pad]))
    plain = unpadded(problem, world)
    assert plain.n_path == rows
    mesh = Mesh.uniform(2, 8)
    ours, theirs = build_nlp(problem, mesh, 2.0), build_nlp(plain, mesh, 2.0)
    assert (ours.n_variables, ours.n_constraints) == (theirs.n_variables, theirs.n_constraints)
    np.testing.assert_array_equal(ours.constraint_lower, theirs.constraint_lower)
    np.testing.assert_array_equal(ours.jacobian_rows, theirs.jacobian_rows)
    np.testing.assert_array_equal(ours.jacobian_cols, theirs.jacobian_cols)
    np.testing.assert_array_equal(ours.hessian_rows, theirs.hessian_rows)
    z = np.clip(rng.standard_normal(ours.n_variables), ours.lower, ours.upper)
    lam = rng.standard_normal(ours.n_constraints)
    values = [*ours.objective_and_constraints(z), *ours.gradient_and_jacobian(z), ours.hessian(z, lam, 0.7)]
    plain = [*theirs.objective_and_constraints(z), *theirs.gradient_and_jacobian(z), theirs.hessian(z, lam, 0.7)]
    for k, (a, b) in enumerate(zip(values, plain)):
        if k < 4 and world.boxes is None:  # a column's row and its derivatives: bit for bit
            np.testing.assert_array_equal(a, b)
        else:  # the Hessian's sum over the rows, and the smooth minimum, add zeros: rounding only
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    # a check point of a padding row is left out of the NLP too
    checks = CheckPoints([0, 1], [0.1, -0.2], [0, int(np.flatnonzero(pad)[0])])
    assert build_nlp(problem, mesh, 2.0, checks=checks).n_check_rows == 1


def test_padded_sizes():
    assert [uav.padded_size(n) for n in (0, 1, 7, 8, 9, 16, 17, 30, 100, 103)] == [8, 8, 8, 8, 16, 16, 32, 32, 128, 128]


@pytest.mark.parametrize("first, second", [("walls", "simple2"), ("columns", "random_columns"),
                                           ("forest", "random_spheres")])  # fmt: skip
def test_a_new_world_of_the_same_dimension_compiles_nothing(first, second):
    # walls and simple2 have 7 and 8 columns (padded to 8), columns and random_columns 20 and
    # 30 (32); forest and random_spheres 102 and 99 boxes (128) with 5 and 0 rows of their own (8)
    for name in (first, second):
        world = load_world(name)
        guess = path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal)
        before = compilation_count()
        solve(uav_problem(world), Mesh.single(12), guess, options={"max_iter": 1})
    assert compilation_count() == before
