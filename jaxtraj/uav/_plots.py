"""Matplotlib figures of worlds, paths and trajectories (metres; top view, and 3D and side views of 3D worlds).

Every function returns a :class:`matplotlib.figure.Figure` and touches no global state: the
figures are made without :mod:`matplotlib.pyplot`, so importing this module selects no backend
and keeps no figure alive. A notebook displays a returned figure inline; :func:`save_plot` writes one
to a file (atomically, :func:`jaxtraj._output.save_figure`). The single-panel functions take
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

from .._output import save_figure
from ..ocp import Solution, dense_times
from ..worlds import World

__all__ = ["draw_world", "draw_world_3d", "plot_path", "plot_trajectory_xy", "plot_plan", "plot_study",
           "plot_trajectories", "save_plot"]  # fmt: skip


def save_plot(fig: Figure, out: str | Path) -> Path:
    """Write ``fig`` to ``out`` (format from the suffix, tight bounding box, the figure's dpi)
    and return the path."""
    return save_figure(fig, out, bbox_inches="tight")


def _axes(ax: Axes | None, figsize=(6, 6), dpi: int = 120) -> tuple[Figure, Axes]:
    if ax is not None:
        return cast(Figure, ax.get_figure()), ax
    fig = Figure(figsize=figsize, dpi=dpi)
    return fig, fig.subplots()


#: the projections of :func:`draw_world`: axis indices (x, y, z) drawn right and up
VIEWS = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def draw_world(ax, world: World, grid: bool = True, view: str = "xy") -> None:
    """Draw blocked cells, obstacles with keep-out circles, start and goal on ``ax`` (x right, y up).

    3D worlds: the projection ``view`` (``"xy"`` top, ``"xz"`` or ``"yz"`` side) of their obstacle
    boxes (:mod:`jaxtraj.worlds.boxes`); ``grid`` does not apply."""
    if view not in VIEWS or (world.boxes is None and view != "xy"):
        raise ValueError(f"view must be one of {sorted(VIEWS) if world.boxes is not None else ['xy']}, got {view!r}")
    i, j = VIEWS[view]
    if world.boxes is not None:
        b = world.boxes
        for centre, half, relaxed in zip(b.centres, b.halves, b.relaxed):
            ax.add_patch(Rectangle((centre[i] - half[i], centre[j] - half[j]), 2 * half[i], 2 * half[j], zorder=1,
                                   color="tab:orange" if relaxed else "0.45", alpha=0.35))  # fmt: skip
    else:
        if grid:
            occupied = np.argwhere(world.grid == 1)
            for cell in occupied:
                cx, cy = world.cells_to_metres(cell)[:2]
                half = world.cell_size / 2
                ax.add_patch(
                    Rectangle((cx - half, cy - half), world.cell_size, world.cell_size, color="0.85", zorder=0)
                )
        for centre in world.obstacle_centres:
            ax.add_patch(Circle(centre[:2], world.obstacle_radius, color="0.45", alpha=0.6, zorder=1))
            ax.add_patch(Circle(centre[:2], world.keep_out_radius, fill=False, ls="--", color="tab:red", lw=0.8,
                                zorder=1))  # fmt: skip
    ax.plot(world.start[i], world.start[j], "o", color="tab:green", ms=8, label="start", zorder=5)
    ax.plot(world.goal[i], world.goal[j], "*", color="tab:purple", ms=12, label="goal", zorder=5)
    ax.set_xlim(world.position_bounds[i])
    ax.set_ylim(world.position_bounds[j])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[i]} [m]")
    ax.set_ylabel(f"{'xyz'[j]} [m]")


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


def _draw_speed(ax, fig, solution: Solution, view: str = "xy") -> None:
    i, j = VIEWS[view]
    t = dense_times(solution.mesh, solution.break_times, per_interval=10)
    x = solution.state(t)
    sc = ax.scatter(x[:, i], x[:, j], c=np.linalg.norm(x[:, 3:6], axis=1), s=3, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="speed [m/s]", shrink=0.7)


def draw_world_3d(ax, world: World) -> None:
    """Draw a 3D world's obstacle boxes (relaxed endpoint cells in orange), start and goal on a 3D axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if world.boxes is None:
        raise ValueError(f"world {world.name} is 2D; draw it with draw_world")
    corners = np.array([[(a >> k) & 1 for k in range(3)] for a in range(8)]) * 2.0 - 1.0  # (8, 3) of +-1
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    b = world.boxes
    polys, colours = [], []
    for centre, half, relaxed in zip(b.centres, b.halves, b.relaxed):
        v = centre + corners * half
        polys += [v[f] for f in faces]
        colours += ["tab:orange" if relaxed else "0.6"] * len(faces)
    ax.add_collection3d(Poly3DCollection(polys, facecolors=colours, edgecolors="0.35", linewidths=0.2, alpha=0.25))
    ax.scatter(*world.start, color="tab:green", s=40, label="start")
    ax.scatter(*world.goal, color="tab:purple", marker="*", s=80, label="goal")
    bounds = world.position_bounds
    ax.set_xlim(bounds[0])
    ax.set_ylim(bounds[1])
    ax.set_zlim(bounds[2])
    ax.set_box_aspect(tuple(np.diff(bounds, axis=1).ravel()))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def plot_plan(result) -> Figure:
    """The paper's three views and the diagnostics of a :class:`~jaxtraj.uav.PlanResult`:
    (a) path on the grid, (b) trajectory coloured by speed, (c) collocation nodes with the
    keep-out circles and the closest approach to an obstacle marked, (d) position and velocity
    against time with the speed bounds,
    (e) controls against their bounds, (f) ``eps_a`` per interval with segment boundaries.
    For a 3D world, (a)–(c) are a 3D view of the boxes, path and trajectory, and its top and
    side projections with the nodes and the closest approach."""
    world, sol, err = result.world, result.solution, result.refinement.error
    fig = Figure(figsize=(17, 10), dpi=100)
    if world.boxes is not None:
        a, b, c = _plot_plan_3d(fig, result)
        d, e, f = (fig.add_subplot(2, 3, k) for k in (4, 5, 6))
    else:
        (a, b, c), (d, e, f) = fig.subplots(2, 3)
        _plot_plan_2d(fig, result, a, b, c)
    segments = np.repeat(np.arange(sol.mesh.n_segments), np.asarray(sol.mesh.points) - 1)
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


def _closest(ax, result, view: str = "xy") -> None:
    """Mark the closest approach to an obstacle (:func:`jaxtraj.uav._pipeline.table_measures`) in ``view``."""
    m = result.measures
    if np.isfinite(m["min_clearance_dense"]):
        i, j = VIEWS[view]
        closest = result.solution.state(m["closest_time"])[0]
        ax.plot(closest[i], closest[j], "x", color="tab:red", ms=11, mew=2.5, zorder=6,
                label=f"closest approach, clearance {1e3 * m['min_clearance_dense']:.1f} mm")  # fmt: skip


def _plot_plan_2d(fig, result, a, b, c) -> None:
    """Panels (a)–(c) of :func:`plot_plan` for a 2D world: path, trajectory, nodes (top views)."""
    world, sol = result.world, result.solution
    draw_world(a, world)
    wp = result.path.waypoints_m
    a.plot(wp[:, 0], wp[:, 1], "-o", color="tab:blue", ms=4, label="Lazy Theta* path", zorder=4)
    a.set_title("(a) planned path", fontsize=10)
    a.legend(loc="upper left", fontsize=7)
    draw_world(b, world, grid=False)
    _draw_speed(b, fig, sol)
    b.set_title(f"(b) trajectory, J = {sol.criterion:.4g}, t_f = {sol.tf:.3g} s", fontsize=10)
    draw_world(c, world, grid=False)
    c.scatter(sol.states[:, 0], sol.states[:, 1], s=10, c="k", zorder=4, label="nodes")
    c.plot(*sol.states[sol.mesh.offsets, :2].T, "s", color="tab:orange", ms=6, zorder=5, label="segment starts")
    _closest(c, result)
    c.set_title(f"(c) collocation nodes ({sol.mesh.n_nodes} nodes, {sol.mesh.n_segments} segments, "
                f"{result.measures['check_rows']} check rows)", fontsize=10)  # fmt: skip
    c.legend(loc="upper left", fontsize=7)


def _plot_plan_3d(fig, result):
    """Panels (a)–(c) of :func:`plot_plan` for a 3D world: a 3D view of the boxes, path and
    trajectory, and its top (xy) and side (xz) projections with the nodes and the closest approach."""
    world, sol = result.world, result.solution
    a = fig.add_subplot(2, 3, 1, projection="3d")
    draw_world_3d(a, world)
    wp = result.path.waypoints_m
    a.plot(*wp.T, "--", color="tab:blue", lw=1, label="Lazy Theta* path")
    x = sol.state(dense_times(sol.mesh, sol.break_times, per_interval=10))
    a.plot(*x[:, :3].T, color="k", lw=1.5, label="trajectory")
    a.set_title(f"(a) J = {sol.criterion:.4g}, t_f = {sol.tf:.3g} s", fontsize=10)
    a.legend(loc="upper left", fontsize=7)
    panels = []
    for k, view, label in ((2, "xy", "(b) top view"), (3, "xz", "(c) side view")):
        ax = fig.add_subplot(2, 3, k)
        i, j = VIEWS[view]
        draw_world(ax, world, view=view)
        ax.plot(wp[:, i], wp[:, j], "--", color="tab:blue", lw=1, zorder=3)
        _draw_speed(ax, fig, sol, view)
        ax.scatter(sol.states[:, i], sol.states[:, j], s=8, c="k", zorder=4, label="nodes")
        _closest(ax, result, view)
        ax.set_title(f"{label} ({sol.mesh.n_nodes} nodes, {result.measures['path_rows']} node rows, "
                     f"{result.measures['check_rows']} check rows)", fontsize=10)  # fmt: skip
        ax.legend(loc="upper left", fontsize=7)
        panels.append(ax)
    return a, panels[0], panels[1]


def plot_trajectories(results, *, labels=None, columns: int = 3) -> Figure:
    """Top views of several :class:`~jaxtraj.uav.PlanResult` side by side (the paper's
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


def plot_study(summary: list[dict], rows: list[dict]) -> Figure:
    """A study's figure: success rate per guess level with its 95 % interval, and the wall time
    of every run per guess level (box plots, log scale), one colour per method.

    Args:
        summary: :func:`jaxtraj.uav.summarise` rows.
        rows: the runs (the tidy table's rows) the summary was made of.
    """
    levels = list(dict.fromkeys(s["level"] for s in summary))
    methods = list(dict.fromkeys(s["method"] for s in summary))
    fig = Figure(figsize=(11, 4.2), dpi=110)
    rate_ax, time_ax = fig.subplots(1, 2)
    width = 0.8 / len(methods)
    for k, method in enumerate(methods):
        colour = f"C{k}"
        x = np.arange(len(levels)) + (k - (len(methods) - 1) / 2) * width
        stats = [next((s for s in summary if s["level"] == lv and s["method"] == method), None) for lv in levels]
        rate = np.array([s["success_rate"] if s else np.nan for s in stats])
        low = np.array([s["success_low"] if s else np.nan for s in stats])
        high = np.array([s["success_high"] if s else np.nan for s in stats])
        rate_ax.errorbar(x, 100 * rate, yerr=100 * np.vstack([rate - low, high - rate]), fmt="o", color=colour,
                         capsize=4, label=method)  # fmt: skip
        times = [[r["total_s"] for r in rows if r["level"] == lv and r["method"] == method
                  and np.isfinite(r["total_s"])] for lv in levels]  # fmt: skip
        boxes = time_ax.boxplot(times, positions=x, widths=0.8 * width, patch_artist=True, manage_ticks=False,
                                medianprops={"color": "black"})  # fmt: skip
        for patch in boxes["boxes"]:
            patch.set(facecolor=colour, alpha=0.4)
        time_ax.plot([], [], "s", color=colour, alpha=0.6, label=method)
    runs = max((s["runs"] for s in summary), default=0)
    for ax in (rate_ax, time_ax):
        ax.set_xticks(np.arange(len(levels)), levels, rotation=15, fontsize=8)
        ax.set_xlim(-0.6, len(levels) - 0.4)
        ax.legend(fontsize=8)
    rate_ax.set(ylim=(-5, 105), ylabel="success rate (%)", title=f"success, 95 % Wilson interval ({runs} worlds)")
    time_ax.set(yscale="log", ylabel="wall time per run (s)", title="time per run (all runs)")
    fig.tight_layout()
    return fig
