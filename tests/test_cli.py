import json
import subprocess
import sys

import pytest

from jaxtraj.cli import main

FIELDS = [
    "world",
    "method",
    "guess",
    "success",
    "status",
    "message",
    "objective",
    "tf",
    "nlp_iterations",
    "points",
    "segments",
    "variables",
    "constraints",
    "jacobian_nonzeros",
    "hessian_nonzeros",
    "max_defect",
    "sum_violation",
    "obstacle_violation",
    "obstacle_violation_dense",
    "min_clearance_dense",
    "time",
    "trajectory",
]


def test_solve_writes_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    rc = main(
        [
            "solve",
            "--world",
            "simple2",
            "--points",
            "15",
            "--guess",
            "position",
            "--json",
            str(out),
            "--plot",
            str(png),
            "--no-cache",
        ]
    )
    report = json.loads(out.read_text())
    assert all(k in report for k in FIELDS)
    # IPOPT converges, but 15 nodes leave the trajectory cutting a corner between them: not a success
    assert report["status"] == 0 and report["method"] == "psm"
    assert report["min_clearance_dense"] < -1e-3 and report["success"] is False and rc == 1
    assert report["points"] == [15] and report["segments"] == 1
    assert set(report["time"]) == {"compile_s", "solve_s", "total_s"}
    assert len(report["trajectory"]["t"]) == 15 and len(report["trajectory"]["x"][0]) == 13
    assert report["variables"] == 15 * 17 + 1
    assert png.stat().st_size > 10_000
    assert "FAILED (collision between nodes)" in capsys.readouterr().out


def test_failed_solve_exits_1_and_says_so(tmp_path):
    out = tmp_path / "r.json"
    rc = main(["solve", "--world", "simple2", "--points", "15", "--max-iter", "3", "--json", str(out), "--no-cache"])
    report = json.loads(out.read_text())
    assert rc == 1 and report["success"] is False and report["status"] == -1


@pytest.mark.parametrize(
    "argv, message",
    [
        (["solve", "--world", "atlantis"], "unknown world 'atlantis'"),
        (["solve", "--world", "simple2", "--points", "2"], "--points: must be >= 3"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv + ["--no-cache"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err and err.startswith("jaxtraj: error:")


def test_python_m_lists_worlds():
    out = subprocess.run([sys.executable, "-m", "jaxtraj", "worlds"], capture_output=True, text=True, check=True).stdout
    assert "random_columns" in out and "simple2" in out and len(out.splitlines()) == 9
