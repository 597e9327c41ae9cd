"""Scenario worlds: the paper's built-in scenarios, their loader and a generator of new ones.

The JSON files in ``data/`` are the paper's scenarios (format: ``data/README.md``).
:func:`load_world` turns one into a :class:`World`: grid, obstacles and boundary states
in metres, ready for the planner and the trajectory optimiser. :func:`generate_world` makes
seeded worlds of several families.

Modules: ``_loader`` (:class:`World`, reading and validation), ``_generate`` (the families and
suites) and ``boxes`` (the obstacle boxes' exact and smooth distances, a public namespace).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

#: public name -> the private module that defines it
_EXPORTS = {
    "FAMILIES": "_generate",
    "generate_world": "_generate",
    "parse_seeds": "_generate",
    "suite_worlds": "_generate",
    "SUITES": "_generate",
    "write_world": "_generate",
    "available_worlds": "_loader",
    "data_dir": "_loader",
    "load_world": "_loader",
    "read_world": "_loader",
    "World": "_loader",
    "world_from_dict": "_loader",
    "WorldError": "_loader",
}

__all__ = [
    "FAMILIES",
    "SUITES",
    "World",
    "WorldError",
    "available_worlds",
    "data_dir",
    "generate_world",
    "load_world",
    "parse_seeds",
    "read_world",
    "suite_worlds",
    "world_from_dict",
    "write_world",
]  # == sorted(_EXPORTS); tests/test_api.py checks it
if TYPE_CHECKING:  # the names for static analysis; at run time they load on first use
    from ._generate import FAMILIES, SUITES, generate_world, parse_seeds, suite_worlds, write_world
    from ._loader import World, WorldError, available_worlds, data_dir, load_world, read_world, world_from_dict

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
