"""Shared fixtures: where the external test sets live, and the system programs tests drive."""

from __future__ import annotations

import os
import shutil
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


def needs_program(name: str, install: str) -> None:
    """Skip without the system program ``name``, except in CI (``CI`` set), where it must be there.

    ``.ci/run`` installs it with apt-get, so a missing program in CI is a failure, not a skip.
    """
    if shutil.which(name) is not None:
        return
    message = f"needs {name} (apt-get install {install})"
    if os.environ.get("CI"):
        pytest.fail(message + "; .ci/run should have installed it", pytrace=False)
    pytest.skip(message)


ITERATIVE = {"osqp", "scs", "highs", "qpsolvers:osqp", "qpsolvers:scs", "qpsolvers:highs"}
"""Backends that may honestly miss the workbench's acceptance at ``mid`` on these small QPs."""


def found_or_honest_miss(sol: object, backend: str) -> bool:
    """True if ``sol`` is found; for an iterative backend a miss must say so (never unchecked).

    Raises AssertionError for an exact backend's miss or a miss with another status.
    """
    import solvers

    if sol.found:  # type: ignore[attr-defined]
        return True
    status = sol.status  # type: ignore[attr-defined]
    assert backend in ITERATIVE, (backend, status)
    assert status in (solvers.Status.INACCURATE, solvers.Status.MAX_ITERATIONS), status
    return False
