"""Every Python code block of the README runs, top to bottom, in one namespace (as dymos's
``test_readme.py`` does): the documented calls are the real API."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), flags=re.S | re.M)


def test_the_readme_has_python_blocks():
    assert len(python_blocks()) >= 4


@pytest.mark.slow
def test_readme_python_blocks_run(capsys):
    namespace: dict = {}
    for block in python_blocks():
        exec(compile(block, str(README), "exec"), namespace)  # noqa: S102
    # what the README says the blocks show
    assert namespace["result"].success and namespace["result"].refinement.stop_reason == "tolerance"
    assert namespace["sol"].success
    assert namespace["energy"] == pytest.approx(6.0, rel=1e-8)
    assert capsys.readouterr().out  # the blocks print their results
