"""Every code block of the README is run (as dymos's ``test_readme.py`` does): the Python blocks
top to bottom in one namespace, and every ``jaxtraj`` command of the shell blocks as a process.
The shell blocks' other lines are the set-up (``pip install``, ``make``), which CI runs itself."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def blocks(language: str, path: Path = README) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", path.read_text(encoding="utf-8"), flags=re.S | re.M)


def commands() -> list[str]:
    """The shell blocks' lines without their comments."""
    lines = [line.split("#", 1)[0].strip() for block in blocks("sh") for line in block.splitlines()]
    return [line for line in lines if line]


def test_the_readme_is_short_and_its_blocks_are_known():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 250
    assert len(blocks("python")) >= 3
    # every shell line is set-up that CI runs (pip, make) or a jaxtraj command that the test below runs
    assert all(re.match(r"(pip install|make|jaxtraj) ", c + " ") for c in commands()), commands()
    assert not re.findall(r"^```(?!python|sh|$)", README.read_text(encoding="utf-8"), flags=re.M)


def test_the_readme_links_and_figure_exist():
    targets = re.findall(r"\]\(([^)#]+)\)", README.read_text(encoding="utf-8"))
    assert len(targets) >= 10
    assert [t for t in targets if not t.startswith("http") and not (ROOT / t).exists()] == []


@pytest.mark.slow
def test_readme_python_blocks_run(capsys):
    namespace: dict = {}
    for block in blocks("python"):
        exec(compile(block, str(README), "exec"), namespace)  # noqa: S102
    # what the README says the blocks show
    assert namespace["result"].success and namespace["result"].refinement.stop_reason == "tolerance"
    assert namespace["sol"].success
    assert namespace["energy"] == pytest.approx(6.0, rel=1e-8)
    assert capsys.readouterr().out  # the blocks print their results


@pytest.mark.slow
@pytest.mark.parametrize("command", [c for c in commands() if c.startswith("jaxtraj ")])
def test_readme_commands_succeed(command, tmp_path):
    argv = shlex.split(command)
    done = subprocess.run([sys.executable, "-m", "jaxtraj", *argv[1:]], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    for i, arg in enumerate(argv):  # every output the command names was written
        if argv[i - 1] in ("--json", "--plot", "--export"):
            assert (tmp_path / arg).stat().st_size > 0, arg
