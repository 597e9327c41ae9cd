"""Bad input and faults: one clear line, the exit-code contract, nothing lost or faked.

Every bad world is generated here from a shipped world; the Ctrl-C tests signal a real
``jaxtraj`` subprocess.
"""

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
import tracemalloc

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import double_integrator

from jaxtraj import OCP, PSM, Mesh, _interrupt, load_world, solve
from jaxtraj._output import strict, to_json, write_text
from jaxtraj.cli import (
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    PLAN_TIME_LIMIT_S,
    _Heartbeat,
    _parser,
    main,
)
from jaxtraj.ocp import MAX_NLP_BYTES, IpoptIterate, OptionError, RefinementSettings, check_options, nlp_bytes, refine
from jaxtraj.planning import segment_clearance
from jaxtraj.uav import DEFAULT_TIME_WEIGHT, keep_out_excess, plan_trajectory, uav_problem
from jaxtraj.worlds import WorldError, data_dir, world_from_dict


def shipped(name="simple2"):
    return json.loads((data_dir() / f"{name}.json").read_text())


def run_cli(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err.strip()


def assert_one_line(err, *fragments):
    assert err.count("\n") == 0 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err


# ---- world files -----------------------------------------------------------------------------


def _set(path, value):
    def mutate(d):
        *head, last = path
        for key in head:
            d = d[key]
        d[last] = value

    return mutate


def _pop(*path):
    def mutate(d):
        *head, last = path
        for key in head:
            d = d[key]
        d.pop(last)

    return mutate


def _grid_value(cell, value):
    def mutate(d):
        d["grid"][cell[0]][cell[1]] = value

    return mutate


BAD_WORLDS = [
    (_pop("metric", "flight_altitude_m"), "missing field 'metric.flight_altitude_m'"),
    (_set(["cell_size_m"], [0.5]), "'cell_size_m' must be a finite positive number, got [0.5]"),
    (_set(["cell_size_m"], "0.5"), "'cell_size_m' must be a finite positive number, got '0.5'"),
    (_set(["cell_size_m"], math.inf), "'cell_size_m' must be a finite positive number"),
    (_set(["cell_size_m"], -1), "'cell_size_m' must be a finite positive number"),
    (_set(["grid_shape"], 8), "'grid_shape' must be a list of 2 positive integers"),
    (_set(["goal"], [1, 0]), "'start' and 'goal' are the same cell [1, 0]"),
    (_set(["metric", "start_m"], [math.nan, -2.0, 1.0]), "'metric.start_m' must be a finite number, got nan"),
    (_set(["origin_m"], [math.nan, -2.0]), "'origin_m' must be a finite number"),
    (_set(["metric", "obstacle_radius_m"], math.inf), "'metric.obstacle_radius_m' must be a finite positive number"),
    (_set(["metric", "obstacle_radius_m"], -0.3), "'metric.obstacle_radius_m' must be a finite positive number"),
    (_set(["metric", "start_m"], [1.25, 1.5, 1.0]), "metric.start_m [1.25, 1.5, 1.0] is not the start cell [1, 0]"),
    (_set(["metric", "start_m"], [-1.25, -2.0, 1.5]), "is not the start cell"),  # off the flight altitude
    (_set(["start"], [1.5, 0]), "'start' has fractional entries"),
    (_set(["obstacles"], [[2.5, 2]]), "'obstacles' has fractional entries"),
    (_grid_value((0, 0), 7), "'grid' values must be 0 (free), 1 (blocked), 2 (start) or 3 (goal), got [7]"),
    (_grid_value((0, 0), 2), "start marker 2 at [0, 0]"),
    (_set(["obstacles"], [[1, 0]]), "start [-1.25, -2.0, 1.0] lies inside the obstacle at cell [1, 0]"),
    (_set(["name"], ""), "'name' must be a non-empty string"),
    (_set(["dimension"], True), "'dimension' must be 2 or 3"),
    (_set(["grid"], [[0, 1], [0]]), "'grid' must be a rectangular array of integers"),
    (_set(["metric", "position_bounds_m", "x"], [2.0]), "'metric.position_bounds_m.x' must be a list of 2 numbers"),
    (_set(["metric"], []), "'metric' must be a JSON object"),
    (_set(["notes"], "text"), "'notes' must be a list of strings"),
    (_set(["start"], [[1, 0], [2, 0]]), "'start' must be one cell, got 2"),
    # the earlier cases stay answered
    (_pop("grid"), "missing field 'grid'"),
    (_set(["dimension"], 4), "'dimension' must be 2 or 3"),
    (_set(["grid_shape"], [3, 3]), "'grid_shape' says"),
    (_set(["start"], [99, 0]), "'start' has cells outside the grid"),
    (_set(["start"], [2, 2]), "start cell [2, 2] is blocked"),
    (_set(["metric", "keep_out_radius_m"], 1.0), "keep_out_radius_m"),
    (_pop("metric", "position_bounds_m"), "missing field 'metric.position_bounds_m'"),
]


@pytest.mark.parametrize("mutate, message", BAD_WORLDS)
def test_bad_world_is_named_in_one_line(mutate, message, tmp_path, capsys):
    data = shipped()
    mutate(data)
    with pytest.raises(WorldError) as info:
        world_from_dict(copy.deepcopy(data), "w.json")
    assert message in str(info.value) and "\n" not in str(info.value)
    # and through the command line, as a file: exit 2, one line, before any work
    path = tmp_path / "w.json"
    path.write_text(json.dumps(data))  # NaN and inf as Python's json writes them
    rc, out, err = run_cli(["plan", "--world", str(path), "--no-cache"], capsys)
    assert rc == EXIT_USAGE and out == ""
    assert_one_line(err, "jaxtraj: error: world", str(path), message)


def test_world_file_that_is_not_utf8_names_the_file(tmp_path, capsys):
    path = tmp_path / "latin1.json"
    path.write_bytes(json.dumps(shipped()).replace('"simple2"', '"caf\u00e9"').encode("latin-1"))
    rc, out, err = run_cli(["path", "--world", str(path)], capsys)
    assert rc == EXIT_USAGE
    assert_one_line(err, str(path), "not UTF-8")


def test_every_shipped_world_passes_the_checks():
    for name in (
        "columns",
        "forest",
        "orchard",
        "random_columns",
        "random_spheres",
        "simple",
        "simple2",
        "simple3",
        "walls",
    ):
        load_world(name)


def test_start_in_a_keep_out_zone_is_refused_before_any_solve(tmp_path, capsys):
    # an obstacle listed next to the start (its grid cell free): the planner would not see it,
    # and the optimiser could never leave the start; before, plan ground through 8 x 1000 IPOPT iterations
    data = shipped("walls")  # cells of 0.174 m, keep-out radius 0.195 m
    data["obstacles"].append([1, 3])
    path = tmp_path / "near.json"
    path.write_text(json.dumps(data))
    load_world(path)  # a valid world for grid planning
    with pytest.raises(WorldError, match="within the keep-out radius"):
        uav_problem(load_world(path))
    for command in (["plan"], ["solve"], ["levels", "--levels", "position"]):
        start = time.perf_counter()
        rc, out, err = run_cli(command + ["--world", str(path), "--no-cache"], capsys)
        assert (
            rc == EXIT_USAGE and out == "" and time.perf_counter() - start < 60
        )  # no solve ran (a hang would not end)
        assert_one_line(
            err,
            "world " + str(path),
            "start [-0.173913, -1.652174, 1.0] lies within the keep-out radius",
            "cell [1, 3]",
        )


def test_3d_endpoints_next_to_an_obstacle_are_planned_and_said(capsys):
    # the goal lies 0.05 m from a cell, closer than the UAV radius: not refused, never silent
    rc, out, err = run_cli(
        ["plan", "--world", "forest", "--no-cache", "--quiet", "--max-iterations", "1", "--time-limit", "1"], capsys
    )
    assert rc == EXIT_FAILED  # one iteration in 1 s cannot end ok
    assert_one_line(err, "note: goal [0.4, 0.4, 0.6] lies 0.05 m from the occupied cell [13, 14, 6]",
                    "closer than the UAV radius 0.0717 m")  # fmt: skip


# ---- options, numbers, sizes, outputs ---------------------------------------------------------


def test_ipopt_options_are_typed_as_ipopt_wants():
    typed = check_options(
        {"max_wall_time": 60, "tol": "1", "max_iter": "25", "mu_strategy": "adaptive", "acceptable_tol": 1e-6}
    )
    assert typed == {
        "max_wall_time": 60.0,
        "tol": 1.0,
        "max_iter": 25,
        "mu_strategy": "adaptive",
        "acceptable_tol": 1e-6,
    }
    assert isinstance(typed["max_wall_time"], float) and isinstance(typed["max_iter"], int)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"max_itr": 5}, "IPOPT option max_itr=5: unknown option"),
        ({"max_iter": 2.5}, "max_iter=2.5: takes an integer"),
        ({"tol": -1.0}, "tol=-1.0: value not allowed (valid: 0 < default 1e-08 <= +inf)"),
        ({"mu_strategy": "fast"}, "valid settings: monotone, adaptive"),
        ({"linear_solver": "ma57"}, "this IPOPT build has mumps only"),
        ({"tol": None}, "a number or a string is needed"),
        ({"print_level": True}, "a number or a string is needed"),
    ],
)
def test_bad_ipopt_option_is_refused_naming_it(options, message):
    with pytest.raises(OptionError) as info:
        check_options(options)
    assert message in str(info.value)


def test_library_refuses_a_bad_option_before_the_path_and_compile():
    calls = []
    problem = double_integrator(tf_bounds=(1, 1))
    with pytest.raises(OptionError, match="unknown option"):
        solve(problem, Mesh.single(5), options={"no_such_option": 1}, monitor=calls.append)
    with pytest.raises(OptionError, match="takes a number"):
        plan_trajectory(load_world("simple2"), method=PSM(), options={"tol": "x"})
    assert calls == []


@pytest.mark.parametrize(
    "argv, message",
    [
        (["solve", "--world", "simple2", "--ipopt", "max_wall_time=x"], "max_wall_time='x': takes a number"),
        (["solve", "--world", "simple2", "--ipopt", "nonsense=1"], "nonsense='1': unknown option"),
        (["solve", "--world", "simple2", "--ipopt", "novalue"], "must be KEY=VALUE"),
        (["solve", "--world", "simple2", "--points", "100000"], "GiB (limit 2 GiB)"),
        (["solve", "--world", "simple2", "--points", "2"], "--points: must be >= 3"),
        (["solve", "--world", "simple2", "--segments", "0"], "--segments: must be >= 1"),
        (["plan", "--world", "simple2", "--tol", "inf"], "--tol: must be finite"),
        (["plan", "--world", "simple2", "--tol", "nan"], "--tol: must be finite"),
        (["plan", "--world", "simple2", "--tol", "0"], "--tol: must be positive"),
        (["plan", "--world", "simple2", "--time-limit", "-5"], "--time-limit: must be positive"),
        (["plan", "--world", "simple2", "--time-weight", "-1"], "--time-weight: must be >= 0"),
        (["plan", "--world", "simple2", "--dense-per-interval", "1"], "--dense-per-interval: must be >= 2"),
        (["plan", "--world", "simple2", "--max-iterations", "0"], "--max-iterations: must be >= 1"),
        (["plan", "--world", "simple2", "--guess", "simple", "--control"], "control=True needs a path level"),
        (["plan", "--world", "simple2", "--method", "psm", "--init", "multi"], "PSM solves a single segment"),
        (["plan", "--world", "atlantis"], "unknown world 'atlantis'"),
        (["levels", "--world", "simple2", "--levels", "warp"], "unknown guess level 'warp'"),
        (
            ["plan", "--world", "simple2", "--plot", "out/figure.xyz"],
            "--plot out/figure.xyz: unknown figure format '.xyz'",
        ),
        (["plan"], "the following arguments are required: --world"),
        (["fly"], "invalid choice: 'fly'"),
    ],
)
def test_bad_command_line_is_one_line_and_exit_2(argv, message, capsys):
    rc, out, err = run_cli(
        argv + (["--no-cache"] if argv[0] in ("solve", "plan", "levels") and len(argv) > 1 else []), capsys
    )
    assert rc == EXIT_USAGE and out == ""
    assert_one_line(err, "jaxtraj: error:", message)


def test_unwritable_outputs_are_found_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    read_only = tmp_path / "ro"
    read_only.mkdir()
    read_only.chmod(0o500)
    cases = [
        (["solve", "--json", str(blocker / "r.json")], f"{blocker} is a file, not a directory"),
        (["plan", "--plot", str(blocker / "r.png")], "--plot"),
        (["levels", "--csv", str(tmp_path)], "is a directory"),
    ]
    if os.geteuid() != 0:  # root writes anywhere
        cases.append((["plan", "--json", str(read_only / "r.json")], "cannot write there"))
    try:
        for argv, message in cases:
            rc, out, err = run_cli([argv[0], "--world", "simple2", "--no-cache", *argv[1:]], capsys)
            assert rc == EXIT_USAGE and out == ""
            assert_one_line(err, message)
    finally:
        read_only.chmod(0o700)


def test_nlp_size_check_matches_the_limit():
    problem = uav_problem(load_world("simple2"))
    assert nlp_bytes(problem, Mesh.single(500)) < MAX_NLP_BYTES  # the refinement's max_points fits
    assert nlp_bytes(problem, Mesh.single(100_000)) > 1e4 * MAX_NLP_BYTES
    with pytest.raises(ValueError, match="GiB"):
        solve(problem, Mesh.single(2000))


def test_minor_inputs_are_refused():
    world = load_world("simple2")
    with pytest.raises(ValueError, match="points must be an integer >= 3"):
        plan_trajectory(world, method=PSM(), points=0)
    dyn, cost = (lambda x, u, p: x), (lambda x, u, p: jnp.sum(x**2))
    with pytest.raises(ValueError, match="state_lower has NaN at index \\[1\\]"):
        OCP(dynamics=dyn, running_cost=cost, n_states=2, n_controls=0, state_lower=[0.0, math.nan])
    with pytest.raises(ValueError, match="n_states must be an integer >= 1, got 2.5"):
        OCP(dynamics=dyn, running_cost=cost, n_states=2.5, n_controls=0)
    with pytest.raises(ValueError, match="tf_max > 0"):
        OCP(dynamics=dyn, running_cost=cost, n_states=2, n_controls=0, tf_bounds=(0, 0))
    with pytest.raises(ValueError, match="initial_state must be finite where given"):
        OCP(dynamics=dyn, running_cost=cost, n_states=2, n_controls=0, initial_state=[0.0, math.inf])


def test_help_and_defaults():
    parser = _parser()
    levels = parser._subparsers._group_actions[0].choices["levels"]
    assert "path to a world JSON file" in " ".join(levels.format_help().split())
    args = parser.parse_args(["plan", "--world", "simple2"])
    assert args.time_limit == PLAN_TIME_LIMIT_S and math.isfinite(PLAN_TIME_LIMIT_S)
    assert args.time_weight == DEFAULT_TIME_WEIGHT  # the CLI's copy of the default
    assert "130 interrupted" in parser.format_help()


# ---- exit codes, strict JSON ---------------------------------------------------------------


def test_internal_error_is_one_line_exit_3_and_debug_shows_it(monkeypatch, capsys):
    import jaxtraj.ocp

    def broken(*args, **kwargs):
        raise ZeroDivisionError("something inside broke")

    monkeypatch.setattr(jaxtraj.ocp, "solve", broken)
    rc, out, err = run_cli(["solve", "--world", "simple2", "--points", "5", "--no-cache", "--quiet"], capsys)
    assert rc == EXIT_INTERNAL
    assert_one_line(err, "jaxtraj: internal error: ZeroDivisionError: something inside broke", "--debug")
    with pytest.raises(ZeroDivisionError):
        main(["solve", "--world", "simple2", "--points", "5", "--no-cache", "--quiet", "--debug"])


def test_json_is_strict_on_an_obstacle_free_world(tmp_path, capsys):
    data = shipped()
    data["grid"] = [[0] * 9 for _ in range(8)]
    data["grid"][1][0], data["grid"][6][7] = 2, 3
    data["obstacles"] = []
    world = tmp_path / "open.json"
    world.write_text(json.dumps(data))
    out = tmp_path / "r.json"
    rc, _, _ = run_cli(["solve", "--world", str(world), "--points", "12", "--guess", "position", "--json", str(out),
                        "--no-cache", "--quiet"], capsys)  # fmt: skip
    assert rc in (0, EXIT_FAILED)

    def refuse(constant):
        raise AssertionError(f"non-standard JSON constant {constant}")

    report = json.loads(out.read_text(), parse_constant=refuse)
    assert report["min_clearance_dense"] is None  # +inf: no obstacle
    assert [p for p in os.listdir(tmp_path) if p.startswith(".")] == []  # no temporary files left


def test_strict_json_helpers(tmp_path):
    value = {
        "a": math.inf,
        "b": [1.0, -math.inf, math.nan],
        "c": np.float64(2.5),
        "d": np.array([1, 2]),
        "e": (np.int64(3),),
    }
    assert strict(value) == {"a": None, "b": [1.0, None, None], "c": 2.5, "d": [1, 2], "e": [3]}
    assert "Infinity" not in to_json(value) and "NaN" not in to_json(value)
    target = write_text(tmp_path / "sub" / "x.json", to_json(value))
    assert json.loads(target.read_text())["a"] is None and os.listdir(tmp_path / "sub") == ["x.json"]


# ---- clearance measures on large worlds --------------------------------------------------------


def _brute_segment_clearance(points, centres, radius):
    a, b = points[:-1, None, :], points[1:, None, :]
    ab = b - a
    t = np.clip(np.sum((centres[None] - a) * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(a + t[..., None] * ab - centres[None], axis=2).min() - radius)


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_clearance_is_exact(dim, rng):
    for _ in range(100):
        points = rng.uniform(0, 10, (rng.integers(2, 9), dim))
        centres = rng.uniform(0, 10, (rng.integers(1, 60), dim))
        assert segment_clearance(points, centres, 0.3) == pytest.approx(
            _brute_segment_clearance(points, centres, 0.3), abs=1e-12
        )


@pytest.mark.slow
def test_clearance_measures_need_no_all_pairs_arrays(rng):
    # a 1000 x 1000 maze's worth of centres and an A*-like path of 2000 unit legs: all-pairs
    # arrays would be 2000 x 300 000 x 2 doubles (9.6 GB); the k-d tree needs a few MB
    centres = rng.integers(0, 1000, (300_000, 2)).astype(float)
    walk = np.cumsum(rng.choice([[1.0, 0.0], [0.0, 1.0]], 2000), axis=0) * 0.25
    tracemalloc.start()
    value = segment_clearance(walk, centres, 0.5)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 200e6
    # the reference: every centre within 5 of the walk's bounding box, leg by leg in chunks (a
    # centre outside it is farther than 5 from every leg, and the answer is nearer than that)
    margin = 5.0
    box = np.all((centres >= walk.min(axis=0) - margin) & (centres <= walk.max(axis=0) + margin), axis=1)
    near = centres[box]
    brute = min(_brute_segment_clearance(walk[i : i + 101], near, 0.5) for i in range(0, len(walk) - 1, 100))
    assert brute + 0.5 < margin
    assert value == pytest.approx(brute, abs=1e-12)


def test_keep_out_excess_matches_the_sum_over_obstacles(rng):
    world = load_world("simple2")
    p = np.column_stack([rng.uniform(-2, 2, (400, 2)), np.ones(400)])
    d = np.linalg.norm(p[:, None, :2] - world.obstacle_centres[None], axis=2)
    np.testing.assert_allclose(
        keep_out_excess(world, p), np.maximum(world.keep_out_radius - d, 0).sum(axis=1), atol=1e-15
    )


# ---- sign of life, stop requests -------------------------------------------------------------


class _Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_heartbeat_shows_iteration_and_objective():
    it = IpoptIterate(iteration=42, objective=12.5, inf_pr=1e-3, inf_du=1e-2, mu=1e-4, elapsed_s=5.0)
    tty = _Stream(True)
    beat = _Heartbeat(tty, period_s=2.0)
    beat(it)
    assert tty.text == ""  # not before the period
    beat.last -= 3.0
    beat(it)
    assert tty.text.startswith("\r") and "ipopt iteration   42" in tty.text
    assert " ".join(tty.text.split()[3:5]) == "objective 12.5"
    assert "\n" not in tty.text  # one updating line
    beat.clear()
    assert tty.text.endswith("\r\033[K")
    log = _Stream(False)
    beat = _Heartbeat(log)
    beat.last -= 3.0
    beat(it)
    assert log.text == ""  # a log gets a line every 10 s
    beat.last -= 10.0
    beat(it)
    assert log.text.endswith("\n") and "\r" not in log.text


def _free_time_double_integrator():
    return double_integrator(cost=lambda x, u, p: 1 + 0.5 * u[0] ** 2, tf_bounds=(0.1, 10.0))


def test_monitor_sees_every_iteration():
    seen = []
    sol = solve(_free_time_double_integrator(), Mesh.single(8), monitor=seen.append)
    assert sol.success and [it.iteration for it in seen] == list(range(sol.iterations + 1))
    assert seen[-1].objective == pytest.approx(sol.objective, rel=1e-6)


def test_a_stop_request_ends_ipopt_and_the_refinement():
    _interrupt.request()
    try:
        sol = solve(_free_time_double_integrator(), Mesh.single(8))
        assert sol.status == 5 and not sol.success and sol.iterations == 0  # IPOPT's User_Requested_Stop
        result = refine(
            _free_time_double_integrator(), Mesh.single(8), "simple", method=PSM(), settings=RefinementSettings()
        )
        assert result.stop_reason == "interrupted" and result.iterations == 1 and not result.success
    finally:
        _interrupt.clear()


def _start_plan(tmp_path, *extra):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    argv = [sys.executable, "-m", "jaxtraj", "plan", "--world", "walls", "--method", "psm", *extra]
    return subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


@pytest.mark.slow
def test_ctrl_c_during_refinement_stops_promptly_and_writes_what_was_finished(tmp_path):
    out = tmp_path / "r.json"
    proc = _start_plan(tmp_path, "--json", str(out))
    first = proc.stdout.readline()  # the first refinement iteration's line: IPOPT is on the next mesh
    while first.startswith("  ipopt iteration"):  # the 10 s heartbeat, where compiling took that long
        first = proc.stdout.readline()
    assert first.startswith("[ 1]"), first
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert time.perf_counter() - sent < 30  # the next IPOPT iteration, or the 3 s grace
    assert proc.returncode == EXIT_INTERRUPTED
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) <= 1, stderr
    assert [p for p in os.listdir(tmp_path) if p.startswith(".")] == []  # no partial file
    if out.exists():  # IPOPT stopped at its next iteration: what was finished, marked
        report = json.loads(out.read_text())
        assert report["stop_reason"] == "interrupted" and report["success"] is False
        assert "INTERRUPTED (stop: interrupted)" in stdout
    else:  # the process was inside code that cannot look (a compile): ended after the grace period
        assert stderr.strip() == "jaxtraj: interrupted"


@pytest.mark.slow
def test_ctrl_c_during_start_up_is_one_line(tmp_path):
    proc = _start_plan(tmp_path)
    time.sleep(0.7)  # importing JAX
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_INTERRUPTED
    # stopped where the input checks end, or by the watcher inside an import or a compile
    assert stderr.strip().splitlines() == ["jaxtraj: interrupted"], stderr
    assert "[ 1]" not in stdout  # no refinement iteration ran
