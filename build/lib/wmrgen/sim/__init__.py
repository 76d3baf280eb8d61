"""Running scenarios on the generated code: one run, its metrics and files, and sweeps."""

from .._metrics import METRIC_DEFINITIONS, compute_metrics, metric_arrays
from ._results import read_trajectory, write_run
from ._simulate import SimulationDiverged, SimulationResult, chunk_plan, simulate

__all__ = ["METRIC_DEFINITIONS", "SimulationDiverged", "SimulationResult", "chunk_plan",
           "compute_metrics", "metric_arrays", "read_trajectory", "simulate", "write_run"]
