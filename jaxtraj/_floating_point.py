"""One floating-point path on every x86-64 CPU with AVX2 and any core count: the kernels and the
BLAS thread count are pinned before they load.

Two libraries pick their kernels by the CPU they run on. OpenBLAS (bundled with cyipopt's
MUMPS and with NumPy) chooses among per-microarchitecture kernels at load time, and XLA
compiles our node kernels for the host's widest vector ISA. An AVX-512 Xeon and an AVX2 EPYC
therefore round differently, IPOPT's iterates drift apart, and a solve near a branch point can
end differently. The project measured exactly that: random_columns from the simple guess ended
ok on an EPYC and at ``max_iterations`` on a Xeon.

A third choice is the machine's core count: OpenBLAS splits its work over as many threads as
there are cores, and the split changes the summation order. Measured on a generated column
field (PSEM, orientation guess, 8 refinement iterations): with one BLAS thread and with two,
``J`` and ``t_f`` differed in the 15th digit. So a 2-core and a 16-core machine, or a serial
study and its single-threaded Dask workers, would not give the same bits.

Importing :mod:`jaxtraj` first (the CLI and ``make demo`` do) sets, unless already set:

* ``OPENBLAS_CORETYPE=Haswell``: the AVX2 + FMA kernels, on every x86-64 CPU that has both;
* ``XLA_FLAGS += --xla_cpu_max_isa=AVX2``: XLA targets no wider ISA (x86-64);
* ``OPENBLAS_NUM_THREADS=1`` (every CPU): one BLAS thread, whatever the core count. Our
  matrices are small (per-node blocks, MUMPS fronts of a few hundred rows): on 2 cores a plan
  took the same time within the machine's noise with one thread as with two.

This does not make a fragile solve robust (the refinement loop's aids do that, see
:mod:`jaxtraj.ocp._refine`); it makes a result the same bits on other CPUs of the family.
Measured on two (``bench/results/cross_cpu/``): the 90-run convergence grid, run on an AMD EPYC
(AVX-512) with the pins, repeated the grid committed from an Intel Xeon (AVX-512) run for run,
every refinement step's IPOPT iterations and the criterion to all 17 digits; so did the 12 plans
of the 3D worlds. With ``JAXTRAJ_NATIVE_FP=1`` on the EPYC, none of the 45 runs of three of those
worlds was identical (4995 IPOPT iterations against 5154; all still ``ok``). It has no
effect on a library already loaded when jaxtraj is imported (import jaxtraj before NumPy or JAX
to pin those too), nor on non-x86 CPUs. ``JAXTRAJ_NATIVE_FP=1`` keeps each library's own choice.

**Imported too late.** OpenBLAS reads its variables when it loads, at the import of NumPy,
``scipy.linalg`` or cyipopt; a library loaded before jaxtraj keeps the CPU's own kernels and
thread count. That changes results, not only their last digits: a script that imported NumPy
first planned forest (PSM, position guess) in 249 IPOPT iterations (73/112/64 per
solve), against 238 (73/112/53) for ``jaxtraj plan``, each repeatable. So importing
jaxtraj then says so, once, with a :class:`FloatingPointWarning` naming the libraries
(:func:`loaded_too_early`). XLA reads
``XLA_FLAGS`` later, when it starts its CPU backend at the first computation, so JAX imported
first is pinned still.
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["FloatingPointWarning", "loaded_too_early", "pin_floating_point", "PINNED"]

#: what :func:`pin_floating_point` sets (variable -> value)
PINNED = {"OPENBLAS_CORETYPE": "Haswell", "XLA_FLAGS": "--xla_cpu_max_isa=AVX2", "OPENBLAS_NUM_THREADS": "1"}
#: modules whose import loads an OpenBLAS, which reads ``OPENBLAS_*`` then and never again
LOADS_OPENBLAS = ("numpy", "scipy.linalg", "cyipopt")


class FloatingPointWarning(UserWarning):
    """jaxtraj was imported after a library whose kernels it pins; that library keeps its own."""


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def pin_floating_point(environ=os.environ) -> dict[str, str]:
    """Set :data:`PINNED` in ``environ`` where the CPU allows and the user has not chosen;
    returns what was set."""
    if environ.get("JAXTRAJ_NATIVE_FP") == "1":
        return {}
    done = {}
    if "OPENBLAS_NUM_THREADS" not in environ:
        environ["OPENBLAS_NUM_THREADS"] = done["OPENBLAS_NUM_THREADS"] = PINNED["OPENBLAS_NUM_THREADS"]
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return done
    if "OPENBLAS_CORETYPE" not in environ and {"avx2", "fma"} <= _cpu_flags():
        environ["OPENBLAS_CORETYPE"] = done["OPENBLAS_CORETYPE"] = PINNED["OPENBLAS_CORETYPE"]
    flags = environ.get("XLA_FLAGS", "")
    if "xla_cpu_max_isa" not in flags:
        environ["XLA_FLAGS"] = done["XLA_FLAGS"] = (flags + " " + PINNED["XLA_FLAGS"]).strip()
    return done


def loaded_too_early(done: dict[str, str], modules=sys.modules) -> list[str]:
    """The modules of :data:`LOADS_OPENBLAS` already in ``modules`` when the ``OPENBLAS_*``
    variables of ``done`` (what :func:`pin_floating_point` just set) were set: they did not see them."""
    if not any(key.startswith("OPENBLAS_") for key in done):
        return []
    return [name for name in LOADS_OPENBLAS if name in modules]
