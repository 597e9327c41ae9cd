"""Refinement benchmark: the full pipeline (path, guess, mesh refinement) per configuration.

``plan_trajectory`` (through :func:`jaxtraj.uav.run_config`) on ``simple2`` and
``random_columns`` with PSM and PSEM and the ``simple`` and ``position`` guesses
(tolerance 1e-2, at most 10 iterations, a wall-clock cap per run so a stuck configuration
cannot hang the table; capped runs say so). All runs share
one process, so only the first pays the JIT compilation; ``--cold`` additionally times one
configuration in fresh processes without and with the persistent compilation cache.

    python bench/bench_refinement.py [--repeats 3] [--time-limit 60] [--cold]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

from _machine import machine  # bench/, beside this script

from jaxtraj.ocp import RefinementSettings
from jaxtraj.uav import markdown_table, paper_grid, run_config

COLUMNS = ("world", "method", "level", "status", "iterations", "criterion", "abs_error", "points",
           "obstacle_violation", "min_clearance_dense", "compile_s", "solve_s", "total_s")  # fmt: skip

COLD_SNIPPET = """
import time, jaxtraj as jt
from jaxtraj.ocp._cache import enable_compilation_cache
from jaxtraj.uav._pipeline import plan_trajectory
import sys
if sys.argv[1] != "-": enable_compilation_cache(sys.argv[1])
t = time.perf_counter()
r = plan_trajectory(jt.load_world("random_columns"), method=jt.PSEM(), guess="position")
print(time.perf_counter() - t, r.time["compile_s"], r.success)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--cold", action="store_true")
    args = parser.parse_args()
    settings = RefinementSettings(time_limit_s=args.time_limit)
    configs = paper_grid(levels=("simple", "position"), inits=("single",), constraints=(True,))
    print("\n".join(markdown_table([], COLUMNS).splitlines()[:2]), flush=True)
    for config in configs:
        runs = [run_config(config, settings=settings)[0] for _ in range(args.repeats)]
        row = dict(runs[-1], total_s=statistics.median(r["total_s"] for r in runs))
        print(markdown_table([row], COLUMNS).splitlines()[-1], flush=True)
    print(f"\n({machine()}, median of {args.repeats}; one process)")
    if args.cold:
        with tempfile.TemporaryDirectory() as cache:
            for label, where in (
                ("cold, no cache", "-"),
                ("cold, filling cache", cache),
                ("new process, cache warm", cache),
            ):
                t0 = time.perf_counter()
                out = subprocess.run(
                    [sys.executable, "-c", COLD_SNIPPET, where], capture_output=True, text=True, check=True
                )
                run_s, compile_s, ok = out.stdout.split()
                print(
                    f"random_columns psem position, {label}: plan {float(run_s):.2f} s "
                    f"(compile {float(compile_s):.2f} s, success {ok}), process {time.perf_counter() - t0:.2f} s"
                )


if __name__ == "__main__":
    main()
