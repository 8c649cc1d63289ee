"""Scenario files: spec, loading and validation, compilation to arrays, built-in scenarios."""

from trafficjax.scenario.compile import compile_network
from trafficjax.scenario.demand import compile_demand
from trafficjax.scenario.load import Scenario, builtin_scenarios, load_scenario, parse_scenario
from trafficjax.scenario.spec import ScenarioSpec

__all__ = [
    "Scenario",
    "ScenarioSpec",
    "builtin_scenarios",
    "compile_demand",
    "compile_network",
    "load_scenario",
    "parse_scenario",
]
