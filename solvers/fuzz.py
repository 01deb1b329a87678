"""Seeded fuzzing of a backend through the formulations, each case in a worker process
with a wall-clock guard (``make fuzz``; a few hundred cases a backend in ``make test``).

A case is a seed and a kind: ``force`` (a random :class:`FrictionPyramid` set up fresh:
2-6 contacts, tilted normals, mu, wrench; one in five made infeasible by a torque row
asking more normal force than the bounds allow), ``force_seq`` (five random force QPs of
one size through ``update(P=, q=, G=, h=)`` on a kept workspace) and ``alloc_seq`` (five
random :class:`WheelAllocation` cases, with or without lateral forces, some beyond the
friction limits, through ``update`` on a kept workspace). Each solve is judged against
DAQP at ``high`` (Clarabel where DAQP fails) and the formulation's own units:

- hang: no answer within the guard; crash: the worker died; exception: anything but a
  ``WorkbenchError`` escaped;
- wrong certificate: INFEASIBLE or UNBOUNDED on a problem the reference solved;
- wrong found: ``found`` with a point off the reference (force QP: a weighted wrench
  error more than ``wrench_tol`` worse, or a row violated by more than it; allocation: a force more
  than 10 ``force_tol`` away), or ``found`` on an infeasible problem;
- miss: not ``found`` on a feasible problem (allowed, counted).

The backend has the formulation's acceptance set (``backend.acceptance``). A failing
solve is saved as ``.npz`` (the QP's fields, with the kind, seed, step, backend and
preset) for :func:`replay`.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import signal
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import qpsolvers

from workbench.errors import WorkbenchError

KINDS = ("force", "force_seq", "alloc_seq")
FAILURES = ("hang", "crash", "exception", "wrong_certificate", "wrong_found")
GUARD = 30.0
"""Wall-clock guard of one case [s]: a sequence of five solves at <= 1 s each, plus set-up."""


@dataclass(frozen=True)
class Step:
    """One solve of a case and how it was judged."""

    status: str
    found: bool
    verdict: str  # "ok", "miss", "infeasible" (recognised) or one of FAILURES


@dataclass
class Report:
    """Counts of a fuzz run of one backend."""

    backend: str
    cases: int = 0
    solves: int = 0
    verdicts: Counter[str] = field(default_factory=Counter)
    failures: list[tuple[str, int, str]] = field(default_factory=list)

    def failed(self) -> int:
        """Number of solves with a verdict in FAILURES."""
        return sum(self.verdicts[f] for f in FAILURES)


# -- random instances ------------------------------------------------------------------


def _frame(normal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = normal / np.linalg.norm(normal)
    a = rng.standard_normal(3)
    t1 = a - (a @ n) * n
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1), n])


def force_instance(rng: np.random.Generator, n: int, infeasible: bool) -> Any:
    """A random FrictionPyramid, updated; infeasible: a torque row sum(f_n) >= n fz_max + 1."""
    from formulations.friction_pyramid import FrictionPyramid

    normals = np.tile([0.0, 0.0, 1.0], (n, 1)) + 0.3 * rng.standard_normal((n, 3))
    R = np.array([_frame(v, rng) for v in normals])
    fz_max = float(rng.choice([1e3, 1e4]))
    limits = None
    if infeasible:
        limits = (np.array([n * fz_max + 1.0]), np.array([1e9]))
    form = FrictionPyramid(
        n, float(rng.uniform(0.3, 1.0)), fz_max=fz_max, rotations=R, torque_limits=limits
    )
    pos = np.column_stack(
        [rng.uniform(-0.4, 0.4, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.9, -0.5, n)]
    )
    w = np.concatenate(
        [rng.normal(0, 10, 3) + [0, 0, rng.uniform(50, 600)], rng.normal(0, 10, 3)]
    )
    T = None if limits is None else np.kron(np.ones((1, n)), R[0][:, 2])
    form.update(w, pos, torque_map=T)
    return form


def alloc_instance(rng: np.random.Generator, lateral: bool) -> tuple[Any, dict[str, Any]]:
    """A random WheelAllocation and the arguments of a random update (some infeasible)."""
    from formulations.wheel_allocation import WheelAllocation

    hw, lf, lr = rng.uniform(0.2, 0.4), rng.uniform(0.2, 0.5), rng.uniform(0.2, 0.5)
    pos = np.array([[lf, hw], [lf, -hw], [-lr, hw], [-lr, -hw]])
    tau = float(rng.choice([rng.uniform(5, 50), 1e6]))  # 1e6: torque-unbounded
    form = WheelAllocation(pos, 0.1, float(rng.uniform(0.3, 1.0)), tau, lateral=lateral)
    return form, alloc_args(rng, form)


def alloc_args(rng: np.random.Generator, form: Any) -> dict[str, Any]:
    """Random arguments of ``WheelAllocation.update``: F_des up to 1.2 times mu sum(N)."""
    N = rng.uniform(20, 200, form.n_wheels)
    reach = form.mu * N.sum() * rng.uniform(0.1, 1.2)
    d = rng.standard_normal(3)
    fd = reach * d / np.linalg.norm(d) * np.array([1.0, 1.0, 0.3])
    return {"F_des": fd, "normal_forces": N, "weights": rng.uniform(0.5, 2.0, form.n_wheels)}


# -- judging ---------------------------------------------------------------------------


def _reference(problem: qpsolvers.Problem) -> Any:
    import solvers

    for name in ("daqp", "clarabel"):
        sol = solvers.solve(problem, name, "high")
        if sol.found or sol.status.value in ("infeasible", "unbounded"):
            return sol
    return sol


def _judge(form: Any, sol: Any, ref: Any) -> str:
    status = sol.status.value
    if not ref.found:
        if ref.status.value != "infeasible":
            return "ok"  # the reference itself failed: nothing to judge against
        if sol.found:
            return "wrong_found"
        return "infeasible" if status == "infeasible" else "miss"
    if status in ("infeasible", "unbounded"):
        return "wrong_certificate"
    if not sol.found:
        return "miss"
    x, p = sol.x, form.problem
    if p.G is not None and np.max(p.G @ x - p.h) > form.acceptance_tol:
        return "wrong_found"
    if hasattr(form, "wrench_tol"):
        e, e_ref = form.wrench_error(x), form.wrench_error(ref.x)
        return "wrong_found" if e > e_ref + form.wrench_tol else "ok"
    far = np.abs(x - ref.x).max() > 10 * form.acceptance_tol
    bad = np.abs(form.command(x).residual).max() > form.acceptance_tol
    return "wrong_found" if far or bad else "ok"


def _save(out: Path | None, problem: qpsolvers.Problem, meta: dict[str, Any]) -> None:
    if out is None:
        return
    out.mkdir(parents=True, exist_ok=True)
    arrays = {
        k: np.asarray(getattr(problem, k))
        for k in ("P", "q", "G", "h", "A", "b", "lb", "ub")
        if getattr(problem, k) is not None
    }
    name = f"{meta['backend'].replace(':', '_')}_{meta['kind']}_{meta['seed']}_{meta['step']}"
    arrays.update({k: np.asarray(v) for k, v in meta.items()})
    np.savez(out / f"{name}.npz", **arrays)  # type: ignore[arg-type]


# -- one case, in the worker -----------------------------------------------------------


def run_case(
    backend: str, kind: str, seed: int, settings: str = "mid", out: Path | None = None
) -> list[Step]:
    """Run one seeded case on a backend (in this process) and judge every solve."""
    import solvers

    rng = np.random.default_rng(seed)
    b = solvers.get_backend(backend, settings)
    steps: list[Step] = []

    def solve_one(form: Any, fresh: bool, step: int, **update: Any) -> None:
        b.acceptance = form.accepts
        try:
            if fresh:
                b.setup(form.problem)
            else:
                b.update(**update)
            sol = b.solve()
        except WorkbenchError as e:
            steps.append(Step(type(e).__name__, False, "ok"))
            return
        except Exception as e:  # noqa: BLE001 - the point of the fuzz: nothing else escapes
            steps.append(Step(f"{type(e).__name__}: {e}", False, "exception"))
            _save(out, form.problem, dict(backend=backend, kind=kind, seed=seed, step=step))
            return
        verdict = _judge(form, sol, _reference(form.problem))
        steps.append(Step(sol.status.value, sol.found, verdict))
        if verdict in FAILURES:
            meta = dict(backend=backend, kind=kind, seed=seed, step=step, settings=settings)
            _save(out, form.problem, meta)

    if kind == "force":
        solve_one(force_instance(rng, int(rng.integers(2, 7)), rng.random() < 0.2), True, 0)
    elif kind == "force_seq":
        n = int(rng.integers(2, 7))
        for k in range(5):
            form = force_instance(rng, n, False)
            p = form.problem
            solve_one(form, k == 0, k, P=p.P, q=p.q, G=p.G, h=p.h)
    elif kind == "alloc_seq":
        form, args = alloc_instance(rng, bool(rng.random() < 0.5))
        for k in range(5):
            changed = form.update(**(args if k == 0 else alloc_args(rng, form)))
            solve_one(form, k == 0, k, **changed)
    else:
        raise WorkbenchError(f"unknown fuzz kind {kind!r}; kinds: {', '.join(KINDS)}")
    return steps


def _worker(conn: mpc.Connection) -> None:
    while True:
        job = conn.recv()
        if job is None:
            return
        try:
            conn.send(run_case(*job))
        except Exception as e:  # noqa: BLE001 - reported as the case's exception
            conn.send([Step(f"{type(e).__name__}: {e}", False, "exception")])


class _Worker:
    """A forked worker process that runs cases until one outlives the guard."""

    def __init__(self) -> None:
        ctx = mp.get_context("fork")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child,), daemon=True)
        self.proc.start()

    def run(self, job: tuple[Any, ...], guard: float) -> list[Step] | str:
        self.conn.send(job)
        if not self.conn.poll(guard):
            return "hang"
        try:
            steps: list[Step] = self.conn.recv()
        except EOFError:
            return "crash"
        return steps

    def stop(self, kill: bool = False) -> None:
        if kill and self.proc.pid is not None:
            os.kill(self.proc.pid, signal.SIGKILL)
        else:
            self.conn.send(None)
        self.proc.join(5.0)


def cases(count: int, seed: int = 0) -> Iterator[tuple[str, int]]:
    """``count`` (kind, seed) pairs: half fresh force QPs, a quarter of each sequence."""
    for i in range(count):
        yield ("force", "force", "force_seq", "alloc_seq")[i % 4], seed * 1_000_003 + i


def fuzz(
    backend: str,
    count: int,
    settings: str = "mid",
    seed: int = 0,
    out: Path | None = None,
    guard: float = GUARD,
) -> Report:
    """Run ``count`` cases on a backend, each in a worker with a wall-clock guard."""
    report = Report(backend)
    worker = _Worker()
    try:
        for kind, s in cases(count, seed):
            result = worker.run((backend, kind, s, settings, out), guard)
            report.cases += 1
            if isinstance(result, str):  # hang or crash: the worker is gone or stuck
                worker.stop(kill=True)
                worker = _Worker()
                result = [Step("-", False, result)]
            for st in result:
                report.solves += 1
                report.verdicts[st.verdict] += 1
                if st.verdict in FAILURES:
                    report.failures.append((kind, s, f"{st.verdict}: {st.status}"))
    finally:
        worker.stop(kill=True)
    return report


def replay(path: Path, settings: str | None = None) -> tuple[Any, Any]:
    """(solution, reference) of a saved failing solve, set up fresh on its backend."""
    import solvers

    d = np.load(path)
    fields = {k: d[k] for k in ("P", "q", "G", "h", "A", "b", "lb", "ub") if k in d.files}
    problem = qpsolvers.Problem(**fields)
    preset = settings or (str(d["settings"]) if "settings" in d.files else "mid")
    backend = str(d["backend"]) if "backend" in d.files else "daqp"
    return solvers.solve(problem, backend, preset), _reference(problem)
