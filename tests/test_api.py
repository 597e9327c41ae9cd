"""The public surface: every exported name resolves, and entry points take options by keyword."""

import inspect

import pytest

import jaxtraj as jt
import jaxtraj.ocp
import jaxtraj.planning
import jaxtraj.uav
import jaxtraj.worlds
from jaxtraj.uav import Config, run_config

#: entry point -> how many leading parameters may be positional
POSITIONAL = {
    jt.plan_trajectory: 1,
    jt.refine: 3,
    jt.solve: 3,
    jt.uav_problem: 1,
    jt.path_guess: 3,
    jt.make_guess: 4,
    run_config: 1,
    jt.run_study: 2,
    jt.generate_world: 1,
    Config: 0,
}


NAMESPACES = [jt, jt.ocp, jt.uav, jt.planning, jt.worlds]


@pytest.mark.parametrize("namespace", NAMESPACES, ids=lambda m: m.__name__)
def test_every_exported_name_resolves(namespace):
    assert namespace.__all__ == sorted(namespace._EXPORTS)  # the literal list (for static analysis) is the lazy table
    for name in namespace.__all__:
        assert getattr(namespace, name) is not None, name
    assert set(namespace.__all__) <= set(dir(namespace))
    with pytest.raises(AttributeError, match="has no attribute 'nonexistent'"):
        _ = namespace.nonexistent


def test_the_top_level_names_are_the_namespaces_objects():
    """``jaxtraj`` only gathers: each of its names is the very object its namespace exports."""
    for name in jt.__all__:
        homes = [m for m in NAMESPACES[1:] if name in m.__all__]
        assert homes or name in {"CRAZYFLIE", "Crazyflie"}, name
        assert all(getattr(m, name) is getattr(jt, name) for m in homes), name
    assert jt.CRAZYFLIE is jt.uav.quadrotor.CRAZYFLIE


@pytest.mark.parametrize("function", list(POSITIONAL), ids=lambda f: f.__name__)
def test_options_are_keyword_only(function):
    params = list(inspect.signature(function).parameters.values())
    n = POSITIONAL[function]
    assert all(p.kind is p.POSITIONAL_OR_KEYWORD for p in params[:n])
    assert all(p.kind is p.KEYWORD_ONLY for p in params[n:]), [
        p.name for p in params[n:] if p.kind is not p.KEYWORD_ONLY
    ]


def test_a_positional_option_is_refused():
    with pytest.raises(TypeError):
        Config("random_columns", "single", "simple", False, "psm")  # type: ignore[misc]
    with pytest.raises(TypeError):
        jt.plan_trajectory(jt.load_world("simple2"), "psm")  # type: ignore[misc]


def test_stop_reasons_are_plain_strings_in_json_with_messages():
    import json

    from jaxtraj._output import to_json

    assert json.loads(to_json({"stop_reason": jt.StopReason.TOLERANCE})) == {"stop_reason": "tolerance"}
    assert jt.StopReason("max_points") is jt.StopReason.MAX_POINTS and f"{jt.StopReason.COLLISION}" == "collision"
    assert {r for r in jt.StopReason if r.success} == {jt.StopReason.TOLERANCE, jt.StopReason.CONVERGED}
    assert all(r.message for r in jt.StopReason)


def test_importing_the_namespaces_and_the_cli_does_not_load_jax():
    """The lazy namespaces keep ``import jaxtraj`` light: the CLI answers bad input before JAX
    (about 2 s) loads, and the guess-level specs it checks come through ``jaxtraj.uav``."""
    import subprocess
    import sys

    code = (
        "import sys, jaxtraj, jaxtraj.cli, jaxtraj.ocp, jaxtraj.uav, jaxtraj.worlds\n"
        "jaxtraj.uav.GuessSpec.parse('orientation+control')\n"
        "assert 'jax' not in sys.modules\n"
        "jaxtraj.ocp.solve\n"
        "assert 'jax' in sys.modules  # the check above can fail\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
