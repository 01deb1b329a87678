"""SCS (ADMM, conic, sparse): rows ``[A; G; I; -I]`` in a zero and a nonnegative cone."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
import scs

from solvers.backend import Backend, Capabilities, RawResult
from solvers.conic_rows import ConicRows
from solvers.qp import QP
from solvers.solution import Status

_STATUS = {
    1: Status.SOLVED,
    2: Status.INACCURATE,
    -1: Status.UNBOUNDED,
    -6: Status.UNBOUNDED,
    -2: Status.INFEASIBLE,
    -7: Status.INFEASIBLE,
    -3: Status.NUMERICAL_ERROR,
    -4: Status.NUMERICAL_ERROR,
    -5: Status.NUMERICAL_ERROR,
}


class ScsBackend(Backend):
    """SCS's persistent solver: ``b`` and ``c`` are updated in place, warm-started from (x, y, s).

    Rows with infinite right-hand sides are left out; a change of which are finite,
    or of a matrix, sets SCS up again.
    """

    name = "scs"
    package = "scs"
    capabilities = Capabilities(
        dense=False, sparse=True, warm_start=True, update=True, time_limit=True
    )

    def _options(self) -> dict[str, Any]:
        s = self.settings
        opts: dict[str, Any] = {"verbose": False}
        if not s.native:
            # 100x tighter (at least 1e-10): at 10x 46 of 540 feasible fuzz solves at mid
            # missed the formulation's acceptance, at 100x 18
            eps_abs, eps_rel = s.solver_tolerances(0.01)
            opts.update(eps_abs=eps_abs, eps_rel=eps_rel, max_iters=s.max_iter * 10)
        if s.time_limit is not None:
            opts["time_limit_secs"] = s.time_limit
        opts.update(self.options)
        return opts

    def _setup(self, qp: QP) -> None:
        self.rows = ConicRows(qp)
        Acl = self.rows.matrix(qp)
        b = self.rows.rhs(qp)
        self._pad = Acl.shape[0] == 0  # SCS needs a row: 0'x <= 1 in the nonnegative cone
        if self._pad:
            Acl, b = sp.csc_matrix((1, qp.n)), np.ones(1)
        data = {
            "P": sp.triu(sp.csc_matrix(qp.P), format="csc"),
            "A": Acl,
            "b": b,
            "c": qp.q.copy(),
        }
        cone = {"z": qp.m_eq, "l": Acl.shape[0] - qp.m_eq}
        self.solver = scs.SCS(data, cone, **self._options())
        self._last: dict[str, np.ndarray] | None = None

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        if not self.rows.same(qp) or {"P", "G", "A"}.intersection(changed):
            self._setup(qp)
            return
        kw: dict[str, Any] = {}
        if "q" in changed:
            kw["c"] = qp.q
        if {"h", "b", "lb", "ub"}.intersection(changed) and not self._pad:
            kw["b"] = self.rows.rhs(qp)
        self.solver.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        if warm_start and self._last is not None:
            sol = self.solver.solve(True, self._last["x"], self._last["y"], self._last["s"])
        else:
            sol = self.solver.solve(False)
        info = sol["info"]
        status = _STATUS.get(int(info["status_val"]), Status.NUMERICAL_ERROR)
        self._last = {k: sol[k] for k in ("x", "y", "s")} if status is Status.SOLVED else None
        y = np.asarray(sol["y"])
        duals, z_box = self.rows.duals(qp, y[: y.size - self._pad])
        return RawResult(np.array(sol["x"]), duals, z_box, status, int(info["iter"]))
