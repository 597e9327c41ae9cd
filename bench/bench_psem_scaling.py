"""PSEM scaling: time per IPOPT iteration against the number of segments, with the default options.

Fixed-mesh solves of K segments of 15 points (K = 3, 6, 12, 24, 48, 96 by default) on simple2
and random_columns from the position guess (clipped into the bounds), each capped at
``--max-iter`` IPOPT iterations and ``--time-limit`` s of IPOPT wall time. Each solve runs in a
subprocess with a hard timeout (a single late iteration can take minutes where MUMPS storms on
delayed pivots, as it did under IPOPT's default scaling, ``mumps_scaling = 77``; IPOPT checks its
wall-time cap only between iterations), streaming every
iteration's elapsed time, so a killed solve still reports the iterations it finished.

Reported per solve: iterations done, time per iteration (mean, and over the first 10), the
slowest iteration, and the status. The exponent ``p`` is the least-squares fit of
``log(s per iteration) = p log K + c`` over the sizes of each world; ``worst / fit`` is the
largest ratio of a size's time per iteration to the fitted line.

    python bench/bench_psem_scaling.py [--segments 3 6 12 24 48 96] [--max-iter 30]
        [--time-limit 120] [--markdown out.md] [--plot out.png]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _machine import machine  # bench/, beside this script

CHILD = """
import json, sys, time
import jaxtraj as jt
from jaxtraj.ocp import constrain
world_name, segments, max_iter, limit = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
world = jt.load_world(world_name)
problem = jt.uav_problem(world)
path = world.cells_to_metres(world.lazy_theta_path_cells)
guess = constrain(jt.path_guess(path, world.start, world.goal, level="position"), problem)
mesh = jt.Mesh.uniform(segments, 15)
jt.solve(problem, jt.Mesh.uniform(2, 15), guess, options={"max_iter": 1})  # compile outside the timing
def monitor(it):
    print(json.dumps({"iteration": it.iteration, "elapsed_s": it.elapsed_s}), flush=True)
sol = jt.solve(problem, mesh, guess, options={"max_iter": max_iter, "max_wall_time": limit}, monitor=monitor)
stats = sol.stats
status = "converged" if sol.success else sol.message.split(" (")[0][:40]
print(json.dumps({"done": True, "status": status, "success": sol.success,
                  "iterations": sol.iterations, "solve_s": stats["solve_s"], "variables": stats["variables"]}),
      flush=True)
"""


def run(world: str, segments: int, max_iter: int, limit: float) -> dict:
    """One solve in a subprocess, killed ``limit + 120`` s after it starts."""
    argv = [sys.executable, "-c", CHILD, world, str(segments), str(max_iter), str(limit)]
    start = time.perf_counter()
    try:
        out = subprocess.run(argv, capture_output=True, text=True, timeout=limit + 120).stdout
        killed = False
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        killed = True
    lines = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    elapsed = [r["elapsed_s"] for r in lines if "iteration" in r]
    done = next((r for r in lines if r.get("done")), {})
    steps = np.diff(elapsed) if len(elapsed) > 1 else np.zeros(0)
    return {
        "world": world,
        "segments": segments,
        "variables": done.get("variables", ""),
        "status": "killed" if killed else done.get("status", "no result"),
        "iterations": len(steps),
        "s_per_iteration": float(steps.mean()) if steps.size else math.nan,
        "first10_s_per_iteration": float(steps[:10].mean()) if steps.size else math.nan,
        "slowest_iteration_s": float(steps.max()) if steps.size else math.nan,
        "wall_s": time.perf_counter() - start,
    }


def fit(rows: list[dict], key: str) -> tuple[float, float]:
    """Exponent ``p`` of ``key ~ K^p`` and the largest ratio of a size to the fitted line."""
    k = np.log([r["segments"] for r in rows])
    y = np.log([r[key] for r in rows])
    p, c = np.polyfit(k, y, 1)
    return float(p), float(np.exp(y - (p * k + c)).max())


def markdown(rows: list[dict], fits: dict) -> str:
    head = "| world | K | variables | status | iterations | s/iteration | first 10: s/iteration | slowest [s] |"
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        lines.append(
            f"| {r['world']} | {r['segments']} | {r['variables']} | {r['status']} | {r['iterations']} "
            f"| {r['s_per_iteration']:.3f} | {r['first10_s_per_iteration']:.3f} | {r['slowest_iteration_s']:.2f} |"
        )
    lines.append("")
    for world, (p_all, worst_all, p_10, worst_10) in fits.items():
        lines.append(
            f"- {world}: exponent {p_all:.2f} (worst size {worst_all:.2f}x the fit) over all iterations; "
            f"{p_10:.2f} ({worst_10:.2f}x) over the first 10"
        )
    return "\n".join(lines)


def plot(rows: list[dict], fits: dict, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    for world in fits:
        sel = [r for r in rows if r["world"] == world]
        k = np.array([r["segments"] for r in sel])
        ax.loglog(k, [r["s_per_iteration"] for r in sel], "o-", label=f"{world}: all iterations")
        ax.loglog(k, [r["first10_s_per_iteration"] for r in sel], "s--", label=f"{world}: first 10")
    k = np.array(sorted({r["segments"] for r in rows}))
    ax.loglog(k, 0.01 * k, ":", color="grey", label="linear")
    ax.set_xlabel("segments K (15 points each)")
    ax.set_ylabel("s per IPOPT iteration")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", nargs="+", default=["simple2", "random_columns"])
    parser.add_argument("--segments", nargs="+", type=int, default=[3, 6, 12, 24, 48, 96])
    parser.add_argument("--max-iter", type=int, default=30)
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--markdown", type=Path)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plot", type=Path)
    args = parser.parse_args()
    if len(set(args.segments)) < 2 or min(args.segments) < 1:
        parser.error("--segments needs at least two different sizes >= 1 to fit an exponent")
    rows = []
    for world in args.worlds:
        for k in args.segments:
            rows.append(run(world, k, args.max_iter, args.time_limit))
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    fits = {}
    for world in args.worlds:
        sel = [r for r in rows if r["world"] == world and r["iterations"] > 0]
        fits[world] = (*fit(sel, "s_per_iteration"), *fit(sel, "first10_s_per_iteration"))
    text = markdown(rows, fits)
    print(f"({machine()}; max_iter {args.max_iter}, "
          f"{args.time_limit:g} s cap per solve)\n\n{text}")  # fmt: skip
    if args.markdown:
        args.markdown.write_text(text + "\n")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "fits": fits}, indent=1) + "\n")
    if args.plot:
        plot(rows, fits, args.plot)


if __name__ == "__main__":
    main()
