"""jaxtraj: UAV trajectory planning by Chebyshev pseudospectral optimal control (JAX + IPOPT).

Importing jaxtraj pins the CPU kernels of OpenBLAS and XLA to AVX2, so that other x86-64 CPUs
follow the same floating-point path (:mod:`jaxtraj._floating_point`; ``JAXTRAJ_NATIVE_FP=1``
opts out), and enables float64 in JAX (the NLP needs it): through ``JAX_ENABLE_X64`` before JAX
loads, or JAX's config where JAX is loaded already.

The names below load their modules on first use, so that ``import jaxtraj`` and the command
line's answers to bad input do not wait for JAX (about 2 s).
"""

import importlib as _importlib
import os as _os
import sys as _sys
from typing import TYPE_CHECKING

from ._floating_point import pin_floating_point

pin_floating_point()
_os.environ["JAX_ENABLE_X64"] = "1"
if "jax" in _sys.modules:
    _sys.modules["jax"].config.update("jax_enable_x64", True)

#: public name -> the module that defines it
_EXPORTS = {
    "enable_compilation_cache": "cache",
    "CheckPoints": "checks",
    "dense_check": "checks",
    "Guess": "guess",
    "GuessSpec": "guess_spec",
    "constrain": "guess",
    "simple_guess": "guess",
    "path_guess": "levels",
    "ErrorReport": "error",
    "discretisation_error": "error",
    "IpoptIterate": "ipopt",
    "OptionError": "ipopt",
    "Mesh": "mesh",
    "OCP": "ocp",
    "StopReason": "results",
    "PlanResult": "pipeline",
    "make_guess": "levels",
    "plan_trajectory": "pipeline",
    "CRAZYFLIE": "quadrotor",
    "Crazyflie": "quadrotor",
    "IterationRecord": "refinement",
    "Refinement": "refinement",
    "RefinementSettings": "refinement",
    "refine": "refinement",
    "PSM": "rules",
    "PSEM": "rules",
    "AlgebraicPoints": "rules",
    "PaperPoints": "rules",
    "Solution": "solution",
    "dense_times": "solution",
    "solve": "solver",
    "uav_problem": "uav",
    "World": "worlds",
    "available_worlds": "worlds",
    "load_world": "worlds",
    "generate_world": "worlds.generate",
    "run_study": "execution",
    "summarise": "summary",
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
if TYPE_CHECKING:  # the names for static analysis; at run time __getattr__ loads them on first use
    from .cache import enable_compilation_cache
    from .checks import CheckPoints, dense_check
    from .error import ErrorReport, discretisation_error
    from .execution import run_study
    from .guess import Guess, constrain, simple_guess
    from .guess_spec import GuessSpec
    from .ipopt import IpoptIterate, OptionError
    from .levels import make_guess, path_guess
    from .mesh import Mesh
    from .ocp import OCP
    from .pipeline import PlanResult, plan_trajectory
    from .quadrotor import CRAZYFLIE, Crazyflie
    from .refinement import IterationRecord, Refinement, RefinementSettings, refine
    from .results import StopReason
    from .rules import PSEM, PSM, AlgebraicPoints, PaperPoints
    from .solution import Solution, dense_times
    from .solver import solve
    from .summary import summarise
    from .uav import uav_problem
    from .worlds import World, available_worlds, load_world
    from .worlds.generate import generate_world

__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(_importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
