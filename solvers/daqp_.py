"""DAQP (dual active-set, dense): its ``Model`` workspace while the matrices stay, the
stateless ``solve`` on preallocated arrays on ticks where they change.

Measured here: with new matrices every tick (force and whole-body QPs) the stateless
call is the faster (3.8 vs 5.1 us on the 12-variable force QP); with fixed matrices
(the 160-step preview-ZMP QP, only q and h change) the model keeps its factorisation
and working set (23 vs 355 us). Stateless solves warm-start by marking the previous
solution's active constraints in ``sense``.
"""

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
    """DAQP on ``[bounds; C]`` rows with two-sided limits; equality rows flagged in ``sense``."""

    name = "daqp"
    package = "daqp"
    capabilities = Capabilities(
        dense=True,
        sparse=False,
        warm_start=True,
        update=True,
        needs_pd=True,
        certifies_unbounded=False,
    )

    def _options(self) -> dict[str, float]:
        s = self.settings
        opts: dict[str, float] = (
            {}
            if s.native
            else {
                "primal_tol": max(s.eps_abs * 0.1, 1e-12),
                "iter_limit": s.max_iter,
            }
        )
        opts.update(self.options)
        return opts

    def _setup(self, qp: QP) -> None:
        n = qp.n
        self._nb = n if qp.has_bounds else 0
        nb = self._nb
        self.H = np.array(qp.dense("P"))
        self.A = np.array(qp.dense("C"))
        self.bu = np.empty(nb + qp.m)
        self.bl = np.empty(nb + qp.m)
        self._fill_bounds(qp)
        sense = np.zeros(nb + qp.m, dtype=np.intc)
        sense[nb + qp.m_ineq :] = EQUALITY
        self.sense = sense
        self._warm = sense.copy()
        self._model: daqp.Model | None = None
        self._matrices_changed = True
        self._inequality = sense == 0
        self._nz = np.zeros(nb + qp.m, dtype=bool)
        self._opts = self._options()

    def _fill_bounds(self, qp: QP) -> None:
        nb = self._nb
        if nb:
            self.bu[:nb] = qp.ub
            self.bl[:nb] = qp.lb
        self.bu[nb:] = qp.u
        self.bl[nb:] = qp.l

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._require_qp()
        if "P" in changed:
            np.copyto(self.H, qp.P)
            self._matrices_changed = True
        if "G" in changed or "A" in changed:
            np.copyto(self.A, qp.C)
            self._matrices_changed = True
        vectors = "h" in changed or "b" in changed or "lb" in changed or "ub" in changed
        if vectors:
            self._fill_bounds(qp)
        if self._model is not None and not self._matrices_changed:
            kw = {"f": qp.q} if "q" in changed else {}
            if vectors:
                kw.update(bupper=self.bu, blower=self.bl)
            self._model.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._require_qp()
        if self._matrices_changed:  # stateless on these ticks; a model only pays off later
            self._model = None
            sense = self.sense
            if warm_start:  # mark the inequalities active at the last solution (ACTIVE = 1)
                nz = self._nz
                np.not_equal(self._lam, 0.0, out=nz)
                nz &= self._inequality
                sense = self._warm
                np.add(self.sense, nz, out=sense, casting="unsafe")
            x, _, flag, info = daqp.solve(
                self.H, qp.q, self.A, self.bu, self.bl, sense, **self._opts
            )
            self._matrices_changed = False
        else:
            if self._model is None or not warm_start:
                self._model = daqp.Model()
                self._model.setup(self.H, qp.q, self.A, self.bu, self.bl, self.sense)
                self._model.settings = self._opts
            x, _, flag, info = self._model.solve()
        lam = np.asarray(info["lam"])
        self._lam = lam
        nb = self._nb
        status = _STATUS.get(int(flag), Status.NUMERICAL_ERROR)
        z_box = lam[:nb] if nb else np.zeros(qp.n)
        return RawResult(np.asarray(x), lam[nb:], z_box, status, int(info["iterations"]))
