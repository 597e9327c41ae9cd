"""The two IPOPT backends on the same fixed-mesh NLPs: cyipopt (Ipopt 3.14.11, MUMPS 5.5.1) and
the fast backend (Ipopt's C interface on the casadi wheel's Ipopt 3.14.19, MUMPS 5.8.2 + METIS).

Each case is solved ``--repeats`` times per backend, alternating, from the position guess; the
table gives the IPOPT iterations, the objective, the median solve time and the time per IPOPT
iteration split into our callbacks and IPOPT's own work (linear algebra and the rest). Needs the
``fast`` extra (``pip install -e '.[fast]'``).

    python bench/bench_backends.py [--repeats 3] [--worlds simple2 random_columns] [--out bench/results/backends.md]
"""

from __future__ import annotations  # noqa: I001 (jaxtraj first, below)

import jaxtraj as jt  # first, as `jaxtraj plan` does: it pins NumPy's BLAS kernels and threads

import argparse
import datetime
import os
import statistics
import sys
from pathlib import Path

from _machine import machine  # bench/, beside this script

from jaxtraj.ocp import enable_compilation_cache, ipopt_backend

#: (segments, points per segment)
CASES = ((1, 15), (1, 30), (1, 60), (1, 90), (4, 15), (8, 15), (16, 15), (32, 15))


def solve_with(backend: str, problem, mesh, guess, options) -> jt.Solution:
    os.environ["JAXTRAJ_IPOPT"] = backend
    return jt.solve(problem, mesh, guess, options=options)


def split(solutions: list[jt.Solution]) -> tuple[float, float]:
    """Median ms per IPOPT iteration: our callbacks, IPOPT's own work."""
    ours = statistics.median(1e3 * s.timings.callback_s / max(s.iterations, 1) for s in solutions)
    own = statistics.median(1e3 * (s.timings.solve_s - s.timings.callback_s) / max(s.iterations, 1) for s in solutions)
    return ours, own


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--worlds", nargs="+", default=["simple2", "random_columns"])
    parser.add_argument("--time-limit", type=float, default=120.0, help="IPOPT wall-time cap per solve (s)")
    parser.add_argument("--out", type=Path, default=None, help="write the Markdown here too")
    args = parser.parse_args(argv)
    os.environ["JAXTRAJ_IPOPT"] = "fast"
    ipopt_backend()  # a one-line error where the fast backend is not installed
    enable_compilation_cache()
    options = {"max_wall_time": args.time_limit}
    lines = [
        "| world | mesh | backend | status | IPOPT its | J | solve [s] | ms/it: callbacks + IPOPT "
        "| fast/cyipopt solve |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    ratios = []
    for world_name in args.worlds:
        world = jt.load_world(world_name)
        problem = jt.uav_problem(world)
        guess = jt.path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal)
        for segments, points in CASES:
            mesh = jt.Mesh.uniform(segments, points)
            runs: dict[str, list[jt.Solution]] = {"cyipopt": [], "fast": []}
            for _ in range(args.repeats):
                for backend in runs:  # alternating, so that the host's drift falls on both
                    runs[backend].append(solve_with(backend, problem, mesh, guess, options))
            medians = {b: statistics.median(s.timings.solve_s for s in sols) for b, sols in runs.items()}
            ratio = medians["fast"] / medians["cyipopt"]
            ratios.append(ratio)
            label = f"psm {points}" if segments == 1 else f"psem {segments}x{points}"
            for backend, sols in runs.items():
                sol = sols[-1]
                ours, own = split(sols)
                status = "converged" if sol.success else sol.message.split(".")[0]
                lines.append(
                    f"| {world_name} | {label} | {backend} | {status} | {sol.iterations} | {sol.objective:.6g} "
                    f"| {medians[backend]:.3f} | {ours:.1f} + {own:.1f} | {ratio:.2f} |"
                )
            print(lines[-2], lines[-1], sep="\n", file=sys.stderr, flush=True)
    os.environ.pop("JAXTRAJ_IPOPT")
    text = "\n".join([
        "# IPOPT backends: cyipopt against Ipopt's C interface on the casadi wheel's library",
        "",
        f"`python bench/bench_backends.py --repeats {args.repeats}`, {datetime.date.today()}, {machine()}. "
        "Fixed meshes from the position guess, the same NLP and options (`jaxtraj.ocp.default_options`); "
        f"median of {args.repeats} solves per backend, alternating. `ms/it`: wall time per IPOPT iteration "
        "inside our callbacks, and the rest of the solve (IPOPT and MUMPS). The backends' Ipopt and MUMPS "
        "versions differ, so their iteration paths may differ too.",
        "",
        *lines,
        "",
        f"fast/cyipopt solve time: median {statistics.median(ratios):.2f}, range {min(ratios):.2f}-{max(ratios):.2f}.",
    ]) + "\n"  # fmt: skip
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
