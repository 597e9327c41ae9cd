"""Studies: serial and Dask runs give the same rows; rows stream to disk and a study resumes;
the summary statistics are right."""

import csv
import json
import math

import pytest

import jaxtraj.uav
from jaxtraj.cli import main
from jaxtraj.ocp import RefinementSettings
from jaxtraj.uav import TIMING_COLUMNS, Config, run_id, run_study, summarise, wilson_interval
from jaxtraj.uav import _execution as execution
from jaxtraj.worlds import read_world, suite_worlds

SEEDS = "2:4"  # two generated column fields whose position-guess plans converge in seconds
#: what ``jaxtraj study`` runs with by default
STUDY_SETTINGS = RefinementSettings(time_limit_s=600.0, ipopt_budget=400)


def _without_timings(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _csv(path):
    return list(csv.DictReader(path.open()))


@pytest.fixture(scope="module")
def serial_study(tmp_path_factory):
    """A small suite run serially through the command line."""
    out = tmp_path_factory.mktemp("serial")
    argv = ["study", "--suite", "columns", "--seeds", SEEDS, "--levels", "position", "--methods", "psm", "psem",
            "--serial", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    return out


@pytest.mark.slow
def test_local_cluster_of_two_gives_the_serial_rows(serial_study, tmp_path):
    """The same study on a LocalCluster of 2 workers (started and stopped here): the same rows,
    timings aside, in the same order."""
    pytest.importorskip("distributed")
    worlds = suite_worlds("columns", range(2, 4))
    configs = [Config(world=w, init="single", level="position", constraints=True, method=m)
               for w in worlds for m in ("psm", "psem")]  # fmt: skip
    rows = run_study(configs, worlds, out=tmp_path, settings=STUDY_SETTINGS,
                     scheduler="local", workers=2)  # fmt: skip
    serial = _csv(serial_study / "runs.csv")
    local = _csv(_write_csv(rows, tmp_path / "local.csv"))
    assert [r["run_id"] for r in local] == [r["run_id"] for r in serial]
    assert _without_timings(local) == _without_timings(serial)
    assert all(r["status"] == "ok" for r in serial)  # a real comparison: converged plans, not four errors


def _worker_settings():
    import os

    import dask

    keys = ("distributed.worker.profile.enabled", "distributed.admin.tick.interval")
    return {k: dask.config.get(k) for k in keys}, os.environ.get("OPENBLAS_NUM_THREADS")


def test_local_workers_run_without_the_profiler():
    """The LocalCluster's worker processes see :data:`WORKER_CONFIG` (no statistical profiler,
    slow housekeeping ticks) and one BLAS thread. A nested configuration dictionary would not
    reach them: the nanny merges it shallowly over the whole configuration."""
    distributed = pytest.importorskip("distributed")
    with execution._local_cluster(1) as cluster, distributed.Client(cluster) as client:
        ((config, blas_threads),) = client.run(_worker_settings).values()
        periodic = client.run(lambda dask_worker: sorted(dask_worker.periodic_callbacks))
    assert config == {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}
    assert blas_threads == "1"
    assert not any("profile" in name for names in periodic.values() for name in names)


def _write_csv(rows, path):
    from jaxtraj.uav import write_csv

    write_csv(rows, path, execution.RUN_COLUMNS)
    return path


@pytest.mark.slow
def test_study_writes_tidy_table_summary_and_figure(serial_study):
    rows = _csv(serial_study / "runs.csv")
    assert len(rows) == 4 and {r["family"] for r in rows} == {"columns"} and {r["seed"] for r in rows} == {"2", "3"}
    streamed = [json.loads(line) for line in (serial_study / "runs.jsonl").read_text().splitlines()]
    assert sorted(r["run_id"] for r in streamed) == sorted(r["run_id"] for r in rows)
    summary = _csv(serial_study / "summary.csv")
    assert [(s["level"], s["method"], s["runs"]) for s in summary] == [("position", m, "2") for m in ("PSM", "PSEM")]
    assert (serial_study / "study.png").stat().st_size > 10_000
    assert (serial_study / "summary.md").read_text().startswith("| level | method |")


@pytest.mark.slow
def test_resume_runs_only_what_is_missing(serial_study, tmp_path, monkeypatch):
    """A finished study reruns nothing; a run marked interrupted, or cut off mid-line, is rerun;
    a directory with other settings is refused."""
    worlds = suite_worlds("columns", range(2, 4))
    configs = [Config(world=w, init="single", level="position", constraints=True, method=m)
               for w in worlds for m in ("psm", "psem")]  # fmt: skip
    settings = STUDY_SETTINGS
    out = tmp_path / "study"
    out.mkdir()
    (out / "study.json").write_text((serial_study / "study.json").read_text())
    lines = (serial_study / "runs.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    ran = []
    monkeypatch.setattr(execution, "run_task", lambda task: ran.append(run_id(task.config)) or {
        **first, "run_id": run_id(task.config), "status": "ok"})  # fmt: skip

    (out / "runs.jsonl").write_text("\n".join(lines) + "\n")
    assert len(run_study(configs, worlds, out=out, settings=settings, scheduler="serial")) == 4
    assert ran == []

    interrupted = {**json.loads(lines[1]), "status": "interrupted"}
    (out / "runs.jsonl").write_text("\n".join([lines[0], json.dumps(interrupted), lines[2], lines[3][:40]]) + "\n")
    rows = run_study(configs, worlds, out=out, settings=settings, scheduler="serial")
    assert sorted(ran) == sorted([json.loads(lines[1])["run_id"], json.loads(lines[3])["run_id"]])
    assert [r["run_id"] for r in rows] == [run_id(c) for c in configs]

    with pytest.raises(ValueError, match="holds a study with other settings"):
        run_study(configs, worlds, out=out, settings=RefinementSettings(time_limit_s=10.0), scheduler="serial")


def test_bad_world_is_a_row_not_a_crash():
    content, _ = read_world("simple2")
    broken = {**content, "start": [[99, 99]]}
    config = Config(world="simple2", init="single", level="position", constraints=True, method="psm")
    row = execution.run_task(execution.StudyTask(config, broken, RefinementSettings(), 0.05, None))
    assert row["status"].startswith("error: WorldError:") and "outside the grid" in row["status"]
    assert math.isnan(row["criterion"]) and row["run_id"] == "simple2/single/position/constr/psm"


def test_study_input_errors_before_any_run(tmp_path, monkeypatch):
    worlds = suite_worlds("columns", range(1))
    config = Config(world="columns-10-0.25-s0", init="single", level="position", constraints=True, method="psm")
    with pytest.raises(ValueError, match="lists a run twice"):
        run_study([config, config], worlds, out=tmp_path, scheduler="serial")
    with pytest.raises(ValueError, match=r"no world content for \['elsewhere'\]"):
        run_study([Config(world="elsewhere", init="single", level="position", constraints=True, method="psm")],
                  worlds, out=tmp_path, scheduler="serial")  # fmt: skip
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="is a file, not a directory"):
        run_study([config], worlds, out=tmp_path / "file", scheduler="serial")
    monkeypatch.setattr(execution, "dask_available", lambda: False)
    with pytest.raises(ValueError, match="needs dask.distributed"):
        run_study([config], worlds, out=tmp_path / "d", scheduler="local")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--suite", "columns", "--levels", "warp"], "unknown guess level 'warp'"),
        (["--suite", "lava"], "unknown suite 'lava'"),
        (["--worlds", "simple2", "--seeds", "0:2"], "--seeds selects the worlds of a --suite"),
        (["--suite", "columns", "--seeds", "4:2"], "seeds must be START:STOP"),
        (["--suite", "columns", "--methods", "psm", "--inits", "multi"], "--inits multi needs --methods psem"),
        (["--worlds", "nowhere.json"], "unknown world 'nowhere.json'"),
        (["--suite", "columns", "--serial", "--workers", "2"], "--workers sizes the LocalCluster"),
        (["--suite", "columns", "--cache-dir", "c", "--no-cache"], "contradict each other"),
    ],
)
def test_cli_study_bad_input_is_one_line(argv, message, tmp_path, capsys):
    assert main(["study", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_without_dask_runs_serially_and_says_so(tmp_path, monkeypatch, capsys):
    for module in (execution, jaxtraj.uav):  # where run_study looks and where the CLI looks
        monkeypatch.setattr(module, "dask_available", lambda: False)
    ran = []
    monkeypatch.setattr(execution, "_run_serial", lambda tasks, emit: ran.extend(tasks))
    assert main(["study", "--suite", "columns", "--seeds", "0:1", "--levels", "position", "--methods", "psm",
                 "--quiet", "--out", str(tmp_path / "o")]) == 130  # fmt: skip
    assert len(ran) == 1
    assert "dask.distributed is not installed" in capsys.readouterr().err
    assert main(["study", "--suite", "columns", "--seeds", "0:1", "--scheduler", "tcp://localhost:1",
                 "--out", str(tmp_path / "p")]) == 2  # fmt: skip


def test_wilson_interval_matches_the_textbook_values():
    # Wilson (1927) score interval, z = 1.96: the values of e.g. statsmodels' proportion_confint
    assert wilson_interval(5, 10) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.277533), abs=1e-6)
    assert wilson_interval(10, 10) == pytest.approx((0.722467, 1.0), abs=1e-6)
    assert wilson_interval(45, 50) == pytest.approx((0.786, 0.9565), abs=1e-3)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_summary_groups_quantiles_and_failures():
    def row(level, status, t, its, clearance=-1e-4):
        return {"level": level, "method": "PSM", "init": "single", "constr": "yes", "status": status, "total_s": t,
                "ipopt_iterations": its, "iterations": 3, "min_clearance_dense": clearance}  # fmt: skip

    rows = [row("position", "ok", float(t), 10 * t) for t in range(1, 10)]
    rows += [row("position", "time_limit", 30.0, 400), row("orientation", "error: ValueError: x", math.nan, math.nan)]
    position, orientation = summarise(rows)
    assert (position["runs"], position["ok"], position["success_rate"]) == (10, 9, 0.9)
    assert position["time_median_s"] == pytest.approx(5.5)  # 1..9 and 30
    assert position["time_p90_s"] == pytest.approx(9 + 0.1 * 21)
    assert position["failures"] == "time_limit:1"
    assert position["clearance_min_m"] == -1e-4
    assert (orientation["ok"], orientation["failures"]) == (0, "error:1")
    assert math.isnan(orientation["time_median_s"]) and math.isnan(orientation["clearance_median_m"])


def test_a_task_that_fails_on_a_cluster_is_a_row_and_the_study_goes_on(tmp_path, monkeypatch):
    """On a running scheduler (here an in-process cluster, so the patched task runs in its
    threads): the task that raises becomes an error row, the others finish."""
    distributed = pytest.importorskip("distributed")
    worlds = suite_worlds("columns", range(2))
    configs = [Config(world=w, init="single", level="position", constraints=True, method="psm") for w in worlds]

    def task(t):
        if t.config.world.endswith("s0"):
            raise RuntimeError("worker lost")
        return {"run_id": run_id(t.config), "status": "ok", "total_s": 1.0}

    monkeypatch.setattr(execution, "run_task", task)
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        rows = run_study(configs, worlds, out=tmp_path, scheduler=cluster.scheduler_address)
    assert [r["status"] for r in rows] == ["error: RuntimeError: worker lost", "ok"]
    assert rows[0]["family"] == "columns" and rows[0]["seed"] == 0
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 2
