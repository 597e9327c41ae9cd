"""jaxtraj: UAV trajectory planning by Chebyshev pseudospectral optimal control (JAX + IPOPT).

Importing jaxtraj enables float64 in JAX (the NLP needs it) and, first of all, pins the
CPU kernels of OpenBLAS and XLA to AVX2, so that other x86-64 CPUs follow the same floating-point path
(:mod:`jaxtraj._floating_point`; ``JAXTRAJ_NATIVE_FP=1`` opts out).
"""

from ._floating_point import pin_floating_point

pin_floating_point()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from .checks import CheckPoints, dense_check  # noqa: E402
from .guess import Guess, constrain, simple_guess  # noqa: E402
from .levels import path_guess  # noqa: E402
from .mesh import Mesh  # noqa: E402
from .ocp import OCP  # noqa: E402
from .quadrotor import CRAZYFLIE, Crazyflie  # noqa: E402
from .refine import RefinementSettings, refine  # noqa: E402
from .solution import Solution, dense_times  # noqa: E402
from .solver import solve  # noqa: E402
from .uav import uav_problem  # noqa: E402
from .worlds import World, available_worlds, load_world  # noqa: E402

__all__ = [
    "CRAZYFLIE",
    "CheckPoints",
    "Crazyflie",
    "Guess",
    "Mesh",
    "OCP",
    "RefinementSettings",
    "Solution",
    "World",
    "available_worlds",
    "constrain",
    "dense_check",
    "dense_times",
    "load_world",
    "path_guess",
    "refine",
    "simple_guess",
    "solve",
    "uav_problem",
]
__version__ = "0.1.0"
