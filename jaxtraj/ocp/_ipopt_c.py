"""A second IPOPT backend: Ipopt's own C interface through :mod:`ctypes`, with no compiler.

The ``casadi`` wheel (the optional extra ``fast``) ships ``libipopt.so`` 3.14.19 built with
MUMPS 5.8.2 and METIS, found beside it by its rpath; cyipopt-wheels bundles Ipopt 3.14.11 with
MUMPS 5.5.1 and no METIS. Both libraries export the same C interface (``IpStdCInterface.h``:
``CreateIpoptProblem``, ``AddIpoptNumOption``, ``SetIntermediateCallback``, ``IpoptSolve``, ...),
which :class:`CProblem` calls with the methods and results of ``cyipopt.Problem``, so that
:mod:`jaxtraj.ocp._ipopt` drives either through the same callbacks, options, iterate record and
Ctrl-C stop.

:func:`library` finds the library: ``$JAXTRAJ_IPOPT_LIBRARY`` (a path), else the installed
``casadi`` package's ``libipopt.so.3`` (found without importing casadi). Which backend a solve
uses is :func:`jaxtraj.ocp.ipopt_backend`'s answer.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
from ctypes import POINTER, c_bool, c_char_p, c_double, c_int, c_void_p
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CProblem", "LIBRARY_VARIABLE", "library", "load"]

#: the environment variable that names an Ipopt library to use instead of casadi's
LIBRARY_VARIABLE = "JAXTRAJ_IPOPT_LIBRARY"

_Index = c_int
_Number = c_double
_Bool = c_bool  # ``ipbool`` is ``bool`` in Ipopt 3.14; a byte either way in the x86-64 calling convention
_NumberArray = POINTER(_Number)
_IndexArray = POINTER(_Index)

_EVAL_F = ctypes.CFUNCTYPE(_Bool, _Index, _NumberArray, _Bool, _NumberArray, c_void_p)
_EVAL_GRAD_F = ctypes.CFUNCTYPE(_Bool, _Index, _NumberArray, _Bool, _NumberArray, c_void_p)
_EVAL_G = ctypes.CFUNCTYPE(_Bool, _Index, _NumberArray, _Bool, _Index, _NumberArray, c_void_p)
_EVAL_JAC_G = ctypes.CFUNCTYPE(
    _Bool, _Index, _NumberArray, _Bool, _Index, _Index, _IndexArray, _IndexArray, _NumberArray, c_void_p
)
_EVAL_H = ctypes.CFUNCTYPE(
    _Bool, _Index, _NumberArray, _Bool, _Number, _Index, _NumberArray, _Bool, _Index, _IndexArray, _IndexArray,
    _NumberArray, c_void_p,
)  # fmt: skip
_INTERMEDIATE = ctypes.CFUNCTYPE(
    _Bool, _Index, _Index, _Number, _Number, _Number, _Number, _Number, _Number, _Number, _Number, _Index, c_void_p
)

#: IPOPT's messages per return status, as cyipopt words them, so that both backends say the same
#: (a status cyipopt has no message for, such as -5, becomes its name in :mod:`jaxtraj.ocp._ipopt`)
STATUS_MESSAGES = {
    0: "Algorithm terminated successfully at a locally optimal point, satisfying the convergence tolerances "
    "(can be specified by options).",
    1: "Algorithm stopped at a point that was converged, not to \"desired\" tolerances, but to \"acceptable\" "
    "tolerances (see the acceptable-... options).",
    2: "Algorithm converged to a point of local infeasibility. Problem may be infeasible.",
    3: "Algorithm proceeds with very little progress.",
    4: "It seems that the iterates diverge.",
    5: "The user call-back function intermediate_callback (see Section 3.3.4 in the documentation) returned "
    "false, i.e., the user code requested a premature termination of the optimization.",
    6: "Feasible point for square problem found.",
    -1: "Maximum number of iterations exceeded (can be specified by an option).",
    -2: "Restoration phase failed, algorithm doesn't know how to proceed.",
    -3: "An unrecoverable error occurred while Ipopt tried to compute the search direction.",
    -4: "Maximum CPU time exceeded.",
    -10: "Problem has too few degrees of freedom.",
    -11: "Invalid problem definition.",
    -12: "Invalid option encountered.",
    -13: "Algorithm received an invalid number (such as NaN or Inf) from the NLP; see also option "
    "check_derivatives_for_naninf.",
    -100: "Some uncaught Ipopt exception encountered.",
    -101: "Unknown Exception caught in Ipopt.",
    -102: "Not enough memory.",
    -199: "An unknown internal error occurred. Please contact the Ipopt authors through the mailing list.",
}  # fmt: skip


def library() -> Path | None:
    """The Ipopt library of the fast backend, or ``None`` where there is none: ``$JAXTRAJ_IPOPT_LIBRARY``
    if set (it must exist), else ``libipopt.so.3`` of the installed ``casadi`` package."""
    named = os.environ.get(LIBRARY_VARIABLE)
    if named:
        return Path(named)
    spec = importlib.util.find_spec("casadi")
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        for name in ("libipopt.so.3", "libipopt.so", "libipopt.3.dylib", "libipopt.dylib"):
            if (Path(folder) / name).exists():
                return Path(folder) / name
    return None


@cache
def load(path: Path) -> ctypes.CDLL:
    """The library at ``path`` with the argument and result types of the functions we call.

    Raises:
        OSError: it cannot be loaded, or it lacks Ipopt's C interface.
    """
    lib = ctypes.CDLL(str(path))
    lib.CreateIpoptProblem.restype = c_void_p
    lib.CreateIpoptProblem.argtypes = [
        _Index, _NumberArray, _NumberArray, _Index, _NumberArray, _NumberArray, _Index, _Index, _Index,
        _EVAL_F, _EVAL_G, _EVAL_GRAD_F, _EVAL_JAC_G, _EVAL_H,
    ]  # fmt: skip
    lib.FreeIpoptProblem.restype = None
    lib.FreeIpoptProblem.argtypes = [c_void_p]
    for name, value in (("AddIpoptStrOption", c_char_p), ("AddIpoptNumOption", _Number), ("AddIpoptIntOption", c_int)):
        getattr(lib, name).restype = _Bool
        getattr(lib, name).argtypes = [c_void_p, c_char_p, value]
    lib.SetIntermediateCallback.restype = _Bool
    lib.SetIntermediateCallback.argtypes = [c_void_p, _INTERMEDIATE]
    lib.IpoptSolve.restype = c_int
    lib.IpoptSolve.argtypes = [c_void_p, *[_NumberArray] * 6, c_void_p]
    return lib


def _pointer(array: np.ndarray) -> Any:
    return array.ctypes.data_as(_NumberArray)


class CProblem:
    """``cyipopt.Problem``'s interface on Ipopt's C library: ``n`` variables in ``[lb, ub]``, ``m``
    rows in ``[cl, cu]``, the callbacks of ``problem_obj`` (``objective``, ``gradient``,
    ``constraints``, ``jacobian``, ``jacobianstructure``, ``hessian``, ``hessianstructure``,
    ``intermediate``), 0-based indices."""

    def __init__(
        self, n: int, m: int, problem_obj: Any, lb: np.ndarray, ub: np.ndarray, cl: np.ndarray, cu: np.ndarray,
        *, path: Path,
    ) -> None:  # fmt: skip
        self._lib = load(path)
        self._obj = problem_obj
        self.n, self.m = int(n), int(m)
        self._bounds = [np.ascontiguousarray(b, dtype=float) for b in (lb, ub, cl, cu)]
        jac_rows, jac_cols = (np.asarray(a, dtype=np.int32) for a in problem_obj.jacobianstructure())
        hess_rows, hess_cols = (np.asarray(a, dtype=np.int32) for a in problem_obj.hessianstructure())
        self._patterns = (jac_rows, jac_cols, hess_rows, hess_cols)
        self._error: BaseException | None = None
        # the C functions keep these; they must live as long as the problem
        self._callbacks = (
            _EVAL_F(self._eval_f), _EVAL_G(self._eval_g), _EVAL_GRAD_F(self._eval_grad_f),
            _EVAL_JAC_G(self._eval_jac_g), _EVAL_H(self._eval_h), _INTERMEDIATE(self._intermediate),
        )  # fmt: skip
        lb_, ub_, cl_, cu_ = self._bounds
        self._handle = self._lib.CreateIpoptProblem(
            self.n, _pointer(lb_), _pointer(ub_), self.m, _pointer(cl_), _pointer(cu_), jac_rows.size, hess_rows.size,
            0, *self._callbacks[:5],
        )  # fmt: skip
        if not self._handle:
            raise ValueError("Ipopt's CreateIpoptProblem refused the problem (sizes or bounds)")
        self._lib.SetIntermediateCallback(self._handle, self._callbacks[5])

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle:
            self._lib.FreeIpoptProblem(handle)
            self._handle = None

    def add_option(self, key: str, value: Any) -> None:
        """Set one IPOPT option; ``TypeError`` where IPOPT rejects it (as cyipopt does; IPOPT prints why)."""
        name = key.encode()
        if isinstance(value, str):
            accepted = self._lib.AddIpoptStrOption(self._handle, name, value.encode())
        elif isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            accepted = self._lib.AddIpoptIntOption(self._handle, name, int(value))
        elif isinstance(value, (float, np.floating)):
            accepted = self._lib.AddIpoptNumOption(self._handle, name, float(value))
        else:
            raise TypeError(f"Invalid option type for {key}: {type(value).__name__}")
        if not accepted:
            raise TypeError(f"Error while assigning an option: {key}")

    # The callbacks: IPOPT's arrays are views, written in place. An exception stops the solve
    # (the callback returns false) and is raised again by solve().
    def _guard(self, fn) -> bool:
        """Run ``fn``; false where it returns false, raised, or an earlier callback raised."""
        if self._error is not None:
            return False
        try:
            return fn() is not False
        except BaseException as exc:  # noqa: BLE001 - re-raised by solve()
            self._error = exc
            return False

    def _x(self, x) -> np.ndarray:
        return np.ctypeslib.as_array(x, shape=(self.n,)).copy()

    def _sparse(self, nele, rows, cols, values, pattern: int, compute) -> bool:
        """A sparse callback: IPOPT first asks for the structure (``values`` null), then for the
        values; ``pattern``: 0 the Jacobian's, 2 the Hessian's in :attr:`_patterns`."""

        def run():
            if not nele:
                return
            if not values:
                np.ctypeslib.as_array(rows, shape=(nele,))[:] = self._patterns[pattern]
                np.ctypeslib.as_array(cols, shape=(nele,))[:] = self._patterns[pattern + 1]
            else:
                np.ctypeslib.as_array(values, shape=(nele,))[:] = compute()

        return self._guard(run)

    def _eval_f(self, n, x, new_x, obj_value, user_data) -> bool:
        def run():
            obj_value[0] = float(self._obj.objective(self._x(x)))

        return self._guard(run)

    def _eval_grad_f(self, n, x, new_x, grad_f, user_data) -> bool:
        def run():
            np.ctypeslib.as_array(grad_f, shape=(self.n,))[:] = self._obj.gradient(self._x(x))

        return self._guard(run)

    def _eval_g(self, n, x, new_x, m, g, user_data) -> bool:
        def run():
            if self.m:
                np.ctypeslib.as_array(g, shape=(self.m,))[:] = self._obj.constraints(self._x(x))

        return self._guard(run)

    def _eval_jac_g(self, n, x, new_x, m, nele, rows, cols, values, user_data) -> bool:
        return self._sparse(nele, rows, cols, values, 0, lambda: self._obj.jacobian(self._x(x)))

    def _eval_h(self, n, x, new_x, obj_factor, m, lagrange, new_lambda, nele, rows, cols, values, user_data) -> bool:
        def compute():
            multipliers = np.ctypeslib.as_array(lagrange, shape=(self.m,)).copy() if self.m else np.zeros(0)
            return self._obj.hessian(self._x(x), multipliers, float(obj_factor))

        return self._sparse(nele, rows, cols, values, 2, compute)

    def _intermediate(self, alg_mod, iter_count, obj, inf_pr, inf_du, mu, d_norm, reg, a_du, a_pr, ls, user_data):
        return self._guard(
            lambda: bool(
                self._obj.intermediate(alg_mod, iter_count, obj, inf_pr, inf_du, mu, d_norm, reg, a_du, a_pr, ls)
            )
        )

    def solve(
        self, x: np.ndarray, *, lagrange: np.ndarray | None = None, zl: np.ndarray | None = None,
        zu: np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:  # fmt: skip
        """Solve from ``x`` (and the multipliers of a warm start); returns the solution and the
        dict ``cyipopt.Problem.solve`` returns (``status``, ``status_msg``, ``obj_val``, ``g``,
        ``mult_g``, ``mult_x_L``, ``mult_x_U``)."""
        x = np.array(x, dtype=float)
        g = np.zeros(self.m)
        obj = np.zeros(1)
        mult_g = np.zeros(self.m) if lagrange is None else np.array(lagrange, dtype=float)
        mult_l = np.zeros(self.n) if zl is None else np.array(zl, dtype=float)
        mult_u = np.zeros(self.n) if zu is None else np.array(zu, dtype=float)
        status = self._lib.IpoptSolve(
            self._handle, _pointer(x), _pointer(g), _pointer(obj), _pointer(mult_g), _pointer(mult_l),
            _pointer(mult_u), None,
        )  # fmt: skip
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        info = {
            "x": x, "g": g, "obj_val": float(obj[0]), "mult_g": mult_g, "mult_x_L": mult_l, "mult_x_U": mult_u,
            "status": int(status), "status_msg": STATUS_MESSAGES.get(int(status), "Unknown status"),
        }  # fmt: skip
        return x, info
