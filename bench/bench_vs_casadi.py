"""jaxtraj against CasADi + IPOPT on the same fixed-mesh NLP.

For each case the NLP is transcribed once by jaxtraj; CasADi then rebuilds *the same* NLP
symbolically — same scaled variables ``z_hat``, same differentiation matrices, quadrature
weights, break-time map, bounds, constraint order and time rows, the UAV dynamics,
criterion with the time weight and scaled obstacle rows re-written in CasADi SX — and both start
IPOPT from the same point (the position guess through the world's stored Lazy Theta* path, or
with ``--guess simple`` the simple guess on 15 and 30 points) with the same options
(:func:`jaxtraj.ocp.default_options`, MUMPS). CasADi's functions are expanded to SX
(``expand=True``, its fastest interpreted mode) and it computes its own exact Hessian.

Reported per case: IPOPT status, iterations, objective and solve wall time of both, their
ratio, where each solver's time per IPOPT iteration goes (its NLP functions — our callbacks'
wall time, CasADi's ``t_wall_nlp_*`` statistics — against the rest of the solve, IPOPT's own work,
mostly the linear system), and CasADi's set-up time (graph construction and derivative
generation). Where both converged to different objectives, :func:`cross_check` restarts each
from the other's solution to tell two local optima of the same NLP from a transcription
mismatch. jaxtraj's one-off JIT compilation is excluded from its solve time (it is paid once
per problem, see ``bench_nlp.py``) and shown separately. Median of ``--repeats`` solves.

With ``--perturb K`` each case is also solved by both from ``K`` nearby starts, the scaled start
point times ``1 + 1e-6 n`` (``n`` standard normal, seeded per start and shared by both), clipped
into the bounds: a count of converged solves over the ``K + 1`` starts says how often each
converges near that start, where the outcome from one start can turn on a rounding difference.

    pip install -e '.[bench]'      # CasADi is an optional extra, never a runtime dependency
    python bench/bench_vs_casadi.py [--repeats 3] [--time-limit 60] [--guess simple --perturb 4]
"""

from __future__ import annotations  # noqa: I001 (jaxtraj first, below)

import jaxtraj as jt  # first, as `jaxtraj plan` does: it pins NumPy's BLAS kernels and threads

import argparse
import statistics
import sys
import time

import numpy as np

try:
    import casadi as ca
except ImportError:  # pragma: no cover
    sys.exit("bench_vs_casadi needs CasADi: pip install -e '.[bench]'")

from _machine import machine  # bench/, beside this script

from jaxtraj.ocp import build_nlp, default_options, initial_point, run_ipopt

CASES = [("psm", 1, 15), ("psm", 1, 30), ("psm", 1, 60), ("psem", 4, 15), ("psem", 8, 15)]
#: the convergence comparison from the simple guess (``--guess simple``): 15 and 30 points
SIMPLE_CASES = [("psm", 1, 15), ("psm", 1, 30), ("psem", 2, 15)]


def casadi_node_function(problem: jt.OCP) -> ca.Function:
    """``(x (13), u (4)) -> (f (13), L, h (n_obs))`` of :mod:`jaxtraj.uav`, in CasADi SX (the
    world's columns: the padding rows, which no NLP imposes, are left out)."""
    p = {k: np.asarray(v) for k, v in problem.params.items()}
    x, u = ca.SX.sym("x", 13), ca.SX.sym("u", 4)
    v, q, omega = x[3:6], x[6:10], x[10:13]
    thrust, torque = u[0], u[1:4]
    qw, qx, qy, qz = ca.vertsplit(q / ca.sqrt(ca.dot(q, q)))
    rot = ca.vertcat(
        ca.horzcat(1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
        ca.horzcat(2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
        ca.horzcat(2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
    )
    force_body = ca.vertcat(0, 0, thrust) + thrust * (ca.DM(p["drag"]) @ (rot.T @ v))
    accel = rot @ force_body / float(p["mass"]) - ca.DM([0, 0, float(p["g"])])
    a, b, c, d = ca.vertsplit(q)
    gamma = ca.vertcat(ca.horzcat(-b, a, d, -c), ca.horzcat(-c, -d, a, b), ca.horzcat(-d, c, -b, a))
    inertia = ca.DM(p["inertia"])
    omega_dot = (torque - ca.cross(omega, inertia * omega)) / inertia
    f = ca.vertcat(v, accel, 0.5 * gamma.T @ omega, omega_dot)
    dx = ca.vertcat(x[0:6], x[10:13]) - ca.DM(p["target_state"])
    du = u - ca.DM(p["target_control"])
    cost = (
        ca.dot(dx, ca.DM(p["Q"]) * dx)
        + float(p["Q_q"]) * (1 - q[0] / ca.sqrt(ca.dot(q, q)))
        + ca.dot(du, ca.DM(p["R"]) * du)
    )
    centres, r = p["obstacle_centres"][problem.path_imposed], float(p["keep_out_radius"])  # not the padding
    rel = ca.repmat(x[: centres.shape[1]].T, centres.shape[0], 1) - ca.DM(centres)
    h = (ca.sum2(rel * rel) - r**2) / (2.0 * r - float(p["clearance_tolerance"]))
    return ca.Function("node", [x, u], [f, cost, h])


def casadi_solver(nlp, options: dict):
    """An ``nlpsol`` for jaxtraj's ``nlp`` (same scaled variables and constraint order)."""
    a, prob = nlp.arrays, nlp.problem
    nx, nu, m = prob.n_states, prob.n_controls, nlp.n_nodes
    z_hat = ca.MX.sym("z", nlp.n_variables)
    z = z_hat * ca.DM(nlp.z_scale)
    w = ca.reshape(z[: m * (nx + nu)], nx + nu, m)  # column j = node j
    theta = z[m * (nx + nu) :]
    breaks = ca.DM(a.break_map) @ theta  # T_1..T_S (fixed fractions of t_f, or free)
    durations = ca.DM(a.duration_map) @ theta
    half_h = ca.vec(0.5 * durations[a.point_segment.tolist()])
    f, cost, h = casadi_node_function(prob).map(m)(w[:nx, :], w[nx:, :])
    node = a.point_node.tolist()
    diff = ca.DM(a.diff.tocoo().astype(float))
    defects = w[:nx, :] @ diff.T - f[:, node] * ca.repmat(half_h.T, nx, 1)  # (nx, P): column p = point p
    g = [ca.vec(defects), ca.vec(h)]
    if a.time_rows.size:  # segment shares (free break times) or duration ties (fixed fractions)
        g.append(ca.DM(a.time_rows) @ theta)
    objective = ca.dot(half_h * ca.DM(a.quad_weight), ca.vec(cost[0, node])) + prob.time_weight * breaks[-1]
    opts = {"expand": True, "print_time": False, "ipopt": {k: v for k, v in options.items() if k != "sb"}}
    opts["ipopt"]["sb"] = "yes"
    return ca.nlpsol("casadi", "ipopt", {"x": z_hat, "f": objective, "g": ca.vertcat(*g)}, opts)


def cross_check(nlp, solver, ours, theirs, bounds) -> str:
    """Why two objectives differ: restart each solver from the other's primal-dual solution.

    When both restarts stay where they start, both points are KKT points of the one NLP: two
    local optima, reached because rounding differences sent the two iteration paths apart."""
    z_theirs = np.asarray(theirs["x"]).ravel()
    lam_x = np.asarray(theirs["lam_x"]).ravel()
    mult = (np.asarray(theirs["lam_g"]).ravel(), np.maximum(-lam_x, 0.0), np.maximum(lam_x, 0.0))
    ours_there = run_ipopt(nlp, z_theirs, multipliers=mult)
    z_ours = nlp.pack(ours.states, ours.controls, ours.break_times[1:])
    theirs_here = solver(x0=z_ours, lam_g0=ours.multipliers[0], **bounds)
    j_ours, j_theirs = ours.objective, float(theirs["f"])

    def stays(j, j0):
        return abs(j - j0) <= 1e-8 * abs(j0)

    if stays(ours_there.objective, j_theirs) and stays(float(theirs_here["f"]), j_ours):
        return (f"two local optima: each restart from the other's solution stays there "
                f"({ours_there.iterations} / {solver.stats()['iter_count']} iterations)")  # fmt: skip
    return (
        f"restarts: jaxtraj from CasADi's -> J={ours_there.objective:.8g}, "
        f"CasADi from ours -> J={float(theirs_here['f']):.8g}"
    )


#: relative size of the ``--perturb`` starts' perturbation of the scaled start point
PERTURBATION = 1e-6


def perturbed_starts(nlp, z0: np.ndarray, count: int) -> list[np.ndarray]:
    """``z0`` and ``count`` starts ``z0 (1 + PERTURBATION n)`` (seeds 1..count), clipped into the bounds."""
    starts = [z0]
    for seed in range(1, count + 1):
        noise = np.random.default_rng(seed).standard_normal(z0.shape)
        starts.append(np.clip(z0 * (1.0 + PERTURBATION * noise), nlp.lower, nlp.upper))
    return starts


def casadi_converges(solver, z0: np.ndarray, bounds: dict) -> bool:
    solver(x0=z0, **bounds)
    return bool(solver.stats()["success"])


def casadi_function_s(stats: dict) -> float:
    """Wall seconds CasADi spent in its NLP functions (values, gradient, Jacobian, Hessian) in one solve."""
    return sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))


def split_ms(solves: list[tuple[float, float, int]]) -> str:
    """``"functions + IPOPT"`` ms per IPOPT iteration, medians over ``(function s, solve s, iterations)``:
    the time in the NLP's callbacks, and the rest of the solve (IPOPT's own work, mostly the linear
    system)."""
    functions = statistics.median(f / max(n, 1) for f, _, n in solves)
    rest = statistics.median((t - f) / max(n, 1) for f, t, n in solves)
    return f"{1e3 * functions:.1f} + {1e3 * rest:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--worlds", nargs="+", default=["simple2", "random_columns"])
    parser.add_argument("--guess", choices=("position", "simple", "paper-simple"), default="position",
                        help="start point: the position guess (default), the simple guess, or the paper's simple "
                             "guess (t_f = 90 s); the simple guesses solve SIMPLE_CASES")  # fmt: skip
    parser.add_argument("--perturb", type=int, default=0, metavar="K",
                        help="also solve each case from K nearby starts and count the converged solves")  # fmt: skip
    args = parser.parse_args()
    options = {"max_wall_time": args.time_limit}  # over default_options(nlp), for both solvers
    print("| world | mesh | nodes | jaxtraj status | iter | J | solve [s] | CasADi status | iter | J | solve [s] "
          "| CasADi/jaxtraj | rel. diff J | jaxtraj ms/it: functions + IPOPT | CasADi ms/it: functions + IPOPT "
          "| CasADi set-up [s] | jaxtraj compile [s] |")  # fmt: skip
    print("|" + "---|" * 17)
    notes, counts = [], []
    for world_name in args.worlds:
        world = jt.load_world(world_name)
        problem = jt.uav_problem(world)
        if args.guess in ("simple", "paper-simple"):
            tf = 0.5 * sum(problem.tf_bounds) if args.guess == "paper-simple" else None
            guess, cases = jt.simple_guess(problem, tf), SIMPLE_CASES
        else:
            guess, cases = (
                jt.path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal),
                CASES,
            )
        for method, segments, points in cases:
            mesh = jt.Mesh.uniform(segments, points)
            ours = [jt.solve(problem, mesh, guess, options=options) for _ in range(args.repeats)]
            t0 = time.perf_counter()
            nlp = build_nlp(problem, mesh, time_scale=guess.tf)
            solver = casadi_solver(nlp, {**default_options(nlp), **options})  # ours: run_ipopt's own
            setup_s = time.perf_counter() - t0
            z0 = initial_point(nlp, guess)
            bounds = dict(lbx=nlp.lower, ubx=nlp.upper, lbg=nlp.constraint_lower, ubg=nlp.constraint_upper)
            theirs = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                theirs_out = solver(x0=z0, **bounds)
                theirs.append((time.perf_counter() - t0, float(theirs_out["f"]), solver.stats()))
            our_s = statistics.median(s.timings.solve_s for s in ours)
            their_s = statistics.median(t[0] for t in theirs)
            sol, (_, their_j, stats) = ours[-1], theirs[-1]
            our_split = split_ms([(s.timings.callback_s, s.timings.solve_s, s.iterations) for s in ours])
            their_split = split_ms([(casadi_function_s(t[2]), t[0], t[2]["iter_count"]) for t in theirs])
            their_status = stats["return_status"].replace("Maximum_WallTime_Exceeded", "wall-time cap")
            our_status = "converged" if sol.success else sol.message
            label = f"{method} {segments}x{points}" if segments > 1 else f"psm {points}"
            print(
                f"| {world_name} | {label} | {mesh.n_nodes} | {our_status} | {sol.iterations} | {sol.objective:.6g} "
                f"| {our_s:.3f} | {their_status} | {stats['iter_count']} | {their_j:.6g} | {their_s:.3f} "
                f"| {their_s / our_s:.2f} | {abs(their_j - sol.objective) / abs(their_j):.1e} "
                f"| {our_split} | {their_split} | {setup_s:.2f} "
                f"| {ours[0].timings.compile_s:.2f} |",
                flush=True,
            )
            if abs(their_j - sol.objective) > 1e-8 * abs(their_j) and sol.success and stats["success"]:
                notes.append(f"{world_name} {label}: " + cross_check(nlp, solver, sol, theirs_out, bounds))
            if args.perturb:
                starts = perturbed_starts(nlp, z0, args.perturb)
                ours_ok = sum(run_ipopt(nlp, z, options).success for z in starts)
                theirs_ok = sum(casadi_converges(solver, z, bounds) for z in starts)
                counts.append((world_name, label, ours_ok, theirs_ok, len(starts)))
    for note in notes:
        print(f"- {note}")
    if counts:
        print(f"\nConverged from the start and {args.perturb} perturbed starts (relative {PERTURBATION:g}):\n")
        print("| world | mesh | jaxtraj | CasADi |\n|---|---|---|---|")
        for world_name, label, ours_ok, theirs_ok, n in counts:
            print(f"| {world_name} | {label} | {ours_ok}/{n} | {theirs_ok}/{n} |")
        for world_name in dict.fromkeys(c[0] for c in counts):
            mine = [c for c in counts if c[0] == world_name]
            print(f"- {world_name}: jaxtraj {sum(c[2] for c in mine)}, CasADi {sum(c[3] for c in mine)} "
                  f"of {sum(c[4] for c in mine)}")  # fmt: skip
        print(f"- all: jaxtraj {sum(c[2] for c in counts)}, CasADi {sum(c[3] for c in counts)} "
              f"of {sum(c[4] for c in counts)}")  # fmt: skip
    print(
        f"\n({machine()}, CasADi {ca.__version__}; {args.guess} guess; median of {args.repeats} solves; "
        f"{args.time_limit:g} s wall-time cap per solve)"
    )


if __name__ == "__main__":
    main()
