"""Running scenarios on the generated code: one run, its metrics, status and files,
and sweeps."""

from .._metrics import (METRIC_DEFINITIONS, STATUSES, Divergence, Tracker, compute_metrics,
                        metric_arrays)
from ._results import (OutputError, metrics_document, read_scenario_document, read_trajectory,
                       run_to_folder, scenario_document, write_run)
from ._simulate import (SimulationDiverged, SimulationResult, chunk_plan, foreseen_instabilities,
                        simulate)
from ._sweep import SweepResult, sweep
from ._sweep_spec import GridAxis, SweepSpec, Variation

__all__ = ["Divergence", "GridAxis", "METRIC_DEFINITIONS", "OutputError", "STATUSES",
           "SimulationDiverged", "SimulationResult", "SweepResult", "SweepSpec", "Tracker",
           "Variation", "chunk_plan", "compute_metrics",
           "foreseen_instabilities", "metric_arrays", "metrics_document", "read_scenario_document",
           "read_trajectory", "scenario_document",
           "run_to_folder", "simulate", "sweep", "write_run"]
