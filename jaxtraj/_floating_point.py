"""One floating-point path on every x86-64 CPU with AVX2 and any core count: the kernels and the
BLAS thread count are pinned before they load.

OpenBLAS (in cyipopt's MUMPS and in NumPy) picks its kernels by the CPU at load time, and XLA
compiles for the host's widest vector ISA, so an AVX-512 Xeon and an AVX2 EPYC round
differently and IPOPT's iterates drift apart; OpenBLAS's thread count changes the summation
order too. Importing :mod:`jaxtraj` first (the CLI and ``make demo`` do) sets, unless set:

* ``OPENBLAS_CORETYPE=Haswell``: the AVX2 + FMA kernels, on every x86-64 CPU that has both;
* ``XLA_FLAGS += --xla_cpu_max_isa=AVX2``: XLA targets no wider ISA (x86-64);
* ``OPENBLAS_NUM_THREADS=1``: one BLAS thread, whatever the core count (our matrices are small).

This makes a result the same bits on other CPUs of the family; it does not make a fragile
solve robust. ``JAXTRAJ_NATIVE_FP=1`` keeps each library's own choice. OpenBLAS reads its
variables when it loads (NumPy, ``scipy.linalg``, cyipopt); a library loaded before jaxtraj keeps
the CPU's own kernels, which changes iteration paths, so importing jaxtraj then says so once
with a :class:`FloatingPointWarning` (:func:`loaded_too_early`). XLA reads ``XLA_FLAGS`` at its
first computation, so JAX imported first is pinned still. Measurements:
``docs/design-decisions.md``, "One floating-point path".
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
