"""OSQP (ADMM, sparse): set up once, update vectors and matrix values, warm-started by default."""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.quiet import c_stdout_silenced
from solvers.solution import Status
from solvers.sparse_pattern import FixedPattern

_STATUS = {
    "solved": Status.SOLVED,
    "solved inaccurate": Status.INACCURATE,
    "primal infeasible": Status.INFEASIBLE,
    "primal infeasible inaccurate": Status.INFEASIBLE,
    "dual infeasible": Status.UNBOUNDED,
    "dual infeasible inaccurate": Status.UNBOUNDED,
    "maximum iterations reached": Status.MAX_ITERATIONS,
    "run time limit reached": Status.TIME_LIMIT,
}


class OsqpBackend(Backend):
    """OSQP with bounds as identity rows appended to ``C``; the workspace persists."""

    name = "osqp"
    package = "osqp"
    capabilities = Capabilities(
        dense=False, sparse=True, warm_start=True, update=True, time_limit=True
    )

    def _options(self) -> dict[str, Any]:
        s = self.settings
        opts: dict[str, Any] = {"verbose": False}
        if not s.native:
            # 100x tighter than the check (at least 1e-10), polished: at 10x unpolished,
            # 210 of 540 feasible fuzz solves at mid missed the formulation's acceptance,
            # at 100x 73, polished 14 (1000x unpolished: 61 at 3x the time). osqp 1.1
            # prints "Polishing not needed" whatever `verbose` says: the solve runs with
            # file descriptor 1 on /dev/null. Termination checked every 10 iterations, not
            # 25: a warm-started control-loop re-solve converges in a few tens (solo12
            # whole-body QP: median 30 instead of 50 iterations, 453 instead of 556 us).
            # The polish refines its reduced KKT solve 8 times, not 3 (OSQP's default), at
            # `mid` and `high`: on the trot's whole-body QP (P's diagonal 1e-3 to 10) each step
            # cuts the stationarity error of the flat joint accelerations about 30x, and after
            # 3 the polished point missed the check on 78 of 1000 recorded solves (OSQP's own
            # dual tolerance, relative to the largest term, accepts it); after 8, 0.
            eps_abs, eps_rel = s.solver_tolerances(0.01)
            opts.update(
                eps_abs=eps_abs,
                eps_rel=eps_rel,
                check_termination=10,
                max_iter=s.max_iter,
                eps_prim_inf=1e-9,
                eps_dual_inf=1e-9,
                polishing=True,
                polish_refine_iter=8 if s.eps_abs <= 1e-6 else 3,
            )
        if s.time_limit is not None:
            opts["time_limit"] = s.time_limit
        opts.update(self.options)
        return opts

    def _setup(self, qp: QP) -> None:
        n = qp.n
        nb = n if qp.has_bounds else 0
        self._nb = nb
        self.Ppat = FixedPattern(qp.P, "upper")
        self.Cpat = FixedPattern(qp.C)  # C's own pattern (full if C is dense)
        blocks = [self.Cpat.csc] + ([sp.identity(n, format="csc")] if nb else [])
        Afull = sp.csc_matrix(sp.vstack(blocks, format="csc"))
        Afull.sort_indices()
        self.Afull = Afull
        self._c_slots = self._slots_of_c(Afull, qp.m)
        self.l = np.concatenate([qp.l, qp.lb if nb else []])
        self.u = np.concatenate([qp.u, qp.ub if nb else []])
        self.solver = osqp.OSQP()
        opts = self._options()
        self._quiet = bool(opts.get("polishing")) and not opts["verbose"]
        self.solver.setup(self.Ppat.csc, qp.q, Afull, self.l, self.u, **opts)

    @staticmethod
    def _slots_of_c(Afull: sp.csc_matrix, m: int) -> np.ndarray:
        """Positions in ``Afull.data`` of the entries that come from C (rows < m), in CSC order."""
        return np.flatnonzero(Afull.indices < m)

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        kw: dict[str, Any] = {}
        if "q" in changed:
            kw["q"] = qp.q
        if "P" in changed:
            kw["Px"] = self.Ppat.refresh(qp.P)
        if "G" in changed or "A" in changed:
            cdata = self.Cpat.refresh(qp.C)
            self.Afull.data[self._c_slots] = cdata
            kw["Ax"] = self.Afull.data
        if {"h", "b", "lb", "ub"}.intersection(changed):
            m = qp.m
            self.l[:m] = qp.l
            self.u[:m] = qp.u
            if self._nb:
                self.l[m:] = qp.lb
                self.u[m:] = qp.ub
            kw["l"] = self.l
            kw["u"] = self.u
        self.solver.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        if not warm_start:
            self.solver.warm_start(x=np.zeros(qp.n), y=np.zeros(self.Afull.shape[0]))
        if self._quiet:
            with c_stdout_silenced():
                res = self.solver.solve(raise_error=False)
        else:
            res = self.solver.solve(raise_error=False)
        status = _STATUS.get(str(res.info.status).lower(), Status.NUMERICAL_ERROR)
        x = None if res.x is None else np.array(res.x)
        y = None if res.y is None else np.array(res.y)
        m = qp.m
        duals = None if y is None else y[:m]
        z_box = None if y is None or not self._nb else y[m:]
        return RawResult(x, duals, z_box, status, int(res.info.iter))
