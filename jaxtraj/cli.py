"""Command line: ``jaxtraj worlds [generate] | path | solve | plan | levels | study`` (also ``python -m jaxtraj``).

Exit status, the same for every command:

* **0** success: IPOPT converged, the error tolerance is met (``plan``, ``levels``) and the
  dense trajectory keeps every keep-out zone to within 1 mm;
* **1** it ran but did not succeed; the stop reason is printed in one line and is in the
  JSON (``"success": false``, ``stop_reason``);
* **2** bad input or usage, answered in one line before any work starts (options, numbers,
  IPOPT options, output paths, world files, sizes) or, for a world without a grid path from
  start to goal, when the path search ends;
* **3** internal error: one line, and ``--debug`` shows the traceback;
* **4** an output could not be written whole (a full disk, a closed pipe): one line; a file
  that was there keeps its old content;
* **130** interrupted (Ctrl-C): one line; with ``--json`` / ``--csv`` what was finished is
  written, marked ``"stop_reason": "interrupted"``. No partial file is ever left.

An output path may be ``-`` (standard output; the other lines then go to standard error), a
device or a FIFO (written through, never replaced) or a file (written whole, then renamed into
place).

``study`` measures how often plans succeed, so its 0 means that every run of the grid finished
and is a row of its tables, failed plans included (the success rate is the answer); 130 that
it was interrupted, and the same command resumes it.

``plan`` and ``levels`` have a default wall-clock cap (``--time-limit``), reported as the stop
reason ``time_limit``. Unless ``--quiet``, a long IPOPT solve shows its iteration and objective
every few seconds (one updating line on a terminal, a line every 10 s otherwise).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .uav import LEVELS, GuessSpec  # light: no JAX, so bad specs are answered at once

__all__ = [
    "main",
    "run",
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_USAGE",
    "EXIT_INTERNAL",
    "EXIT_OUTPUT",
    "EXIT_INTERRUPTED",
]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL, EXIT_OUTPUT, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130
#: default wall-clock cap of ``plan`` (s)
PLAN_TIME_LIMIT_S = 600.0
#: default wall-clock cap of each ``levels`` run (s)
LEVELS_TIME_LIMIT_S = 30.0
#: default IPOPT iteration budget of each ``study`` run (its deterministic cap), and its wall-clock safety net (s)
STUDY_IPOPT_BUDGET, STUDY_TIME_LIMIT_S = 400, 600.0


class _UsageError(ValueError):
    """Bad command-line input, found before any work."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of the usage block."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"jaxtraj: error: {self.prog.split(' ', 1)[-1]}: {message} (see {self.prog} --help)\n")
        raise SystemExit(EXIT_USAGE)


def _ipopt_option(text: str) -> tuple[str, str]:
    if "=" not in text or not text.split("=", 1)[0]:
        raise argparse.ArgumentTypeError(f"IPOPT option must be KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    return key, value  # typed by jaxtraj.ocp.check_options, as IPOPT wants it


def _number(kind: str) -> Callable[[str], float]:
    """argparse type: a float that is finite and positive (``kind="positive"``), non-negative,
    or positive where ``inf`` means no limit (``"limit"``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if (
            math.isnan(value)
            or (math.isinf(value) and kind != "limit")
            or (kind == "limit" and math.isinf(value) and value < 0)
        ):
            raise argparse.ArgumentTypeError(
                f"must be finite, got {text!r}" if kind != "limit" else f"must be positive (or inf), got {text!r}"
            )
        if (kind in ("positive", "limit") and value <= 0) or (kind == "non-negative" and value < 0):
            raise argparse.ArgumentTypeError(
                f"must be {'positive' if kind != 'non-negative' else '>= 0'}, got {text!r}"
            )
        return value

    return parse


def _integer(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


def _parser() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    world_help = "built-in world name (jaxtraj worlds) or path to a world JSON file"
    parser = _Parser(prog="jaxtraj", description="UAV trajectory planning by pseudospectral optimal control",
                     epilog="exit status: 0 success, 1 ran but did not succeed, 2 bad input, 3 internal error, "
                            "4 an output could not be written, 130 interrupted")  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    worlds = sub.add_parser("worlds", help="list the built-in worlds, or generate new ones", parents=[common])
    worlds_sub = worlds.add_subparsers(dest="worlds_command", parser_class=_Parser)
    gen = worlds_sub.add_parser("generate", help="seeded random worlds in the paper's format", parents=[common])
    gen.add_argument("--family", required=True, help="columns, maze (2D) or spheres (3D)")
    gen.add_argument("--seeds", default="0", help="one seed, or START:STOP (default 0)")
    gen.add_argument("--size", type=_integer(1), help="cells per side (default per family)")
    gen.add_argument("--density", type=_number("non-negative"), help="occupied fraction (maze: walls knocked out)")
    gen.add_argument("--out", type=Path, required=True, help="a .json file (one seed) or a directory")

    st = sub.add_parser("study", help="a suite of worlds x guess levels x methods, serially or on Dask",
                        parents=[common])  # fmt: skip
    which = st.add_mutually_exclusive_group(required=True)
    which.add_argument("--suite", help="generated suite: columns, dense-columns, maze or spheres")
    which.add_argument("--worlds", nargs="+", help="built-in world names or world JSON files")
    st.add_argument("--seeds", help="seeds of the suite's worlds, START:STOP (default 0:10)")
    st.add_argument(
        "--levels",
        nargs="+",
        default=["position", "orientation", "angular_rate+control"],
        help="guess levels, LEVEL or LEVEL+control (default: position orientation angular_rate+control)",
    )
    st.add_argument("--methods", nargs="+", default=["psm", "psem"], choices=("psm", "psem"))
    st.add_argument("--inits", nargs="+", default=["single"], choices=("single", "multi"),
                    help="initialisations (multi pairs with PSEM only)")  # fmt: skip
    st.add_argument("--raw", action="store_true", help="do not clip the guesses into the bounds and boundary values")
    st.add_argument("--ipopt-budget", type=_integer(1), default=STUDY_IPOPT_BUDGET, metavar="N",
                    help=f"IPOPT iterations per run, all its solves together (default {STUDY_IPOPT_BUDGET}): "
                         "a cap that ends a run at the same iterate on any machine")  # fmt: skip
    st.add_argument("--time-limit", type=_number("limit"), default=STUDY_TIME_LIMIT_S,
                    help=f"wall-clock cap per run, a safety net (s, default {STUDY_TIME_LIMIT_S:g})")  # fmt: skip
    _add_problem_options(st)
    st.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output directory: runs.jsonl (streamed, resumable), runs.csv, summary.csv/.md, study.png",
    )
    run_on = st.add_mutually_exclusive_group()
    run_on.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786) instead of a LocalCluster"
    )
    run_on.add_argument("--serial", action="store_true", help="run in this process, one run after another")
    st.add_argument("--workers", type=_integer(1), help="LocalCluster worker processes (default: one per core)")
    st.add_argument("--cache-dir", type=Path, help="the workers' persistent compilation cache (default: jaxtraj's)")
    st.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    st.add_argument("--quiet", action="store_true", help="no progress bar")

    path = sub.add_parser("path", help="plan a grid path (Lazy Theta* or A*)", parents=[common])
    path.add_argument("--world", required=True, help=world_help)
    path.add_argument("--algorithm", default="lazy-theta", choices=("lazy-theta", "astar"))
    path.add_argument("--neighbourhood", type=int, default=0, choices=(0, 4, 8, 6, 26), help="default 8 (2D) / 26 (3D)")
    path.add_argument("--clearance", action="store_true", help="keep every leg the keep-out radius from obstacles")
    path.add_argument("--json", type=Path, help="write the path to this JSON file")
    path.add_argument("--plot", type=Path, help="write the figure to this file (.png, .pdf, .svg)")

    pl = sub.add_parser("plan", help="path, guess and mesh refinement: the full pipeline", parents=[common])
    pl.add_argument("--world", required=True, help=world_help)
    pl.add_argument("--method", default="psem", choices=("psm", "psem"))
    pl.add_argument("--guess", default="position", choices=LEVELS, help="initial guess level")
    pl.add_argument("--control", action="store_true", help="guess thrust and torque too (orientation and up)")
    pl.add_argument("--raw", action="store_true", help="do not clip the guess into the bounds and boundary values")
    pl.add_argument("--init", default="single", choices=("single", "multi"), help="one segment, or one per path leg")
    pl.add_argument(
        "--tol", type=_number("positive"), default=1e-2, help="tolerance on the max absolute error (default 1e-2)"
    )
    pl.add_argument("--max-iterations", type=_integer(1), default=10)
    pl.add_argument(
        "--time-limit",
        type=_number("limit"),
        default=PLAN_TIME_LIMIT_S,
        help=f"wall-clock cap of the refinement (s, default {PLAN_TIME_LIMIT_S:g}; inf: none)",
    )
    pl.add_argument(
        "--clearance",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="plan the path keeping the keep-out radius (default: in 3D worlds only)",
    )
    _add_problem_options(pl)
    pl.add_argument(
        "--rule",
        default="algebraic",
        choices=("algebraic", "paper"),
        help="points a segment gets: error ~ N^-2 prediction (default) or the paper's P_k",
    )
    pl.add_argument(
        "--dense-per-interval",
        type=_integer(2),
        default=50,
        help="samples per node interval of the collision check (default 50)",
    )
    pl.add_argument(
        "--node-only",
        action="store_true",
        help="obstacle rows at the nodes only, no check rows between them (a collision then ends the run)",
    )
    pl.add_argument(
        "--interval-checks",
        type=_integer(0),
        default=None,
        metavar="N",
        help="check points inside every node interval on every solve (default: the world's, "
        "1 in 2D and 3 in 3D; 0: none)",
    )
    pl.add_argument(
        "--no-dual-warm-start",
        action="store_true",
        help="warm-start each refinement step from the previous trajectory only, not its multipliers",
    )
    pl.add_argument("--retry-guess", action="append", default=[], metavar="LEVEL[+control]",
                    help="if the plan does not succeed, plan again from this guess level (repeatable, in order; "
                         "each attempt has --time-limit; the report lists every retry)")  # fmt: skip
    pl.add_argument(
        "--ipopt",
        type=_ipopt_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="IPOPT option for every solve (repeatable)",
    )
    pl.add_argument("--json", type=Path, help="write the report to this JSON file")
    pl.add_argument("--plot", type=Path, help="write the figures to this file (.png, .pdf, .svg)")
    pl.add_argument("--export", type=Path, action="append", default=[], metavar="FILE",
                    help="write the trajectory for a flight stack (repeatable): FILE.poly.csv the Crazyflie's "
                         "piecewise 7th-order polynomials, FILE.csv setpoints at --rate")  # fmt: skip
    pl.add_argument(
        "--rate",
        type=_number("positive"),
        default=100.0,
        metavar="HZ",
        help="samples per second of a setpoint --export (default 100)",
    )
    pl.add_argument("--quiet", action="store_true", help="no progress lines")
    pl.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")

    lv = sub.add_parser("levels", help="compare initial-guess levels: a small grid of the paper's Tables III-VI",
                        parents=[common])  # fmt: skip
    lv.add_argument("--world", required=True, help=world_help)
    lv.add_argument(
        "--levels",
        nargs="+",
        default=["simple", "position", "orientation", "angular_rate+control"],
        help="levels, LEVEL or LEVEL+control (default: simple position orientation angular_rate+control)",
    )
    lv.add_argument("--methods", nargs="+", default=["psm", "psem"], choices=("psm", "psem"))
    lv.add_argument("--init", default="single", choices=("single", "multi"))
    lv.add_argument("--raw", action="store_true", help="do not clip the guesses into the bounds and boundary values")
    lv.add_argument(
        "--time-limit",
        type=_number("limit"),
        default=LEVELS_TIME_LIMIT_S,
        help=f"wall-clock cap per run (s, default {LEVELS_TIME_LIMIT_S:g}; inf: none)",
    )
    _add_problem_options(lv)
    lv.add_argument("--csv", type=Path, help="write the table to this CSV file")
    lv.add_argument("--plot", type=Path, help="write the trajectories side by side to this file (.png, .pdf, .svg)")
    lv.add_argument("--quiet", action="store_true", help="no progress lines")
    lv.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")

    solve = sub.add_parser("solve", help="solve one fixed-mesh NLP", parents=[common])
    solve.add_argument("--world", required=True, help=world_help)
    solve.add_argument("--points", type=_integer(3), default=30, help="CGL points per segment (default 30)")
    solve.add_argument("--segments", type=_integer(1), default=1, help="number of equal segments (1 = PSM, default)")
    solve.add_argument("--guess", default="simple", choices=LEVELS, help="initial guess level")
    solve.add_argument("--control", action="store_true", help="guess thrust and torque too (orientation and up)")
    solve.add_argument("--raw", action="store_true", help="do not clip the guess into the bounds and boundary values")
    solve.add_argument("--hessian", default="exact", choices=("exact", "limited-memory"))
    _add_problem_options(solve)
    solve.add_argument("--max-iter", type=_integer(0), default=None, help="IPOPT max_iter")
    solve.add_argument(
        "--ipopt",
        type=_ipopt_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="IPOPT option (repeatable), e.g. max_wall_time=60",
    )
    solve.add_argument("--json", type=Path, help="write the report to this JSON file")
    solve.add_argument("--plot", type=Path, help="write the top-view figure to this file (.png, .pdf, .svg)")
    solve.add_argument("--quiet", action="store_true", help="no progress lines")
    solve.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    return parser


def _add_problem_options(parser: argparse.ArgumentParser) -> None:
    default = 0.05  # jaxtraj.uav.DEFAULT_TIME_WEIGHT (checked by the tests; not imported: it loads JAX)
    parser.add_argument(
        "--time-weight",
        type=_number("non-negative"),
        default=default,
        metavar="RHO",
        help=f"minimise J + RHO t_f (default {default}); 0 is the paper's problem exactly",
    )


class _Heartbeat:
    """IPOPT monitor: iteration and objective every ``period_s`` (one updating line on a
    terminal; a plain line every 10 s otherwise)."""

    def __init__(self, stream=None, period_s: float = 2.0) -> None:
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self.period_s = period_s if self.tty else 10.0
        self.last = time.perf_counter()
        self.shown = False

    def __call__(self, it) -> None:
        now = time.perf_counter()
        if now - self.last < self.period_s:
            return
        self.last = now
        text = (f"  ipopt iteration {it.iteration:4d}  objective {it.objective:11.5g}  "
                f"infeasibility {it.inf_pr:8.2e}  {it.elapsed_s:6.1f} s")  # fmt: skip
        self.stream.write(f"\r{text}\033[K" if self.tty else text + "\n")
        self.stream.flush()
        self.shown = self.tty

    def clear(self) -> None:
        """Remove the updating line before other output."""
        if self.shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self.shown = False
        self.last = time.perf_counter()


def _check_outputs(args) -> None:
    from ._output import check_writable

    for flag in ("json", "csv"):
        if getattr(args, flag, None):
            check_writable(getattr(args, flag), f"--{flag}")
    if getattr(args, "plot", None):
        check_writable(args.plot, "--plot", figure=True)
    for path in getattr(args, "export", []):
        if not str(path).lower().endswith(".csv"):
            raise _UsageError(f"--export {path}: use FILE.poly.csv (Crazyflie polynomials) or FILE.csv (setpoints)")
        check_writable(path, "--export")


def _export(args, result) -> int:
    """Write the plan's ``--export`` files; ``EXIT_FAILED`` where the polynomials need more pieces
    than the Crazyflie holds (said in one line), else ``EXIT_OK``."""
    from .uav import fit_polynomials, write_polynomials, write_setpoints

    status = EXIT_OK
    for path in args.export:
        if str(path).lower().endswith(".poly.csv"):
            try:
                fitted = fit_polynomials(result.solution)
            except ValueError as exc:
                print(f"jaxtraj: error: --export {path}: {_one_line(exc)}", file=sys.stderr)
                status = EXIT_FAILED
                continue
            write_polynomials(fitted, path)
            error = f"{fitted.position_error * 1e3:.3g} mm, velocity error {fitted.velocity_error * 1e2:.3g} cm/s"
            print(f"wrote {path}: {len(fitted.durations)} pieces, position error {error}")
        else:
            write_setpoints(result.solution, path, rate_hz=args.rate)
            _wrote(path)
    return status


def _load_world(args, *, trajectory: bool):
    """The world of ``--world``, checked; ``trajectory``: also its endpoints for the optimiser."""
    from .worlds import load_world

    world = load_world(args.world)
    if trajectory:
        world.check_endpoints()
    return world


def _write_json(path: Path | None, kind: str, report: dict) -> None:
    """``report`` as the JSON file of ``kind``, its ``schema`` field first (``jaxtraj/schemas/``)."""
    if path:
        from ._output import schema_id, to_json, write_text

        write_text(path, to_json({"schema": schema_id(kind), **report}))
        _wrote(path)


def _wrote(path: Path) -> None:
    """The ``wrote ...`` line of an output (none for standard output, which the data is on)."""
    if str(path) != "-":
        print(f"wrote {path}")


def _solve(args, ready: Callable[[], None]) -> int:
    _check_outputs(args)
    world = _load_world(args, trajectory=True)  # before JAX loads: a bad world is answered at once
    from . import _interrupt
    from .ocp import Mesh, RefinementSettings, StopReason, check_options, check_size, dense_check, solve
    from .planning import plan
    from .uav import make_guess, solution_report, uav_problem

    GuessSpec(args.guess, args.control)  # checks the pair
    options: dict[str, Any] = {"hessian_approximation": args.hessian, **dict(args.ipopt)}
    if args.max_iter is not None:
        options["max_iter"] = args.max_iter
    options = check_options(options)
    mesh = Mesh.uniform(args.segments, args.points)
    problem = uav_problem(world, time_weight=args.time_weight)
    check_size(problem, mesh)
    ready()
    heartbeat = None if args.quiet else _Heartbeat()
    path = plan(world)
    guess = make_guess(args.guess, world, path, problem, control=args.control, constraints=not args.raw)
    solution = solve(problem, mesh, guess, options=options, monitor=heartbeat)
    if heartbeat:
        heartbeat.clear()
    report = solution_report(solution, world, guess.label)
    # flyable: the stop rule's dense check (50 samples per node interval and a local search)
    check, limits = dense_check(solution), RefinementSettings()
    clear, within = check.max_excess <= limits.path_tolerance, check.bound_excess <= limits.bound_tolerance
    interrupted = _interrupt.requested()
    report["success"] = solution.success and clear and within and not interrupted
    stop = (StopReason.INTERRUPTED if interrupted else StopReason.CONVERGED if report["success"]
            else StopReason.NOT_CONVERGED if not solution.success
            else StopReason.COLLISION if not clear else StopReason.BOUNDS)  # fmt: skip
    report["stop_reason"] = stop
    status = "ok" if stop.success else stop.message
    print(
        f"{world.name}: {status} ({solution.message}) J={solution.criterion:.6g} tf={solution.tf:.4g}s "
        f"iterations={solution.iterations} min clearance (dense)={report['min_clearance_dense']:.3g} m "
        f"worst bound: {_worst_bound(report)} "
        f"compile={solution.timings.compile_s:.2f}s solve={solution.timings.solve_s:.2f}s"
    )
    _write_json(args.json, "solve", report)
    if interrupted:
        return EXIT_INTERRUPTED
    if args.plot:
        from .uav import plot_trajectory_xy, save_plot

        waypoints = None if args.guess == "simple" else path.waypoints_m
        print(f"wrote {save_plot(plot_trajectory_xy(solution, world, waypoints=waypoints), args.plot)}")
    return EXIT_OK if report["success"] else EXIT_FAILED


def _worst_bound(report: dict[str, Any]) -> str:
    """The report's worst bound excess in words (``worst_bound``, :func:`~jaxtraj.ocp.describe_bound`)."""
    from .ocp import describe_bound

    worst = report.get("worst_bound")
    return "none" if worst is None else describe_bound(worst)


def _plan(args, ready: Callable[[], None]) -> int:
    _check_outputs(args)
    world = _load_world(args, trajectory=True)  # before JAX loads: a bad world is answered at once
    from .ocp import RefinementSettings, method_named, points_rule_named
    from .uav import check_plan, plan_trajectory
    from .uav.quadrotor import CRAZYFLIE

    settings = RefinementSettings(
        tolerance=args.tol, max_iterations=args.max_iterations, time_limit_s=args.time_limit,
        dense_per_interval=args.dense_per_interval, check_points=not args.node_only,
        interval_checks=args.interval_checks, dual_warm_start=not args.no_dual_warm_start,
    )  # fmt: skip
    common: dict[str, Any] = dict(
        method=method_named(args.method, points_rule_named(args.rule)), guess=args.guess, init=args.init,
        control=args.control, settings=settings,
        options=dict(args.ipopt), time_weight=args.time_weight, retry=args.retry_guess,
    )  # fmt: skip
    check_plan(world, points=None, model=CRAZYFLIE, **common)
    ready()
    for note in world.endpoint_notes():
        print(f"note: {note}", file=sys.stderr)
    heartbeat = None if args.quiet else _Heartbeat()

    def progress(i, rec):
        if heartbeat:
            heartbeat.clear()
        print(
            f"[{i + 1:2d}] points {'+'.join(map(str, rec.points)):18s} segments {rec.segments:2d} "
            f"eps_a,max {rec.abs_error_max:9.3e} eps_r,max {rec.rel_error_max:6.2f} J {rec.objective:9.5g} "
            f"ipopt {rec.nlp_iterations:4d} {'ok ' if rec.success else 'FAIL'} "
            f"excess {rec.path_excess:9.2e} check rows {rec.check_rows:4d} "
            f"bound excess {rec.bound_excess:9.2e} bound rows {rec.bound_rows:4d} "
            f"compile {rec.compile_s:5.2f}s solve {rec.solve_s:5.2f}s",
            flush=True,
        )

    result = plan_trajectory(
        world, constraints=not args.raw, clearance_path=args.clearance, progress=None if args.quiet else progress,
        monitor=heartbeat, **common,
    )  # fmt: skip
    if heartbeat:
        heartbeat.clear()
    report = result.as_dict()
    stop = result.refinement.stop_reason
    status = "ok" if result.success else f"{'INTERRUPTED' if stop == 'interrupted' else 'FAILED'} (stop: {stop})"
    if result.refinement.detail:
        status += f" ({result.refinement.detail})"
    print(
        f"{world.name}: {status} J={report['criterion']:.6g} eps_a,max={report['abs_error_max']:.3g} "
        f"iterations={report['refinement_iterations']} sum viol={report['sum_violation']:.3g} "
        f"obstacle viol={report['obstacle_violation']:.3g} min clearance={report['min_clearance_dense']:.3g} m "
        f"worst bound: {_worst_bound(report)} total={result.time['total_s']:.2f}s "
        f"(compile {result.time['compile_s']:.2f}s, solve {result.time['solve_s']:.2f}s)"
    )
    for attempt in result.retries:
        print(f"  retried: the plan from the {attempt['guess']} guess stopped at {attempt['stop_reason']} "
              f"({attempt['refinement_iterations']} iterations, {attempt['total_s']:.1f} s)")  # fmt: skip
    _write_json(args.json, "plan", report)
    if stop == "interrupted":
        return EXIT_INTERRUPTED
    if args.plot:
        from .uav import plot_plan, save_plot

        print(f"wrote {save_plot(plot_plan(result), args.plot)}")
    exported = _export(args, result)
    return EXIT_OK if result.success and exported == EXIT_OK else EXIT_FAILED


def _levels(args, ready: Callable[[], None]) -> int:
    _check_outputs(args)
    world = _load_world(args, trajectory=True)  # before JAX loads: a bad world is answered at once
    from .ocp import RefinementSettings
    from .uav import Config, markdown_table, run_grid, write_csv

    for spec in args.levels:
        GuessSpec.parse(spec)  # bad specs fail before anything runs
    settings = RefinementSettings(time_limit_s=args.time_limit)
    configs = [
        Config(world=args.world, init=args.init, level=spec, constraints=not args.raw, method=m)
        for spec in args.levels
        for m in args.methods
    ]
    if args.init == "multi" and "psm" in args.methods:
        raise _UsageError("PSM solves a single segment: --init multi needs --methods psem")
    columns = ("level", "constr", "method", "status", "iterations", "criterion", "abs_error", "sum_violation",
               "obstacle_violation", "min_clearance_dense", "bound_excess_dense", "check_rows", "total_s",
               "points")  # fmt: skip

    heartbeat = None if args.quiet else _Heartbeat()
    from ._progress import format_duration, time_left

    started, done = time.perf_counter(), [0]

    def progress(row):
        done[0] += 1
        if heartbeat:
            heartbeat.clear()
            left = time_left(time.perf_counter() - started, done[0], len(configs) - done[0])
            print(f"  [{done[0]}/{len(configs)}] {row['level']} {row['method']}: {row['status']} "
                  f"({row['total_s']:.1f} s), ETA {format_duration(left)}", flush=True)  # fmt: skip

    ready()
    rows, results = run_grid(configs, settings, progress, time_weight=args.time_weight, monitor=heartbeat)
    cap = f"{args.time_limit:g} s cap per run" if math.isfinite(args.time_limit) else "no time cap"
    print(f"\n{world.name}, {args.init}-segment init, eps_a,max <= 1e-2, <= 10 iterations, {cap}\n")
    print(markdown_table(rows, columns))
    if args.csv:
        write_csv(rows, args.csv)
        _wrote(args.csv)
    if any(r["status"] == "interrupted" for r in rows) or len(rows) < len(configs):
        return EXIT_INTERRUPTED
    if args.plot:
        from .uav import plot_trajectories, save_plot

        labels = [f"{r['method']} {r['level']}" for r in rows]
        print(f"wrote {save_plot(plot_trajectories(results, labels=labels, columns=len(args.methods)), args.plot)}")
    return EXIT_OK if all(r["status"] == "ok" for r in rows) else EXIT_FAILED


def _path(args, ready: Callable[[], None]) -> int:
    from .planning import plan

    _check_outputs(args)
    world = _load_world(args, trajectory=False)
    ready()
    path = plan(world, args.algorithm, args.neighbourhood, args.clearance)
    print(
        f"{world.name}: {path.algorithm} path with {len(path.waypoints_cells)} waypoints, {path.length_m:.3f} m, "
        f"{path.expansions} expansions, {path.time_s:.3f} s, min clearance {path.min_clearance_m:.3f} m"
    )
    _write_json(args.json, "path", path.as_dict())
    if args.plot:
        from .uav import plot_path, save_plot

        print(f"wrote {save_plot(plot_path(path, world), args.plot)}")
    return EXIT_OK


def _worlds(args, ready: Callable[[], None]) -> int:
    from .worlds import available_worlds, load_world

    if args.worlds_command == "generate":
        return _generate(args, ready)
    ready()
    for name in available_worlds():
        w = load_world(name)
        print(
            f"{name:16s} {w.dimension}D grid {'x'.join(map(str, w.grid.shape)):9s} "
            f"{len(w.obstacle_centres):4d} obstacles"
        )
    return EXIT_OK


def _generate(args, ready: Callable[[], None]) -> int:
    from ._output import check_writable
    from .worlds import generate_world, parse_seeds, write_world

    if str(args.out) == "-":
        raise _UsageError("--out -: worlds are written to a .json file or a directory, not standard output")
    seeds = parse_seeds(args.seeds)
    one_file = len(seeds) == 1 and args.out.suffix == ".json"
    if not one_file and args.out.suffix == ".json":
        raise _UsageError(f"--out {args.out}: several seeds need a directory, not a .json file")
    first = generate_world(args.family, seed=seeds[0], size=args.size, density=args.density)  # bad options: fail now
    check_writable(args.out if one_file else args.out / ".probe.json", "--out")
    ready()
    for seed in seeds:
        content = first if seed == seeds[0] else generate_world(args.family, seed=seed, size=args.size,
                                                                  density=args.density)  # fmt: skip
        target = write_world(content, args.out if one_file else args.out / f"{content['name']}.json")
        print(f"wrote {target}: {content['dimension']}D, {content['n_obstacles']} obstacles, "
              f"start {content['start']}, goal {content['goal']}")  # fmt: skip
    return EXIT_OK


def _study(args, ready: Callable[[], None]) -> int:
    from .worlds import WorldError, read_world, world_from_dict

    for spec in args.levels:
        GuessSpec.parse(spec)
    if "multi" in args.inits and "psem" not in args.methods:
        raise _UsageError("PSM solves a single segment: --inits multi needs --methods psem")
    if args.worlds and args.seeds:
        raise _UsageError("--seeds selects the worlds of a --suite; --worlds names them")
    if args.workers and (args.serial or args.scheduler):
        raise _UsageError("--workers sizes the LocalCluster; it does not apply with --serial or --scheduler")
    if args.cache_dir and args.no_cache:
        raise _UsageError("--cache-dir and --no-cache contradict each other")
    if args.worlds:
        worlds = {}
        for name in args.worlds:
            content, where = read_world(name)
            world = world_from_dict(content, where)
            world.check_endpoints()
            if world.name in worlds:
                raise WorldError(f"two worlds are named {world.name!r}")
            worlds[world.name] = content
    else:
        from .worlds import SUITES, parse_seeds, suite_worlds

        if args.suite not in SUITES:
            raise _UsageError(f"unknown suite {args.suite!r}; use one of {sorted(SUITES)}")
        worlds = suite_worlds(args.suite, parse_seeds(args.seeds or "0:10"))
    from .ocp import RefinementSettings
    from .uav import RUN_COLUMNS, Config, dask_available, run_study, write_tables

    if str(args.out) == "-" or (args.out.exists() and not args.out.is_dir()):
        raise _UsageError(f"--out {args.out}: a study writes a directory, not a file or standard output")
    scheduler = "serial" if args.serial else (args.scheduler or "local")
    if scheduler != "serial" and not dask_available():
        if args.scheduler:
            raise _UsageError("--scheduler needs dask.distributed: pip install -e '.[scale]'")
        print("note: dask.distributed is not installed (pip install -e '.[scale]'): running serially",
              file=sys.stderr)  # fmt: skip
        scheduler = "serial"
    configs = [Config(world=w, init=i, level=lv, constraints=not args.raw, method=m)
               for w in worlds for lv in args.levels for i in args.inits for m in args.methods
               if not (m == "psm" and i == "multi")]  # fmt: skip
    settings = RefinementSettings(time_limit_s=args.time_limit, ipopt_budget=args.ipopt_budget)
    ready()
    where = "this process" if scheduler == "serial" else scheduler if args.scheduler else "a LocalCluster"
    print(f"study: {len(worlds)} worlds x {len(configs) // len(worlds)} configurations = {len(configs)} runs "
          f"on {where}; rows stream to {args.out / 'runs.jsonl'}", flush=True)  # fmt: skip
    rows = run_study(configs, worlds, out=args.out, settings=settings, time_weight=args.time_weight,
                     scheduler=scheduler, workers=args.workers,
                     cache_dir=False if args.no_cache else args.cache_dir, progress=not args.quiet)  # fmt: skip
    summary, paths = write_tables(args.out, rows, RUN_COLUMNS)
    if rows:
        from .uav import plot_study, save_plot

        paths.append(save_plot(plot_study(summary, rows), args.out / "study.png"))
    from .uav import SUMMARY_COLUMNS, markdown_table

    print(markdown_table(summary, SUMMARY_COLUMNS))
    print("wrote " + ", ".join(map(str, paths)))
    if len(rows) < len(configs):
        print(f"jaxtraj: interrupted: {len(rows)} of {len(configs)} runs finished; run the same command again "
              "to resume", file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    return EXIT_OK


COMMANDS = {"study": _study, "worlds": _worlds, "path": _path, "plan": _plan, "levels": _levels, "solve": _solve}


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxtraj`` command; returns the exit status (see the module docstring).

    Each command checks its input first and calls ``ready()`` when the work starts: a
    ``ValueError`` before that is bad input (2), any exception after it an internal error (3),
    except :class:`~jaxtraj.planning.PlanningError` (no grid path: 2).
    """
    from . import _interrupt

    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, already printed)
        return int(exc.code or 0)
    started = [False]

    def ready() -> None:  # the input is checked; the work (and any compilation) starts
        if _interrupt.requested():  # a Ctrl-C during the checks (or JAX's import): stop here
            raise KeyboardInterrupt
        started[0] = True
        if args.command in ("solve", "plan", "levels", "study") and not args.no_cache:
            from .ocp import enable_compilation_cache

            enable_compilation_cache()

    outputs = [getattr(args, flag, None) for flag in ("json", "csv")]  # --export takes a .csv file only
    to_stdout = any(str(out) == "-" for out in outputs if out is not None)
    with _interrupt.sigint_requests_stop(message="jaxtraj: interrupted"), contextlib.ExitStack() as stack:
        if to_stdout:
            from ._output import data_on_stdout

            stack.enter_context(data_on_stdout())
        try:
            return COMMANDS[args.command](args, ready)
        except KeyboardInterrupt:  # from ready(), or a Ctrl-C that came before the handler was in place
            print("jaxtraj: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        except Exception as exc:
            from ._output import OutputError
            from .planning import PlanningError

            if args.debug:
                raise
            if isinstance(exc, OutputError):
                print(f"jaxtraj: error: {_one_line(exc)}", file=sys.stderr)
                return EXIT_OUTPUT
            if isinstance(exc, PlanningError) or (isinstance(exc, ValueError) and not started[0]):
                print(f"jaxtraj: error: {_one_line(exc)}", file=sys.stderr)
                return EXIT_USAGE
            print(
                f"jaxtraj: internal error: {type(exc).__name__}: {_one_line(exc)} (run with --debug for the traceback)",
                file=sys.stderr,
            )
            return EXIT_INTERNAL


def run() -> None:
    """The console script: :func:`main`, then end the process with its status at once.

    Everything is written by then (outputs are closed, JAX and numba write their caches when
    they compile), so the interpreter's shutdown is skipped: JAX's exit handlers take about
    0.5 s, and during shutdown Python restores its default Ctrl-C handler, which would end the
    process with status -2."""
    try:
        status = main()
    except KeyboardInterrupt:  # a Ctrl-C in the moment main restores Python's handler
        print("jaxtraj: interrupted", file=sys.stderr)
        status = EXIT_INTERRUPTED
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
