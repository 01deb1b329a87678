"""Benchmarks say where they ran: CPU model, cores and versions."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from workbench.machine import cpu_name, describe, versions

ROOT = Path(__file__).resolve().parents[1]
# the benchmarks a user runs (bench/peers/run.py drives the peers' processes)
BENCH = sorted((ROOT / "bench").glob("*.py")) + [ROOT / "bench" / "peers" / "run.py"]


def test_describe_names_the_cpu_cores_and_versions() -> None:
    line = describe(("daqp",))
    assert cpu_name() in line and f"{os.cpu_count()} cores" in line
    for name, version in versions().items():
        assert f"{name} {version}" in line
    assert "numpy" in versions() and "mujoco" in versions()
    assert "daqp " in line and "daqp None" not in line


@pytest.mark.parametrize("script", BENCH, ids=lambda p: p.name)
def test_every_benchmark_prints_where_it_ran(script: Path) -> None:
    assert "describe(" in script.read_text(), f"{script.name} does not print describe()"
