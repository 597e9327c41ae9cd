"""The docs site: it builds with ``--strict`` (a broken link, reference or docstring fails), its
API reference lists every public name of the five namespaces, the notebooks are rendered with
their outputs, and every Python block of its pages runs."""

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "pages"
CONFIG = ROOT / "docs" / "mkdocs.yml"
NAMESPACES = {"jaxtraj": "jaxtraj", "jaxtraj.ocp": "ocp", "jaxtraj.uav": "uav", "jaxtraj.planning": "planning",
              "jaxtraj.worlds": "worlds"}  # fmt: skip


def nav_pages() -> list[str]:
    return re.findall(r":\s*(\S+\.(?:md|ipynb))\s*$", CONFIG.read_text(encoding="utf-8"), flags=re.M)


def test_every_page_is_in_the_nav_and_every_nav_entry_exists():
    pages = nav_pages()
    assert all((DOCS / p).exists() for p in pages), [p for p in pages if not (DOCS / p).exists()]
    own = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md") if "bench-results" not in p.parts}
    assert own <= set(pages), own - set(pages)
    assert {f"api/{page}.md" for page in NAMESPACES.values()} <= set(pages)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    build = [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(CONFIG), "--site-dir", str(out)]
    done = subprocess.run(build, cwd=ROOT, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    return out


@pytest.mark.slow
@pytest.mark.parametrize("namespace", NAMESPACES)
def test_the_api_reference_lists_every_public_name(site, namespace):
    html = (site / "api" / NAMESPACES[namespace] / "index.html").read_text(encoding="utf-8")
    names = importlib.import_module(namespace).__all__
    assert [n for n in names if f'id="{namespace}.{n}"' not in html] == []


@pytest.mark.slow
def test_the_notebooks_are_rendered_with_their_outputs(site):
    for notebook in ("quickstart", "guess_levels", "worlds_3d"):
        html = (site / "notebooks" / notebook / "index.html").read_text(encoding="utf-8")
        assert html.count("data:image/png;base64") >= 1, notebook
        assert "Traceback" not in html and "FloatingPointWarning" not in html, notebook


@pytest.mark.slow
def test_the_pages_python_blocks_run(capsys):
    for page in sorted(DOCS.glob("*.md")):
        namespace: dict = {}
        for block in re.findall(r"^```python\n(.*?)^```", page.read_text(encoding="utf-8"), flags=re.S | re.M):
            exec(compile(block, str(page), "exec"), namespace)  # noqa: S102
    assert capsys.readouterr().out
