"""Guess-level grids: configurations, rows, tables, the CLI and the benchmark's quick subset."""

import csv
import io
import math
import sys
from pathlib import Path

import pytest

from jaxtraj.cli import main
from jaxtraj.ocp import RefinementSettings
from jaxtraj.uav import COLUMNS, PAPER_SPECS, Config, GuessSpec, markdown_table, paper_grid, run_config, write_csv

BENCH = Path(__file__).resolve().parents[2] / "bench"


def test_parse_guess_spec():
    assert GuessSpec.parse("position") == GuessSpec("position", False)
    assert GuessSpec.parse("angular_rate+control") == GuessSpec("angular_rate", True)
    assert GuessSpec.parse("angular_rate+control").spec == "angular_rate+control"
    assert [GuessSpec.parse(s).depth for s in ("simple", "position", "angular_rate")] == [-1, 0, 3]
    for bad in ("orientation+torque", "torque", "velocity+control"):
        with pytest.raises(ValueError, match="LEVEL\\+control|unknown guess level|needs the attitude"):
            GuessSpec.parse(bad)


def test_paper_grid_is_the_tables_grid():
    grid = paper_grid()
    # per world: single init 6 levels x 2 constraints x 2 methods, multi init PSEM only
    assert len(grid) == 2 * (6 * 2 * 2 + 6 * 2) == 72
    assert len(set(grid)) == len(grid)
    assert not [c for c in grid if c.method == "psm" and c.init == "multi"]
    assert {c.level for c in grid} == set(PAPER_SPECS)


def test_a_cell_that_raises_is_a_row_that_says_so():
    row, result = run_config(
        Config(world="simple2", init="single", level="simple+control", constraints=True, method="psm")
    )
    assert result is None and row["status"].startswith("error: ValueError: the simple guess interpolates")
    assert math.isnan(row["criterion"]) and row["method"] == "PSM" and row["constr"] == "yes"
    assert set(COLUMNS) <= set(row)


def test_a_run_row_carries_the_measures():
    row, result = run_config(
        Config(world="random_columns", init="single", level="orientation", constraints=True, method="psm"),
        settings=RefinementSettings(max_iterations=1),
    )
    assert row["status"] == "max_iterations" and not result.success  # one iteration cannot meet 1e-2 here
    assert row["iterations"] == 1 and row["points"] == "15" and row["segments"] == 1
    assert row["criterion"] == result.measures["criterion"] and row["abs_error"] == result.refinement.error.abs_max
    assert row["ipopt_iterations"] == result.solution.iterations > 0
    assert row["tf"] == result.solution.tf


def test_tables_and_csv():
    rows = [
        {"level": "position", "criterion": 17.2912, "abs_error": 0.00636, "total_s": float("nan"), "points": "15+15"}
    ]
    table = markdown_table(rows, ("level", "criterion", "abs_error", "total_s", "points"))
    assert table.splitlines()[2] == "| position | 17.3 | 6.36e-03 | – | 15+15 |"
    text = write_csv(rows, columns=("level", "criterion", "points"))
    assert list(csv.DictReader(io.StringIO(text))) == [{"level": "position", "criterion": "17.2912", "points": "15+15"}]


def test_cli_levels(tmp_path, capsys):
    assert main(["levels", "--world", "random_columns", "--levels", "torque"]) == 2
    assert "unknown guess level 'torque'" in capsys.readouterr().err
    out = tmp_path / "levels.csv"
    code = main(["levels", "--world", "random_columns", "--levels", "orientation", "--methods", "psm",
                 "--csv", str(out), "--plot", str(tmp_path / "levels.png"), "--no-cache"])  # fmt: skip
    rows = list(csv.DictReader(out.open()))
    assert code == 0 and [(r["level"], r["method"], r["status"]) for r in rows] == [("orientation", "PSM", "ok")]
    assert float(rows[0]["abs_error"]) <= 1e-2
    assert (tmp_path / "levels.png").stat().st_size > 10_000
    assert "| orientation | yes | PSM | ok |" in capsys.readouterr().out


def test_paper_reference_values_join_our_rows():
    sys.path.insert(0, str(BENCH))
    import bench_guess_levels as bench

    paper = bench.paper_rows()
    assert len(paper) == 32  # Tables III (9), IV (5), V (12), VI (6)
    ours = {"world": "random_columns", "init": "single", "level": "position", "constr": "yes", "method": "PSM"}
    assert bench.with_paper(ours, paper)["paper_criterion"] == "1.90e+01"
    ours = {"world": "simple2", "init": "single", "level": "angular_rate", "constr": "yes", "method": "PSM"}
    assert bench.with_paper(ours, paper)["paper_iterations"] == "6 / 5"  # the paper lists two such rows
    ours = {"world": "simple2", "init": "single", "level": "simple", "constr": "no", "method": "PSM"}
    assert bench.with_paper(ours, paper)["paper_iterations"] == ""  # the paper found no trajectory


@pytest.mark.slow
def test_benchmark_quick_subset(tmp_path):
    sys.path.insert(0, str(BENCH))
    import bench_guess_levels as bench

    assert bench.main(["--quick", "--out", str(tmp_path), "--no-cache"]) == 0
    rows = list(csv.DictReader((tmp_path / "guess_levels_quick.csv").open()))
    assert [(r["level"], r["method"]) for r in rows] == [(c.level, c.method.upper()) for c in bench.QUICK]
    assert all(r["status"] in ("ok", "ipopt_budget", "time_limit", "max_iterations") for r in rows)
    text = (tmp_path / "guess_levels_quick.md").read_text()
    assert "## random_columns, single-segment initialisation" in text and "paper_criterion" in text
