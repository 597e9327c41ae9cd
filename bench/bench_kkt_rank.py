"""The rank of the NLP's equality rows near hover: why the KKT matrix goes singular with segments.

Builds the UAV NLP of ``--world`` on fixed meshes of K x 15 points from a path guess (``--guess``,
default the position guess; clipped), forms the Jacobian of its equality rows (defects and, for
K > 1, the duration ties) in the free variables, dense, and takes its singular values. At the
guess itself (the position guess's attitude is hover, ``q = [1, 0, 0, 0]``, and its rates are
zero at every node; the orientation guess tilts and turns), and at points tilted and spun
away from it: ``amp`` is added to ``q_x, q_y, q_z`` and ``10 amp`` rad/s to the
body rates at every free node, with normal noise (seeded).

Reported per mesh and amplitude: the rows and free variables, how many singular values lie
below 1e-9 of the largest (the rank deficiency), the smallest ``K + 1`` ones (the first and
the last of them), the next one, and the largest.

    python bench/bench_kkt_rank.py [--world random_columns] [--guess position] [--segments 1 3 6 12]
        [--out bench/results/kkt_rank.md]
"""

from __future__ import annotations  # noqa: I001 (jaxtraj first, below)

import jaxtraj as jt  # first: jaxtraj pins NumPy's BLAS kernels

import argparse
from pathlib import Path

import numpy as np

from jaxtraj._output import write_text
from jaxtraj.ocp import build_nlp, constrain, initial_point
from jaxtraj.uav import PATH_LEVELS
from _machine import machine  # bench/, beside this script

AMPLITUDES = (0.0, 1e-3, 1e-2, 1e-1)


def equality_jacobian(nlp, z_hat: np.ndarray) -> np.ndarray:
    """The equality rows' Jacobian in the free variables, dense ``(rows, free variables)``."""
    _, values = nlp.gradient_and_jacobian(z_hat)
    jac = np.zeros((nlp.n_constraints, nlp.n_variables))
    np.add.at(jac, (nlp.jacobian_rows, nlp.jacobian_cols), values)
    return jac[np.ix_(nlp.constraint_lower == nlp.constraint_upper, nlp.lower < nlp.upper)]


def away_from_hover(nlp, z_hat: np.ndarray, amp: float, rng: np.random.Generator) -> np.ndarray:
    """``z_hat`` with ``amp`` of noise on the free nodes' ``q_x, q_y, q_z`` and ``10 amp`` rad/s on their rates."""
    states, controls, breaks = nlp.unpack(z_hat)
    inner = slice(1, len(states) - 1)
    states[inner, 7:10] += amp * rng.standard_normal((len(states) - 2, 3))
    states[inner, 10:13] += 10 * amp * rng.standard_normal((len(states) - 2, 3))
    return nlp.pack(states, controls, breaks[1:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="random_columns")
    parser.add_argument("--guess", default="position", choices=PATH_LEVELS, help="path guess level (default position)")
    parser.add_argument("--segments", type=int, nargs="+", default=[1, 3, 6, 12])
    parser.add_argument("--out", type=Path, default=None, help="Markdown file to write")
    args = parser.parse_args()
    world = jt.load_world(args.world)
    problem = jt.uav_problem(world)
    path = world.cells_to_metres(world.lazy_theta_path_cells)
    guess = constrain(jt.path_guess(path, world.start, world.goal, level=args.guess), problem)
    rng = np.random.default_rng(0)
    lines = [
        "| K x 15 | rows x free variables | amp | deficiency | smallest K + 1 singular values | next | largest |",
        "|---|---|---|---|---|---|---|",
    ]
    for segments in args.segments:
        nlp = build_nlp(problem, jt.Mesh.uniform(segments, 15))
        z0 = initial_point(nlp, guess)
        for amp in AMPLITUDES:
            jac = equality_jacobian(nlp, away_from_hover(nlp, z0, amp, rng) if amp else z0)
            s = np.linalg.svd(jac, compute_uv=False)
            low = s[::-1]
            small = f"{low[0]:.1e} ... {low[segments]:.1e}"
            deficiency = int((s < 1e-9 * s[0]).sum())
            size = f"{jac.shape[0]} x {jac.shape[1]}"
            lines.append(
                f"| {segments} | {size} | {amp:g} | {deficiency} | {small} | {low[segments + 1]:.1e} | {s[0]:.0f} |"
            )
            print(lines[-1], flush=True)
    head = (
        f"# Rank of the equality rows near hover ({args.world}, {args.guess} guess)\n\n"
        f"`python bench/bench_kkt_rank.py --world {args.world} --guess {args.guess} "
        f"--segments {' '.join(map(str, args.segments))}`, "
        f"{machine()}. `amp`: noise added to `q_x, q_y, q_z` "
        "and 10 x that (rad/s) to the body rates at the free nodes; 0 is the guess itself. "
        "`deficiency`: singular values below 1e-9 of the largest.\n\n"
    )
    if args.out:
        write_text(args.out, head + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
