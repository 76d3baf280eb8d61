"""wmrgen: a wheeled-robot tracking controller (BFLBC + NDOB) written once as
CasADi graphs, generated as C, simulated, and checked.

Public surface::

    scenario = wmrgen.load_scenario("scenarios/circle_proposed.toml")
    result = wmrgen.simulate(scenario)          # compiled code
    result.t, result.e_D, ...                   # arrays named like the CSV columns
    lib = wmrgen.load_library()
    lib.plant([0, 0, 0], [1, 0], 1.0, 1.0)      # any generated function
"""

from .build import BuildError as BuildError, CompilerNotFound as CompilerNotFound
from .metrics import compute_metrics as compute_metrics
from .parameters import Scenario as Scenario
from .runtime import Library as Library, load_library as load_library
from .scenario import ScenarioError as ScenarioError, load_scenario as load_scenario
from .simulate import (SimulationDiverged as SimulationDiverged,
                       SimulationResult as SimulationResult, simulate as simulate)

__all__ = ["BuildError", "CompilerNotFound", "Library", "Scenario", "ScenarioError",
           "SimulationDiverged", "SimulationResult", "compute_metrics", "load_library",
           "load_scenario", "simulate"]
