"""Test sets that yield named QPs: the built-in robot QPs, Maros-Meszaros, and robotics MPC.

The external sets are read from a folder (by default ``../shared/testsets/`` beside
the project); nothing is copied into the project.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np
import qpsolvers
import scipy.io as sio
import scipy.sparse as sp

from workbench.errors import WorkbenchError

INF = 1e20  # Maros-Meszaros files write infinity as +-1e20
DEFAULT_ROOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "testsets"


class NamedProblem(NamedTuple):
    """One QP of a test set.

    Attributes:
        name: the problem's name in its set.
        problem: the canonical QP.
        cost_offset: constant added to 1/2 x'Px + q'x to compare with ``optimal_cost``.
        optimal_cost: the published optimum, where the set has one.
    """

    name: str
    problem: qpsolvers.Problem
    cost_offset: float = 0.0
    optimal_cost: float | None = None


def _folder(path: Path | str | None, sub: str) -> Path:
    folder = Path(path) if path is not None else DEFAULT_ROOT / sub
    if not folder.is_dir():
        raise WorkbenchError(
            f"test set folder {folder} not found; pass --path DIR pointing at the {sub} files"
        )
    return folder


def mat_to_problem(d: dict) -> tuple[qpsolvers.Problem, float]:
    """A Maros-Meszaros MAT dict (``l <= Ax <= u``, +-1e20 infinite) as a canonical QP and r."""
    P = sp.csc_matrix(d["P"], dtype=float)
    P = sp.csc_matrix((P + P.T) / 2)
    q = np.asarray(d["q"], dtype=float).reshape(-1)
    A = sp.csr_matrix(d["A"], dtype=float)
    lo = np.asarray(d["l"], dtype=float).reshape(-1)
    hi = np.asarray(d["u"], dtype=float).reshape(-1)
    eq = np.isclose(lo, hi, rtol=0.0, atol=1e-12) & (np.abs(hi) < INF)
    up = ~eq & (hi < INF)
    low = ~eq & (lo > -INF)
    G = sp.vstack([A[up], -A[low]], format="csc")
    h = np.concatenate([hi[up], -lo[low]])
    Aeq = sp.csc_matrix(A[eq]) if eq.any() else None
    beq = hi[eq] if eq.any() else None
    r = float(np.asarray(d.get("r", 0.0)).reshape(-1)[0]) if "r" in d else 0.0
    prob = qpsolvers.Problem(P, q, G if G.shape[0] else None, h if G.shape[0] else None, Aeq, beq)
    return prob, r


def maros_meszaros(path: Path | str | None = None) -> Iterator[NamedProblem]:
    """The Maros-Meszaros problems in ``path`` (MAT files and OPTCOSTS.json)."""
    folder = _folder(path, "maros_meszaros")
    costs_file = folder / "OPTCOSTS.json"
    costs = json.loads(costs_file.read_text()) if costs_file.exists() else {}
    for f in sorted(folder.glob("*.mat")):
        prob, r = mat_to_problem(sio.loadmat(f))
        yield NamedProblem(f.stem, prob, r, costs.get(f.stem))


def mpc(path: Path | str | None = None) -> Iterator[NamedProblem]:
    """The robotics MPC problems (``.npz`` in qpsolvers' format) in ``path``."""
    folder = _folder(path, "mpc_qpbenchmark")
    for f in sorted(
        folder.glob("*.npz"),
        key=lambda p: (
            p.stem.rstrip("0123456789"),
            int("0" + p.stem[len(p.stem.rstrip("0123456789")) :]),
        ),
    ):
        yield NamedProblem(f.stem, qpsolvers.Problem.load(str(f)))


def builtin(path: Path | str | None = None) -> Iterator[NamedProblem]:
    """The robot QPs of this project's formulations, built from their matrix forms."""
    from workbench.builtin_problems import builtin_problems

    yield from builtin_problems()


TESTSETS: dict[str, Callable[[Path | str | None], Iterator[NamedProblem]]] = {
    "builtin": builtin,
    "maros-meszaros": maros_meszaros,
    "mpc": mpc,
}


def load_testset(name: str, path: Path | str | None = None) -> list[NamedProblem]:
    """All problems of a test set by name.

    Raises:
        WorkbenchError: an unknown name (lists the valid ones) or a missing folder.
    """
    if name not in TESTSETS:
        raise WorkbenchError(f"unknown test set {name!r}; valid test sets: {', '.join(TESTSETS)}")
    return list(TESTSETS[name](path))
