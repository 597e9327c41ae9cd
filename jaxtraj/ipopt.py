"""cyipopt adapter: hands an :class:`~jaxtraj.transcription.NLP` to IPOPT.

cyipopt does not pass IPOPT's ``new_x`` flag, so the objective/constraint values and the
gradient/Jacobian values are each cached for the last ``x`` they were computed at.
Time spent inside the callbacks is accumulated so that benchmarks can report the share of
solve time that is ours versus IPOPT's (linear algebra in MUMPS).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import cyipopt
import numpy as np

from .transcription import NLP

__all__ = ["DEFAULT_OPTIONS", "IpoptResult", "run_ipopt", "SUCCESS_STATUSES"]

#: Options we set unless the caller overrides them.
DEFAULT_OPTIONS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-8,
    "max_iter": 1000,
    "mu_strategy": "adaptive",
    "nlp_scaling_method": "gradient-based",
    "linear_solver": "mumps",
}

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

    def __init__(self, nlp: NLP) -> None:
        self.nlp = nlp
        self._fg_key: bytes | None = None
        self._fg: tuple[float, np.ndarray] | None = None
        self._gj_key: bytes | None = None
        self._gj: tuple[np.ndarray, np.ndarray] | None = None
        self.callback_s = 0.0
        self.calls = {"objective": 0, "constraints": 0, "gradient": 0, "jacobian": 0, "hessian": 0}
        self.iterations = 0

    def _values(self, x):
        key = x.tobytes()
        if key != self._fg_key:
            self._fg = self.nlp.objective_and_constraints(x)
            self._fg_key = key
        return self._fg

    def _derivatives(self, x):
        key = x.tobytes()
        if key != self._gj_key:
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

    def intermediate(self, alg_mod, iter_count, *args):
        self.iterations = int(iter_count)
        return True


def run_ipopt(
    nlp: NLP,
    z0: np.ndarray,
    options: Mapping[str, Any] | None = None,
    multipliers: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> IpoptResult:
    """Solve ``nlp`` from the scaled initial point ``z0``.

    Args:
        nlp: the transcribed problem.
        z0: scaled initial point, shape ``(n_variables,)``; clipped into the bounds.
        options: IPOPT options, overriding :data:`DEFAULT_OPTIONS`
            (e.g. ``{"hessian_approximation": "limited-memory"}``).
        multipliers: ``(constraint, lower, upper)`` multipliers for a warm start; when given,
            ``warm_start_init_point = yes`` is set unless ``options`` says otherwise.
    """
    opts = dict(DEFAULT_OPTIONS)
    if multipliers is not None:
        opts.update(warm_start_init_point="yes", warm_start_bound_push=1e-9, warm_start_mult_bound_push=1e-9)
    opts.update(options or {})
    callbacks = _Callbacks(nlp)
    problem = cyipopt.Problem(
        n=nlp.n_variables,
        m=nlp.n_constraints,
        problem_obj=callbacks,
        lb=nlp.lower,
        ub=nlp.upper,
        cl=nlp.constraint_lower,
        cu=nlp.constraint_upper,
    )
    for key, value in opts.items():
        problem.add_option(key, value)
    x0 = np.clip(np.asarray(z0, dtype=float), nlp.lower, nlp.upper)
    kwargs = {}
    if multipliers is not None:
        kwargs = {"lagrange": multipliers[0], "zl": multipliers[1], "zu": multipliers[2]}
    start = time.perf_counter()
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
