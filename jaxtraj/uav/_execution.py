"""Where a study's runs execute: in this process, on a Dask ``LocalCluster``, or on a running
Dask scheduler; rows stream to disk as runs finish, and an interrupted study resumes.

:func:`run_study` takes the grid (:class:`~jaxtraj.uav.Config` cells) and the worlds' JSON
content (shipped or generated, :mod:`jaxtraj.worlds._generate`) and runs every cell once:

* **A task is one run** (:func:`run_task`): the world is built from its content in the worker,
  so a remote worker needs jaxtraj but no files. A run that raises is a row with
  ``status = "error: ..."`` (:func:`jaxtraj.uav.run_config`); a task that fails on its worker
  is a row ``error: <exception>`` too, and the study goes on. ``settings.ipopt_budget`` caps
  each run at the same iterate on any machine, ``settings.time_limit_s`` by the wall clock.
* **Streaming and resume.** Each finished row is appended to ``runs.jsonl`` in the output
  directory at once (one JSON object per line, flushed). A later :func:`run_study` on the same
  directory keeps the rows there, except ``interrupted`` ones, and runs only the rest.
  ``study.json`` records the settings; a directory holding a study with other settings is
  refused (one line) rather than mixed.
* **Same answers everywhere.** Every run builds its own problem from the same data and the
  kernels are pure, so a row does not depend on where or in which order it runs: serially,
  on 2 local workers or on a remote cluster the rows are identical, timings aside (the test
  suite checks it). The exception is a run stopped by its wall-clock cap, whose last iterate
  depends on the machine's speed; the IPOPT budget has no such exception.
* **Workers.** The default ``LocalCluster`` has one single-threaded worker process per core
  (BLAS and OpenMP pinned to 1 thread, as :mod:`jaxtraj._floating_point` pins BLAS in every
  jaxtraj process, so that workers and a serial run round alike). Each worker
  compiles the kernels once per problem shape and keeps them for its later runs, and loads
  and fills the persistent compilation cache (``cache_dir``, default
  :func:`jaxtraj.ocp.default_cache_dir`; ``False``: none) that all local workers share.
* **Worker overhead.** Dask's statistical profiler and its 20 ms housekeeping ticks take the
  GIL from the run on every tick; the ``LocalCluster`` turns the first off and slows the
  second (:data:`WORKER_CONFIG`). Workers of a running scheduler keep their own
  configuration: set the same keys there (README, "Studies on a Dask cluster").
* **Without Dask** (``pip install -e '.[scale]'`` adds it), ``scheduler="serial"`` runs in this
  process, with the same rows.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

from .. import _interrupt
from .._output import to_json, write_text
from ..ocp import RefinementSettings
from ..worlds import world_from_dict
from ._problem import DEFAULT_TIME_WEIGHT
from ._study import COLUMNS, Config, base_row, error_status, run_config

__all__ = ["RUN_COLUMNS", "TIMING_COLUMNS", "StudyTask", "dask_available", "run_id", "run_study", "run_task"]

#: the tidy table's columns: the run's identity, the world's family and seed, then the measures
RUN_COLUMNS = ("run_id", "family", "seed", *COLUMNS)
#: columns that differ from run to run of the same cell (wall times)
TIMING_COLUMNS = ("total_s", "compile_s", "solve_s")
#: how often (s) the Dask loop looks for a stop request while it waits for runs
POLL_S = 0.5
#: environment of local Dask workers: one BLAS / OpenMP thread each
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Dask configuration of local workers: no statistical profiler (it samples every thread's
#: stack every 10 ms under the GIL, which our Python-driven IPOPT loop pays for), and the event
#: loop's housekeeping ticks at 1 s rather than 20 ms. Measured together on 12 runs on 2
#: workers: 158-159 s of machine CPU time against 171-190 s with Dask's defaults (the same
#: runs take 141 s serially). Dotted keys: the nanny merges this dictionary shallowly into
#: the whole configuration before the worker sets it
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def run_id(config: Config) -> str:
    """A cell's identity in the streamed rows: ``world/init/level/constr/method``."""
    return "/".join([config.world, config.init, config.level, "constr" if config.constraints else "raw",
                     config.method])  # fmt: skip


@dataclass(frozen=True)
class StudyTask:
    """One run as shipped to a worker: the cell, its world's JSON content and the settings."""

    config: Config
    world: Mapping[str, Any]
    settings: RefinementSettings
    time_weight: float
    cache_dir: str | None


_cache_enabled: set[str] = set()


def run_task(task: StudyTask) -> dict:
    """Run one task (in a worker or in-process) and return its row (:data:`RUN_COLUMNS`)."""
    if task.cache_dir is not None and task.cache_dir not in _cache_enabled:
        from ..ocp import enable_compilation_cache

        enable_compilation_cache(task.cache_dir)
        _cache_enabled.add(task.cache_dir)
    start = time.perf_counter()
    try:
        world = world_from_dict(dict(task.world), task.config.world)
    except ValueError as exc:
        row = base_row(task.config, error_status(exc), time.perf_counter() - start)
    else:
        row, _ = run_config(task.config, settings=task.settings, world=world, time_weight=task.time_weight)
    return {**_identity(task), **row}


def _identity(task: StudyTask) -> dict:
    """The first columns of a task's row: run id, and the family and seed of a generated world."""
    generator = task.world.get("generator", {})
    return {"run_id": run_id(task.config), "family": generator.get("family", ""), "seed": generator.get("seed", "")}


def dask_available() -> bool:
    """Whether ``dask.distributed`` can be imported (the ``scale`` extra)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def _manifest(configs: Sequence[Config], settings: RefinementSettings, time_weight: float) -> dict:
    return {"settings": asdict(settings), "time_weight": time_weight, "runs": [run_id(c) for c in configs]}


def _read_rows(path: Path) -> list[dict]:
    """The rows streamed to ``path`` so far; a line cut short by a crash is skipped."""
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return rows


def _floats(row: dict) -> dict:
    """A row read back from JSON: ``null`` measures become NaN again, as run_config writes them."""
    return {k: float("nan") if v is None else v for k, v in row.items()}


def _prepare(out: Path, configs: Sequence[Config], settings: RefinementSettings, time_weight: float) -> dict[str, dict]:
    """Check or write ``study.json``; the finished rows of an earlier run of the same study, by run id."""
    manifest = _manifest(configs, settings, time_weight)
    path = out / "study.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old.get("settings") != json.loads(to_json(manifest["settings"])) or old.get("time_weight") != time_weight:
            raise ValueError(f"{out} holds a study with other settings (its study.json); use another output "
                             "directory or delete it")  # fmt: skip
    wanted = set(manifest["runs"])
    done = {r["run_id"]: _floats(r) for r in _read_rows(out / "runs.jsonl")}
    done = {k: r for k, r in done.items() if k in wanted and r.get("status") != "interrupted"}
    write_text(path, to_json(manifest))
    return done


class _Stream:
    """Appends rows to ``runs.jsonl`` as they finish, and reports progress
    (:class:`jaxtraj._progress.Progress`: a bar on a terminal, a line per run otherwise)."""

    def __init__(self, out: Path, total: int, initial: int, failures: int, progress: bool) -> None:
        self.file = (out / "runs.jsonl").open("a")
        self.progress = None
        if progress:
            from .._progress import Progress

            self.progress = Progress(total, desc="study", unit="run", initial=initial, failures=failures)

    def __call__(self, row: dict) -> None:
        with _interrupt.writing():
            self.file.write(to_json(row, indent=None) + "\n")
            self.file.flush()
        if self.progress is not None:
            self.progress.step(failed=row["status"] != "ok", label=f"{row['run_id']}: {row['status']}")

    def close(self) -> None:
        self.file.close()
        if self.progress is not None:
            self.progress.close()


def _run_serial(tasks: Sequence[StudyTask], emit: Callable[[dict], None]) -> None:
    for task in tasks:
        if _interrupt.requested():
            return
        emit(run_task(task))


def _local_cluster(workers: int | None = None):
    """A Dask ``LocalCluster`` of ``workers`` (default: one per core) single-threaded worker
    processes, with :data:`WORKER_ENV` and :data:`WORKER_CONFIG` and no dashboard."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                        dashboard_address=None,  # pyright: ignore[reportArgumentType]  (None: no dashboard)
                        env=WORKER_ENV, config=WORKER_CONFIG)  # fmt: skip


def _run_dask(tasks: Sequence[StudyTask], emit: Callable[[dict], None], scheduler: str, workers: int | None) -> None:
    from distributed import Client, wait

    cluster = _local_cluster(workers) if scheduler == "local" else None
    client = Client(cluster if cluster is not None else scheduler)
    try:
        # longest first, as far as is known beforehand: a PSM run costs about twice a PSEM run
        # (bench/results/study_columns), so the last runs on the workers are the short ones
        futures = {client.submit(run_task, t, pure=False, retries=0, priority=int(t.config.method == "psm")): t
                   for t in tasks}  # fmt: skip
        pending = set(futures)
        while pending and not _interrupt.requested():  # a Ctrl-C is seen within POLL_S
            try:
                # a synchronous client's wait returns (done, not_done); its annotation says coroutine
                done, pending = cast(Any, wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED"))
            except TimeoutError:
                continue
            for future in done:
                try:
                    row = future.result()
                except Exception as exc:  # a lost worker: the run is a row, the study goes on
                    task = futures[future]
                    row = {**_identity(task), **base_row(task.config, error_status(exc), float("nan"))}
                emit(row)
        client.cancel(list(pending))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_study(
    configs: Sequence[Config],
    worlds: Mapping[str, Mapping[str, Any]],
    *,
    out: str | Path,
    settings: RefinementSettings = RefinementSettings(),
    time_weight: float = DEFAULT_TIME_WEIGHT,
    scheduler: str = "local",
    workers: int | None = None,
    cache_dir: str | Path | None | bool = None,
    progress: bool = False,
) -> list[dict]:
    """Run every cell of ``configs`` once (see the module docstring) and return the rows in the
    order of ``configs``; after a requested stop (Ctrl-C) only the finished ones.

    Args:
        configs: the cells; each ``config.world`` must be a key of ``worlds``.
        worlds: world name -> JSON content (:func:`jaxtraj.worlds.generate_world`, or a
            shipped world's file read as JSON).
        out: output directory: ``study.json``, the streamed ``runs.jsonl``.
        settings: as :func:`jaxtraj.uav.run_config`, for every run.
        time_weight: as :func:`jaxtraj.uav.run_config`, for every run.
        scheduler: ``"serial"`` (in this process), ``"local"`` (a ``LocalCluster`` started and
            stopped here) or the address of a running scheduler (``"tcp://host:8786"``).
        workers: processes of the ``LocalCluster`` (default: one per core).
        cache_dir: persistent compilation cache of the workers; ``None``: the default directory,
            ``False``: none.
        progress: show completed/total, ETA and failures so far on stderr (a tqdm bar on a terminal,
            a line per run otherwise).

    Raises:
        ValueError: a cell whose world is not given, duplicate cells, an unusable ``out``, a
            ``scheduler`` that needs Dask when it is not installed; all before any run.
    """
    ids = [run_id(c) for c in configs]
    if len(set(ids)) != len(ids):
        raise ValueError("the study lists a run twice")
    missing = sorted({c.world for c in configs} - set(worlds))
    if missing:
        raise ValueError(f"no world content for {missing}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if scheduler != "serial" and not dask_available():
        raise ValueError("a Dask scheduler needs dask.distributed: pip install -e '.[scale]', or run serially")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output {out} is a file, not a directory")
    out.mkdir(parents=True, exist_ok=True)
    done = _prepare(out, configs, settings, time_weight)
    if cache_dir is None:
        from ..ocp import default_cache_dir

        cache_dir = default_cache_dir()
    cache = None if cache_dir is False else str(cache_dir)
    tasks = [StudyTask(c, worlds[c.world], settings, time_weight, cache) for c in configs if run_id(c) not in done]
    failures = sum(r["status"] != "ok" for r in done.values())
    stream = _Stream(out, len(configs), len(done), failures, progress)
    rows = dict(done)

    def emit(row: dict) -> None:
        stream(row)
        rows[row["run_id"]] = row

    try:
        if tasks and scheduler == "serial":
            _run_serial(tasks, emit)
        elif tasks:
            _run_dask(tasks, emit, scheduler, workers)
    finally:
        stream.close()
    return [rows[i] for i in ids if i in rows]
