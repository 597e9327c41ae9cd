"""Both IPOPT backends (cyipopt, and Ipopt's C interface on the casadi wheel's library,
:mod:`jaxtraj.ocp._ipopt_c`) take the same options, give the same iterate record and results,
and stop on request. The fast backend's tests run where its library is installed
(``pip install 'jaxtraj[fast]'``) and are skipped, saying so, where it is not."""

import numpy as np
import pytest
from helpers import double_integrator

from jaxtraj import PSEM, Guess, Mesh, _interrupt, refine, solve
from jaxtraj.ocp import TEXTBOOK, OptionError, RefinementSettings, check_options, ipopt_backend
from jaxtraj.ocp._ipopt_c import library

FAST = library() is not None and library().exists()  # pyright: ignore[reportOptionalMemberAccess]
BACKENDS = ["cyipopt", pytest.param("fast", marks=pytest.mark.skipif(not FAST, reason="casadi is not installed"))]


@pytest.fixture(params=BACKENDS)
def backend(request, monkeypatch):
    monkeypatch.setenv("JAXTRAJ_IPOPT", request.param)
    assert ipopt_backend() == request.param
    return request.param


def test_the_backend_choice_is_checked(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXTRAJ_IPOPT", "mosek")
    with pytest.raises(ValueError, match="JAXTRAJ_IPOPT='mosek': must be one of cyipopt, fast or auto"):
        ipopt_backend()
    monkeypatch.setenv("JAXTRAJ_IPOPT", "fast")
    monkeypatch.setenv("JAXTRAJ_IPOPT_LIBRARY", str(tmp_path / "libipopt.so.3"))
    with pytest.raises(ValueError, match="JAXTRAJ_IPOPT=fast: no Ipopt library found"):
        ipopt_backend()
    monkeypatch.setenv("JAXTRAJ_IPOPT", "auto")  # auto falls back to cyipopt
    assert ipopt_backend() == "cyipopt"


@pytest.mark.parametrize("name", ["energy", "bang_bang", "bryson_denham"])
def test_textbook_problems_reach_their_optimum(backend, name):
    problem = TEXTBOOK[name]
    settings = RefinementSettings(tolerance=1e-4)
    result = refine(problem.build(), Mesh.single(15), "simple", method=PSEM(), settings=settings)
    assert result.success and result.stop_reason == "tolerance"
    assert result.solution.objective == pytest.approx(problem.optimum, rel=1e-3)


def test_options_are_judged_alike(backend):
    assert check_options({"max_wall_time": 60, "tol": "1e-6", "mu_strategy": "adaptive"}) == {
        "max_wall_time": 60.0, "tol": 1e-6, "mu_strategy": "adaptive",
    }  # fmt: skip
    with pytest.raises(OptionError, match=r"max_iter=-3: value not allowed \(valid: 0 <= default 3000"):
        check_options({"max_iter": -3})
    with pytest.raises(OptionError, match="unknown option"):
        check_options({"nonsense_option": 1})


def test_the_iterate_record_and_the_duals(backend):
    seen = []
    problem = double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0))
    sol = solve(problem, Mesh.single(8), monitor=seen.append)
    assert sol.success and sol.message.startswith("Algorithm terminated successfully")
    assert [it.iteration for it in seen] == list(range(sol.iterations + 1))
    assert seen[-1].objective == pytest.approx(sol.objective, rel=1e-6)
    warm = solve(problem, Mesh.single(10), Guess.from_solution(sol), warm_start=sol)  # its duals start the next mesh
    assert warm.success and warm.iterations < sol.iterations
    assert warm.objective == pytest.approx(sol.objective, rel=1e-4)


@pytest.mark.skipif(not FAST, reason="casadi is not installed")
def test_the_backends_agree(monkeypatch):
    problem = double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0))
    found = {}
    for name in ("cyipopt", "fast"):
        monkeypatch.setenv("JAXTRAJ_IPOPT", name)
        found[name] = solve(problem, Mesh.uniform(2, 10))
    a, b = found["cyipopt"], found["fast"]
    assert a.success and b.success
    assert b.objective == pytest.approx(a.objective, rel=1e-8) and b.tf == pytest.approx(a.tf, rel=1e-6)
    np.testing.assert_allclose(b.states, a.states, atol=1e-6)


def test_a_stop_request_ends_the_solve(backend):
    _interrupt.request()
    try:
        sol = solve(double_integrator(), Mesh.single(8))
        assert sol.status == 5 and not sol.success and sol.iterations == 0  # User_Requested_Stop
    finally:
        _interrupt.clear()


def test_an_error_in_a_callback_is_raised_not_swallowed(backend):
    def broken(x, u, p):
        raise RuntimeError("the cost broke")

    with pytest.raises(RuntimeError, match="the cost broke"):
        solve(double_integrator(cost=broken), Mesh.single(6))
