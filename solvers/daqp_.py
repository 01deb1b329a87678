"""DAQP (dual active-set, dense): a persistent ``daqp.Model``, hot-started from its working set."""

from __future__ import annotations

import daqp
import numpy as np

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.solution import Status

EQUALITY = 5

# exit flags of daqp (https://darnstrom.github.io/daqp/parameters)
_STATUS = {
    1: Status.SOLVED,
    2: Status.SOLVED,  # soft optimum
    -1: Status.INFEASIBLE,
    -2: Status.NUMERICAL_ERROR,  # cycling
    -3: Status.UNBOUNDED,
    -4: Status.MAX_ITERATIONS,
    -5: Status.NUMERICAL_ERROR,  # non-convex
    -6: Status.NUMERICAL_ERROR,  # overdetermined initial active set
}


class DaqpBackend(Backend):
    """DAQP through its ``Model`` workspace: set up once, ``update`` the numbers."""

    name = "daqp"
    package = "daqp"
    capabilities = Capabilities(
        dense=True, sparse=False, warm_start=True, update=True, needs_pd=True,
        certifies_unbounded=False,
    )

    def _options(self) -> dict[str, float]:
        s = self.settings
        opts: dict[str, float] = {} if s.native else {
            "primal_tol": max(s.eps_abs, 1e-12),
            "iter_limit": s.max_iter,
        }
        opts.update(self.options)
        return opts

    def _setup(self, qp: QP) -> None:
        n = qp.n
        self._nb = n if qp.has_bounds else 0
        nb = self._nb
        self.H = np.ascontiguousarray(qp.dense("P"))
        self.f = qp.q  # a view: qp.update writes in place
        self.A = np.ascontiguousarray(qp.dense("C"))
        self.bu = np.empty(nb + qp.m)
        self.bl = np.empty(nb + qp.m)
        self._fill_bounds(qp)
        sense = np.zeros(nb + qp.m, dtype=np.intc)
        sense[nb + qp.m_ineq :] = EQUALITY
        self.sense = sense
        self.model = daqp.Model()
        self.model.setup(self.H, self.f, self.A, self.bu, self.bl, self.sense)
        self.model.settings = self._options()

    def _fill_bounds(self, qp: QP) -> None:
        nb = self._nb
        if nb:
            self.bu[:nb] = qp.ub
            self.bl[:nb] = qp.lb
        self.bu[nb:] = qp.u
        self.bl[nb:] = qp.l

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._require_qp()
        kw = {}
        if "P" in changed:
            np.copyto(self.H, qp.dense("P"))
            kw["H"] = self.H
        if "q" in changed:
            kw["f"] = self.f
        if "G" in changed or "A" in changed:
            np.copyto(self.A, qp.C)
            kw["A"] = self.A
        if {"h", "b", "lb", "ub"}.intersection(changed):
            self._fill_bounds(qp)
            kw["bupper"] = self.bu
            kw["blower"] = self.bl
        self.model.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._require_qp()
        if not warm_start:
            self.model.update(sense=self.sense)  # reset the working set to the set-up one
        x, _, flag, info = self.model.solve()
        lam = np.asarray(info["lam"])
        nb = self._nb
        status = _STATUS.get(int(flag), Status.NUMERICAL_ERROR)
        z_box = lam[:nb] if nb else np.zeros(qp.n)
        return RawResult(np.asarray(x), lam[nb:], z_box, status, int(info["iterations"]))
