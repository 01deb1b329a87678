"""Scenario options: declared by the Params docstrings, listed, and parsed from text."""

from __future__ import annotations

import dataclasses

import pytest

import sims
from sims.options import parse_assignments, parse_value
from workbench.errors import ScenarioError


def _text(value: object) -> str:
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return ",".join(repr(v) for v in value)
    return str(value)


@pytest.mark.parametrize("name", sims.names())
def test_every_option_is_listed_and_its_default_round_trips_through_text(name: str) -> None:
    cls = sims.scenario_class(name)
    options = cls.options()
    assert [o.name for o in options] == [f.name for f in dataclasses.fields(cls.Params)]
    documented = [o for o in options if o.meaning or o.unit]
    assert len(documented) >= 0.8 * len(options), [o.name for o in options if o not in documented]
    for o in options:
        assert parse_value(cls.Params, o.name, _text(o.default)) == o.default, o


def test_scenario_defaults_and_units_come_through() -> None:
    slope = {o.name: o for o in sims.scenario_class("humanoid-slope").options()}
    assert slope["slope_deg"].default == 20.0 and slope["slope_deg"].unit == "deg"
    climb = {o.name: o for o in sims.scenario_class("lwr-climb").options()}
    assert climb["heights"].type == "tuple[float, float]" and climb["heights"].unit == "m"
    assert climb["v_nom"].meaning == "cruise speed of (4.13) (0.70)"  # from the base Params


def test_text_values_take_the_option_type() -> None:
    climb = sims.scenario_class("lwr-climb").Params
    assert parse_assignments(climb, ["heights=0.03,0.05", "tol=0.02"]) == {
        "heights": (0.03, 0.05), "tol": 0.02}
    with pytest.raises(ScenarioError, match="option heights takes 2 comma-separated values, got 3"):
        parse_value(climb, "heights", "1,2,3")
    walk = sims.scenario_class("humanoid-walk").Params
    assert parse_value(walk, "n_steps", "4") == 4
    assert parse_value(walk, "friction", "None") is None
    assert parse_value(walk, "friction", "0.4") == 0.4
    with pytest.raises(ScenarioError, match="option n_steps takes an int, got '4.5'"):
        parse_value(walk, "n_steps", "4.5")
