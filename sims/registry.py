"""Scenarios by name, imported when first asked for. Adding a scenario is one line here."""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping

from sims.scenario import Scenario

_WHERE: dict[str, str] = {
    "skidsteer-circle": "sims.skidsteer.scenarios:SkidsteerCircle",
    "skidsteer-rotate": "sims.skidsteer.scenarios:SkidsteerRotate",
    "quadruped-stand": "sims.quadruped.scenarios:QuadrupedStand",
    "quadruped-push": "sims.quadruped.scenarios:QuadrupedPush",
    "quadruped-crawl": "sims.quadruped.scenarios:QuadrupedCrawl",
    "quadruped-trot": "sims.quadruped.trot:QuadrupedTrot",
    "lwr-joint-step": "sims.lwr.scenarios:LwrJointStep",
    "lwr-line": "sims.lwr.scenarios:LwrLine",
    "lwr-curve": "sims.lwr.scenarios:LwrCurve",
    "lwr-climb": "sims.lwr.scenarios:LwrClimb",
    "lwr-ward": "sims.lwr.ward:LwrWard",
    "lwr-ward-avoid": "sims.lwr.ward:LwrWardAvoid",
    "humanoid-walk": "sims.walking.scenarios:HumanoidWalk",
    "humanoid-slope": "sims.walking.scenarios:HumanoidSlope",
    "humanoid-push": "sims.walking.scenarios:HumanoidPush",
    "humanoid-servo": "sims.walking.scenarios:HumanoidServo",
}


class _Registry(Mapping[str, type[Scenario]]):
    """Name -> scenario class; a family's modules are imported on the first lookup."""

    def __init__(self, where: Mapping[str, str]) -> None:
        self._where = dict(where)
        self._loaded: dict[str, type[Scenario]] = {}

    def __getitem__(self, name: str) -> type[Scenario]:
        if name not in self._loaded:
            module, attr = self._where[name].split(":")
            self._loaded[name] = getattr(importlib.import_module(module), attr)
        return self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._where)

    def __len__(self) -> int:
        return len(self._where)


SCENARIOS: Mapping[str, type[Scenario]] = _Registry(_WHERE)
"""Registry name -> scenario class (imported on first lookup)."""
