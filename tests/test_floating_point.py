"""The pinned floating-point path (:mod:`jaxtraj._floating_point`)."""

import os
import platform
import subprocess
import sys

import pytest

from jaxtraj._floating_point import PINNED, _cpu_flags, loaded_too_early, pin_floating_point

x86 = platform.machine().lower() in ("x86_64", "amd64")


@pytest.mark.skipif(not x86, reason="the pins are for x86-64")
def test_pins_what_the_user_left_unset():
    env = {"XLA_FLAGS": "--xla_dump_to=/tmp/x"}
    done = pin_floating_point(env)
    assert env["XLA_FLAGS"] == "--xla_dump_to=/tmp/x --xla_cpu_max_isa=AVX2"
    assert env["OPENBLAS_NUM_THREADS"] == done["OPENBLAS_NUM_THREADS"] == "1"
    if {"avx2", "fma"} <= _cpu_flags():
        assert env["OPENBLAS_CORETYPE"] == PINNED["OPENBLAS_CORETYPE"] == done["OPENBLAS_CORETYPE"]
    else:  # a kernel the CPU cannot run would crash the process
        assert "OPENBLAS_CORETYPE" not in env


def test_user_choices_and_the_opt_out_are_kept():
    chosen = {"OPENBLAS_CORETYPE": "SkylakeX", "XLA_FLAGS": "--xla_cpu_max_isa=AVX512", "OPENBLAS_NUM_THREADS": "4"}
    env = dict(chosen)
    assert pin_floating_point(env) == {}
    assert env == chosen
    env = {"JAXTRAJ_NATIVE_FP": "1"}
    assert pin_floating_point(env) == {} and env == {"JAXTRAJ_NATIVE_FP": "1"}


@pytest.mark.skipif(not x86, reason="the pins are for x86-64")
def test_importing_jaxtraj_pinned_this_process():
    if os.environ.get("JAXTRAJ_NATIVE_FP") == "1":
        pytest.skip("opted out")
    assert "--xla_cpu_max_isa" in os.environ.get("XLA_FLAGS", "")
    assert "OPENBLAS_NUM_THREADS" in os.environ


def _import_warnings(code: str, **env) -> str:
    """stderr of a fresh interpreter running ``code`` with the pin variables unset (plus ``env``)."""
    clean = {k: v for k, v in os.environ.items() if k not in PINNED and k != "JAXTRAJ_NATIVE_FP"}
    run = subprocess.run([sys.executable, "-W", "always", "-c", code], env={**clean, **env}, capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    assert run.returncode == 0, run.stderr
    return run.stderr


def test_importing_jaxtraj_after_numpy_says_so():
    """NumPy loaded first keeps its own BLAS kernels and threads: importing jaxtraj then warns,
    naming it; jaxtraj first, or the opt-out, is silent."""
    late = _import_warnings("import numpy, cyipopt, jaxtraj")
    assert "FloatingPointWarning" in late and "imported after numpy, scipy.linalg, cyipopt:" in late
    assert "import jaxtraj first" in late
    assert "FloatingPointWarning" not in _import_warnings("import jaxtraj, numpy, cyipopt")
    assert "FloatingPointWarning" not in _import_warnings("import numpy, jaxtraj", JAXTRAJ_NATIVE_FP="1")
    # variables the user set before NumPy loaded did reach it: nothing to say
    assert "FloatingPointWarning" not in _import_warnings("import numpy, jaxtraj", **PINNED)


def test_loaded_too_early_names_only_the_libraries_that_missed_a_blas_variable():
    modules = {"numpy": object(), "scipy.linalg": object(), "jax": object()}
    assert loaded_too_early({"OPENBLAS_NUM_THREADS": "1"}, modules) == ["numpy", "scipy.linalg"]
    assert loaded_too_early({"XLA_FLAGS": PINNED["XLA_FLAGS"]}, modules) == []  # XLA reads it later
    assert loaded_too_early({}, modules) == []
