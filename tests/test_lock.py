"""The lock file that `make test` installs agrees with pyproject's declared ranges."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$")


def locked() -> dict[str, str]:
    """Name -> version of every pin in requirements.lock that applies on this interpreter."""
    pins: dict[str, str] = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        m = PIN.match(line)
        if m and (m[3] is None or Marker(m[3]).evaluate()):
            pins[canonicalize_name(m[1])] = m[2]
    return pins


def declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = [r for group in project["optional-dependencies"].values() for r in group]
    return [Requirement(r) for r in project["dependencies"] + extras]


def test_the_lock_parses_and_pins_with_hashes() -> None:
    text = (ROOT / "requirements.lock").read_text()
    assert len(locked()) > 50
    assert text.count("--hash=sha256:") >= len(locked())


@pytest.mark.parametrize("req", declared(), ids=str)
def test_every_declared_dependency_is_locked_inside_its_range(req: Requirement) -> None:
    pins = locked()
    name = canonicalize_name(req.name)
    assert name in pins, f"{req.name} is declared in pyproject.toml but not locked; run make lock"
    assert req.specifier.contains(pins[name], prereleases=True), (
        f"{req.name}=={pins[name]} in requirements.lock is outside pyproject's {req.specifier}; "
        "run make lock"
    )
