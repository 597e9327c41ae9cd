"""Start-up: the whole ``jaxtraj plan`` process, cold and warm, and the plan inside a process.

``jaxtraj plan --world random_columns --method psem --guess position`` as a fresh process
(``python -m jaxtraj``, timed from outside): **cold** with empty numba and XLA caches
(``NUMBA_CACHE_DIR`` and ``JAXTRAJ_CACHE_DIR`` pointed at new directories), **warm** with the
caches the cold run filled. Then the **in-process** plan: ``plan_trajectory`` again in a process
that has planned once. Each figure is the median of ``--repeats`` runs; the plan's own split
(path, compile, solve, from its JSON report) is the median run's.

``--checkouts A B ...`` runs the same measurements from other checkouts of jaxtraj (each
process's working directory is the checkout, so ``python -m jaxtraj`` imports its code),
alternating between them run by run, so that a comparison sees the same host speed.

    python bench/bench_startup.py [--repeats 5] [--checkouts . /tmp/old-checkout]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import machine  # bench/, beside this script

PLAN = ["plan", "--world", "random_columns", "--method", "psem", "--guess", "position", "--quiet"]

IN_PROCESS = """
import sys, time
import jaxtraj as jt
world = jt.load_world("random_columns")
jt.plan_trajectory(world, method=jt.PSEM(), guess="position")
t = time.perf_counter()
result = jt.plan_trajectory(world, method=jt.PSEM(), guess="position")
print(time.perf_counter() - t, result.success)
"""


def with_caches(caches: Path) -> dict[str, str]:
    """This process's environment with the numba and XLA caches under ``caches``."""
    return dict(os.environ, NUMBA_CACHE_DIR=str(caches / "numba"), JAXTRAJ_CACHE_DIR=str(caches / "xla"))


def plan_process(checkout: Path, caches: Path, report: Path) -> dict:
    """One ``jaxtraj plan`` process in ``checkout`` with its caches under ``caches``."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "jaxtraj", *PLAN, "--json", str(report)], cwd=checkout,
                   env=with_caches(caches), check=True, capture_output=True)  # fmt: skip
    wall = time.perf_counter() - start
    done = json.loads(report.read_text())
    return {"process_s": wall, **done["time"], "success": done["success"]}


def in_process(checkout: Path, caches: Path) -> float:
    """The second plan in one process (its first compiled or loaded the kernels)."""
    code = "from jaxtraj.ocp import enable_compilation_cache; enable_compilation_cache()\n" + IN_PROCESS
    out = subprocess.run([sys.executable, "-c", code], cwd=checkout, env=with_caches(caches), check=True,
                         capture_output=True, text=True).stdout.split()  # fmt: skip
    if out[1] != "True":
        raise RuntimeError(f"the in-process plan in {checkout} did not succeed")
    return float(out[0])


def listed(seconds: list[float]) -> str:
    return ", ".join(f"{x:.2f}" for x in seconds)


def median_run(runs: list[dict]) -> dict:
    return sorted(runs, key=lambda r: r["process_s"])[len(runs) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--checkouts", nargs="+", type=Path, default=[Path(__file__).resolve().parents[1]])
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    checkouts = [c.resolve() for c in args.checkouts]
    for c in checkouts:
        if not (c / "jaxtraj" / "__init__.py").is_file():
            parser.error(f"{c} is not a jaxtraj checkout (no jaxtraj/__init__.py)")
    runs: dict[Path, dict[str, list]] = {c: {"cold": [], "warm": [], "in_process": []} for c in checkouts}
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "plan.json"
        for k in range(args.repeats):
            for i, c in enumerate(checkouts):
                caches = Path(tmp) / f"{i}-{k}"
                runs[c]["cold"].append(plan_process(c, caches, report))
                runs[c]["warm"].append(plan_process(c, caches, report))
                runs[c]["in_process"].append(in_process(c, caches))
    print("| checkout | process | median [s] | runs [s] | plan's path / compile / solve / total [s] (median run) |")
    print("|---|---|---|---|---|")
    for c in checkouts:
        for kind in ("cold", "warm"):
            seconds = [r["process_s"] for r in runs[c][kind]]
            m = median_run(runs[c][kind])
            split = " / ".join(f"{m[k]:.2f}" for k in ("path_s", "compile_s", "solve_s", "total_s"))
            print(f"| {c.name} | {kind} | {statistics.median(seconds):.2f} | {listed(seconds)} | {split} |")
        seconds = runs[c]["in_process"]
        print(f"| {c.name} | in-process plan | {statistics.median(seconds):.2f} | {listed(seconds)} | |")
    print(f"\n({machine()}; `jaxtraj {' '.join(PLAN)}`; median of {args.repeats}, checkouts alternating run by run)")


if __name__ == "__main__":
    main()
