"""A generated suite run serially and on a Dask LocalCluster: wall time and identical rows.

Runs the same study (suite worlds x guess levels x methods) twice, in this process one run after
another (``scheduler="serial"``) and on a ``LocalCluster`` of ``--workers`` single-threaded
processes, each into its own fresh output directory, both with the persistent compilation cache
(warm from any earlier run). It reports both wall times, their ratio, and whether the rows agree
once the wall-time columns are set aside. Runs are capped by an IPOPT iteration budget, which
ends a run at the same iterate anywhere; rows stopped by the wall-clock safety net are listed
apart (their last iterate depends on the machine's speed).

    python bench/bench_study.py [--suite columns] [--seeds 0:8] [--workers 2] [--ipopt-budget 400]
                                [--time-limit inf] [--out bench/results/study_scaling.md]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from jaxtraj._output import to_json, write_text
from jaxtraj.ocp import RefinementSettings
from jaxtraj.uav import TIMING_COLUMNS, Config, run_study
from jaxtraj.worlds import parse_seeds, suite_worlds

LEVELS = ("position", "orientation", "angular_rate+control")
METHODS = ("psm", "psem")


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def comparable(row: dict) -> str:
    return to_json({k: v for k, v in row.items() if k not in TIMING_COLUMNS}, indent=None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="columns")
    parser.add_argument("--seeds", default="0:8")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ipopt-budget", type=int, default=400)
    parser.add_argument("--time-limit", type=float, default=float("inf"))
    parser.add_argument("--out", type=Path, default=Path("bench/results/study_scaling.md"))
    args = parser.parse_args()
    worlds = suite_worlds(args.suite, parse_seeds(args.seeds))
    configs = [Config(world=w, init="single", level=lv, constraints=True, method=m)
               for w in worlds for lv in LEVELS for m in METHODS]  # fmt: skip
    settings = RefinementSettings(time_limit_s=args.time_limit, ipopt_budget=args.ipopt_budget)
    scratch = Path(tempfile.mkdtemp(prefix="bench_study_"))
    walls, rows = {}, {}
    try:
        for scheduler in ("serial", "local"):
            start = time.perf_counter()
            rows[scheduler] = run_study(configs, worlds, out=scratch / scheduler, settings=settings,
                                        scheduler=scheduler, workers=args.workers)  # fmt: skip
            walls[scheduler] = time.perf_counter() - start
            print(f"{scheduler}: {walls[scheduler]:.1f} s", flush=True)
    finally:
        shutil.rmtree(scratch)
    capped = [r["run_id"] for rs in rows.values() for r in rs if r["status"] == "time_limit"]
    same = [comparable(a) == comparable(b) for a, b in zip(rows["serial"], rows["local"])]
    differ = [a["run_id"] for a, b, s in zip(rows["serial"], rows["local"], same) if not s]
    ok = sum(r["status"] == "ok" for r in rows["serial"])
    busy = {k: sum(r["total_s"] for r in rs) for k, rs in rows.items()}
    text = "\n".join([
        "# A study serially and on a Dask LocalCluster",
        "",
        f"{time.strftime('%Y-%m-%d')}, {cpu_model()} ({platform.machine()}, {os.cpu_count()} cores), "
        f"Python {platform.python_version()}; "
        f"suite `{args.suite}` seeds {args.seeds} ({len(worlds)} worlds) x {', '.join(LEVELS)} x PSM, PSEM "
        f"= {len(configs)} runs; each capped at {args.ipopt_budget} IPOPT iterations (deterministic) and "
        f"{args.time_limit:g} s (safety net); persistent compilation cache on.",
        "",
        "| run | wall time (s) | ratio to serial | sum of the runs' own times (s) |",
        "|---|---|---|---|",
        f"| serial, in-process | {walls['serial']:.1f} | 1.00 | {busy['serial']:.1f} |",
        f"| LocalCluster, {args.workers} single-threaded workers | {walls['local']:.1f} | "
        f"{walls['local'] / walls['serial']:.2f} | {busy['local']:.1f} |",
        "",
        f"On the cluster the runs take {busy['local'] / busy['serial']:.2f}x their serial time each (two "
        f"processes share the machine); its workers were busy {busy['local'] / (args.workers * walls['local']):.0%} "
        "of the wall time (the rest: start-up and the tail, where one worker has no run left).",
        "",
        f"Rows identical, timings aside: **{sum(same)} of {len(same)}**"
        + (f" (differ: {', '.join(differ)})" if differ else "") + f". Runs ok: {ok} of {len(configs)}. "
        f"Runs stopped by the time cap (either run): {len(set(capped))}"
        + (f" ({', '.join(sorted(set(capped)))})" if capped else "") + ".",
        "",
        "Regenerate: `.venv/bin/python bench/bench_study.py --seeds " + args.seeds + "`",
        "",
    ])  # fmt: skip
    write_text(args.out, text)
    write_text(args.out.with_suffix(".json"),
               json.dumps({"wall_s": walls, "busy_s": busy, "identical": sum(same), "runs": len(same)}))  # fmt: skip
    print(text)


if __name__ == "__main__":
    main()
