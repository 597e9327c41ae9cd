"""A generated suite run serially and on a Dask LocalCluster: wall time and identical rows.

Runs the same study (suite worlds x guess levels x methods) ``--repeats`` times in this process
one run after another (``scheduler="serial"``) and as often on a ``LocalCluster`` of
``--workers`` single-threaded processes, alternating, each into its own fresh output directory,
all with the persistent compilation cache (warm from any earlier run). It reports the wall
times, the ratio of each pair and their median, and whether the rows of every repeat agree
once the wall-time columns are set aside. Runs are capped by an IPOPT iteration budget, which
ends a run at the same iterate anywhere; rows stopped by the wall-clock safety net are listed
apart (their last iterate depends on the machine's speed).

What the machine allows is measured first, without Dask: the first world's runs in one plain
process alone, then in two such processes at once. Their slowdown (two copies of our workload
side by side, against one) bounds the cluster's ratio from below at about slowdown / 2. The
CPU time the hypervisor steals (``/proc/stat``) is reported for every phase.

    python bench/bench_study.py [--suite columns] [--seeds 0:2] [--workers 2] [--repeats 3]
                                [--ipopt-budget 400] [--time-limit inf]
                                [--out bench/results/study_scaling.md]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import machine  # bench/, beside this script

from jaxtraj._output import to_json, write_text
from jaxtraj.ocp import RefinementSettings
from jaxtraj.uav import TIMING_COLUMNS, Config, run_study
from jaxtraj.worlds import parse_seeds, suite_worlds

LEVELS = ("position", "orientation", "angular_rate+control")
METHODS = ("psm", "psem")


def cpu_times() -> list[int]:
    """The machine's CPU time so far, in clock ticks: user, nice, system, idle, ..., steal."""
    return [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]


class Phase:
    """Wall time and stolen CPU time (s) of a block."""

    def __enter__(self) -> Phase:
        self.start, self.ticks = time.perf_counter(), cpu_times()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.start
        self.steal = (cpu_times()[7] - self.ticks[7]) / os.sysconf("SC_CLK_TCK")


def calibrate(args: argparse.Namespace, seed: int, scratch: Path, copies: int) -> Phase:
    """``copies`` plain processes of this script at once (no Dask), each running world
    ``seed``'s runs serially (``--serial-into``)."""
    argv = [sys.executable, __file__, "--suite", args.suite, "--seeds", f"{seed}:{seed + 1}",
            "--ipopt-budget", str(args.ipopt_budget), "--time-limit", str(args.time_limit)]  # fmt: skip
    with Phase() as phase:
        procs = [subprocess.Popen([*argv, "--serial-into", str(scratch / f"calibrate{copies}_{i}")])
                 for i in range(copies)]  # fmt: skip
        codes = [p.wait() for p in procs]
    if any(codes):
        raise SystemExit("a calibration process failed")
    return phase


def comparable(row: dict) -> str:
    return to_json({k: v for k, v in row.items() if k not in TIMING_COLUMNS}, indent=None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="columns")
    parser.add_argument("--seeds", default="0:2")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ipopt-budget", type=int, default=400)
    parser.add_argument("--time-limit", type=float, default=float("inf"))
    parser.add_argument("--out", type=Path, default=Path("bench/results/study_scaling.md"))
    parser.add_argument("--serial-into", type=Path, help=argparse.SUPPRESS)  # a calibration process
    args = parser.parse_args()
    worlds = suite_worlds(args.suite, parse_seeds(args.seeds))
    configs = [Config(world=w, init="single", level=lv, constraints=True, method=m)
               for w in worlds for lv in LEVELS for m in METHODS]  # fmt: skip
    settings = RefinementSettings(time_limit_s=args.time_limit, ipopt_budget=args.ipopt_budget)
    if args.serial_into is not None:
        run_study(configs, worlds, out=args.serial_into, settings=settings, scheduler="serial")
        return
    scratch = Path(tempfile.mkdtemp(prefix="bench_study_"))
    first_seed = parse_seeds(args.seeds)[0]
    phases: dict[str, list[Phase]] = {"serial": [], "local": []}
    rows: dict[str, list[list[dict]]] = {"serial": [], "local": []}
    try:
        one, two = (calibrate(args, first_seed, scratch, n) for n in (1, args.workers))
        print(f"calibration: one process {one.wall:.1f} s, {args.workers} at once {two.wall:.1f} s", flush=True)
        for repeat in range(args.repeats):
            # alternate the order, so that a drift of the machine's speed favours neither
            for scheduler in ("serial", "local") if repeat % 2 == 0 else ("local", "serial"):
                with Phase() as phase:
                    rows[scheduler].append(run_study(configs, worlds, out=scratch / f"{scheduler}{repeat}",
                                                     settings=settings, scheduler=scheduler,
                                                     workers=args.workers))  # fmt: skip
                phases[scheduler].append(phase)
                print(f"{repeat}: {scheduler} {phase.wall:.1f} s", flush=True)
    finally:
        shutil.rmtree(scratch)
    slowdown = two.wall / one.wall
    reference = rows["serial"][0]
    every = [rs for k in ("serial", "local") for rs in rows[k]]
    capped = sorted({r["run_id"] for rs in every for r in rs if r["status"] == "time_limit"})
    differ = sorted({a["run_id"] for rs in every for a, b in zip(reference, rs) if comparable(a) != comparable(b)})
    ok = sum(r["status"] == "ok" for r in reference)
    failed = [f"{r['run_id']} ({r['status']})" for r in reference if r["status"] != "ok"]
    ratios = [loc.wall / ser.wall for ser, loc in zip(phases["serial"], phases["local"])]
    busy = {k: [sum(r["total_s"] for r in rs) for rs in rows[k]] for k in rows}
    table = []
    for i, (ser, loc) in enumerate(zip(phases["serial"], phases["local"])):
        table.append(f"| {i + 1} | {ser.wall:.1f} | {loc.wall:.1f} | **{ratios[i]:.2f}** | "
                     f"{busy['local'][i] / busy['serial'][i]:.2f} | {ser.steal:.1f} / {loc.steal:.1f} |")  # fmt: skip
    text = "\n".join([
        "# A study serially and on a Dask LocalCluster",
        "",
        f"{time.strftime('%Y-%m-%d')}, {machine()}; "
        f"suite `{args.suite}` seeds {args.seeds} ({len(worlds)} worlds) x {', '.join(LEVELS)} x PSM, PSEM "
        f"= {len(configs)} runs; each capped at {args.ipopt_budget} IPOPT iterations (deterministic) and "
        f"{args.time_limit:g} s (safety net); persistent compilation cache on. The study ran "
        f"{args.repeats} times serially in this process and {args.repeats} times on a LocalCluster of "
        f"{args.workers} single-threaded workers, alternating.",
        "",
        "| repeat | serial wall (s) | LocalCluster wall (s) | ratio | per-run time, cluster / serial | "
        "CPU time stolen, serial / cluster (s) |",
        "|---|---|---|---|---|---|",
        *table,
        "",
        f"**Median ratio {statistics.median(ratios):.2f}** (min {min(ratios):.2f}, max {max(ratios):.2f}).",
        "",
        f"What the machine allowed, without Dask, just before: the {len(LEVELS) * len(METHODS)} runs of seed "
        f"{first_seed} took {one.wall:.1f} s in one plain process alone and {two.wall:.1f} s as {args.workers} "
        f"such processes at once ({one.steal:.1f} and {two.steal:.1f} s stolen): a slowdown of "
        f"{slowdown:.2f}x, so no schedule of these runs gets below a ratio of about "
        f"{slowdown / args.workers:.2f} then. This machine's speed drifts by up to 2x between minutes "
        "(a shared host), which is why the phases alternate and the ratio is a median.",
        "",
        f"Rows identical, timings aside, in all {len(every)} studies (serial and cluster, every repeat): "
        + ("**yes**" if not differ else f"**no** (differ: {', '.join(differ)})")
        + f". Runs ok: {ok} of {len(configs)}" + (f" (not ok: {', '.join(failed)})" if failed else "") + ". "
        f"Runs stopped by the time cap (any repeat): {len(capped)}" + (f" ({', '.join(capped)})" if capped else "")
        + ".",
        "",
        f"Regenerate: `.venv/bin/python bench/bench_study.py --seeds {args.seeds} --repeats {args.repeats}`",
        "",
    ])  # fmt: skip
    write_text(args.out, text)
    write_text(args.out.with_suffix(".json"),
               json.dumps({"wall_s": {k: [p.wall for p in v] for k, v in phases.items()}, "busy_s": busy,
                           "steal_s": {k: [p.steal for p in v] for k, v in phases.items()}, "ratios": ratios,
                           "identical": not differ, "runs": len(configs),
                           "calibration_s": {"one": one.wall, "two": two.wall}, "not_ok": failed}))  # fmt: skip
    print(text)


if __name__ == "__main__":
    main()
