"""Bad inputs and faults, tried as a new user would: the answer each gets from the command line.

Every case runs ``python -m jaxtraj ...`` in a fresh process (bad worlds are generated from a
shipped world in a temporary directory) and records the exit status, the number of lines on
stderr, whether a traceback appeared, the first stderr line and the wall time. Ctrl-C cases send
SIGINT after a delay. Writes ``<out>/bad_inputs.md`` and prints it.

    python bench/bench_bad_inputs.py [--out bench/results] [--huge]

``--huge`` adds a 2000 x 2000 maze (about 1.2 million blocked cells): the A* path and its
reported time, and the size check of ``plan`` on it.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine  # bench/, beside this script

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "jaxtraj" / "worlds" / "data"


def shipped(name: str = "simple2") -> dict:
    return json.loads((DATA / f"{name}.json").read_text())


def world_file(directory: Path, label: str, mutate, base: str = "simple2") -> str:
    data = copy.deepcopy(shipped(base))
    mutate(data)
    path = directory / f"{label}.json"
    path.write_text(json.dumps(data))
    return str(path)


def set_(*path_value):
    *path, value = path_value

    def mutate(d):
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value

    return mutate


def pop(*path):
    def mutate(d):
        for key in path[:-1]:
            d = d[key]
        d.pop(path[-1])

    return mutate


def cases(tmp: Path, huge: bool) -> list[tuple[str, list[str], float | None]]:
    """(description, argv after ``jaxtraj``, seconds before SIGINT or None)."""
    w = lambda label, mutate, base="simple2": world_file(tmp, label, mutate, base)  # noqa: E731

    def grid_value(d):
        d["grid"][0][0] = 7

    def near_obstacle(d):
        d["obstacles"].append([1, 3])

    def open_world(d):
        d["grid"] = [[0] * 9 for _ in range(8)]
        d["grid"][1][0], d["grid"][6][7] = 2, 3
        d["obstacles"] = []

    blocker = tmp / "a_file"
    blocker.write_text("x")
    (tmp / "latin1.json").write_bytes(json.dumps(shipped()).replace('"simple2"', '"caf\u00e9"').encode("latin-1"))
    out = [
        (
            "Ctrl-C 2 s into plan (start-up, compile)",
            ["plan", "--world", "walls", "--method", "psm", "--json", str(tmp / "i1.json")],
            2.0,
        ),
        (
            "Ctrl-C 10 s into plan (IPOPT)",
            ["plan", "--world", "columns", "--method", "psm", "--guess", "orientation", "--json", str(tmp / "i2.json")],
            10.0,
        ),  # fmt: skip
        ("Ctrl-C 0.5 s into solve (imports)", ["solve", "--world", "simple2"], 0.5),
        (
            "--ipopt max_wall_time=60 (valid)",
            ["plan", "--world", "simple2", "--method", "psm", "--ipopt", "max_wall_time=60", "--quiet"],
            None,
        ),
        (
            "--ipopt tol=1e-6 (valid)",
            ["plan", "--world", "simple2", "--method", "psm", "--ipopt", "tol=1e-6", "--quiet"],
            None,
        ),
        (
            "--ipopt tol=1 (valid, loose)",
            ["solve", "--world", "simple2", "--points", "15", "--guess", "position", "--ipopt", "tol=1", "--quiet"],
            None,
        ),
        ("--ipopt tol=-1", ["solve", "--world", "simple2", "--ipopt", "tol=-1"], None),
        ("--ipopt max_iter=2.5", ["solve", "--world", "simple2", "--ipopt", "max_iter=2.5"], None),
        ("--ipopt unknown name", ["solve", "--world", "simple2", "--ipopt", "max_itr=5"], None),
        ("--ipopt mu_strategy=fast", ["plan", "--world", "simple2", "--ipopt", "mu_strategy=fast"], None),
        ("--ipopt linear_solver=ma27", ["solve", "--world", "simple2", "--ipopt", "linear_solver=ma27"], None),
        ("--json under a file", ["plan", "--world", "simple2", "--json", str(blocker / "r.json")], None),
        ("--plot under a file", ["solve", "--world", "simple2", "--plot", str(blocker / "r.png")], None),
        ("--plot unknown format", ["plan", "--world", "simple2", "--plot", str(tmp / "r.xyz")], None),
        ("--csv is a directory", ["levels", "--world", "simple2", "--csv", str(tmp)], None),
        (
            "not converged (--max-iter 3)",
            ["solve", "--world", "simple2", "--points", "15", "--max-iter", "3", "--quiet"],
            None,
        ),
        ("--points 100000", ["solve", "--world", "simple2", "--points", "100000"], None),
        ("--tol inf", ["plan", "--world", "simple2", "--tol", "inf"], None),
        ("--time-limit -5", ["plan", "--world", "simple2", "--time-limit", "-5"], None),
        ("--points x", ["solve", "--world", "simple2", "--points", "x"], None),
        ("unknown world", ["plan", "--world", "atlantis"], None),
        (
            "missing metric.flight_altitude_m",
            ["plan", "--world", w("no_altitude", pop("metric", "flight_altitude_m"))],
            None,
        ),
        ("cell_size_m a list", ["plan", "--world", w("size_list", set_("cell_size_m", [0.5]))], None),
        ("cell_size_m a string", ["plan", "--world", w("size_str", set_("cell_size_m", "0.5"))], None),
        ("cell_size_m infinite", ["plan", "--world", w("size_inf", set_("cell_size_m", math.inf))], None),
        ("grid_shape an integer", ["plan", "--world", w("shape_int", set_("grid_shape", 8))], None),
        ("start == goal", ["plan", "--world", w("same", set_("goal", [1, 0]))], None),
        ("NaN start_m", ["plan", "--world", w("nan_start", set_("metric", "start_m", [math.nan, -2.0, 1.0]))], None),
        ("NaN origin", ["plan", "--world", w("nan_origin", set_("origin_m", [math.nan, -2.0]))], None),
        (
            "infinite obstacle radius",
            ["plan", "--world", w("r_inf", set_("metric", "obstacle_radius_m", math.inf))],
            None,
        ),
        ("negative obstacle radius", ["plan", "--world", w("r_neg", set_("metric", "obstacle_radius_m", -0.3))], None),
        (
            "start_m not the start cell",
            ["plan", "--world", w("start_m", set_("metric", "start_m", [1.25, 1.5, 1.0]))],
            None,
        ),
        ("fractional cell", ["plan", "--world", w("frac", set_("start", [1.5, 0]))], None),
        ("grid value 7", ["plan", "--world", w("value7", grid_value)], None),
        ("non-UTF-8 file", ["plan", "--world", str(tmp / "latin1.json")], None),
        ("start inside a listed obstacle", ["plan", "--world", w("inside", set_("obstacles", [[1, 0]]))], None),
        (
            "start in a keep-out zone (walls + obstacle [1, 3])",
            ["plan", "--world", w("near", near_obstacle, "walls")],
            None,
        ),
        ("3D world forest (goal in a keep-out zone)", ["plan", "--world", "forest"], None),
        (
            "obstacle-free world, --json",
            [
                "solve",
                "--world",
                w("open", open_world),
                "--points",
                "12",
                "--guess",
                "position",
                "--json",
                str(tmp / "open_out.json"),
                "--quiet",
            ],
            None,
        ),  # fmt: skip
    ]
    if huge:
        rng = np.random.default_rng(0)
        grid = (rng.random((2000, 2000)) < 0.3).astype(int)
        grid[0, 0] = grid[-1, -1] = 0
        grid[:2, :2] = grid[-2:, -2:] = 0
        data = shipped()
        size = 4.0 / 1999
        data.update(grid_shape=[2000, 2000], grid=grid.tolist(), start=[0, 0], goal=[1999, 1999], cell_size_m=size,
                    origin_m=[-2.0, -2.0], obstacles=np.argwhere(grid == 1).tolist(), lazy_theta_path=[[0, 0]],
                    astar_path=[[0, 0]])  # fmt: skip
        radius = size * 0.5**0.5
        data["metric"].update(start_m=[-2.0, -2.0, 1.0], goal_m=[2.0, 2.0, 1.0], obstacle_radius_m=radius,
                              uav_safe_radius_m=0.0, keep_out_radius_m=radius)  # fmt: skip
        maze = tmp / "maze2000.json"
        maze.write_text(json.dumps(data))
        out += [
            ("2000 x 2000 maze: path --algorithm astar", ["path", "--world", str(maze), "--algorithm", "astar"], None),
            ("2000 x 2000 maze: plan (size check)", ["plan", "--world", str(maze)], None),
        ]
    return out


def run_case(argv: list[str], interrupt_after: float | None, cwd: Path) -> dict:
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "jaxtraj", *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    if interrupt_after is not None:
        time.sleep(interrupt_after)
        proc.send_signal(signal.SIGINT)
        sent = time.perf_counter()
    stdout, stderr = proc.communicate(timeout=900)
    wall = time.perf_counter() - (sent if interrupt_after is not None else start)
    lines = [line for line in stderr.splitlines() if line.strip()]
    answer = lines[-1] if lines else (stdout.strip().splitlines() or [""])[-1]
    return {"rc": proc.returncode, "stderr_lines": len(lines), "traceback": "Traceback" in stderr,
            "answer": answer, "wall_s": wall}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "results")
    parser.add_argument("--huge", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as directory:
        tmp = Path(directory)
        for label, case_argv, after in cases(tmp, args.huge):
            result = run_case(case_argv, after, tmp)
            if label.startswith("obstacle-free"):
                text = (tmp / "open_out.json").read_text()
                result["answer"] += f" (JSON: Infinity {'present' if 'Infinity' in text else 'absent'})"
            leftovers = [p for p in os.listdir(tmp) if p.startswith(".")]
            result["answer"] += f" [temporary files left: {leftovers}]" if leftovers else ""
            rows.append((label, result))
            print(f"{label}: rc {result['rc']} ({result['wall_s']:.1f} s) {result['answer'][:160]}", flush=True)
    lines = [
        "# Bad inputs and faults: the command line's answers\n",
        f"{datetime.date.today()}, {machine()}. "
        "`python bench/bench_bad_inputs.py" + (" --huge" if args.huge else "") + "`. Time: from the start "
        "(or from the Ctrl-C) to the exit, including Python and imports.\n",
        "| case | exit | stderr lines | traceback | time (s) | answer (last stderr line, else last stdout line) |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in rows:
        answer = r["answer"].replace("|", "\\|")
        lines.append(
            f"| {label} | {r['rc']} | {r['stderr_lines']} | {'yes' if r['traceback'] else 'no'} "
            f"| {r['wall_s']:.1f} | {answer} |"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bad_inputs.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'bad_inputs.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
