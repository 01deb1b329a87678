"""Scenarios by name. Adding a scenario is one file in ``sims/`` plus one line here."""

from __future__ import annotations

from sims.scenario import Scenario
from sims.skidsteer import SkidsteerCircle, SkidsteerRotate

SCENARIOS: dict[str, type[Scenario]] = {
    SkidsteerCircle.name: SkidsteerCircle,
    SkidsteerRotate.name: SkidsteerRotate,
}
"""Registry name -> scenario class."""
