"""wmrgen: a wheeled-robot tracking controller (BFLBC + NDOB) written once as
CasADi graphs, generated as C, simulated, and checked.

Public surface::

    scenario = wmrgen.load_scenario("scenarios/circle_proposed.toml")
    result = wmrgen.simulate(scenario)          # compiled code
    result.t, result.e_D, ...                   # arrays named like the CSV columns
    lib = wmrgen.load_library()
    lib.plant([0, 0, 0], [1, 0], 1.0, 1.0)      # any generated function

Names are imported on first use, so that the plotting and report modules can
be used without loading CasADi.
"""

from importlib import import_module

_EXPORTS = {
    "BuildError": "build", "CompilerNotFound": "build",
    "compute_metrics": "metrics",
    "Scenario": "parameters",
    "Library": "runtime", "load_library": "runtime",
    "ScenarioError": "scenario", "load_scenario": "scenario",
    "SimulationDiverged": "simulation", "SimulationResult": "simulation", "simulate": "simulation",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'wmrgen' has no attribute {name!r}")
    return getattr(import_module(f".{module}", __name__), name)


def __dir__():
    return __all__
