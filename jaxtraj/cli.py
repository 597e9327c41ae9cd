"""Command line: ``jaxtraj worlds | path | solve | plan | levels`` (also ``python -m jaxtraj``).

Errors in the input (unknown world, bad option values) print one line and exit with
status 2. ``solve`` exits with 0 when IPOPT converged and the dense trajectory keeps every
keep-out zone to within 1 mm, 1 otherwise (the JSON then says ``"success": false`` and why);
``plan`` likewise, where success also needs the error tolerance met; ``levels`` exits with 1
unless every run succeeded.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence


__all__ = ["main", "solve_report"]


def _ipopt_option(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"IPOPT option must be KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    for cast in (int, float):
        try:
            return key, cast(value)
        except ValueError:
            pass
    return key, value


def _parser() -> argparse.ArgumentParser:
    from .pipeline import GUESS_LEVELS

    parser = argparse.ArgumentParser(prog="jaxtraj", description="UAV trajectory planning by pseudospectral optimal control")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("worlds", help="list the built-in worlds")

    path = sub.add_parser("path", help="plan a grid path (Lazy Theta* or A*)")
    path.add_argument("--world", required=True, help="built-in world name or path to a world JSON file")
    path.add_argument("--algorithm", default="lazy-theta", choices=("lazy-theta", "astar"))
    path.add_argument("--neighbourhood", type=int, default=0, choices=(0, 4, 8, 6, 26), help="default 8 (2D) / 26 (3D)")
    path.add_argument("--clearance", action="store_true", help="keep every leg the keep-out radius from obstacles")
    path.add_argument("--json", type=Path, help="write the path to this JSON file")
    path.add_argument("--plot", type=Path, help="write the figure to this PNG file")

    pl = sub.add_parser("plan", help="path, guess and mesh refinement: the full pipeline")
    pl.add_argument("--world", required=True, help="built-in world name or path to a world JSON file")
    pl.add_argument("--method", default="psem", choices=("psm", "psem"))
    pl.add_argument("--guess", default="position", choices=GUESS_LEVELS, help="initial guess level")
    pl.add_argument("--control", action="store_true", help="guess thrust and torque too (orientation and up)")
    pl.add_argument("--raw", action="store_true", help="do not clip the guess into the bounds and boundary values")
    pl.add_argument("--init", default="single", choices=("single", "multi"), help="one segment, or one per path leg")
    pl.add_argument("--tol", type=float, default=1e-2, help="tolerance on the max absolute error (default 1e-2)")
    pl.add_argument("--max-iterations", type=int, default=10)
    pl.add_argument("--time-limit", type=float, default=float("inf"), help="wall-clock limit of the refinement (s)")
    pl.add_argument("--clearance", action="store_true", help="plan the path keeping the keep-out radius")
    _add_problem_options(pl)
    pl.add_argument("--rule", default="algebraic", choices=("algebraic", "paper"),
                    help="points a segment gets: error ~ N^-2 prediction (default) or the paper's P_k")
    pl.add_argument("--dense-per-interval", type=int, default=50,
                    help="samples per node interval of the collision check (default 50)")
    pl.add_argument("--node-only", action="store_true",
                    help="obstacle rows at the nodes only, no check rows between them (a collision then ends the run)")
    pl.add_argument("--interval-checks", type=int, default=1, metavar="N",
                    help="check points inside every node interval on every solve (default 1; 0: none)")
    pl.add_argument("--no-dual-warm-start", action="store_true",
                    help="warm-start each refinement step from the previous trajectory only, not its multipliers")
    pl.add_argument("--json", type=Path, help="write the report to this JSON file")
    pl.add_argument("--plot", type=Path, help="write the figures to this PNG file")
    pl.add_argument("--quiet", action="store_true", help="no progress lines")
    pl.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")

    lv = sub.add_parser("levels", help="compare initial-guess levels: a small grid of the paper's Tables III-VI")
    lv.add_argument("--world", required=True, help="built-in world name")
    lv.add_argument("--levels", nargs="+", default=["simple", "position", "orientation", "angular_rate+control"],
                    help="levels, LEVEL or LEVEL+control (default: simple position orientation angular_rate+control)")
    lv.add_argument("--methods", nargs="+", default=["psm", "psem"], choices=("psm", "psem"))
    lv.add_argument("--init", default="single", choices=("single", "multi"))
    lv.add_argument("--raw", action="store_true", help="do not clip the guesses into the bounds and boundary values")
    lv.add_argument("--time-limit", type=float, default=30.0, help="wall-clock cap per run (s, default 30)")
    _add_problem_options(lv)
    lv.add_argument("--csv", type=Path, help="write the table to this CSV file")
    lv.add_argument("--plot", type=Path, help="write the trajectories side by side to this PNG file")
    lv.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")

    solve = sub.add_parser("solve", help="solve one fixed-mesh NLP")
    solve.add_argument("--world", required=True, help="built-in world name or path to a world JSON file")
    solve.add_argument("--points", type=int, default=30, help="CGL points per segment (default 30)")
    solve.add_argument("--segments", type=int, default=1, help="number of equal segments (1 = PSM, default)")
    solve.add_argument("--guess", default="simple", choices=GUESS_LEVELS, help="initial guess level")
    solve.add_argument("--control", action="store_true", help="guess thrust and torque too (orientation and up)")
    solve.add_argument("--raw", action="store_true", help="do not clip the guess into the bounds and boundary values")
    solve.add_argument("--hessian", default="exact", choices=("exact", "limited-memory"))
    _add_problem_options(solve)
    solve.add_argument("--max-iter", type=int, default=None, help="IPOPT max_iter")
    solve.add_argument("--ipopt", type=_ipopt_option, action="append", default=[], metavar="KEY=VALUE")
    solve.add_argument("--json", type=Path, help="write the report to this JSON file")
    solve.add_argument("--plot", type=Path, help="write the top-view figure to this PNG file")
    solve.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    return parser


def _add_problem_options(parser: argparse.ArgumentParser) -> None:
    from .uav import DEFAULT_TIME_WEIGHT

    parser.add_argument("--time-weight", type=float, default=DEFAULT_TIME_WEIGHT, metavar="RHO",
                        help=f"minimise J + RHO t_f (default {DEFAULT_TIME_WEIGHT}); 0 is the paper's problem exactly")


def solve_report(solution, world, guess_label: str) -> dict[str, Any]:
    """The JSON report of a UAV solve (see the README for the fields)."""
    from .pipeline import REPORT_PER_INTERVAL
    from .solution import dense_times
    from .uav import clearance, quaternion_norm_error

    t_dense = dense_times(solution.mesh, solution.break_times, REPORT_PER_INTERVAL)
    x_dense = solution.state(t_dense)
    summary = solution.summary()
    report = {
        "world": world.name,
        "method": "psm" if solution.mesh.n_segments == 1 else "psem",
        "guess": guess_label,
        **{k: summary[k] for k in ("success", "status", "message", "objective", "criterion", "tf", "nlp_iterations")},
        "time_weight": solution.problem.time_weight,
        **{k: summary[k] for k in ("points", "segments", "variables", "constraints", "path_rows", "check_rows")},
        **{k: summary[k] for k in ("jacobian_nonzeros", "hessian_nonzeros", "max_defect", "sum_violation")},
        "obstacle_violation": summary["path_violation"],
        "obstacle_violation_dense": summary["path_violation_dense"],
        "min_clearance_dense": float(clearance(world, x_dense[:, :3]).min()),
        "quaternion_norm_error": quaternion_norm_error(solution.states),
        "quaternion_norm_error_dense": quaternion_norm_error(x_dense),
        "time": summary["time"],
        "trajectory": {
            "t": solution.times.tolist(),
            "x": solution.states.tolist(),
            "u": solution.controls.tolist(),
        },
    }
    return report


def _write_json(path: Path | None, report: dict) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=1))
        print(f"wrote {path}")


def _solve(args) -> int:
    from .mesh import Mesh
    from .pipeline import make_guess
    from .planning import plan
    from .solver import solve
    from .checks import dense_check
    from .refine import RefinementSettings
    from .uav import uav_problem
    from .worlds import load_world

    world = load_world(args.world)
    mesh = Mesh.uniform(args.segments, args.points)
    problem = uav_problem(world, time_weight=args.time_weight)
    path = plan(world)
    guess = make_guess(args.guess, world, path, problem, control=args.control, constraints=not args.raw)
    options: dict[str, Any] = {"hessian_approximation": args.hessian}
    if args.max_iter is not None:
        options["max_iter"] = args.max_iter
    options.update(dict(args.ipopt))
    solution = solve(problem, mesh, guess, options)
    report = solve_report(solution, world, guess.label)
    # flyable: the stop rule's dense check (50 samples per node interval and a local search)
    flyable = dense_check(solution).max_excess <= RefinementSettings().path_tolerance
    report["success"] = solution.success and flyable
    status = "ok" if report["success"] else ("FAILED (collision between nodes)" if solution.success else "NOT CONVERGED")
    print(
        f"{world.name}: {status} ({solution.message}) J={solution.criterion:.6g} tf={solution.tf:.4g}s "
        f"iterations={solution.iterations} min clearance (dense)={report['min_clearance_dense']:.3g} m "
        f"compile={solution.timings.compile_s:.2f}s solve={solution.timings.solve_s:.2f}s"
    )
    _write_json(args.json, report)
    if args.plot:
        from .plot import plot_trajectory_xy

        waypoints = None if args.guess == "simple" else path.waypoints_m
        print(f"wrote {plot_trajectory_xy(solution, world, args.plot, waypoints=waypoints)}")
    return 0 if report["success"] else 1


def plan_report(result) -> dict[str, Any]:
    """The JSON report of :func:`jaxtraj.pipeline.plan_trajectory` (fields of ``solve`` plus refinement)."""
    report = solve_report(result.solution, result.world, result.guess)
    report["method"] = result.method
    report["init"] = result.init
    report["obstacle_violation_nodes"] = report.pop("obstacle_violation")
    report["sum_violation_nodes"] = report.pop("sum_violation")
    m = result.measures
    report.update(
        success=result.success,
        criterion=m["criterion"],
        refinement_iterations=result.refinement.iterations,
        abs_error_max=m["abs_error"],
        rel_error_max=m["rel_error"],
        sum_violation=m["sum_violation"],
        obstacle_violation=m["obstacle_violation"],
        min_clearance_dense=m["min_clearance_dense"],
        closest_time=m["closest_time"],
        stop_reason=result.refinement.stop_reason,
        history=[r.as_dict() for r in result.refinement.history],
        path=result.path.as_dict(),
        time=result.time,
    )
    return report


def _plan(args) -> int:
    from .pipeline import plan_trajectory
    from .refine import RefinementSettings
    from .worlds import load_world

    world = load_world(args.world)
    settings = RefinementSettings(
        tolerance=args.tol, max_iterations=args.max_iterations, time_limit_s=args.time_limit, rule=args.rule,
        dense_per_interval=args.dense_per_interval, check_points=not args.node_only,
        interval_checks=args.interval_checks, dual_warm_start=not args.no_dual_warm_start,
    )  # fmt: skip

    def progress(i, rec):
        print(
            f"[{i + 1:2d}] points {'+'.join(map(str, rec.points)):18s} segments {rec.segments:2d} "
            f"eps_a,max {rec.abs_error_max:9.3e} eps_r,max {rec.rel_error_max:6.2f} J {rec.objective:9.5g} "
            f"ipopt {rec.nlp_iterations:4d} {'ok ' if rec.success else 'FAIL'} "
            f"excess {rec.path_excess:9.2e} check rows {rec.check_rows:4d} "
            f"compile {rec.compile_s:5.2f}s solve {rec.solve_s:5.2f}s",
            flush=True,
        )

    result = plan_trajectory(
        world, args.method, args.guess, args.init, args.control, not args.raw, settings, clearance_path=args.clearance,
        progress=None if args.quiet else progress, time_weight=args.time_weight,
    )  # fmt: skip
    report = plan_report(result)
    status = "ok" if result.success else f"FAILED (stop: {result.refinement.stop_reason})"
    print(
        f"{world.name}: {status} J={report['criterion']:.6g} eps_a,max={report['abs_error_max']:.3g} "
        f"iterations={report['refinement_iterations']} sum viol={report['sum_violation']:.3g} "
        f"obstacle viol={report['obstacle_violation']:.3g} min clearance={report['min_clearance_dense']:.3g} m "
        f"total={result.time['total_s']:.2f}s (compile {result.time['compile_s']:.2f}s, solve {result.time['solve_s']:.2f}s)"
    )
    _write_json(args.json, report)
    if args.plot:
        from .plot import plot_plan

        print(f"wrote {plot_plan(result, args.plot)}")
    return 0 if result.success else 1


def _levels(args) -> int:
    from .refine import RefinementSettings
    from .study import Config, markdown_table, parse_level, run_grid, write_csv

    for spec in args.levels:
        parse_level(spec)  # bad specs fail before anything runs
    configs = [Config(args.world, args.init, spec, not args.raw, m) for spec in args.levels for m in args.methods]
    columns = ("level", "constr", "method", "status", "iterations", "criterion", "abs_error", "sum_violation",
               "obstacle_violation", "min_clearance_dense", "check_rows", "total_s", "points")  # fmt: skip

    def progress(row):
        print(f"  {row['level']} {row['method']}: {row['status']} ({row['total_s']:.1f} s)", flush=True)

    rows, results = run_grid(configs, RefinementSettings(time_limit_s=args.time_limit), progress, time_weight=args.time_weight)
    print(f"\n{args.world}, {args.init}-segment init, eps_a,max <= 1e-2, <= 10 iterations, {args.time_limit:g} s cap per run\n")
    print(markdown_table(rows, columns))
    if args.csv:
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        from .plot import plot_trajectories

        labels = [f"{r['method']} {r['level']}" for r in rows]
        print(f"wrote {plot_trajectories(results, args.plot, labels, columns=len(args.methods))}")
    return 0 if all(r["status"] == "ok" for r in rows) else 1


def _path(args) -> int:
    from .planning import plan
    from .worlds import load_world

    world = load_world(args.world)
    path = plan(world, args.algorithm, args.neighbourhood, args.clearance)
    print(
        f"{world.name}: {path.algorithm} path with {len(path.waypoints_cells)} waypoints, {path.length_m:.3f} m, "
        f"{path.expansions} expansions, {1e3 * path.time_s:.1f} ms, min clearance {path.min_clearance_m:.3f} m"
    )
    _write_json(args.json, path.as_dict())
    if args.plot:
        from .plot import plot_path

        print(f"wrote {plot_path(path, world, args.plot)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxtraj`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    from .worlds import WorldError, available_worlds, load_world

    try:
        if args.command == "worlds":
            for name in available_worlds():
                w = load_world(name)
                print(f"{name:16s} {w.dimension}D grid {'x'.join(map(str, w.grid.shape)):9s} {len(w.obstacle_centres):4d} obstacles")
            return 0
        if args.command in ("solve", "plan", "levels") and not args.no_cache:
            from .cache import enable_compilation_cache

            enable_compilation_cache()
        if args.command == "path":
            return _path(args)
        if args.command == "plan":
            return _plan(args)
        if args.command == "solve":
            return _solve(args)
        if args.command == "levels":
            return _levels(args)
    except (WorldError, ValueError) as exc:  # PlanningError is a ValueError
        print(f"jaxtraj: error: {exc}", file=sys.stderr)
        return 2
    raise AssertionError(f"unhandled command {args.command}")  # argparse rejects others


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
