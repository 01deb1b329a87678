"""Closed-loop scenarios: a plant, a controller, a reference, disturbances and metrics."""

from sims.api import names, run, scenario_class
from sims.registry import SCENARIOS
from sims.report import skidsteer_report
from sims.runner import RunResult, run_scenario
from sims.scenario import PERTURBATIONS, Command, Fallback, Perturbation, Physics, Scenario

__all__ = [
    "PERTURBATIONS",
    "SCENARIOS",
    "Command",
    "Fallback",
    "Perturbation",
    "Physics",
    "RunResult",
    "Scenario",
    "names",
    "run",
    "run_scenario",
    "scenario_class",
    "skidsteer_report",
]
