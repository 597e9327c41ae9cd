"""Fixed-mesh NLP benchmark: compile vs solve time, IPOPT iterations, callback share.

Each solve is capped at 30 s of IPOPT wall time. Solves the paper's UAV problem on ``simple2``
and ``random_columns`` (guess: position
spline through the world's stored Lazy Theta* path) on PSM meshes of N = 15, 30, 60 points
and PSEM meshes of 4 x 15 and 8 x 15, each ``--repeats`` times in one process. The first
solve of a shape pays the JIT compilation; the later ones must recompile nothing (their
``compile_s`` is the cache lookup). Reported times are medians over the repeats.

    python bench/bench_nlp.py [--repeats 3] [--markdown out.md]
"""

from __future__ import annotations

import argparse
import statistics
import time

from _machine import machine  # bench/, beside this script

import jaxtraj as jt

MESHES = [("psm", jt.Mesh.single(15)), ("psm", jt.Mesh.single(30)), ("psm", jt.Mesh.single(60)),
          ("psem", jt.Mesh.uniform(4, 15)), ("psem", jt.Mesh.uniform(8, 15))]  # fmt: skip


def _mesh_label(mesh: jt.Mesh) -> str:
    return "x".join(map(str, mesh.points)) if mesh.n_segments == 1 else f"{mesh.n_segments}x{mesh.points[0]}"


def run(world_name: str, method: str, mesh: jt.Mesh, repeats: int) -> dict:
    world = jt.load_world(world_name)
    problem = jt.uav_problem(world)
    guess = jt.path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal)
    sols = [jt.solve(problem, mesh, guess, options={"max_wall_time": 30.0}) for _ in range(repeats)]
    first, rest = sols[0], sols[1:] or sols
    solve_s = statistics.median(s.timings.solve_s for s in rest)
    callback_s = statistics.median(s.timings.callback_s for s in rest)
    return {
        "world": world_name,
        "mesh": f"{method} {_mesh_label(mesh)}",
        "nodes": mesh.n_nodes,
        "status": "converged" if first.success else first.message.split(" (")[0].split(":")[0][:34],
        "iterations": first.iterations,
        "objective": first.objective,
        "compile_first_s": first.timings.compile_s,
        "compile_again_s": statistics.median(s.timings.compile_s for s in rest),
        "solve_s": solve_s,
        "ms_per_iteration": 1e3 * solve_s / max(first.iterations, 1),
        "callback_share": callback_s / solve_s,
    }


def markdown(rows: list[dict]) -> str:
    head = (
        "| world | mesh | nodes | status | iter | J | compile 1st [s] | compile again [s] | solve [s] "
        "| ms/iter | callbacks |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['world']} | {r['mesh']} | {r['nodes']} | {r['status']} | {r['iterations']} | {r['objective']:.4g} "
            f"| {r['compile_first_s']:.2f} | {r['compile_again_s']:.3f} | {r['solve_s']:.3f} "
            f"| {r['ms_per_iteration']:.1f} | {100 * r['callback_share']:.0f} % |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--markdown", help="also write the table to this file")
    args = parser.parse_args()
    start = time.perf_counter()
    rows = []
    for w in ("simple2", "random_columns"):
        for m, mesh in MESHES:
            rows.append(run(w, m, mesh, args.repeats))
            print(markdown(rows[-1:]).splitlines()[-1], flush=True)
    table = markdown(rows)
    info = f"{machine()}, repeats={args.repeats}"
    print(table)
    print(f"\n({info}; {time.perf_counter() - start:.0f} s in all)")
    if args.markdown:
        with open(args.markdown, "w") as fh:
            fh.write(table + f"\n\n({info})\n")


if __name__ == "__main__":
    main()
