"""A user's controller in one file (examples/go2_stand.py) through the API and the CLI.

``PdForceStand``: PD on the trunk plus the friction-pyramid force QP, on go2, standing
through a 3 N s lateral push (measured: 3.9 mm largest excursion, 0.3 mm final error, the
same under a perturbed start and a 1% shorter timestep).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import sims
from sims.controller import load_controller

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "go2_stand.py"
PUSH: dict[str, Any] = {"robot": "go2", "impulse": 3.0, "direction": "lateral"}


def assert_stands(metrics: dict) -> None:
    """No fall, the push moved the trunk, which came back; the QP solved every tick."""
    assert metrics["fell"] == 0.0 and metrics["fallbacks"] == 0.0
    assert metrics["max_excursion"] > 1e-3  # the push did something
    assert metrics["final_error"] < 0.01 and metrics["rms_height_error"] < 0.003
    assert metrics["pyramid_violations"] == 0.0


@pytest.mark.parametrize("perturbation", ["", "start +1 mm, +1 mrad"])
def test_user_controller_stands_through_a_push(perturbation: str) -> None:
    controller = load_controller(f"{EXAMPLE}:PdForceStand")
    res = sims.run("quadruped-push", controller=controller, duration=1.2, **PUSH,
                   **sims.PERTURBATIONS.get(perturbation, {}))
    assert res.status == "ok" and res.controller == "PdForceStand"
    assert_stands(res.metrics)
    assert len(EXAMPLE.read_text().splitlines()) < 80


def test_user_controller_from_the_command_line(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    sets = [arg for k, v in PUSH.items() for arg in ("--set", f"{k}={v}")]
    subprocess.run(
        [sys.executable, "-m", "workbench.cli", "run", "quadruped-push", "--controller",
         f"{EXAMPLE.relative_to(ROOT)}:PdForceStand", "--duration", "1.2", "--out",
         str(tmp_path), *sets],
        cwd=ROOT, env=env, check=True, capture_output=True, text=True, timeout=600,
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["controller"] == "PdForceStand"
    assert summary["options"]["robot"] == "go2"
    assert_stands(summary["metrics"])


def test_metrics_of_a_controller_without_internals() -> None:
    """The trot's metrics with a controller that logs no MPC: NaN where they need it."""
    res = sims.run("quadruped-trot", controller=load_controller(f"{EXAMPLE}:PdForceStand"),
                   robot="go2", duration=0.3)
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0
    for name in ("mpc_solve_median", "mpc_failures", "rms_u_rho", "clf_failures"):
        assert math.isnan(m[name])
    assert m["rms_height_error"] < 0.003
    assert "mpc_time" not in res.columns and "u_rho" not in res.columns


def test_compare_and_sweep_take_the_users_file(tmp_path: Path) -> None:
    """The same ``FILE.py:CLASS`` in a comparison and in a sweep (each worker loads it)."""
    from workbench import api

    spec = f"{EXAMPLE}:PdForceStand"
    comp = api.compare("quadruped-push", ["daqp", "quadprog"], controller=spec, duration=0.3,
                       **PUSH)
    for backend in ("daqp", "quadprog"):
        res = comp.results[backend]
        assert res.status == "ok" and res.controller == "PdForceStand"
        assert res.metrics["fell"] == 0.0 and res.metrics["fallbacks"] == 0.0
    res = api.sweep({"scenario": "quadruped-push", "controller": spec, "duration": 0.3,
                     "robot": "go2", "grid": {"impulse": [0.0, 3.0]}}, tmp_path, workers=2)
    rows = res.wide()
    assert res.ran == 2 and all(r["status"] == "ok" for r in rows)
    assert all(r["controller"] == spec and r["fell"] == 0.0 for r in rows)
