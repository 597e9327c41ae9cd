"""Matplotlib figures of worlds, paths and trajectories (metres, top view)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # figures are written to files; no display is needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from .solution import Solution, dense_times  # noqa: E402
from .worlds import World  # noqa: E402

__all__ = ["draw_world", "plot_path", "plot_trajectory_xy"]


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


def plot_trajectory_xy(solution: Solution, world: World, path: str | Path, waypoints=None, title: str = "") -> Path:
    """Top view of a solution: the interpolated trajectory coloured by speed, its nodes,
    the obstacles with keep-out circles, and optionally the planned ``waypoints`` ``(K, >=2)``.
    Writes a PNG to ``path`` and returns it."""
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_world(ax, world)
    if waypoints is not None:
        wp = np.asarray(waypoints)
        ax.plot(wp[:, 0], wp[:, 1], "--", color="0.3", lw=1, label="path")
    t = dense_times(solution.mesh, solution.break_times, per_interval=10)
    x = solution.state(t)
    speed = np.linalg.norm(x[:, 3:6], axis=1)
    sc = ax.scatter(x[:, 0], x[:, 1], c=speed, s=3, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="speed [m/s]", shrink=0.8)
    ax.plot(solution.states[:, 0], solution.states[:, 1], "k.", ms=4, label="nodes", zorder=4)
    status = "converged" if solution.success else f"NOT converged: {solution.message[:40]}"
    ax.set_title(title or f"{world.name}: J = {solution.objective:.3g}, t_f = {solution.tf:.2f} s ({status})", fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_path(path, world: World, out: str | Path) -> Path:
    """Top view of a planned :class:`~jaxtraj.planning.Path` on its world's grid. Writes a PNG."""
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_world(ax, world)
    wp = np.asarray(path.waypoints_m)
    ax.plot(wp[:, 0], wp[:, 1], "-o", color="tab:blue", ms=4, lw=1.5, label=f"{path.algorithm} path", zorder=4)
    ax.set_title(
        f"{world.name}: {path.algorithm}, {path.neighbourhood}-neighbourhood{', clearance' if path.clearance else ''}\n"
        f"length {path.length_m:.3f} m, min clearance {path.min_clearance_m:.3f} m",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=7)
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return target
