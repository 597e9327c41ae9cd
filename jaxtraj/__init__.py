"""jaxtraj: UAV trajectory planning by Chebyshev pseudospectral optimal control (JAX + IPOPT).

Importing jaxtraj pins the CPU kernels of OpenBLAS and XLA to AVX2, so that other x86-64 CPUs
follow the same floating-point path (:mod:`jaxtraj._floating_point`; ``JAXTRAJ_NATIVE_FP=1``
opts out), and enables float64 in JAX (the NLP needs it): through ``JAX_ENABLE_X64`` before JAX
loads, or JAX's config where JAX is loaded already.

The layout: :mod:`jaxtraj.ocp` (the generic CGL solver), :mod:`jaxtraj.uav` (the quadrotor
problem, guess levels, pipeline and studies), :mod:`jaxtraj.planning` (grid paths) and
:mod:`jaxtraj.worlds` (scenarios), each a namespace over private modules; the command line is
:mod:`jaxtraj.cli`. The names below are what a user calls; they load their modules on first use
(:mod:`jaxtraj._lazy`), so that ``import jaxtraj`` and the command line's answers to bad input do
not wait for JAX (about 2 s).
"""

import os as _os
import sys as _sys
import warnings as _warnings
from typing import TYPE_CHECKING

from ._floating_point import FloatingPointWarning as _FloatingPointWarning
from ._floating_point import loaded_too_early as _loaded_too_early
from ._floating_point import pin_floating_point as _pin_floating_point
from ._lazy import lazy_exports

_late = _loaded_too_early(_pin_floating_point())
if _late:
    _warnings.warn(
        f"jaxtraj was imported after {', '.join(_late)}: their OpenBLAS keeps this CPU's own kernels and threads, so "
        "iteration paths can differ from `jaxtraj plan`'s; import jaxtraj first (JAXTRAJ_NATIVE_FP=1: keep them)",
        _FloatingPointWarning,
        stacklevel=2,
    )
_os.environ["JAX_ENABLE_X64"] = "1"
if "jax" in _sys.modules:
    _sys.modules["jax"].config.update("jax_enable_x64", True)

#: public name -> the namespace that defines it (the subpackages: :mod:`jaxtraj.ocp`, the generic
#: solver; :mod:`jaxtraj.uav`, the UAV application; :mod:`jaxtraj.worlds`, the scenarios)
_EXPORTS = {
    "AlgebraicPoints": "ocp",
    "CheckPoints": "ocp",
    "constrain": "ocp",
    "dense_check": "ocp",
    "dense_times": "ocp",
    "discretisation_error": "ocp",
    "enable_compilation_cache": "ocp",
    "ErrorReport": "ocp",
    "Guess": "ocp",
    "IpoptIterate": "ocp",
    "IterationRecord": "ocp",
    "Mesh": "ocp",
    "OCP": "ocp",
    "OptionError": "ocp",
    "PaperPoints": "ocp",
    "PSEM": "ocp",
    "PSM": "ocp",
    "refine": "ocp",
    "Refinement": "ocp",
    "RefinementSettings": "ocp",
    "simple_guess": "ocp",
    "Solution": "ocp",
    "solve": "ocp",
    "StopReason": "ocp",
    "GuessSpec": "uav",
    "make_guess": "uav",
    "path_guess": "uav",
    "plan_trajectory": "uav",
    "PlanResult": "uav",
    "run_study": "uav",
    "summarise": "uav",
    "uav_problem": "uav",
    "CRAZYFLIE": "uav.quadrotor",
    "Crazyflie": "uav.quadrotor",
    "available_worlds": "worlds",
    "generate_world": "worlds",
    "load_world": "worlds",
    "World": "worlds",
}

__all__ = [
    "AlgebraicPoints",
    "CRAZYFLIE",
    "CheckPoints",
    "Crazyflie",
    "ErrorReport",
    "Guess",
    "GuessSpec",
    "IpoptIterate",
    "IterationRecord",
    "Mesh",
    "OCP",
    "OptionError",
    "PSEM",
    "PSM",
    "PaperPoints",
    "PlanResult",
    "Refinement",
    "RefinementSettings",
    "Solution",
    "StopReason",
    "World",
    "available_worlds",
    "constrain",
    "dense_check",
    "dense_times",
    "discretisation_error",
    "enable_compilation_cache",
    "generate_world",
    "load_world",
    "make_guess",
    "path_guess",
    "plan_trajectory",
    "refine",
    "run_study",
    "simple_guess",
    "solve",
    "summarise",
    "uav_problem",
]  # == sorted(_EXPORTS); tests/test_api.py checks it
if TYPE_CHECKING:  # the names for static analysis; at run time they load on first use
    from .ocp import (
        OCP,
        PSEM,
        PSM,
        AlgebraicPoints,
        CheckPoints,
        ErrorReport,
        Guess,
        IpoptIterate,
        IterationRecord,
        Mesh,
        OptionError,
        PaperPoints,
        Refinement,
        RefinementSettings,
        Solution,
        StopReason,
        constrain,
        dense_check,
        dense_times,
        discretisation_error,
        enable_compilation_cache,
        refine,
        simple_guess,
        solve,
    )
    from .uav import GuessSpec, PlanResult, make_guess, path_guess, plan_trajectory, run_study, summarise, uav_problem
    from .uav.quadrotor import CRAZYFLIE, Crazyflie
    from .worlds import World, available_worlds, generate_world, load_world

__version__ = "0.1.0"

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
