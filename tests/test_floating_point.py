"""The pinned floating-point path (:mod:`jaxtraj._floating_point`)."""

import os
import platform

import pytest

from jaxtraj._floating_point import PINNED, _cpu_flags, pin_floating_point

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
