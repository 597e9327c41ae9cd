"""Lazy re-exports for the package namespaces (PEP 562).

Each public namespace (``jaxtraj``, ``jaxtraj.ocp``, ``jaxtraj.uav``, ``jaxtraj.planning``,
``jaxtraj.worlds``) lists its names and the private module that defines each; a name loads its
module on first use. So ``import jaxtraj`` and the command line's answers to bad input do not
wait for JAX (about 2 s), and a light module (the guess-level specs) can be reached through its
namespace without loading the solver.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package``, whose ``exports`` map each public name
    to the module (relative to ``package``, without the leading dot) that defines it.

    A loaded name is stored in the package's namespace, so it is looked up once.
    """
    namespace = sys.modules[package].__dict__

    def __getattr__(name: str) -> object:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{exports[name]}", package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
