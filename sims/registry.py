"""Scenarios by name. Adding a scenario is one file in ``sims/`` plus one line here."""

from __future__ import annotations

from sims.lwr_scenarios import LwrClimb, LwrCurve, LwrJointStep, LwrLine
from sims.lwr_ward import LwrWard, LwrWardAvoid
from sims.quadruped import QuadrupedCrawl, QuadrupedPush, QuadrupedStand
from sims.quadruped_trot import QuadrupedTrot
from sims.scenario import Scenario
from sims.skidsteer import SkidsteerCircle, SkidsteerRotate
from sims.walking import HumanoidPush, HumanoidServo, HumanoidSlope, HumanoidWalk

SCENARIOS: dict[str, type[Scenario]] = {
    SkidsteerCircle.name: SkidsteerCircle,
    SkidsteerRotate.name: SkidsteerRotate,
    QuadrupedStand.name: QuadrupedStand,
    QuadrupedPush.name: QuadrupedPush,
    QuadrupedCrawl.name: QuadrupedCrawl,
    QuadrupedTrot.name: QuadrupedTrot,
    LwrJointStep.name: LwrJointStep,
    LwrLine.name: LwrLine,
    LwrCurve.name: LwrCurve,
    LwrClimb.name: LwrClimb,
    LwrWard.name: LwrWard,
    LwrWardAvoid.name: LwrWardAvoid,
    HumanoidWalk.name: HumanoidWalk,
    HumanoidSlope.name: HumanoidSlope,
    HumanoidPush.name: HumanoidPush,
    HumanoidServo.name: HumanoidServo,
}
"""Registry name -> scenario class."""
