"""Running scenarios on the generated code: one run, its metrics, status and files,
and sweeps.

Names are imported on first use, so that the run folder
(:mod:`wmrgen.sim._run_folder`, numpy and json only) is read by the figures and
the report without loading CasADi.
"""

from importlib import import_module

_EXPORTS = {
    "METRIC_DEFINITIONS": ".._metrics", "compute_metrics": ".._metrics",
    "SimulationDiverged": "..errors",
    "RunFolder": "._run_folder", "read_run": "._run_folder",
    "load_run": "._results", "run_to_folder": "._results", "write_run": "._results",
    "SimulationResult": "._simulate", "simulate": "._simulate",
    "SweepResult": "._sweep", "sweep": "._sweep", "load_sweep": "._sweep_files",
    "GridAxis": "._sweep_spec", "SweepSpec": "._sweep_spec", "Variation": "._sweep_spec",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'wmrgen.sim' has no attribute {name!r}")
    return getattr(import_module(module, __name__), name)


def __dir__():
    return __all__
