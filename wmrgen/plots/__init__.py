"""Figures of runs (matplotlib's object API, no pyplot state, no CasADi): one run's
inputs, errors, trajectory and observer, several runs compared, animations, sweeps."""

from ._animate import (DEFAULT_FPS, AnimationError, InlineAnimation, animation_figure,
                       animation_html, frame_indices, render_animation)
from ._compare import (compare_figures, comparison_figure, metrics_csv, metrics_markdown,
                       metrics_rows, overlay_figure, trajectories_figure, write_comparison)
from ._figures import (Run, control_figure, disturbance_figure, error_figure, law_signals,
                       robot_frame, run_figures, sample_time_figure, save_figures,
                       trajectory_figure)
from ._sweep_figures import grid_figure, sweep_figure
from ._runs import figure_title, legend, legends, run_title
from ._style import CYCLE, OKABE_ITO, break_wraps

__all__ = ["CYCLE", "DEFAULT_FPS", "OKABE_ITO", "animation_figure", "animation_html",
           "AnimationError", "break_wraps", "compare_figures", "comparison_figure",
           "control_figure", "disturbance_figure", "error_figure", "figure_title",
           "frame_indices", "grid_figure", "InlineAnimation", "law_signals", "legend",
           "legends", "metrics_csv", "metrics_markdown", "metrics_rows",
           "overlay_figure", "render_animation", "robot_frame", "Run", "run_figures",
           "run_title", "sample_time_figure", "save_figures", "sweep_figure",
           "trajectories_figure", "trajectory_figure", "write_comparison"]
