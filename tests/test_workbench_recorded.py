"""Recorded QP sequences: recorded in the loop, replayed to the same solutions, cold and warm."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import solvers
from workbench import api
from workbench.errors import WorkbenchError
from workbench.recorded import (
    BUILTIN_RUNS,
    RecordingBackend,
    RecordingFactory,
    builtin_name,
    load,
    record_builtin,
    recorded_problems,
    replay,
    sequences,
)


@pytest.fixture(scope="module")
def builtin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("recorded")
    record_builtin(out)
    return out


def test_builtin_set_records_every_scenario_of_its_list(builtin: Path) -> None:
    names = {f.name.split("-seq")[0] for f in builtin.glob("*.npz")}
    assert names == {builtin_name(s, o) for s, _, _, o in BUILTIN_RUNS}
    assert "quadruped-trot-piqp_sparse" in names
    skid = load(builtin / "skidsteer-circle-seq000.npz")
    assert skid.backend == "daqp" and skid.settings == "mid"
    assert len(skid.problems) == 83  # 1 s at 12 ms
    assert skid.x.shape == (83, 4) and all(skid.found)
    assert set(skid.changed[0]) == {"P", "q", "A", "b", "lb", "ub"}
    assert len(skid.changed[1]) < len(skid.changed[0])  # only what the controller updated


def test_a_recorded_sequence_replays_to_the_solutions_it_recorded(builtin: Path) -> None:
    report = replay(builtin, backends=["daqp"])
    assert {r["mode"] for r in report.rows} == {"cold", "warm"}
    n = sum(len(s.problems) for s in sequences(builtin))
    assert len(report.rows) == 2 * n
    exact = {s.name for s in sequences(builtin) if s.backend == "daqp" and not s.equilibrated}
    assert exact and any(s.equilibrated for s in sequences(builtin))  # walking's soft corners
    for r in report.rows:
        assert r["status"] == r["recorded_status"] == "solved", r
        # daqp's own unscaled: exactly; equilibrated ones (scale factors of their own set-up)
        # and piqp_sparse's MPC (recorded at mid): to the solver's accuracy
        assert r["x_error"] <= (1e-9 if r["sequence"] in exact else 1e-4), r
    for s in report.summaries:
        assert s.found == s.ticks == n


def test_other_backends_replay_to_the_recorded_optimum(builtin: Path, tmp_path: Path) -> None:
    skid = builtin / "skidsteer-circle-seq000.npz"
    seq_dir = tmp_path / "one"
    seq_dir.mkdir()
    (seq_dir / skid.name).write_bytes(skid.read_bytes())
    report = replay(seq_dir, backends=["quadprog", "osqp"], settings="high", out=tmp_path / "r")
    for s in report.summaries:
        assert s.found == s.ticks == 83
        assert s.x_error_max < (1e-6 if s.backend == "quadprog" else 1e-3)
    assert (tmp_path / "r" / "replay.csv").read_text().startswith("sequence,tick,backend,mode,")
    md = (tmp_path / "r" / "replay.md").read_text()
    assert "| quadprog | cold | 83/83 |" in md and "| osqp | warm | 83/83 |" in md


def test_recorded_problems_are_a_static_test_set(builtin: Path) -> None:
    problems = list(recorded_problems(builtin))
    assert len(problems) == sum(len(s.problems) for s in sequences(builtin))
    first = next(p for p in problems if p.name == "skidsteer-circle-seq000/00000")
    backend = solvers.get_backend("daqp")
    backend.setup(first.problem)
    sol = backend.solve()
    np.testing.assert_allclose(sol.x, load(builtin / "skidsteer-circle-seq000.npz").x[0],
                               atol=1e-9)


def test_run_with_record_wraps_the_factory_not_get_backend(tmp_path: Path) -> None:
    original = solvers.get_backend
    res = api.run("skidsteer-circle", controller="C3", duration=0.5, record=tmp_path)
    assert solvers.get_backend is original and solvers.registry.get_backend is original
    (seq,) = sequences(tmp_path)
    assert seq.name == "skidsteer-circle-seq000" and len(seq.problems) == res.log.n == 41
    assert list(seq.status) == list(res.columns["qp_status"])
    factory = RecordingFactory(solvers.Backends("osqp", "high"))
    b = factory()
    assert isinstance(b, RecordingBackend) and b.name == "osqp" and b.settings.name == "high"
    assert factory.save(tmp_path / "none") == []  # a backend that never solved writes nothing


def test_replay_refuses_what_it_cannot_replay(tmp_path: Path) -> None:
    with pytest.raises(WorkbenchError, match=r"no recorded sequences \(\*.npz\) in"):
        replay(tmp_path)
    with pytest.raises(WorkbenchError, match="unknown replay mode.s. hot; valid modes: cold, warm"):
        replay(tmp_path, modes=["hot"])
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    with pytest.raises(WorkbenchError, match="is not a recorded QP sequence"):
        replay(tmp_path, backends=["daqp"])


def test_the_trots_mpc_sequence_replays_to_its_plan(builtin: Path, tmp_path: Path) -> None:
    (mpc,) = [s for s in sequences(builtin) if s.name.startswith("quadruped-trot")
              and s.x.shape[1] == 120]  # 10 steps x 4 feet x 3 forces, condensed
    assert mpc.backend == "daqp" and len(mpc.problems) == 16 and all(mpc.found)  # 33 Hz
    assert all(set(c) == {"P", "q", "lb", "ub"} for c in mpc.changed[1:])
    first = {tuple(np.asarray(p.ub).reshape(10, 4, 3)[0, :, 2] > 0) for p in mpc.problems}
    assert first == {(True,) * 4, (True, False, False, True), (False, True, True, False)}
    seq_dir = tmp_path / "mpc"
    seq_dir.mkdir()
    name = f"{mpc.name}.npz"
    (seq_dir / name).write_bytes((builtin / name).read_bytes())
    report = replay(seq_dir, backends=["daqp", "proxqp_sparse"], settings="high")
    for s in report.summaries:
        assert s.found == s.ticks == 16, s
        assert s.x_error_max < (1e-9 if s.backend == "daqp" else 1e-5), s  # forces up to 16 N


def test_the_trots_sparse_mpc_sequence_replays_through_sparse_backends(
    builtin: Path, tmp_path: Path
) -> None:
    """The sparse shape (forces and states' errors, dynamics as equalities), recorded with
    piqp_sparse in the loop: its structure is fixed (A, b and the bounds change; P, q (no
    linear term in the errors) and G do not); replayed cold and warm it gives back its
    plans through piqp_sparse exactly and through OSQP and Clarabel at the recorded ``mid``
    to 1e-4 (measured 8.3e-6 / 5.2e-6; forces up to 16 N)."""
    (mpc,) = [s for s in sequences(builtin) if s.name.startswith("quadruped-trot-piqp_sparse")
              and s.x.shape[1] == 240]  # 120 forces + 10 steps x 12 states
    assert mpc.backend == "piqp_sparse" and mpc.settings == "mid"
    assert len(mpc.problems) == 16 and all(mpc.found)
    assert all(set(c) == {"A", "b", "lb", "ub"} for c in mpc.changed[1:])
    first = {tuple(np.asarray(p.ub)[:120].reshape(10, 4, 3)[0, :, 2] > 0) for p in mpc.problems}
    assert first == {(True,) * 4, (True, False, False, True), (False, True, True, False)}
    seq_dir = tmp_path / "sparse"
    seq_dir.mkdir()
    name = f"{mpc.name}.npz"
    (seq_dir / name).write_bytes((builtin / name).read_bytes())
    report = replay(seq_dir, backends=["piqp_sparse", "osqp", "clarabel"])
    assert {(s.backend, s.mode) for s in report.summaries} == {
        (b, m) for b in ("piqp_sparse", "osqp", "clarabel") for m in ("cold", "warm")}
    for s in report.summaries:
        assert s.found == s.ticks == 16, s
        assert s.x_error_max < (1e-9 if s.backend == "piqp_sparse" else 1e-4), s
