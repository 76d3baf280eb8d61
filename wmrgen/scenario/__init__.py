"""Scenarios: the values of one experiment, from a TOML file or from Python,
validated against the parameters the components declare."""

from ._load import load_scenario, parse_scenario
from ._reference import scenario_reference
from ._scenario import CORE, Scenario, ScenarioError, accepted_parameters, valid_name

__all__ = ["CORE", "Scenario", "ScenarioError", "accepted_parameters", "load_scenario",
           "parse_scenario", "scenario_reference", "valid_name"]
