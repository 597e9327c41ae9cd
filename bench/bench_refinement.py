"""Refinement benchmark: the full pipeline (path, guess, mesh refinement) per configuration.

``plan_trajectory`` on ``simple2`` and ``random_columns`` with PSM and PSEM and the
``simple`` and ``position`` guesses (tolerance 1e-2, at most 10 iterations, a wall-clock cap
per run so a stuck configuration cannot hang the table; capped runs say so). All runs share
one process, so only the first pays the JIT compilation; ``--cold`` additionally times one
configuration in fresh processes without and with the persistent compilation cache.

    python bench/bench_refinement.py [--repeats 3] [--time-limit 60] [--cold]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import jaxtraj as jt
from jaxtraj.pipeline import plan_trajectory
from jaxtraj.refine import RefinementSettings

COLD_SNIPPET = """
import time, jaxtraj as jt
from jaxtraj.cache import enable_compilation_cache
from jaxtraj.pipeline import plan_trajectory
import sys
if sys.argv[1] != "-": enable_compilation_cache(sys.argv[1])
t = time.perf_counter()
r = plan_trajectory(jt.load_world("random_columns"), "psem", "position")
print(time.perf_counter() - t, r.time["compile_s"], r.success)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--cold", action="store_true")
    args = parser.parse_args()
    settings = RefinementSettings(time_limit_s=args.time_limit)
    print("| world | method | guess | status | iter | J | eps_a,max | points | obstacle viol | min clear [m] "
          "| path [s] | compile [s] | solve [s] | total [s] |")  # fmt: skip
    print("|" + "---|" * 14)
    for world_name in ("simple2", "random_columns"):
        world = jt.load_world(world_name)
        for method in ("psm", "psem"):
            for guess in ("simple", "position"):
                runs = [plan_trajectory(world, method, guess, settings=settings) for _ in range(args.repeats)]
                r = runs[-1]
                total = statistics.median(x.time["total_s"] for x in runs)
                status = "ok" if r.success else r.refinement.stop_reason
                m = r.measures
                print(
                    f"| {world_name} | {method} | {guess} | {status} | {r.refinement.iterations} | {m['criterion']:.4g} "
                    f"| {m['abs_error']:.2e} | {'+'.join(map(str, r.solution.mesh.points))} "
                    f"| {m['obstacle_violation']:.2e} | {m['min_clearance_dense']:.3f} | {r.time['path_s']:.3f} "
                    f"| {r.time['compile_s']:.2f} | {r.time['solve_s']:.2f} | {total:.2f} |",
                    flush=True,
                )
    print(f"\n({platform.machine()}, Python {platform.python_version()}, median of {args.repeats}; one process)")
    if args.cold:
        with tempfile.TemporaryDirectory() as cache:
            for label, where in (("cold, no cache", "-"), ("cold, filling cache", cache), ("new process, cache warm", cache)):
                t0 = time.perf_counter()
                out = subprocess.run([sys.executable, "-c", COLD_SNIPPET, where], capture_output=True, text=True, check=True)
                run_s, compile_s, ok = out.stdout.split()
                print(f"random_columns psem position, {label}: plan {float(run_s):.2f} s (compile {float(compile_s):.2f} s, "
                      f"success {ok}), process {time.perf_counter() - t0:.2f} s")  # fmt: skip


if __name__ == "__main__":
    main()
