"""Sparse derivatives of the NLP against finite differences and against dense JAX derivatives."""

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtraj import Mesh, load_world, uav_problem
from jaxtraj.ocp import CheckPoints, build_nlp, chebyshev

MESHES = {
    "psm": Mesh.single(6),
    "psem": Mesh((5, 4, 6), (0.2, 0.5, 0.3)),
    "psem-free": Mesh((5, 4, 6), (0.2, 0.5, 0.3), free_breaks=True),
}
VARIANTS = ["psm", "psem", "psem-free", "psm+checks", "psem+checks", "psem-free+checks"]


@pytest.fixture(scope="module")
def problem():
    return uav_problem(load_world("simple2"), time_weight=0.0)


def make_nlp(problem, variant, rng):
    """The NLP of a test variant: plain, or with a time weight, a random node-row mask and check
    points between the nodes (two per segment, one of them on every path row)."""
    mesh = MESHES[variant.removesuffix("+checks")]
    if not variant.endswith("+checks"):
        return build_nlp(problem, mesh, time_scale=3.0)
    problem = replace(problem, time_weight=0.37)
    node_rows = rng.random((mesh.n_nodes, problem.n_path)) < 0.5
    segment = np.repeat(np.arange(mesh.n_segments), 2)
    tau = rng.uniform(-0.95, 0.95, segment.size)
    row = rng.integers(0, problem.n_path, segment.size)
    return build_nlp(problem, mesh, time_scale=3.0, node_rows=node_rows, checks=CheckPoints(segment, tau, row))


def random_point(nlp, rng):
    z = rng.standard_normal(nlp.n_variables)
    s = nlp.mesh.n_segments if nlp.mesh.free_breaks else 1
    z[-s:] = np.cumsum(rng.uniform(0.5, 1.5, s)) / nlp.z_scale[-s:]  # positive, ordered break times
    return z


def dense(rows, cols, values, shape):
    out = np.zeros(shape)
    np.add.at(out, (rows, cols), values)
    return out


def central_difference(fun, z, eps=1e-6):
    cols = []
    for i in range(z.size):
        e = np.zeros_like(z)
        e[i] = eps
        cols.append((np.asarray(fun(z + e)) - np.asarray(fun(z - e))) / (2 * eps))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("variant", VARIANTS)
def test_gradient_and_jacobian_match_finite_differences(problem, variant, rng):
    nlp = make_nlp(problem, variant, rng)
    z = random_point(nlp, rng)
    grad, jac = nlp.gradient_and_jacobian(z)
    jac_dense = dense(nlp.jacobian_rows, nlp.jacobian_cols, jac, (nlp.n_constraints, nlp.n_variables))
    fd_jac = central_difference(lambda v: nlp.objective_and_constraints(v)[1], z)
    fd_grad = central_difference(lambda v: nlp.objective_and_constraints(v)[0], z)
    np.testing.assert_allclose(jac_dense, fd_jac, atol=1e-6 * max(1, np.abs(fd_jac).max()))
    np.testing.assert_allclose(grad, fd_grad, atol=1e-6 * max(1, np.abs(fd_grad).max()))
    assert len(set(zip(nlp.jacobian_rows.tolist(), nlp.jacobian_cols.tolist()))) == jac.size  # no duplicates


@pytest.mark.parametrize("variant", VARIANTS)
def test_hessian_matches_finite_differences_of_lagrangian_gradient(problem, variant, rng):
    nlp = make_nlp(problem, variant, rng)
    z = random_point(nlp, rng)
    lam = rng.standard_normal(nlp.n_constraints)
    sigma = 0.7
    values = nlp.hessian(z, lam, sigma)
    assert np.all(nlp.hessian_rows >= nlp.hessian_cols)  # lower triangle
    assert len(set(zip(nlp.hessian_rows.tolist(), nlp.hessian_cols.tolist()))) == values.size
    lower = dense(nlp.hessian_rows, nlp.hessian_cols, values, (nlp.n_variables,) * 2)
    hess = lower + np.tril(lower, -1).T

    def lagrangian_gradient(v):
        grad, jac = nlp.gradient_and_jacobian(v)
        return sigma * grad + np.bincount(nlp.jacobian_cols, jac * lam[nlp.jacobian_rows], minlength=v.size)

    fd = central_difference(lagrangian_gradient, z)
    np.testing.assert_allclose(hess, fd, atol=1e-6 * max(1, np.abs(fd).max()))


def _on_nodes(mesh, segments, blocks):
    """Segment ``segments[i]``'s matrix ``blocks[i]`` ``(rows_i, N_k)`` placed on that segment's
    columns of the mesh's ``M`` nodes and stacked: ``(sum rows_i, M)``."""
    out = [np.zeros((len(b), mesh.n_nodes)) for b in blocks]
    for full, k, block in zip(out, segments, blocks):
        full[:, mesh.offsets[k] : mesh.offsets[k] + mesh.points[k]] = block
    return np.concatenate(out) if out else np.zeros((0, mesh.n_nodes))


def _interpolation_rows(mesh, places):
    """The interpolants' weights at ``places`` ``[(segment, tau), ...]`` over the nodes, ``(L, M)``."""
    return _on_nodes(
        mesh, [k for k, _ in places], [chebyshev.interpolation_matrix(mesh.points[k], [t]) for k, t in places]
    )


def reference_objective_and_constraints(nlp, z_hat):
    """An independent, dense, JAX-traceable transcription of the same NLP (for tests only): the
    whole mesh as stacked dense matrices over the nodes, one ``vmap`` per model function."""
    prob, mesh = nlp.problem, nlp.mesh
    nx, nw = prob.n_states, prob.n_states + prob.n_controls
    m = mesh.n_nodes
    z = z_hat * nlp.z_scale
    w = z[: m * nw].reshape(m, nw)
    theta = z[nlp.theta_start :]
    # the lifted variables: per distinct (segment, tau) in sorted order, the entries ``lifted``
    lifted = nlp.arrays.lifted
    places = sorted({(int(k), float(tau)) for k, tau in zip(nlp.checks.segment, nlp.checks.tau)})
    y = z[m * nw : nlp.theta_start].reshape(len(places), lifted.size)
    shares = np.asarray(mesh.fractions) / np.sum(mesh.fractions)
    tied = not mesh.free_breaks and mesh.n_segments > 1  # durations as variables, tied to t_f by rows
    breaks = theta if mesh.free_breaks else np.cumsum(shares) * theta[-1]
    durations = theta[:-1] if tied else jnp.diff(jnp.concatenate([jnp.zeros(1), breaks]))
    point_node, point_segment = mesh.point_node, mesh.point_segment  # collocation point -> node, segment
    d_rows = _on_nodes(mesh, range(mesh.n_segments), [chebyshev.differentiation_matrix(n) for n in mesh.points])
    weights = np.concatenate([chebyshev.clenshaw_curtis_weights(n) for n in mesh.points])
    x, u = w[:, :nx], w[:, nx:]
    f = jax.vmap(prob.dynamics, in_axes=(0, 0, None))(x[point_node], u[point_node], prob.params)
    cost = jax.vmap(prob.running_cost, in_axes=(0, 0, None))(x[point_node], u[point_node], prob.params)
    half = durations[point_segment] / 2
    defects = d_rows @ x - half[:, None] * f
    objective = jnp.sum(half * weights * cost)
    path = jax.vmap(prob.path_constraints, in_axes=(0, 0, None))(x, u, prob.params)
    located = list(zip(nlp.checks.segment.tolist(), nlp.checks.tau.tolist()))
    checks = jnp.zeros(0)
    if located:
        wc = (
            (_interpolation_rows(mesh, located) @ w)
            .at[:, lifted]
            .set(y[np.asarray([places.index(c) for c in located])])
        )
        values = jax.vmap(prob.path_constraints, in_axes=(0, 0, None))(wc[:, :nx], wc[:, nx:], prob.params)
        checks = values[np.arange(len(located)), np.asarray(nlp.checks.row)]
    lifts = y - (_interpolation_rows(mesh, places) @ w)[:, lifted]
    order = jnp.zeros(0)
    if mesh.free_breaks and mesh.n_segments > 1:
        order = durations - 1e-4 * breaks[-1]
    if tied:
        order = durations - shares * theta[-1]
    g = jnp.concatenate([defects.ravel(), path[nlp.node_rows], checks, lifts.ravel(), order])
    return objective + prob.time_weight * breaks[-1], g


@pytest.mark.parametrize(
    "variant", [v if v in ("psm", "psem", "psem+checks") else pytest.param(v, marks=pytest.mark.slow) for v in VARIANTS]
)
def test_no_nonzero_outside_the_patterns_at_random_points(problem, variant, rng):
    nlp = make_nlp(problem, variant, rng)
    reference = jax.jit(lambda z: reference_objective_and_constraints(nlp, z))

    def constraints(z):
        return reference_objective_and_constraints(nlp, z)[1]

    def lagrangian(z, lam):
        obj, g = reference_objective_and_constraints(nlp, z)
        return 0.3 * obj + lam @ g

    jac_mask = dense(nlp.jacobian_rows, nlp.jacobian_cols, 1.0, (nlp.n_constraints, nlp.n_variables)) > 0
    hess_mask = dense(nlp.hessian_rows, nlp.hessian_cols, 1.0, (nlp.n_variables,) * 2) > 0
    hess_mask |= hess_mask.T
    jacobian, hessian = jax.jit(jax.jacfwd(constraints)), jax.jit(jax.hessian(lagrangian))
    for _ in range(3):
        z = jnp.asarray(random_point(nlp, rng))
        lam = jnp.asarray(rng.standard_normal(nlp.n_constraints))
        obj, g = reference(z)
        nlp_obj, nlp_g = nlp.objective_and_constraints(np.asarray(z))
        np.testing.assert_allclose(nlp_g, g, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(nlp_obj, obj, rtol=1e-12)
        full_jac = np.asarray(jacobian(z))
        full_hess = np.asarray(hessian(z, lam))
        assert np.abs(full_jac[~jac_mask]).max(initial=0) == 0
        assert np.abs(full_hess[~hess_mask]).max(initial=0) < 1e-12


@pytest.mark.parametrize("name", ["simple2", pytest.param("forest", marks=pytest.mark.slow)])
def test_path_derivatives_in_the_path_variables_alone_equal_the_full_ones(name, rng):
    from jaxtraj.ocp import _kernels as k

    world = load_world(name)
    problem = uav_problem(world)
    model = k.node_model(problem)
    assert model.path_vars == tuple(range(world.dimension))  # the obstacle rows read the position alone
    full = replace(model, path_vars=None)
    nx, nw = problem.n_states, problem.n_states + problem.n_controls
    w = np.concatenate([problem.initial_state, problem.initial_control]) + 0.3 * rng.standard_normal((5, nw))
    weights = (rng.standard_normal(5), rng.standard_normal((5, nx)), rng.standard_normal((5, problem.n_path)))
    for ours, reference in (
        (k.node_first(model, w, problem.params), k.node_first(full, w, problem.params)),
        (k.node_second(model, w, *weights, problem.params), k.node_second(full, w, *weights, problem.params)),
    ):
        for a, b in zip(ours, reference):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    # the check locations' path-only kernels: the same values and derivatives, in the path variables
    idx = model.path_indices
    path_hessian = k.node_second(full, w, np.zeros(5), np.zeros((5, nx)), weights[2], problem.params)[0]
    for ours, reference in (
        (k.path_values(model, w, problem.params), k.node_values(full, w, problem.params)[2]),
        (k.path_first(model, w, problem.params), k.node_first(full, w, problem.params)[4][:, :, idx]),
        (k.path_second(model, w, weights[2], problem.params), path_hessian[:, idx][:, :, idx]),
    ):
        np.testing.assert_allclose(ours, reference, rtol=1e-12, atol=1e-12 * np.abs(reference).max())


def test_no_compilation_for_a_new_mesh(problem):
    from jaxtraj.ocp import compilation_count

    build_nlp(problem, Mesh.single(10)).warm_up(np.ones(10 * 17 + 1))
    before = compilation_count()
    for mesh in (Mesh.single(23), Mesh((15, 20, 9)), Mesh.single(130)):
        nlp = build_nlp(problem, mesh)
        nlp.warm_up(np.ones(nlp.n_variables))
    assert compilation_count() == before


def test_compile_kernels_leaves_nothing_for_a_solve_to_compile():
    from helpers import double_integrator

    from jaxtraj.ocp import compilation_count, compile_kernels

    # functions of its own: no kernel of this problem has been compiled in this process
    problem = double_integrator(path_constraints=lambda x, u, p: jnp.array([1.2 - x[0]]))
    before = compilation_count()
    assert compile_kernels(problem) > 0.0
    compiled = compilation_count()
    assert compiled > before
    assert compile_kernels(problem) == 0.0  # once per problem
    # nodes and check locations, values and both derivatives: all compiled already
    checks = CheckPoints(np.array([0, 1]), np.array([0.3, -0.2]), np.array([0, 0]))
    for mesh in (Mesh.single(7), Mesh.uniform(3, 9)):
        nlp = build_nlp(problem, mesh, checks=checks if mesh.n_segments > 1 else None)
        nlp.warm_up(np.ones(nlp.n_variables))
    assert compilation_count() == compiled


def test_pattern_sizes_grow_linearly_with_segments(problem):
    # per-node blocks + D blocks: doubling the segments (same points each) doubles the nonzeros
    # up to the t_f border, i.e. no dense coupling between segments
    a = build_nlp(problem, Mesh.uniform(2, 10))
    b = build_nlp(problem, Mesh.uniform(4, 10))
    ratio = b.jacobian_rows.size / a.jacobian_rows.size
    assert 1.9 < ratio < 2.1
    assert 1.9 < b.hessian_rows.size / a.hessian_rows.size < 2.1


def test_boundary_values_are_fixed_bounds(problem):
    nlp = build_nlp(problem, Mesh.single(8))
    lo, hi = nlp.lower * nlp.z_scale, nlp.upper * nlp.z_scale
    nw = problem.n_states + problem.n_controls
    first, last = slice(0, nw), slice(7 * nw, 8 * nw)
    for sl, x, u in (
        (first, problem.initial_state, problem.initial_control),
        (last, problem.final_state, problem.final_control),
    ):
        np.testing.assert_array_equal(lo[sl], np.concatenate([x, u]))
        np.testing.assert_array_equal(hi[sl], np.concatenate([x, u]))
    assert np.all(np.log2(nlp.z_scale) == np.round(np.log2(nlp.z_scale)))  # exact scaling


def test_mesh_takes_a_scalar_of_any_number_type_and_names_a_fractional_one():
    assert Mesh(15.0).points == Mesh(np.int64(15)).points == Mesh(15).points == (15,)
    with pytest.raises(ValueError, match="integer number of points"):
        Mesh(15.5)


def test_mesh_point_layout_and_time_map():
    mesh = Mesh((4, 3, 5), (0.5, 0.2, 0.3))
    assert mesh.point_node.tolist() == [0, 1, 2, 3, 3, 4, 5, 5, 6, 7, 8, 9]
    assert mesh.point_segment.tolist() == [0] * 4 + [1] * 3 + [2] * 5
    breaks = mesh.break_fractions() * 2.0
    times = mesh.node_times(breaks)
    np.testing.assert_allclose(times[[0, 3, 5, 9]], [0.0, 1.0, 1.4, 2.0])  # segment ends
    np.testing.assert_allclose(times[1], 0.5 * (1 - np.cos(np.pi / 3)))  # tau = -cos(pi/3) in [0, 1]
    seg, tau = mesh.locate(times, breaks)
    np.testing.assert_allclose(Mesh.time_of(seg, tau, breaks), times, atol=1e-15)  # locate inverts time_of


@pytest.mark.parametrize("segments", [1, 2, 6])
def test_t_f_meets_only_the_duration_ties_on_a_psem_mesh(problem, segments):
    """With fixed fractions and S > 1 segments, t_f's Jacobian column holds the S duration ties
    only, each defect row meets one time variable, its own segment's duration, and a tie row is
    ``h_k - s_k t_f``; one segment keeps ``theta = t_f`` in the defect rows (the PSM NLP)."""
    mesh = Mesh((15,) * (segments - 1) + (12,), np.arange(1, segments + 1))
    nlp = build_nlp(problem, mesh)
    nw = problem.n_states + problem.n_controls
    time_cols = nlp.jacobian_cols >= nlp.n_nodes * nw
    defect_time = time_cols & (nlp.jacobian_rows < nlp.n_defects)
    tf_col = nlp.n_variables - 1
    rows, cols = nlp.jacobian_rows, nlp.jacobian_cols
    if segments == 1:
        assert nlp.n_variables == nlp.n_nodes * nw + 1 and nlp.n_constraints == nlp.n_defects + nlp.n_path_rows
        assert np.array_equal(np.unique(rows[defect_time]), np.arange(nlp.n_defects))
        return
    ties = np.arange(nlp.n_constraints - segments, nlp.n_constraints)
    assert np.array_equal(np.sort(rows[cols == tf_col]), ties)
    point_of_row = rows[defect_time] // problem.n_states
    segment_of_col = cols[defect_time] - nlp.n_nodes * nw
    assert np.array_equal(segment_of_col, mesh.point_segment[point_of_row])  # its own duration only
    assert np.unique(point_of_row).size == mesh.n_points
    shares = np.arange(1, segments + 1) / np.arange(1, segments + 1).sum()
    theta = np.concatenate([shares * 3.0, [3.0]])  # durations that are t_f = 3 s's shares: ties hold
    z = np.concatenate([np.zeros(nlp.n_nodes * nw), theta]) / nlp.z_scale
    g = nlp.objective_and_constraints(z)[1]
    np.testing.assert_allclose(g[ties], 0.0, atol=1e-15)
    assert np.array_equal(nlp.constraint_lower[ties], np.zeros(segments))
    assert np.array_equal(nlp.constraint_upper[ties], np.zeros(segments))


def test_check_rows_read_only_their_location_s_lifted_variables(problem, rng):
    """Lifted check locations: a check row meets only its row's pattern in its location's lifted
    variables, a location's lifting rows hold its segment's nodes once (however many rows are
    checked there), and at a packed point the lifting rows vanish and the check rows are the
    path rows of the interpolant itself (the NLP before lifting)."""
    mesh = MESHES["psem"]
    n_path = problem.n_path
    segment = np.array([0] * n_path + [1])
    tau = np.array([0.3] * n_path + [-0.4])
    row = np.concatenate([np.arange(n_path), [1]])
    nlp = build_nlp(problem, mesh, time_scale=3.0, checks=CheckPoints(segment, tau, row))
    nw = problem.n_states + problem.n_controls
    lifted = nlp.arrays.lifted
    assert set(lifted.tolist()) == set(nlp.patterns.path_cols.tolist())
    y0, n_y = nlp.n_nodes * nw, lifted.size
    first_check = nlp.n_defects + nlp.n_path_rows
    rows, cols = nlp.jacobian_rows, nlp.jacobian_cols
    location = np.array([0] * n_path + [1])
    for c in range(len(row)):
        mine = cols[rows == first_check + c]
        pattern = nlp.patterns.path_cols[nlp.patterns.path_rows == row[c]]
        assert np.array_equal(np.sort(mine), np.sort(y0 + location[c] * n_y + np.searchsorted(lifted, pattern)))
    assert nlp.n_lift_rows == 2 * n_y
    for r in range(nlp.n_lift_rows):
        entries = cols[rows == first_check + len(row) + r]
        k = segment[0] if r < n_y else segment[-1]
        nodes = mesh.offsets[k] + np.arange(mesh.points[k])
        assert np.array_equal(np.sort(entries), np.sort(np.concatenate([[y0 + r], nodes * nw + lifted[r % n_y]])))
    states = rng.standard_normal((nlp.n_nodes, problem.n_states)) * problem.state_scale
    controls = rng.standard_normal((nlp.n_nodes, problem.n_controls)) * problem.control_scale
    z = nlp.pack(states, controls, mesh.break_fractions()[1:] * 4.0)
    g = nlp.objective_and_constraints(z)[1]
    checks = g[first_check : first_check + len(row)]
    np.testing.assert_allclose(g[first_check + len(row) : first_check + len(row) + nlp.n_lift_rows], 0.0, atol=1e-12)
    w = np.concatenate([states, controls], axis=1)
    interp = nlp.checks.interpolation(mesh) @ w
    expected = [problem.path_constraints(v[: problem.n_states], v[problem.n_states :], problem.params)[r]
                for v, r in zip(interp, row)]  # fmt: skip
    np.testing.assert_allclose(checks, expected, rtol=1e-12, atol=1e-12)
