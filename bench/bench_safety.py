"""The cost of safety: check rows between the nodes against constraints at the nodes only.

For each world and method, the full pipeline from the position guess three ways:

* ``node-only``: obstacle rows at the nodes only (``check_points=False``), time weight 0.05;
  a run whose dense trajectory collides ends with ``collision``;
* ``checks``: the default, check rows added where the dense check finds the trajectory near a
  keep-out zone, time weight 0.05;
* ``checks, rho=0``: the same on the paper's problem (no time weight), for the criterion change
  the time weight makes.

Columns: stop reason, refinement iterations, IPOPT iterations summed over them, solve time
summed (s), obstacle rows at the nodes and check rows of the last NLP, the dense clearance at
200 samples per node interval (m), the criterion J and t_f. Medians of ``--repeats`` runs for
the times (the other columns are deterministic on one machine).

    python bench/bench_safety.py [--repeats 3] [--out bench/results/safety.md]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from _machine import machine  # bench/, beside this script

import jaxtraj as jt
from jaxtraj.ocp import RefinementSettings, method_named
from jaxtraj.uav import markdown_table, plan_trajectory

VARIANTS = {"node-only": (False, 0.05), "checks": (True, 0.05), "checks, rho=0": (True, 0.0)}
COLUMNS = ("world", "method", "variant", "status", "iterations", "ipopt_iterations", "solve_s", "path_rows",
           "check_rows", "min_clearance_dense", "criterion", "tf")  # fmt: skip


def run(world, method: str, variant: str, repeats: int) -> dict:
    check_points, rho = VARIANTS[variant]
    settings = RefinementSettings(check_points=check_points, time_limit_s=120)
    times = []
    for _ in range(repeats):
        result = plan_trajectory(
            world, method=method_named(method), guess="position", settings=settings, time_weight=rho
        )
        times.append(result.time["solve_s"])
    history, m = result.refinement.history, result.measures
    return {
        "world": world.name, "method": method.upper(), "variant": variant,
        "status": "ok" if result.success else result.refinement.stop_reason,
        "iterations": len(history), "ipopt_iterations": sum(r.nlp_iterations for r in history),
        "solve_s": statistics.median(times), "path_rows": m["path_rows"], "check_rows": m["check_rows"],
        "min_clearance_dense": m["min_clearance_dense"], "criterion": m["criterion"], "tf": result.solution.tf,
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "safety.md")
    args = parser.parse_args()
    rows = []
    for name in ("simple2", "random_columns"):
        world = jt.load_world(name)
        for method in ("psm", "psem"):
            for variant in VARIANTS:
                rows.append(run(world, method, variant, args.repeats))
                print(rows[-1], flush=True)
    text = (
        f"# Cost of safety\n\n{machine()}, median of {args.repeats} runs "
        f"(solve_s), position guess, tolerance 1e-2, at most 10 iterations.\n\n{markdown_table(rows, COLUMNS)}\n"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
