"""DAQP (dual active-set, dense): its ``Model`` workspace while the matrices stay, the
stateless solve on the QP's own arrays on ticks where they change, through DAQP's C entry
point (:mod:`solvers.daqp_c`; ``daqp.solve`` where the installed release is not the one
whose structs it declares).

Measured here: with new matrices every tick (force and whole-body QPs) the stateless
call is the faster (3.8 vs 5.1 us on the 12-variable force QP); with fixed matrices
(the 160-step preview-ZMP QP, only q and h change) the model keeps its factorisation
and working set (23 vs 355 us). Marking the previous solution's active set in
``sense`` did not speed up the stateless solves (force 9.0 vs 8.4 us, solo12
whole-body 45.9 vs 45.2), so they start cold.

Variables fixed by ``lb == ub`` (how the whole-body QP switches contacts) are
eliminated before a stateless solve (:func:`solvers.kernels.eliminate_fixed`): the
solo12 whole-body QP has 12 of its 42 fixed, and DAQP solves the remaining 30 in 21
instead of 41 us. The workbench's residuals are still those of the full QP.
"""

from __future__ import annotations

import daqp
import numpy as np

from solvers import daqp_c, kernels
from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.solution import Status
from workbench.compiled import preload
from workbench.errors import WorkbenchError

EQUALITY = daqp_c.EQUALITY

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

_FAILED = Status.NUMERICAL_ERROR  # a module constant: an Enum member lookup costs 0.4 us
_NEW = tuple.__new__
"""A named tuple of its fields in order, without the generated ``__new__``'s Python frame."""


class _MergedRows:
    """Inequality rows that negate an earlier one, merged into two-sided DAQP rows.

    A formulation that bounds an expression from both sides writes ``[S; -S] x <= [hi; -lo]``
    (the preview-ZMP QP: 320 rows for 160 steps). DAQP takes ``lo <= S x <= hi`` natively;
    half the rows halve its ``Model.update`` (an O(mn) product) and its factorisation work.
    Used on the ``Model`` path, whose matrices stay fixed; the duals are split back onto
    the original rows (``y_i = max(lam, 0)``, ``y_j = max(-lam, 0)``).
    """

    def __init__(self, qp: QP, nb: int, keep: np.ndarray, kp: np.ndarray, jp: np.ndarray) -> None:
        self.keep, self.kp, self.jp, self.nb = keep, kp, jp, nb
        self.A = np.ascontiguousarray(qp.C[keep] if not qp.sparse else qp.dense("C")[keep])
        self.bu = np.empty(nb + keep.size)
        self.bl = np.empty(nb + keep.size)
        self.sense = np.zeros(nb + keep.size, dtype=np.intc)
        self.sense[nb + int(np.searchsorted(keep, qp.m_ineq)) :] = EQUALITY
        self.fill(qp)

    @classmethod
    def of(cls, qp: QP, nb: int) -> _MergedRows | None:
        """The merge for ``qp``'s current G, or None where no row negates another."""
        C = qp.dense("C")
        seen: dict[bytes, int] = {}
        partner: dict[int, int] = {}
        for i in range(qp.m_ineq):
            row = C[i] + 0.0  # -0.0 -> 0.0, so that bytes compare as numbers
            negated = (-row + 0.0).tobytes()
            first = seen.get(negated)
            if first is not None:  # removed from seen below: each row pairs once
                partner[first] = i
                del seen[negated]
            else:
                seen.setdefault(row.tobytes(), i)
        if not partner:
            return None
        dropped = np.fromiter(partner.values(), dtype=np.intp)
        keep = np.setdiff1d(np.arange(qp.m), dropped)
        kp = np.searchsorted(keep, np.fromiter(partner.keys(), dtype=np.intp))
        return cls(qp, nb, keep, kp, dropped)

    def fill(self, qp: QP) -> None:
        """Refill the merged rows' limits (and the bounds) from the QP."""
        nb = self.nb
        if nb:
            self.bu[:nb] = qp.ub
            self.bl[:nb] = qp.lb
        np.take(qp.u, self.keep, out=self.bu[nb:])
        np.take(qp.l, self.keep, out=self.bl[nb:])
        self.bl[nb + self.kp] = -qp.u[self.jp]

    def duals(self, lam: np.ndarray, m: int) -> np.ndarray:
        """DAQP's row multipliers on the original rows of ``[G; A]``."""
        y = np.zeros(m)
        y[self.keep] = lam
        lk = lam[self.kp]
        y[self.keep[self.kp]] = np.maximum(lk, 0.0)
        y[self.jp] = np.maximum(-lk, 0.0)
        return y


class DaqpBackend(Backend):
    """DAQP on ``[bounds; C]`` rows with two-sided limits; equality rows flagged in ``sense``."""

    name = "daqp"
    package = "daqp"
    _lent_status = _STATUS
    capabilities = Capabilities(
        dense=True,
        sparse=False,
        warm_start=True,
        update=True,
        needs_pd=True,
        certifies_unbounded=False,
        time_limit=True,
    )

    def _options(self) -> dict[str, float]:
        s = self.settings
        tol = max(s.eps_abs * 0.1, 1e-12)
        if self.scaling is not None:  # a row scaled by E_k < 1 violates the original by 1/E_k
            tol = max(tol * min(1.0, float(self.scaling.E.min(initial=1.0))), 1e-14)
        opts: dict[str, float] = {} if s.native else {"primal_tol": tol, "iter_limit": s.max_iter}
        if s.time_limit is not None:
            opts["time_limit"] = s.time_limit
        unknown = sorted(set(self.options) - set(daqp_c.SETTINGS))
        if unknown:
            raise WorkbenchError(
                f"backend 'daqp' has no option {', '.join(map(repr, unknown))}; "
                f"its options are {', '.join(daqp_c.SETTINGS)}"
            )
        opts.update(self.options)
        return opts

    def _setup(self, qp: QP) -> None:
        """Point at the QP's own arrays: its dense P and C, and ``[ub; u]``, ``[lb; l]``
        (contiguous in its vector buffer), so an update writes each number once."""
        n, m = qp.n, qp.m
        nb = n if qp.has_bounds else 0
        self._nb = nb
        self._sparse = qp.sparse
        if qp.sparse:
            self.H, self.A = qp.dense("P"), qp.dense("C")
        else:
            self.H, self.A = qp.P, qp.C
        self.bu = qp.upper if nb else qp.u
        self.bl = qp.lower if nb else qp.l
        self.sense = self._sense(nb, qp)
        self._model: daqp.Model | None = None
        self._merged: _MergedRows | None = None
        self._matrices_changed = True
        self._opts = self._options()
        self._no_box = np.zeros(n)
        self._direct(qp)
        if nb:  # workspace of the reduced QP (fixed variables eliminated)
            self._free = np.zeros(n, dtype=np.intp)
            self._Hr = np.zeros(n * n)
            self._Ar = np.zeros(m * n)
            self._vr = np.zeros(3 * n + 2 * m)
            self._senses: dict[int, np.ndarray] = {}
            self._reduced = (
                daqp_c.DirectReduced(self._Hr, self._Ar, self._vr, n, m, self._opts)
                if daqp_c.available() else None
            )
            self._preload(qp)
        self._none_fixed = False
        """No variable is fixed, or all are, at the current bounds (then skip the elimination)."""

    def _preload(self, qp: QP) -> None:
        """Load the elimination's kernels now, for the arrays they will be called on, not
        at a control loop's first tick with a fixed variable (5-9 ms each from the cache)."""
        if qp.sparse:
            return
        n, m = qp.n, qp.m
        P, C, V, free = qp.P, qp.C, qp.V, self._free
        preload(kernels.eliminate_fixed, P, C, V, free, self._Hr, self._Ar, self._vr)
        direct = self._reduced
        xr, lam = (direct.x, direct.lam) if direct is not None else (np.zeros(n), np.zeros(n + m))
        x, y, z = self._answer if self._answer is not None else (xr, np.zeros(m), xr)
        preload(kernels.restore_fixed, P, C, V, free, 0, xr, lam, x, y, z)

    def _direct(self, qp: QP) -> None:
        """DAQP's C call on the QP's own arrays (an update writes into them), or
        ``daqp.solve``'s arguments where this DAQP release's structs are not known.

        The call's answer buffers (x, row multipliers, bound multipliers) are lent to the
        check (:meth:`Backend._lend`), which copies them into the Solution; the reduced
        path restores its answers into them too. Where they cannot be lent (an equilibrated
        or sparse QP) ``_answer`` is None and each solve returns new arrays."""
        args = (self.H, qp.q, self.A, self.bu, self.bl, self.sense)
        self._answer: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._checked: daqp_c.Fused | None = None
        if not (daqp_c.available() and daqp_c.fits(*args)):
            self._stateless: daqp_c.DirectSolve | tuple[np.ndarray, ...] = args
            return
        nb = self._nb
        solve = self._stateless = daqp_c.DirectSolve(*args, nb, self._opts)
        answer = (solve.x, solve.lam[nb:], solve.lam[:nb] if nb else self._no_box)
        self._lend(*answer)
        if self._lent:
            self._answer = answer
            if daqp_c.fused_agrees():
                self._checked = solve.checked(self._residuals.lent_args)

    @staticmethod
    def _sense(nb: int, qp: QP) -> np.ndarray:
        sense = np.zeros(nb + qp.m, dtype=np.intc)
        sense[nb + qp.m_ineq :] = EQUALITY
        return sense

    def _update(self, changed: tuple[str, ...]) -> None:
        if "lb" in changed or "ub" in changed:
            self._none_fixed = False  # until the elimination has looked again
            if self._lent_solve is not None:  # disarmed: the next solve is _solve's
                self._lent_solve = None
                self._matrices_changed = True
        if "P" in changed or "G" in changed or "A" in changed:
            if self._sparse:
                qp = self._work_qp()
                self.H, self.A = qp.dense("P"), qp.dense("C")
                self._direct(qp)
            self._matrices_changed = True
            if self._checked is not None and (not self._nb or self._none_fixed):
                # the next solve: the fused call, stateless as _solve would be after a
                # matrix update (what _solve resets, reset here: no Python frame then)
                self._lent_solve = self._checked
                self._model = None
                self._matrices_changed = False
        elif self._model is not None:
            qp = self._work_qp()
            kw = {"f": qp.q} if "q" in changed else {}
            if "h" in changed or "b" in changed or "lb" in changed or "ub" in changed:
                if self._merged is None:
                    kw.update(bupper=self.bu, blower=self.bl)
                else:
                    self._merged.fill(qp)
                    kw.update(bupper=self._merged.bu, blower=self._merged.bl)
            self._model.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        if self._matrices_changed:  # stateless on these ticks; a model only pays off later
            self._model = None
            self._matrices_changed = False
            nb = self._nb
            if nb and not self._none_fixed:
                reduced = self._solve_reduced(self._work_qp())
                if reduced is not None:
                    return reduced
            solve = self._stateless
            answer = self._answer
            if answer is not None:  # lent: the check copies them
                if self._checked is None:
                    flag, iters = solve()  # type: ignore[operator]
                    return _NEW(RawResult, (*answer, _STATUS.get(flag, _FAILED), iters, None))
                rp, rd, gap, obj, flag, iters = self._checked()
                return _NEW(RawResult, (*answer, _STATUS.get(flag, _FAILED), iters,
                                        (rp, rd, gap, obj)))
            if isinstance(solve, tuple):
                x, _, flag, info = daqp.solve(*solve, **self._opts)
                lam, iters = info["lam"], info["iterations"]
            else:
                flag, iters = solve()
                x, lam = solve.x.copy(), solve.lam.copy()
            return RawResult(
                x, lam[nb:], lam[:nb] if nb else self._no_box, _STATUS.get(flag, _FAILED), iters,
            )
        qp, nb = self._work_qp(), self._nb
        if self._model is None or not warm_start:
            self._merged = _MergedRows.of(qp, nb)
            m = self._merged
            A, bu, bl, sense = (
                (self.A, self.bu, self.bl, self.sense) if m is None
                else (m.A, m.bu, m.bl, m.sense)
            )
            self._model = daqp.Model()
            self._model.setup(self.H, qp.q, A, bu, bl, sense)
            self._model.settings = self._opts
        x, _, flag, info = self._model.solve()
        merged = self._merged
        lam = info["lam"]
        status = _STATUS.get(flag, _FAILED)
        z_box = lam[:nb] if nb else self._no_box
        rows = lam[nb:] if merged is None else merged.duals(lam[nb:], qp.m)
        return RawResult(x, rows, z_box, status, info["iterations"])

    def _solve_reduced(self, qp: QP) -> RawResult | None:
        """Solve with the fixed variables eliminated; None if none is fixed (or all are)."""
        P, C, V, free = qp.P if not qp.sparse else self.H, self.A, qp.V, self._free
        nr = kernels.eliminate_fixed(P, C, V, free, self._Hr, self._Ar, self._vr)
        n, m = qp.n, qp.m
        if nr == n or nr == 0:
            self._none_fixed = True  # until the bounds change
            return None
        sense = self._senses.get(nr)
        if sense is None:
            sense = self._senses[nr] = self._sense(nr, qp)
        direct = self._reduced
        if direct is not None:
            direct.shape(nr, sense)
            flag, iters = direct()
            xr, lam = direct.x, direct.lam
        else:
            vr = self._vr
            xr, _, flag, info = daqp.solve(
                self._Hr[: nr * nr].reshape(nr, nr), vr[:nr], self._Ar[: m * nr].reshape(m, nr),
                vr[nr : 2 * nr + m], vr[2 * nr + m : 3 * nr + 2 * m], sense, **self._opts,
            )
            lam, iters = info["lam"], info["iterations"]
        answer = self._answer
        x, y, z = answer if answer is not None else (np.empty(n), np.empty(m), np.empty(n))
        kernels.restore_fixed(P, C, V, free, nr, xr, lam, x, y, z)
        return RawResult(x, y, z, _STATUS.get(flag, _FAILED), iters)
