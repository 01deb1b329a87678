"""Scenarios by name. Adding a scenario is one file in ``sims/`` plus one line here."""

from __future__ import annotations

from sims.lwr_scenarios import LwrClimb, LwrCurve, LwrJointStep, LwrLine
from sims.quadruped import QuadrupedCrawl, QuadrupedPush, QuadrupedStand
from sims.scenario import Scenario
from sims.skidsteer import SkidsteerCircle, SkidsteerRotate

SCENARIOS: dict[str, type[Scenario]] = {
    SkidsteerCircle.name: SkidsteerCircle,
    SkidsteerRotate.name: SkidsteerRotate,
    QuadrupedStand.name: QuadrupedStand,
    QuadrupedPush.name: QuadrupedPush,
    QuadrupedCrawl.name: QuadrupedCrawl,
    LwrJointStep.name: LwrJointStep,
    LwrLine.name: LwrLine,
    LwrCurve.name: LwrCurve,
    LwrClimb.name: LwrClimb,
}
"""Registry name -> scenario class."""
