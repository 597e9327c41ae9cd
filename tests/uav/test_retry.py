"""Retrying a failed plan from another guess: only when asked, and always reported."""

from dataclasses import replace

import pytest

from jaxtraj import PSM, load_world
from jaxtraj.cli import EXIT_USAGE, main
from jaxtraj.uav import _pipeline as pipeline
from jaxtraj.uav import plan_trajectory


@pytest.fixture
def first_attempt_fails(monkeypatch):
    """The first refinement gets one iteration (so it stops at max_iterations); later ones run as asked."""
    real, calls = pipeline.refine, []

    def refine(problem, mesh, guess, *, settings, **kwargs):
        calls.append(guess.label)
        if len(calls) == 1:
            settings = replace(settings, max_iterations=1)
        return real(problem, mesh, guess, settings=settings, **kwargs)

    monkeypatch.setattr(pipeline, "refine", refine)
    return calls


@pytest.mark.slow
def test_a_failed_plan_is_retried_from_the_next_guess_and_reported(first_attempt_fails):
    result = plan_trajectory(load_world("simple2"), method=PSM(), guess="velocity", retry=("orientation", "position"))
    assert first_attempt_fails == ["velocity+constr", "orientation+constr"]  # stops at the first success
    assert result.success and result.guess == "orientation+constr"
    (attempt,) = result.retries
    assert attempt["guess"] == "velocity+constr" and attempt["stop_reason"] == "max_iterations"
    assert attempt["refinement_iterations"] == 1 and attempt["nlp_iterations"] > 0
    assert result.time["total_s"] >= attempt["total_s"]


def test_nothing_is_retried_unless_asked(first_attempt_fails):
    result = plan_trajectory(load_world("simple2"), method=PSM(), guess="velocity")
    assert first_attempt_fails == ["velocity+constr"]
    assert not result.success and result.refinement.stop_reason == "max_iterations" and result.retries == ()


def test_a_bad_retry_guess_is_refused_before_any_work(capsys):
    with pytest.raises(ValueError, match="unknown guess level 'warp'"):
        plan_trajectory(load_world("simple2"), method=PSM(), retry=("warp",))
    assert main(["plan", "--world", "simple2", "--retry-guess", "position+control", "--no-cache"]) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert err.startswith("jaxtraj: error:") and "a control guess needs the attitude" in err and "\n" not in err
