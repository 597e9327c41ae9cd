"""Figures: returned, not written; no pyplot, no backend chosen on import."""

import subprocess
import sys

from matplotlib.figure import Figure

from jaxtraj import load_world
from jaxtraj.planning import plan
from jaxtraj.uav import plot_path, save_plot


def test_importing_plot_selects_no_backend_and_no_pyplot():
    code = (
        "import sys, matplotlib\n"
        "before = dict.__getitem__(matplotlib.rcParams, 'backend')\n"
        "import jaxtraj.uav._plots\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
        "assert dict.__getitem__(matplotlib.rcParams, 'backend') == before\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_plot_returns_a_figure_draws_into_given_axes_and_saves(tmp_path):
    world = load_world("simple2")
    path = plan(world)
    fig = plot_path(path, world)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    assert len(fig.axes[0].lines) >= 3  # path, start, goal
    host = Figure()
    left, right = host.subplots(1, 2)
    assert plot_path(path, world, ax=right) is host
    assert right.lines and not left.lines
    out = save_plot(fig, tmp_path / "path.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
