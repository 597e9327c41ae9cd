"""Import boundary: the generic optimal-control core knows nothing about the UAV, the path
planner or the worlds (what the planned ``jaxtraj.ocp`` subpackage will hold)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "jaxtraj"
#: the generic CGL solver: problem, mesh, kernels, transcription, IPOPT, solve, solution,
#: guesses, error, refinement, and the helpers they use
CORE = {"chebyshev", "ocp", "mesh", "kernels", "transcription", "ipopt", "solver", "solution", "guess", "error",
        "refinement", "rules", "results", "checks", "warmstart", "cache", "output", "_interrupt"}  # fmt: skip
DOMAIN = {"uav", "quadrotor", "levels", "pipeline", "study", "execution", "summary", "plot", "cli", "planning",
          "worlds"}  # fmt: skip


def local_imports(module: str) -> set[str]:
    """The jaxtraj modules (top level names) that ``jaxtraj/<module>.py`` imports."""
    tree = ast.parse((PACKAGE / f"{module}.py").read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1 and node.module:
                found.add(node.module.split(".")[0])
            elif node.level == 1:  # from . import a, b
                found.update(alias.name for alias in node.names)
            elif node.level == 0 and node.module and node.module.startswith("jaxtraj"):
                found.add((node.module.split(".") + [""])[1] or "__init__")
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[1] for a in node.names if a.name.startswith("jaxtraj."))
    return found


def test_the_core_modules_exist():
    assert CORE <= {p.stem for p in PACKAGE.glob("*.py")}


def test_the_core_imports_only_the_core():
    for module in sorted(CORE):
        imported = local_imports(module)
        assert not imported & DOMAIN, f"jaxtraj.{module} imports {sorted(imported & DOMAIN)}"
        assert imported <= CORE, f"jaxtraj.{module} imports {sorted(imported - CORE)} outside the core"
