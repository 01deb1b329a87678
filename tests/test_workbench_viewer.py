"""The viewer entry: a clear refusal without a display; keyboard driving of the lwr robot."""

from __future__ import annotations

import numpy as np
import pytest

import sims
from sims.scenario import Physics
from workbench import api
from workbench.errors import WorkbenchError
from workbench.viewer import KEY_END, KEY_LEFT, KEY_PAGE_UP, KEY_UP, KeyboardDrive


def test_viewer_without_a_display_fails_with_one_clear_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(WorkbenchError) as e:
        api.run("skidsteer-circle", duration=0.1, viewer=True)
    assert str(e.value) == (
        "--viewer needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set; "
        "run without --viewer (add --video for a GIF)"
    )


def test_keys_step_the_body_velocity_within_its_limits() -> None:
    keys = KeyboardDrive()
    for code in (KEY_UP, KEY_UP, KEY_LEFT, KEY_PAGE_UP):
        keys.key(code)
    np.testing.assert_allclose(keys.velocity, [0.1, 0.05, 0.1])
    for _ in range(50):
        keys.key(KEY_UP)
    assert keys.velocity[0] == 0.5
    keys.key(999)  # a key without a binding changes nothing
    assert keys.velocity[0] == 0.5
    keys.key(KEY_END)
    np.testing.assert_array_equal(keys.velocity, 0.0)


def test_keyboard_drives_the_lwr_robot_in_closed_loop() -> None:
    """The arrow keys replace the tracker: forward for 2 s drives straight ahead (+x here).

    The keyboard is the run's controller, as :func:`workbench.viewer.view` passes it."""
    keys = KeyboardDrive()
    scenario = sims.scenario_class("lwr-line")(controller=keys, duration=3.0)
    pressed: list[bool] = []

    def on_tick(physics: Physics) -> bool:  # the viewer's key presses, scripted
        if not pressed:
            for _ in range(4):
                keys.key(KEY_UP)  # v = 0.2 m/s
            pressed.append(True)
        return True

    res = sims.run_scenario(scenario, on_tick=on_tick)
    assert res.status == "ok"
    pose = res.columns["pose"]
    np.testing.assert_allclose(res.columns["command"][-1], [0.2, 0.0, 0.0])
    heading = pose[0, 2]
    moved = (pose[-1, :2] - pose[0, :2]) @ np.array([np.cos(heading), np.sin(heading)])
    assert 0.5 < moved < 0.61  # 0.2 m/s for 3 s, less the start-up of the drive
    assert abs(pose[-1, 2] - heading) < 0.1
