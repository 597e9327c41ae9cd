import numpy as np
import pytest

from jaxtraj.ocp import chebyshev as cheb


@pytest.mark.parametrize("n", [2, 3, 5, 8, 15, 30])
def test_nodes_ascending_symmetric_endpoints(n):
    x = cheb.nodes(n)
    assert x.shape == (n,)
    assert x[0] == -1.0 and x[-1] == 1.0
    assert np.all(np.diff(x) > 0)
    np.testing.assert_array_equal(x, -x[::-1])
    np.testing.assert_allclose(x, -np.cos(np.pi * np.arange(n) / (n - 1)), atol=1e-15)


@pytest.mark.parametrize("n", [3, 6, 11, 20, 31])
def test_differentiation_and_quadrature_exact_on_polynomials(n):
    x = cheb.nodes(n)
    d = cheb.differentiation_matrix(n)
    w = cheb.clenshaw_curtis_weights(n)
    for degree in range(n):
        p = np.polynomial.Polynomial(np.random.default_rng(degree).standard_normal(degree + 1))
        np.testing.assert_allclose(d @ p(x), p.deriv()(x), atol=1e-10 * max(1, np.abs(p.deriv()(x)).max()))
        integral = p.integ()(1.0) - p.integ()(-1.0)
        assert abs(w @ p(x) - integral) < 1e-10 * max(1.0, abs(integral))


def test_differentiation_rows_sum_to_zero():
    d = cheb.differentiation_matrix(40)
    assert np.abs(d.sum(axis=1)).max() < 1e-12


def test_known_small_matrix():
    # N = 3 on ascending nodes [-1, 0, 1]: p' of the quadratic interpolant
    d = cheb.differentiation_matrix(3)
    expected = np.array([[-1.5, 2.0, -0.5], [-0.5, 0.0, 0.5], [0.5, -2.0, 1.5]])
    np.testing.assert_allclose(d, expected, atol=1e-14)
    np.testing.assert_allclose(cheb.clenshaw_curtis_weights(3), [1 / 3, 4 / 3, 1 / 3], atol=1e-15)


def test_spectral_convergence_on_smooth_function():
    f = lambda x: np.exp(np.sin(2 * x))  # noqa: E731
    df = lambda x: 2 * np.cos(2 * x) * f(x)  # noqa: E731
    t = np.linspace(-1, 1, 301)
    interp_err, diff_err = [], []
    for n in (6, 11, 16, 21, 26):
        x = cheb.nodes(n)
        interp_err.append(np.abs(cheb.interpolate(f(x), t) - f(t)).max())
        diff_err.append(np.abs(cheb.differentiation_matrix(n) @ f(x) - df(x)).max())
    # exponential: every 5 more points gain at least a factor 20 until rounding level
    for errs in (interp_err, diff_err):
        for a, b in zip(errs[:-1], errs[1:]):
            assert b < max(a / 20, 1e-12)
    assert interp_err[-1] < 1e-10 and diff_err[-1] < 1e-9


def test_clenshaw_curtis_converges_to_quad():
    from scipy.integrate import quad

    f = lambda x: 1.0 / (1.0 + 4 * x**2)  # noqa: E731
    exact = quad(f, -1, 1, epsabs=1e-14)[0]
    err = [abs(cheb.clenshaw_curtis_weights(n) @ f(cheb.nodes(n)) - exact) for n in (9, 17, 33, 65)]
    assert err[-1] < 1e-12
    assert all(b < a for a, b in zip(err[:-1], err[1:]))


def test_interpolation_hits_nodes_and_derivative():
    n = 9
    x = cheb.nodes(n)
    values = np.column_stack([x**3, np.cos(x)])
    np.testing.assert_array_equal(cheb.interpolate(values, x), values)
    t = np.array([-0.73, 0.1, 0.95])
    np.testing.assert_allclose(cheb.interpolate_derivative(values[:, :1], t)[:, 0], 3 * t**2, atol=1e-12)
    p = cheb.interpolation_matrix(n, t)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-14)


def test_bad_point_count():
    with pytest.raises(ValueError, match="n_points"):
        cheb.nodes(1)
    with pytest.raises(ValueError, match="n_points"):
        cheb.differentiation_matrix(2.5)
