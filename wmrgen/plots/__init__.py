"""Figures of runs (matplotlib's object API, no pyplot state, no CasADi)."""

from ._figures import (Run, comparison_figure, control_figure, disturbance_figure, error_figure,
                       robot_frame, run_figures, save_figures, sweep_figure, trajectory_figure)

__all__ = ["Run", "comparison_figure", "control_figure", "disturbance_figure", "error_figure",
           "robot_frame", "run_figures", "save_figures", "sweep_figure", "trajectory_figure"]
