"""Where a figure was measured: the CPU, its cores and the versions of what ran."""

from __future__ import annotations

import os
import platform
import time
from importlib import metadata
from pathlib import Path

PACKAGES = ("numpy", "scipy", "numba", "pin", "mujoco", "qpsolvers", "cvxpy")


def cpu_name() -> str:
    """The CPU model, from /proc/cpuinfo where it exists."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed version of each distribution (those not installed are left out)."""
    found = {}
    for name in packages:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return found


def describe(backends: tuple[str, ...] = ()) -> str:
    """One line for a benchmark's output: date, CPU, cores, BLAS threads, versions."""
    import solvers

    vs = versions() | {b: str(solvers.version(b)) for b in backends}
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    return (
        f"# {time.strftime('%Y-%m-%d')}, {cpu_name()}, {os.cpu_count()} cores, "
        f"OPENBLAS_NUM_THREADS={blas}, Python {platform.python_version()}, "
        + ", ".join(f"{k} {v}" for k, v in vs.items())
    )
