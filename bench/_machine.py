"""The machine a benchmark ran on, in one line, for every script's results header."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what :mod:`platform` knows."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine() -> str:
    """``"2-core AMD EPYC (x86_64), Python 3.11.7, IPOPT backend cyipopt"``: cores, CPU model,
    architecture, Python, and the IPOPT backend the solves use (:func:`jaxtraj.ocp.ipopt_backend`)."""
    from jaxtraj.ocp import ipopt_backend

    return (
        f"{os.cpu_count()}-core {cpu_model()} ({platform.machine()}), Python {platform.python_version()}, "
        f"IPOPT backend {ipopt_backend()}"
    )
