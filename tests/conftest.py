"""Shared fixtures: where the external test sets live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

TESTSETS = Path(
    os.environ.get(
        "WORKBENCH_TESTSETS", Path(__file__).resolve().parents[1] / ".." / "shared" / "testsets"
    )
)


@pytest.fixture(scope="session")
def testsets_dir() -> Path:
    """The shared test-set folder; tests that need it skip where it is absent."""
    if not TESTSETS.is_dir():
        pytest.skip(f"external test sets not found at {TESTSETS}")
    return TESTSETS
