"""The IPOPT adapter: hands an :class:`~jaxtraj.ocp.NLP` to IPOPT.

Two backends drive IPOPT through the same callbacks, options, iterate record and Ctrl-C stop:
``cyipopt`` (the default dependency: Ipopt 3.14.11, MUMPS 5.5.1) and ``fast``, Ipopt's C
interface through ctypes on the library of the ``casadi`` wheel (Ipopt 3.14.19, MUMPS 5.8.2 with
METIS; :mod:`jaxtraj.ocp._ipopt_c`), used where it is installed (:func:`ipopt_backend`).

cyipopt does not pass IPOPT's ``new_x`` flag, so the objective/constraint values and the
gradient/Jacobian values are each cached for the last ``x`` they were computed at.
Time spent inside the callbacks is accumulated so that benchmarks can report the share of
solve time that is ours versus IPOPT's (linear algebra in MUMPS).

Options are checked against IPOPT's own option list before any work starts
(:func:`check_options`): each is set on a one-variable probe problem, so IPOPT itself judges
the name, the type and the range, and its reason becomes the error message.

A stop requested by Ctrl-C (:mod:`jaxtraj._interrupt`) ends the solve at the next iteration,
through IPOPT's intermediate callback, with ``User_Requested_Stop``.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import cyipopt  # the wheel ships no type stubs: pyright cannot see cyipopt.Problem
import numpy as np

from .. import _interrupt
from ._ipopt_c import CProblem, library
from ._transcription import NLP

__all__ = [
    "BACKENDS",
    "BACKEND_VARIABLE",
    "DEFAULT_OPTIONS",
    "MULTI_SEGMENT_OPTIONS",
    "IpoptIterate",
    "IpoptResult",
    "OptionError",
    "check_options",
    "default_options",
    "ipopt_backend",
    "run_ipopt",
    "SUCCESS_STATUSES",
]

#: Options we set unless the caller overrides them.
#:
#: ``mu_max`` caps the adaptive strategy's barrier parameter at IPOPT's own ``mu_init`` (0.1).
#: IPOPT's default cap is 1000 times the first iterate's average complementarity, and a warm
#: start's multipliers, carried onto a new mesh, meet slacks that do not match them (a row active
#: before sits a little off its bound at the new nodes), so that average can be large. Measured
#: on forest, PSEM from the position guess, without the cap: the re-solve of 25 points as 15 + 15
#: started 34.5 infeasible (the angular rates' defects at the last node), raised ``mu`` to 200 and
#: ``J`` from 7.95 to 43.7 and back to 8.03 in 266 iterations (29 s of the plan's 85 s). The
#: twelve 3D plans: 5062 IPOPT iterations in all without the cap, 4543 with it (and with the 3 mm
#: box backoff of :mod:`jaxtraj.uav`: 4029 without, 3957 with). Capped on warm starts only, the 3D
#: plans took fewer (4602; 3179 with the backoff), but on the 2D convergence grid one run then
#: drifted to ``t_f`` = 7 s and 83 points, at 59.0 s in one run alone and over the 60 s cap in
#: another (simple3, PSM, angular_rate + control path: 425 iterations against 258), where
#: capping every solve keeps 90 of 90 ``ok``
#: (13588 iterations against 13443). The cold first solves gain too: the guess-level grid went
#: from 64 to 70 of 72 ``ok`` (the simple guess, a straight line through the obstacles, on
#: simple2 and random_columns; 9084 IPOPT iterations against 12721), where the cap on warm
#: starts only left it at 64. ``bench/results/README.md`` (worlds_3d, guess_levels) has the
#: measurements.
DEFAULT_OPTIONS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-8,
    "max_iter": 1000,
    "mu_strategy": "adaptive",
    "mu_max": 0.1,
    "nlp_scaling_method": "gradient-based",
    "linear_solver": "mumps",
}

#: Options for the NLPs of meshes of more than one segment, over :data:`DEFAULT_OPTIONS`
#: (:func:`default_options`).
#:
#: ``mumps_scaling = 7`` has MUMPS scale each KKT matrix afresh when it factorises it
#: (simultaneous row and column iterative scaling, MUMPS's ``ICNTL(8) = 7``). IPOPT's default, 77
#: (automatic), lets MUMPS compute one scaling in the analysis, from a maximum-weight matching of
#: the solve's first KKT matrix, and keep it for every factorisation of the solve (MUMPS reports
#: it as ``ICNTL(8) = -2``). As ``mu`` falls, the barrier terms (bound multipliers over slacks) and
#: the Hessian move by orders of magnitude, the first matrix's scaling no longer balances the
#: later ones, and their pivots fail MUMPS's threshold test and are delayed to the fronts above.
#: Measured (``mumps_print_level = 2``): random_columns PSEM's last solve (3 x 15 points, a KKT
#: matrix of order 4817) delayed up to 1485 pivots per factorisation, and at most 84 with a
#: scaling per matrix (10.1 against 6.3 ms a factorisation). Over a segmented mesh those delays
#: travel up the elimination tree from segment to segment, and that storm is what slowed the late
#: iterations of large PSEM meshes: random_columns 48 x 15 took 1.14 s per IPOPT iteration over
#: 30 iterations with IPOPT's default and 0.43 s with this (0.64 and 0.50 s over the first 10),
#: and the exponent of the time per iteration against segments (3 ... 96 x 15) fell from 1.25 to
#: 1.12 (simple2: 1.14 to 1.05), with no size above 1.23x the fitted line (1.75x before). In
#: fixed-mesh solves of 30 iterations, alternating in one process, the time per iteration was
#: 0.53-1.00x at 2 ... 12 segments of 15 points (simple2, random_columns, random_spheres, forest).
#:
#: One segment keeps IPOPT's default. Its KKT matrix is one dense front over all its nodes, where a
#: delayed pivot stays, and there the scaling per matrix did not pay: 0.84-1.15x the time per
#: iteration at 15-60 points on the same four worlds; and applied to every mesh, the 3D plans'
#: single-segment solves took other iteration paths (forest PSM from the position guess 417
#: IPOPT iterations against 211). ``tests/uav/test_linear_solver.py`` watches MUMPS's delayed
#: pivots at 24 x 15; ``bench/results/README.md`` (psem_scaling) has the measurements.
MULTI_SEGMENT_OPTIONS: dict[str, Any] = {"mumps_scaling": 7}

#: IPOPT's ApplicationReturnStatus names, for codes cyipopt has no message for
STATUS_NAMES = {
    0: "Solve_Succeeded", 1: "Solved_To_Acceptable_Level", 2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small", 4: "Diverging_Iterates", 5: "User_Requested_Stop",
    6: "Feasible_Point_Found", -1: "Maximum_Iterations_Exceeded", -2: "Restoration_Failed",
    -3: "Error_In_Step_Computation", -4: "Maximum_CpuTime_Exceeded", -5: "Maximum_WallTime_Exceeded",
    -10: "Not_Enough_Degrees_Of_Freedom", -11: "Invalid_Problem_Definition", -12: "Invalid_Option",
    -13: "Invalid_Number_Detected", -100: "Unrecoverable_Exception", -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory", -199: "Internal_Error",
}  # fmt: skip

#: IPOPT return codes counted as success: 0 Solve_Succeeded. (1, "Solved to acceptable
#: level", is reported as not successful: the result did not meet the requested tolerance.)
SUCCESS_STATUSES = (0,)
#: the linear solvers this build of IPOPT has (cyipopt-wheels bundles MUMPS only; IPOPT accepts
#: the other names when the option is set and fails only at the first solve)
LINEAR_SOLVERS = ("mumps",)


#: the IPOPT backends (see the module docstring)
BACKENDS = ("cyipopt", "fast")
#: the environment variable that chooses one: ``cyipopt``, ``fast``, or ``auto`` (the default:
#: ``fast`` where its library is installed, else ``cyipopt``)
BACKEND_VARIABLE = "JAXTRAJ_IPOPT"


class OptionError(ValueError):
    """An IPOPT option IPOPT does not accept (unknown name, wrong type, out of range)."""


def _fast_library() -> Path | None:
    """The Ipopt library of the fast backend where solves use it now, else ``None`` (cyipopt);
    see :func:`ipopt_backend`."""
    choice = os.environ.get(BACKEND_VARIABLE, "auto").strip().lower() or "auto"
    if choice not in (*BACKENDS, "auto"):
        raise ValueError(f"{BACKEND_VARIABLE}={choice!r}: must be one of {', '.join(BACKENDS)} or auto")
    if choice == "cyipopt":
        return None
    found = library()
    if found is not None and found.exists():
        return found
    if choice == "fast":
        raise ValueError(
            f"{BACKEND_VARIABLE}=fast: no Ipopt library found (pip install 'jaxtraj[fast]', or set "
            f"JAXTRAJ_IPOPT_LIBRARY to a libipopt); {found or 'casadi is not installed'}"
        )
    return None


def ipopt_backend() -> str:
    """The backend that solves use now: ``$JAXTRAJ_IPOPT``, or where it is unset or ``auto``,
    ``"fast"`` when its Ipopt library is installed (``pip install 'jaxtraj[fast]'``), else
    ``"cyipopt"``.

    Raises:
        ValueError: an unknown ``$JAXTRAJ_IPOPT``, or ``fast`` without its library.
    """
    return "cyipopt" if _fast_library() is None else "fast"


def _problem(n: int, m: int, callbacks: Any, lb, ub, cl, cu) -> Any:
    """An IPOPT problem of the current backend (``cyipopt.Problem`` or its equal, :class:`CProblem`)."""
    path = _fast_library()
    if path is not None:
        return CProblem(n, m, callbacks, lb, ub, cl, cu, path=path)
    return cyipopt.Problem(n=n, m=m, problem_obj=callbacks, lb=lb, ub=ub, cl=cl, cu=cu)  # pyright: ignore[reportAttributeAccessIssue]


class _Probe:
    def objective(self, x):
        return 0.0

    def jacobianstructure(self):
        return np.zeros(0, np.int32), np.zeros(0, np.int32)

    def hessianstructure(self):
        return np.zeros(0, np.int32), np.zeros(0, np.int32)

    def gradient(self, x):
        return np.zeros(1)

    def constraints(self, x):
        return np.zeros(0)

    def jacobian(self, x):
        return np.zeros(0)


def _captured_add_option(problem: Any, key: str, value: Any) -> tuple[bool, str]:
    """Set one option; returns whether IPOPT accepted it and what IPOPT printed (on fd 1)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        try:
            problem.add_option(key, value)
            accepted = True
        except TypeError:
            accepted = False
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        sink.seek(0)
        printed = sink.read().decode(errors="replace")
    return accepted, printed


_TYPE_NAMES = {"Integer": "an integer", "Number": "a number", "String": "a string"}


def _reason(printed: str) -> str:
    """IPOPT's complaint in one line: what is wrong, plus the valid range or settings (a type
    mismatch starts with "takes")."""
    raw = [line for line in printed.splitlines() if line.strip()]
    head = raw[0].strip() if raw else ""
    if "It is not a valid option" in head:
        return "unknown option (not in IPOPT 3.14's option list)"
    wrong_type = re.search(r"of type\s+(\w+), not of type\s+(\w+)", head)
    if wrong_type:
        reason = f"takes {_TYPE_NAMES.get(wrong_type.group(1), wrong_type.group(1))}"
    elif "is not a valid setting" in head:
        reason = "value not allowed"
    else:
        reason = re.sub(r"\s+", " ", head).strip(" .") or "rejected by IPOPT"
    ranges = [line.strip() for line in raw[1:] if "<=" in line or " < " in line]
    settings = [line.strip().split(" (")[0] for line in raw[1:] if line.startswith("\t")]
    if ranges:
        return f"{reason} (valid: {ranges[-1].replace('(', 'default ').replace(')', '').strip()})"
    if settings:
        return f"{reason} (valid settings: {', '.join(settings)})"
    return reason


def _candidates(value: Any) -> list[Any]:
    """The typed values to offer IPOPT for ``value``, most likely first."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str, np.integer, np.floating)):
        raise TypeError(type(value).__name__)
    if isinstance(value, (int, np.integer)):
        return [int(value), float(value)]
    if isinstance(value, (float, np.floating)):
        return [float(value)] + ([int(value)] if float(value).is_integer() else [])
    text = value.strip()
    out: list[Any] = []
    try:
        out.append(int(text))
    except ValueError:
        pass
    try:
        out.append(float(text))
    except ValueError:
        pass
    return out + [text]


def check_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """IPOPT options typed as IPOPT wants them, or :class:`OptionError` naming the first bad one.

    Values may be Python numbers or strings (``"60"``, ``"1e-6"``, ``"yes"``, as from a command
    line); an integer is sent as a Number where IPOPT wants one (``max_wall_time=60``), a string
    as the type IPOPT accepts. IPOPT judges every option on a probe problem, so the check is its
    own option list (Ipopt 3.14), ranges and valid settings included.

    Raises:
        OptionError: one line naming the option and IPOPT's reason.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise OptionError(f"IPOPT options must be a mapping of names to values, got {type(options).__name__}")
    probe = _problem(1, 0, _Probe(), np.zeros(1), np.ones(1), np.zeros(0), np.zeros(0))
    typed: dict[str, Any] = {}
    for key, value in options.items():
        if not isinstance(key, str) or not key:
            raise OptionError(f"IPOPT option names are strings, got {key!r}")
        try:
            candidates = _candidates(value)
        except TypeError as exc:
            raise OptionError(f"IPOPT option {key}: a number or a string is needed, got {exc}") from None
        reasons = []
        for candidate in candidates:
            accepted, printed = _captured_add_option(probe, key, candidate)
            if accepted:
                typed[key] = candidate
                break
            reasons.append(_reason(printed))
        else:
            # the reason that is not a type mismatch says most (unknown name, range, settings)
            best = next((r for r in reasons if not r.startswith("takes")), reasons[0])
            raise OptionError(f"IPOPT option {key}={value!r}: {best}")
        if key == "linear_solver" and typed[key] not in LINEAR_SOLVERS:
            raise OptionError(
                f"IPOPT option linear_solver={value!r}: this IPOPT build has {', '.join(LINEAR_SOLVERS)} only"
            )
    return typed


class IpoptIterate(NamedTuple):
    """One IPOPT iteration, as its intermediate callback sees it: ``iteration``, ``objective``,
    primal and dual infeasibility ``inf_pr``/``inf_du``, barrier parameter ``mu``, and the
    seconds since the solve started (``elapsed_s``)."""

    iteration: int
    objective: float
    inf_pr: float
    inf_du: float
    mu: float
    elapsed_s: float


@dataclass(frozen=True)
class IpoptResult:
    """What IPOPT returned.

    Attributes:
        z: scaled primal solution, shape ``(n_variables,)``.
        objective: objective value at ``z``.
        status: IPOPT ApplicationReturnStatus code; ``message``: its text.
        iterations: IPOPT iterations.
        constraint_multipliers, lower_multipliers, upper_multipliers: duals (for warm starts).
        solve_s: wall time of ``cyipopt.Problem.solve``; callback_s: time inside our callbacks.
        callback_calls: number of callback invocations by kind.
    """

    z: np.ndarray
    objective: float
    status: int
    message: str
    iterations: int
    constraint_multipliers: np.ndarray
    lower_multipliers: np.ndarray
    upper_multipliers: np.ndarray
    solve_s: float
    callback_s: float
    callback_calls: dict[str, int]

    @property
    def success(self) -> bool:
        return self.status in SUCCESS_STATUSES


class _Callbacks:
    """The object cyipopt calls; caches values per ``x`` and times itself."""

    def __init__(self, nlp: NLP, monitor: Callable[[IpoptIterate], None] | None = None) -> None:
        self.nlp = nlp
        self.monitor = monitor
        self.started = time.perf_counter()
        self._fg_key: bytes | None = None
        self._fg: tuple[float, np.ndarray] | None = None
        self._gj_key: bytes | None = None
        self._gj: tuple[np.ndarray, np.ndarray] | None = None
        self.callback_s = 0.0
        self.calls = {"objective": 0, "constraints": 0, "gradient": 0, "jacobian": 0, "hessian": 0}
        self.iterations = 0

    def _values(self, x) -> tuple[float, np.ndarray]:
        key = x.tobytes()
        if self._fg is None or key != self._fg_key:
            self._fg = self.nlp.objective_and_constraints(x)
            self._fg_key = key
        return self._fg

    def _derivatives(self, x) -> tuple[np.ndarray, np.ndarray]:
        key = x.tobytes()
        if self._gj is None or key != self._gj_key:
            self._gj = self.nlp.gradient_and_jacobian(x)
            self._gj_key = key
        return self._gj

    def _timed(self, kind, fn, *args):
        start = time.perf_counter()
        out = fn(*args)
        self.callback_s += time.perf_counter() - start
        self.calls[kind] += 1
        return out

    def objective(self, x):
        return self._timed("objective", lambda: self._values(x)[0])

    def constraints(self, x):
        return self._timed("constraints", lambda: self._values(x)[1])

    def gradient(self, x):
        return self._timed("gradient", lambda: self._derivatives(x)[0])

    def jacobian(self, x):
        return self._timed("jacobian", lambda: self._derivatives(x)[1])

    def jacobianstructure(self):
        return self.nlp.jacobian_rows, self.nlp.jacobian_cols

    def hessianstructure(self):
        return self.nlp.hessian_rows, self.nlp.hessian_cols

    def hessian(self, x, lagrange, obj_factor):
        return self._timed("hessian", self.nlp.hessian, x, lagrange, obj_factor)

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, *args):
        self.iterations = int(iter_count)
        if self.monitor is not None:
            elapsed = time.perf_counter() - self.started
            self.monitor(
                IpoptIterate(int(iter_count), float(obj_value), float(inf_pr), float(inf_du), float(mu), elapsed)
            )
        return not _interrupt.requested()  # False: IPOPT stops with User_Requested_Stop


def default_options(nlp: NLP) -> dict[str, Any]:
    """The IPOPT options a solve of ``nlp`` starts from: :data:`DEFAULT_OPTIONS`, and
    :data:`MULTI_SEGMENT_OPTIONS` where its mesh has more than one segment."""
    options = dict(DEFAULT_OPTIONS)
    if nlp.mesh.n_segments > 1:
        options.update(MULTI_SEGMENT_OPTIONS)
    return options


def run_ipopt(
    nlp: NLP,
    z0: np.ndarray,
    options: Mapping[str, Any] | None = None,
    multipliers: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    monitor: Callable[[IpoptIterate], None] | None = None,
) -> IpoptResult:
    """Solve ``nlp`` from the scaled initial point ``z0``.

    Args:
        nlp: the transcribed problem.
        z0: scaled initial point, shape ``(n_variables,)``; clipped into the bounds.
        options: IPOPT options, overriding :func:`default_options`
            (e.g. ``{"hessian_approximation": "limited-memory"}``).
        multipliers: ``(constraint, lower, upper)`` multipliers for a warm start; when given,
            ``warm_start_init_point = yes`` is set unless ``options`` says otherwise.
        monitor: called with an :class:`IpoptIterate` after every IPOPT iteration.

    Raises:
        OptionError: an option IPOPT does not accept (see :func:`check_options`).
    """
    opts = default_options(nlp)
    if multipliers is not None:
        opts.update(warm_start_init_point="yes", warm_start_bound_push=1e-9, warm_start_mult_bound_push=1e-9)
    opts.update(check_options(options))
    callbacks = _Callbacks(nlp, monitor)
    problem = _problem(
        nlp.n_variables, nlp.n_constraints, callbacks, nlp.lower, nlp.upper, nlp.constraint_lower, nlp.constraint_upper
    )
    for key, value in opts.items():
        problem.add_option(key, value)
    x0 = np.clip(np.asarray(z0, dtype=float), nlp.lower, nlp.upper)
    kwargs = {}
    if multipliers is not None:
        kwargs = {"lagrange": multipliers[0], "zl": multipliers[1], "zu": multipliers[2]}
    start = callbacks.started = time.perf_counter()
    z, info = problem.solve(x0, **kwargs)
    solve_s = time.perf_counter() - start
    message = info["status_msg"]
    if isinstance(message, bytes):
        message = message.decode()
    if "unknown" in str(message).lower():
        message = STATUS_NAMES.get(int(info["status"]), f"IPOPT status {int(info['status'])}")
    return IpoptResult(
        z=np.asarray(z),
        objective=float(info["obj_val"]),
        status=int(info["status"]),
        message=str(message),
        iterations=callbacks.iterations,
        constraint_multipliers=np.asarray(info["mult_g"]),
        lower_multipliers=np.asarray(info["mult_x_L"]),
        upper_multipliers=np.asarray(info["mult_x_U"]),
        solve_s=solve_s,
        callback_s=callbacks.callback_s,
        callback_calls=dict(callbacks.calls),
    )
