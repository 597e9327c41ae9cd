"""Matplotlib figures of worlds, paths and trajectories (metres, top view).

Every function returns a :class:`matplotlib.figure.Figure` and touches no global state: the
figures are made without :mod:`matplotlib.pyplot`, so importing this module selects no backend
and keeps no figure alive. A notebook displays a returned figure inline; :func:`save` writes one
to a file (atomically, :func:`jaxtraj.output.save_figure`). The single-panel functions take
``ax=`` to draw into an existing axes (of any figure) instead of a new figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from .output import save_figure
from .solution import Solution, dense_times
from .worlds import World

__all__ = ["draw_world", "plot_path", "plot_trajectory_xy", "plot_plan", "plot_trajectories", "save"]


def save(fig: Figure, out: str | Path) -> Path:
    """Write ``fig`` to ``out`` (format from the suffix, tight bounding box, the figure's dpi)
    and return the path."""
    return save_figure(fig, out, bbox_inches="tight")


def _axes(ax: Axes | None, figsize=(6, 6), dpi: int = 120) -> tuple[Figure, Axes]:
    if ax is not None:
        return cast(Figure, ax.get_figure()), ax
    fig = Figure(figsize=figsize, dpi=dpi)
    return fig, fig.subplots()


def draw_world(ax, world: World, grid: bool = True) -> None:
    """Draw blocked cells, obstacles with keep-out circles, start and goal on ``ax`` (x right, y up)."""
    if grid:
        occupied = np.argwhere(world.grid == 1)
        for cell in occupied:
            cx, cy = world.cells_to_metres(cell)[:2]
            half = world.cell_size / 2
            ax.add_patch(Rectangle((cx - half, cy - half), world.cell_size, world.cell_size, color="0.85", zorder=0))
    for centre in world.obstacle_centres:
        ax.add_patch(Circle(centre[:2], world.obstacle_radius, color="0.45", alpha=0.6, zorder=1))
        ax.add_patch(Circle(centre[:2], world.keep_out_radius, fill=False, ls="--", color="tab:red", lw=0.8, zorder=1))
    ax.plot(*world.start[:2], "o", color="tab:green", ms=8, label="start", zorder=5)
    ax.plot(*world.goal[:2], "*", color="tab:purple", ms=12, label="goal", zorder=5)
    bounds = world.position_bounds
    ax.set_xlim(bounds[0])
    ax.set_ylim(bounds[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def plot_trajectory_xy(
    solution: Solution, world: World, *, waypoints=None, title: str = "", ax: Axes | None = None
) -> Figure:
    """Top view of a solution: the interpolated trajectory coloured by speed, its nodes,
    the obstacles with keep-out circles, and optionally the planned ``waypoints`` ``(K, >=2)`` (m)."""
    fig, ax = _axes(ax)
    draw_world(ax, world)
    if waypoints is not None:
        wp = np.asarray(waypoints)
        ax.plot(wp[:, 0], wp[:, 1], "--", color="0.3", lw=1, label="path")
    _draw_speed(ax, fig, solution)
    ax.plot(solution.states[:, 0], solution.states[:, 1], "k.", ms=4, label="nodes", zorder=4)
    status = "converged" if solution.success else f"NOT converged: {solution.message[:40]}"
    ax.set_title(
        title or f"{world.name}: J = {solution.objective:.3g}, t_f = {solution.tf:.2f} s ({status})", fontsize=9
    )
    ax.legend(loc="upper left", fontsize=7)
    return fig


def plot_path(path, world: World, *, ax: Axes | None = None) -> Figure:
    """Top view of a planned :class:`~jaxtraj.planning.GridPath` on its world's grid."""
    fig, ax = _axes(ax)
    draw_world(ax, world)
    wp = np.asarray(path.waypoints_m)
    ax.plot(wp[:, 0], wp[:, 1], "-o", color="tab:blue", ms=4, lw=1.5, label=f"{path.algorithm} path", zorder=4)
    ax.set_title(
        f"{world.name}: {path.algorithm}, {path.neighbourhood}-neighbourhood{', clearance' if path.clearance else ''}\n"
        f"length {path.length_m:.3f} m, min clearance {path.min_clearance_m:.3f} m",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=7)
    return fig


def _draw_speed(ax, fig, solution: Solution) -> None:
    t = dense_times(solution.mesh, solution.break_times, per_interval=10)
    x = solution.state(t)
    sc = ax.scatter(x[:, 0], x[:, 1], c=np.linalg.norm(x[:, 3:6], axis=1), s=3, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="speed [m/s]", shrink=0.7)


def plot_plan(result) -> Figure:
    """The paper's three views and the diagnostics of a :class:`~jaxtraj.pipeline.PlanResult`:
    (a) path on the grid, (b) trajectory coloured by speed, (c) collocation nodes with the
    keep-out circles and the closest approach to an obstacle marked, (d) position and velocity
    against time with the speed bounds,
    (e) controls against their bounds, (f) ``eps_a`` per interval with segment boundaries."""
    world, sol, err = result.world, result.solution, result.refinement.error
    fig = Figure(figsize=(17, 10), dpi=100)
    axes = fig.subplots(2, 3)
    (a, b, c), (d, e, f) = axes
    draw_world(a, world)
    wp = result.path.waypoints_m
    a.plot(wp[:, 0], wp[:, 1], "-o", color="tab:blue", ms=4, label="Lazy Theta* path", zorder=4)
    a.set_title("(a) planned path", fontsize=10)
    a.legend(loc="upper left", fontsize=7)
    draw_world(b, world, grid=False)
    _draw_speed(b, fig, sol)
    b.set_title(f"(b) trajectory, J = {sol.criterion:.4g}, t_f = {sol.tf:.3g} s", fontsize=10)
    draw_world(c, world, grid=False)
    segments = np.repeat(np.arange(sol.mesh.n_segments), np.asarray(sol.mesh.points) - 1)
    c.scatter(sol.states[:, 0], sol.states[:, 1], s=10, c="k", zorder=4, label="nodes")
    c.plot(*sol.states[sol.mesh.offsets, :2].T, "s", color="tab:orange", ms=6, zorder=5, label="segment starts")
    m = result.measures
    if np.isfinite(m["min_clearance_dense"]):
        closest = sol.state(m["closest_time"])[0]
        c.plot(closest[0], closest[1], "x", color="tab:red", ms=11, mew=2.5, zorder=6,
               label=f"closest approach, clearance {1e3 * m['min_clearance_dense']:.1f} mm")  # fmt: skip
    c.set_title(f"(c) collocation nodes ({sol.mesh.n_nodes} nodes, {sol.mesh.n_segments} segments, "
                f"{m['check_rows']} check rows)", fontsize=10)  # fmt: skip
    c.legend(loc="upper left", fontsize=7)
    t = np.linspace(0, sol.tf, 400)
    x, u = sol.state(t), sol.control(t)
    for i, name in enumerate(("x", "y", "z", "vx", "vy", "vz")):
        d.plot(t, x[:, i], label=name, ls="-" if i < 3 else "--")
    vmax = sol.problem.state_upper[3]
    d.axhline(vmax, color="0.5", lw=0.8, ls=":")
    d.axhline(-vmax, color="0.5", lw=0.8, ls=":", label="speed bounds")
    d.set_xlabel("t [s]")
    d.set_title("(d) position [m] and velocity [m/s]", fontsize=10)
    d.legend(fontsize=7, ncol=2)
    lo, hi = sol.problem.control_lower, sol.problem.control_upper
    for i, name in enumerate(sol.problem.control_names):
        e.plot(t, u[:, i] / hi[i], label=f"{name} / {hi[i]:.3g}")
    e.axhline(1.0, color="0.5", lw=0.8, ls=":", label="bounds")
    e.axhline(lo[1] / hi[1], color="0.5", lw=0.8, ls=":")
    e.set_xlabel("t [s]")
    e.set_title("(e) controls relative to their upper bounds", fontsize=10)
    e.legend(fontsize=7)
    starts = np.concatenate([it[:, 0] for it in err.interval_times])
    widths = np.concatenate([np.diff(it, axis=1)[:, 0] for it in err.interval_times])
    f.bar(
        starts,
        np.concatenate(err.absolute),
        width=widths,
        align="edge",
        color=matplotlib.colormaps["tab10"](segments % 10),
    )
    for tb in sol.break_times[1:-1]:
        f.axvline(tb, color="k", lw=0.8, ls="--")
    f.axhline(result.refinement.history[-1].abs_error_max, color="tab:red", lw=0.8, label="eps_a,max")
    f.set_yscale("log")
    f.set_xlabel("t [s]")
    f.set_title(f"(f) eps_a per interval (stop: {result.refinement.stop_reason})", fontsize=10)
    f.legend(fontsize=7)
    status = "converged" if result.success else "NOT converged"
    fig.suptitle(f"{world.name}: {result.method.upper()}, guess {result.guess}, {result.init}-segment init ({status})")
    return fig


def plot_trajectories(results, *, labels=None, columns: int = 3) -> Figure:
    """Top views of several :class:`~jaxtraj.pipeline.PlanResult` side by side (the paper's
    Figs. 3–4): world, Lazy Theta* path (dashed) and trajectory coloured by speed, one panel
    each, titled with ``labels`` (default: method and guess), J and the stop reason. ``None``
    entries (runs that raised) get an empty panel."""
    results = list(results)
    labels = labels or [f"{r.method.upper()} {r.guess}" if r else "error" for r in results]
    rows = -(-len(results) // columns)
    fig = Figure(figsize=(5.5 * columns, 5 * rows), dpi=90)
    axes = fig.subplots(rows, columns, squeeze=False)
    for ax, result, label in zip(axes.flat, results, labels):
        if result is None:
            ax.set_title(f"{label}: no result", fontsize=9)
            continue
        draw_world(ax, result.world, grid=False)
        wp = result.path.waypoints_m
        ax.plot(wp[:, 0], wp[:, 1], "--", color="tab:blue", lw=1, zorder=3)
        _draw_speed(ax, fig, result.solution)
        status = "ok" if result.success else result.refinement.stop_reason
        ax.set_title(
            f"{label}\nJ = {result.solution.objective:.4g}, t_f = {result.solution.tf:.3g} s ({status})", fontsize=9
        )
    for ax in list(axes.flat)[len(results) :]:
        ax.axis("off")
    return fig
