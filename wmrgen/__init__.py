"""wmrgen: a wheeled-robot tracking controller (BFLBC + NDOB) written once as
CasADi graphs, generated as C, simulated, and checked.

Public surface::

    scenario = wmrgen.load_scenario("scenarios/circle_proposed.toml")
    result = wmrgen.simulate(scenario)          # compiled code of its structure
    result.t, result.e_D, ...                   # arrays named like the CSV columns
    lib = wmrgen.load_library(scenario)
    lib.plant([0, 0, 0], [1, 0], 1.0, 1.0)      # any generated function
    sweep = wmrgen.sweep(scenario, vary={"gains.kD": (2.0, 4.0)}, n=1000, seed=1)
    sweep.values, sweep.metrics["rms_pos_err_last10s"], sweep.statuses
    saved = wmrgen.load_run("out/circle_proposed")  # a run folder, as the result it was
    swept = wmrgen.load_sweep("out/circle_proposed-sweep")  # a sweep folder, likewise
    result.plot(), swept.plot(), result.animate()   # figures a notebook shows inline
    result.to_pandas(), swept.to_pandas()          # DataFrames (wmrgen[pandas])
    tuned = wmrgen.tune(scenario, ["gains.kD", "gains.kL"], limits=["peak_abs_w<=5"])

Sub-packages, in the order they build on each other: ``spec`` (parameters as
data), ``model`` (components and the closed loop as CasADi graphs),
``scenario`` (files and validation), ``codegen`` (C, builds, ctypes, export),
``sim`` (runs, files, sweeps), ``tuning`` (gains by IPOPT with exact gradients),
``verify`` (Lyapunov claims), ``plots`` and
``paper`` (figures and the reproduction report; no CasADi), ``cli``.
Extension authors import from :mod:`wmrgen.components`.

Names are imported on first use, so that the plotting and report modules can
be used without loading CasADi.
"""

from importlib import import_module

_EXPORTS = {
    "BuildError": "codegen", "CompilerNotFound": "codegen", "Library": "codegen",
    "load_library": "codegen",
    "compute_metrics": "_metrics",
    "Structure": "model",
    "Scenario": "scenario", "ScenarioError": "scenario", "load_scenario": "scenario",
    "SimulationDiverged": "sim", "SimulationResult": "sim", "simulate": "sim",
    "load_run": "sim", "load_sweep": "sim",
    "SweepResult": "sim", "sweep": "sim",
    "TuneResult": "tuning", "tune": "tuning",
    "WmrgenError": "errors",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'wmrgen' has no attribute {name!r}")
    return getattr(import_module(f".{module}", __name__), name)


def __dir__():
    return __all__
