"""The UAV application: the paper's quadrotor problem, its guess levels, the pipeline and studies.

Built on :mod:`jaxtraj.ocp` (the solver), :mod:`jaxtraj.planning` (grid paths) and
:mod:`jaxtraj.worlds` (scenarios). The layers, each a private module:

- ``quadrotor``: the Crazyflie model (a public namespace of formulas: dynamics, hover,
  rotations);
- ``_problem``: :func:`uav_problem`, the paper's OCP on a world, and its measures (clearance,
  keep-out excess, quaternion norm error);
- ``_guess_spec``, ``_levels``: :class:`GuessSpec` and the path-based guess levels;
- ``_pipeline``: :func:`plan_trajectory` (world to flyable trajectory) and :class:`PlanResult`;
- ``_study``, ``_execution``, ``_summary``: the paper's grid, studies run serially or on Dask,
  and their summary tables;
- ``_export``: setpoint CSVs and the Crazyflie's piecewise polynomials, written and read back;
- ``_plots``: figures (each returns a matplotlib ``Figure`` and draws on ``ax=`` where given).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

#: public name -> the private module that defines it
_EXPORTS = {
    "dask_available": "_execution",
    "RUN_COLUMNS": "_execution",
    "run_id": "_execution",
    "run_study": "_execution",
    "TIMING_COLUMNS": "_execution",
    "CRAZYFLIE_MAX_PIECES": "_export",
    "SETPOINT_UNITS": "_export",
    "PolynomialTrajectory": "_export",
    "fit_polynomials": "_export",
    "read_polynomials": "_export",
    "read_setpoints": "_export",
    "sample_setpoints": "_export",
    "write_polynomials": "_export",
    "write_setpoints": "_export",
    "GuessSpec": "_guess_spec",
    "LEVELS": "_guess_spec",
    "PAPER_SPECS": "_guess_spec",
    "PATH_LEVELS": "_guess_spec",
    "flat_outputs": "_levels",
    "make_guess": "_levels",
    "path_guess": "_levels",
    "position_spline": "_levels",
    "spline_compilation_count": "_levels",
    "spline_outputs": "_levels",
    "waypoint_times": "_levels",
    "check_plan": "_pipeline",
    "initial_mesh": "_pipeline",
    "plan_trajectory": "_pipeline",
    "PlanResult": "_pipeline",
    "solution_report": "_pipeline",
    "draw_world": "_plots",
    "draw_world_3d": "_plots",
    "plot_path": "_plots",
    "plot_plan": "_plots",
    "plot_study": "_plots",
    "plot_trajectories": "_plots",
    "plot_trajectory_xy": "_plots",
    "save_plot": "_plots",
    "clearance": "_problem",
    "CLEARANCE_TOLERANCE": "_problem",
    "DEFAULT_TIME_WEIGHT": "_problem",
    "keep_out_excess": "_problem",
    "nearest_boxes": "_problem",
    "quaternion_norm_error": "_problem",
    "running_cost": "_problem",
    "smooth_box_distance": "_problem",
    "uav_problem": "_problem",
    "COLUMNS": "_study",
    "Config": "_study",
    "markdown_table": "_study",
    "paper_grid": "_study",
    "run_config": "_study",
    "run_grid": "_study",
    "write_csv": "_study",
    "summarise": "_summary",
    "SUMMARY_COLUMNS": "_summary",
    "wilson_interval": "_summary",
    "write_tables": "_summary",
}

__all__ = [
    "CLEARANCE_TOLERANCE",
    "COLUMNS",
    "CRAZYFLIE_MAX_PIECES",
    "Config",
    "DEFAULT_TIME_WEIGHT",
    "GuessSpec",
    "LEVELS",
    "PAPER_SPECS",
    "PATH_LEVELS",
    "PlanResult",
    "PolynomialTrajectory",
    "RUN_COLUMNS",
    "SETPOINT_UNITS",
    "SUMMARY_COLUMNS",
    "TIMING_COLUMNS",
    "check_plan",
    "clearance",
    "dask_available",
    "draw_world",
    "draw_world_3d",
    "fit_polynomials",
    "flat_outputs",
    "initial_mesh",
    "keep_out_excess",
    "make_guess",
    "markdown_table",
    "nearest_boxes",
    "paper_grid",
    "path_guess",
    "plan_trajectory",
    "plot_path",
    "plot_plan",
    "plot_study",
    "plot_trajectories",
    "plot_trajectory_xy",
    "position_spline",
    "quaternion_norm_error",
    "read_polynomials",
    "read_setpoints",
    "run_config",
    "run_grid",
    "run_id",
    "run_study",
    "running_cost",
    "sample_setpoints",
    "save_plot",
    "smooth_box_distance",
    "solution_report",
    "spline_compilation_count",
    "spline_outputs",
    "summarise",
    "uav_problem",
    "waypoint_times",
    "wilson_interval",
    "write_csv",
    "write_polynomials",
    "write_setpoints",
    "write_tables",
]  # == sorted(_EXPORTS); tests/test_api.py checks it
if TYPE_CHECKING:  # the names for static analysis; at run time they load on first use
    from ._execution import RUN_COLUMNS, TIMING_COLUMNS, dask_available, run_id, run_study
    from ._export import (
        CRAZYFLIE_MAX_PIECES,
        SETPOINT_UNITS,
        PolynomialTrajectory,
        fit_polynomials,
        read_polynomials,
        read_setpoints,
        sample_setpoints,
        write_polynomials,
        write_setpoints,
    )
    from ._guess_spec import LEVELS, PAPER_SPECS, PATH_LEVELS, GuessSpec
    from ._levels import (
        flat_outputs,
        make_guess,
        path_guess,
        position_spline,
        spline_compilation_count,
        spline_outputs,
        waypoint_times,
    )
    from ._pipeline import PlanResult, check_plan, initial_mesh, plan_trajectory, solution_report
    from ._plots import (
        draw_world,
        draw_world_3d,
        plot_path,
        plot_plan,
        plot_study,
        plot_trajectories,
        plot_trajectory_xy,
        save_plot,
    )
    from ._problem import (
        CLEARANCE_TOLERANCE,
        DEFAULT_TIME_WEIGHT,
        clearance,
        keep_out_excess,
        nearest_boxes,
        quaternion_norm_error,
        running_cost,
        smooth_box_distance,
        uav_problem,
    )
    from ._study import COLUMNS, Config, markdown_table, paper_grid, run_config, run_grid, write_csv
    from ._summary import SUMMARY_COLUMNS, summarise, wilson_interval, write_tables

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
