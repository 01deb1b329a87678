"""Closed-loop scenarios: a plant, a reference, disturbances, observations and metrics.

The framework is here (scenario, controller interface, runner, log, metrics, video,
comparison, registry); each robot family is a sub-package: :mod:`sims.quadruped`,
:mod:`sims.lwr`, :mod:`sims.walking`, :mod:`sims.skidsteer`.
"""

from sims.api import names, run, scenario_class
from sims.controller import Command, Controller, Observation, Setup, load_controller
from sims.registry import SCENARIOS
from sims.runner import RunResult, run_scenario
from sims.scenario import PERTURBATIONS, Fallback, Perturbation, Physics, Scenario

__all__ = [
    "PERTURBATIONS",
    "SCENARIOS",
    "Command",
    "Controller",
    "Fallback",
    "Observation",
    "Perturbation",
    "Physics",
    "RunResult",
    "Scenario",
    "Setup",
    "load_controller",
    "names",
    "run",
    "run_scenario",
    "scenario_class",
]
