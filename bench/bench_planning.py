"""Planning benchmark: Lazy Theta* and A* on the shipped worlds and on random grids.

Random grids: 100x100 and 500x500 cells (2D, 8-neighbourhood) and 100x100x30 (3D,
26-neighbourhood), 20 % blocked, start and goal at opposite corners. Median wall time of
``--repeats`` runs after one warm-up run (which loads the compiled search from numba's
disk cache), and the vertex expansions.

    python bench/bench_planning.py [--repeats 5]
"""

from __future__ import annotations  # noqa: I001 (jaxtraj first, below)

from jaxtraj.planning import GridMap, astar, lazy_theta_star, plan  # first: jaxtraj pins NumPy's BLAS kernels

import argparse
import statistics
import time

import numpy as np

from jaxtraj.worlds import available_worlds, load_world
from _machine import machine  # bench/, beside this script


def timed(fn, repeats):
    fn()  # warm-up
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for name in available_worlds():
        world = load_world(name)
        for algorithm in ("lazy-theta", "astar"):
            t, path = timed(lambda w=world, a=algorithm: plan(w, a), args.repeats)
            rows.append((name, "x".join(map(str, world.grid.shape)), algorithm, t, path.expansions, path.length_m, "m"))
    rng = np.random.default_rng(0)
    for shape in ((100, 100), (500, 500), (100, 100, 30)):
        blocked = rng.random(shape) < 0.2
        start, goal = (0,) * len(shape), tuple(n - 1 for n in shape)
        blocked[start] = blocked[goal] = False
        grid = GridMap(blocked)
        for label, search in (("lazy-theta", lazy_theta_star), ("astar", astar)):
            t, result = timed(lambda f=search, g=grid, s=start, e=goal: f(g, s, e), args.repeats)
            rows.append(
                ("random 20 %", "x".join(map(str, shape)), label, t, result.expansions, result.length_cells, "cells")
            )
    print("| world | grid | algorithm | median time [ms] | expansions | length |")
    print("|---|---|---|---|---|---|")
    for name, shape, algorithm, t, expansions, length, unit in rows:
        print(f"| {name} | {shape} | {algorithm} | {1e3 * t:.2f} | {expansions} | {length:.3f} {unit} |")
    print(f"\n({machine()}, median of {args.repeats} after a warm-up)")


if __name__ == "__main__":
    main()
