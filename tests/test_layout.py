"""Import boundaries: the generic optimal-control core (``jaxtraj.ocp``) knows nothing about the
UAV, the path planner or the worlds; the planner knows only the worlds; the worlds know nothing
of the rest (but the generator, which draws with the planner); and no namespace reaches into
another's private modules."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "jaxtraj"
SUBPACKAGES = ("ocp", "uav", "planning", "worlds")
#: subpackage -> the jaxtraj namespaces its modules may import (besides its own modules and the
#: top-level private helpers ``_interrupt``, ``_output``, ``_lazy``, ``_progress``)
ALLOWED = {"ocp": set(), "planning": {"worlds"}, "worlds": set(), "uav": {"ocp", "planning", "worlds"}}
#: the one module-level exception: the world generator keeps only the start-goal pairs that the
#: planner can join (the loader and the boxes, which the planner uses, import nothing of it)
EXTRA = {"worlds/_generate.py": {"planning"}}
#: the public modules inside the subpackages: namespaces of formulas (``chebyshev.nodes``)
PUBLIC_MODULES = {"ocp/chebyshev.py", "uav/quadrotor.py", "worlds/boxes.py"}
HELPERS = {"_interrupt", "_output", "_lazy", "_progress"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> set[str]:
    """The absolute jaxtraj names (modules, or a module's attribute) that ``path`` imports."""
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.startswith("jaxtraj"):
                found.update(f"{module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("jaxtraj"))
    return found


def sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def namespace_of(name: str) -> str:
    """``jaxtraj.ocp._mesh.Mesh`` -> ``ocp``; ``jaxtraj._output.to_json`` -> ``_output``."""
    return name.split(".")[1]


def test_the_subpackages_hold_the_modules():
    top = {p.name for p in PACKAGE.glob("*.py")}
    assert top == {"__init__.py", "__main__.py", "cli.py"} | {f"{h}.py" for h in HELPERS | {"_floating_point"}}
    for sub in SUBPACKAGES:
        modules = {p.relative_to(PACKAGE).as_posix() for p in (PACKAGE / sub).glob("*.py")}
        assert f"{sub}/__init__.py" in modules
        public = {m for m in modules if not m.rpartition("/")[2].startswith("_")}
        assert public <= PUBLIC_MODULES, f"jaxtraj.{sub} has public modules {sorted(public - PUBLIC_MODULES)}"


@pytest.mark.parametrize("sub", SUBPACKAGES)
def test_a_subpackage_imports_only_what_it_builds_on(sub):
    for path in (PACKAGE / sub).glob("*.py"):
        allowed = ALLOWED[sub] | HELPERS | EXTRA.get(path.relative_to(PACKAGE).as_posix(), set())
        for name in imported_modules(path):
            where = namespace_of(name)
            assert where == sub or where in allowed, f"{module_name(path)} imports {name}: it may use {sorted(allowed)}"


def test_the_solver_core_imports_nothing_of_the_application():
    """The boundary that matters most, spelled out: ``jaxtraj.ocp`` is a generic CGL solver."""
    for path in (PACKAGE / "ocp").glob("*.py"):
        assert not {namespace_of(n) for n in imported_modules(path)} & {"uav", "planning", "worlds", "cli"}, path


def test_no_namespace_reaches_into_another_s_private_modules():
    for path in sources():
        own = module_name(path).split(".")[1] if "." in module_name(path) else ""
        for name in imported_modules(path):
            parts = name.split(".")
            if parts[1] in SUBPACKAGES and parts[1] != own:
                assert not parts[2].startswith("_"), f"{module_name(path)} imports the private {name}"


def test_the_boundary_check_sees_imports():
    """The checks above would pass vacuously if the import reader found nothing."""
    found = imported_modules(PACKAGE / "uav" / "_pipeline.py")
    assert "jaxtraj.ocp.refine" in found and "jaxtraj.planning.plan" in found
    assert "jaxtraj.ocp._mesh.Mesh" in imported_modules(PACKAGE / "ocp" / "_solve.py")
