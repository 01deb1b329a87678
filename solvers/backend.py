"""The backend interface: set up once, update the numbers, solve, check.

A concrete backend implements ``_setup`` (build its workspace from a :class:`QP`)
and ``_solve`` (solve from that workspace); it may override ``_update`` to refresh
only the changed numbers of a fixed structure. The base class validates, times,
computes the residuals itself and decides ``found``.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
import qpsolvers

from solvers.diagnose import diagnose, is_infeasible, is_unbounded
from solvers.qp import QP
from solvers.residuals import ResidualCheck, Residuals, refined_multipliers
from solvers.scaling import Equilibration
from solvers.settings import Settings, get_settings
from solvers.solution import Solution, Status
from workbench.errors import WorkbenchError

_CERTIFIED = (Status.INFEASIBLE, Status.UNBOUNDED)
_SOLVED = Status.SOLVED  # a module constant: an Enum member lookup costs 0.4 us (3.11)
_FAILED = Status.NUMERICAL_ERROR
_clock = time.perf_counter
_NEW = tuple.__new__
"""A named tuple of its fields in order, without the generated ``__new__``'s Python frame
(a microsecond of a 7-variable DAQP tick)."""

Acceptance = Callable[[np.ndarray, np.ndarray, np.ndarray], bool]
"""A formulation's own test of a point ``(x, duals, z_box)`` (``Formulation.accepts``)."""

LentSolve = Callable[[], tuple[float, float, float, float, int, int]]
"""A backend's next solve as one compiled call that also runs the workbench's residual
kernel on its lent buffers: (primal, dual, gap, objective, the solver's exit flag,
iterations). A backend sets ``_lent_solve`` to one where its next solve takes that path
(and to None where not) and maps its exit flags to a Status in ``_lent_status``;
:meth:`Backend.solve` then builds the Solution without ``_solve`` and ``_check`` where the
residuals pass their absolute test and no acceptance is set."""


@dataclass(frozen=True)
class Capabilities:
    """What a backend can take and do.

    Attributes:
        dense: accepts dense matrices natively.
        sparse: accepts sparse matrices natively.
        warm_start: uses the previous solution to start the next solve.
        update: refreshes numbers of a fixed structure without a rebuild.
        needs_pd: requires P positive definite (not only semidefinite).
        certifies_infeasible: reports primal infeasibility itself.
        certifies_unbounded: reports dual infeasibility (an unbounded QP) itself.
        time_limit: takes a wall-time limit (``Settings.time_limit``); without one the
            backend's time is bounded by its iteration cap only.

    Where a backend certifies neither and a solve fails, the workbench classifies the
    failure itself (:mod:`solvers.diagnose`), so every backend reports INFEASIBLE and
    UNBOUNDED.
    """

    dense: bool
    sparse: bool
    warm_start: bool
    update: bool
    needs_pd: bool = False
    certifies_infeasible: bool = True
    certifies_unbounded: bool = True
    time_limit: bool = False


class RawResult(NamedTuple):
    """A backend's own answer, before the workbench checks it.

    ``residuals``: only with the buffers a backend lent (:meth:`Backend._lend`), the
    workbench's residuals of them, where the backend ran
    :func:`solvers.kernels.residuals_dense` on the lent arguments
    (:attr:`ResidualCheck.lent_args`) in the same compiled call as its solve; None: the
    check computes them.
    """

    x: np.ndarray | None
    duals: np.ndarray | None
    z_box: np.ndarray | None
    status: Status
    iterations: int = -1
    residuals: tuple[float, ...] | None = None


class Backend(ABC):
    """A QP solver with a persistent workspace.

    Args:
        settings: a preset name (``low``, ``default``, ``mid``, ``high``) or a Settings.
        check_psd: check that P is positive semidefinite at set-up and on each update
            of P (an eigenvalue computation); a formulation whose P is PSD by
            construction (``J'J + reg I``) may turn it off for the control loop.
        equilibrate: give the backend the equilibrated problem (:mod:`solvers.scaling`)
            where the original is badly scaled; the answer is mapped back and judged on
            the original.
        **options: backend-specific options passed through to the solver,
            overriding what the preset maps to.

    Usage::

        backend = get_backend("osqp", settings="mid")
        backend.setup(problem)          # validate, build the workspace
        sol = backend.solve()
        backend.update(q=q_new)         # same structure, new numbers
        sol = backend.solve()           # warm-started where the backend can
    """

    name: ClassVar[str]
    capabilities: ClassVar[Capabilities]
    package: ClassVar[str]
    _lent_status: ClassVar[dict[int, Status]] = {}
    """The Status of each exit flag of the backend's :data:`LentSolve` (others: failed)."""

    def __init__(
        self,
        settings: str | Settings = "mid",
        check_psd: bool = True,
        equilibrate: bool = True,
        **options: Any,
    ) -> None:
        self.settings = get_settings(settings)
        self.check_psd = check_psd
        self.equilibrate = equilibrate
        self.options = options
        self.qp: QP | None = None
        self.scaling: Equilibration | None = None
        """The equilibration the backend works through (None: it sees the original)."""
        self._work: QP | None = None
        self.acceptance: Acceptance | None = None
        """Set to a formulation's ``accepts``: ``found`` then requires it too."""
        self._setup_time = 0.0
        self._prev: RawResult | None = None

    # -- the interface ------------------------------------------------------
    def setup(self, problem: qpsolvers.Problem | QP) -> None:
        """Validate a problem and build the workspace for it.

        Raises:
            ProblemError: the problem is malformed (see :class:`QP`).
        """
        qp = problem if isinstance(problem, QP) else QP(problem, check_psd=self.check_psd)
        t0 = time.perf_counter()
        self.qp = self._work = None
        self._prev = None
        self.scaling = Equilibration.of(qp) if self.equilibrate else None
        work = qp if self.scaling is None else self.scaling.scaled
        self._residuals = ResidualCheck(qp)
        self._lent: tuple[np.ndarray, ...] = ()
        self._lent_solve: LentSolve | None = None
        self._setup(work)
        self._x_shape = (qp.n,)
        self.qp, self._work = qp, work
        self._setup_time = time.perf_counter() - t0

    def update(self, fields: Mapping[str, Any] | None = None, /, **named: Any) -> None:
        """Change numbers of the set-up problem, keeping its structure.

        The fields (P, q, G, h, A, b, lb, ub) come as keywords or as one mapping, e.g. a
        formulation's ``update()`` as it returns them (``backend.update(wb.update(q, v))``:
        no keyword dict is built, and the same arrays again skip most type checks).

        Raises:
            ProblemError: a field that fails validation or changes the structure.
            WorkbenchError: no problem has been set up, or ``fields`` is not a mapping.
        """
        qp = self.qp if self.qp is not None else self._require_qp()
        if fields is None:
            fields = named
        elif named or type(fields) is not dict:
            fields = self._merged_fields(fields, named)
        changed = qp._fast_update(fields) or qp._write_checked(fields)  # QP.write, one frame less
        if not changed:  # nothing to hand on (clarabel 0.11 panics on an empty update)
            return
        t0 = _clock()
        if self.scaling is not None:
            self.scaling.refresh(changed)
        self._update(changed)
        self._setup_time = _clock() - t0

    @staticmethod
    def _merged_fields(fields: Any, named: dict[str, Any]) -> dict[str, Any]:
        """A mapping of fields and keyword fields as one dict (a keyword given twice or a
        positional argument that is not a mapping: WorkbenchError)."""
        if not isinstance(fields, Mapping):
            raise WorkbenchError(f"update takes the fields as keywords or one mapping of "
                                 f"them, not a {type(fields).__name__}")
        twice = sorted(set(fields) & set(named))
        if twice:
            raise WorkbenchError(f"update got {', '.join(twice)} both in the mapping and as "
                                 "keywords")
        return {**fields, **named}

    def solve(self, warm_start: bool = True) -> Solution:
        """Solve the set-up problem and check the answer against its residuals.

        Args:
            warm_start: start from the previous solution where the backend can.
        """
        qp = self.qp if self.qp is not None else self._require_qp()
        t0 = _clock()
        lent = self._lent_solve
        if lent is not None:  # solved and checked in one compiled call, on the lent buffers
            rp, rd, gap, obj, flag, iterations = lent()
            solve_time = _clock() - t0
            self._lent_solve = None
            status = self._lent_status.get(flag, _FAILED)
            tol = self.settings.eps_abs
            if (status is _SOLVED and rp <= tol and rd <= tol and gap <= tol
                    and self.acceptance is None):  # the common case, without _check
                lx, ly, lz = self._lent
                self._prev = self._lent_raw
                return _NEW(Solution, (
                    lx.copy(), ly.copy(), lz.copy(), status, True, obj, rp, rd, gap,
                    iterations, self._setup_time, solve_time, self.name, qp.m_ineq,
                ))
            raw = _NEW(RawResult, (*self._lent, status, iterations, (rp, rd, gap, obj)))
            return self._finish(qp, raw, raw, solve_time)
        try:
            raw = self._solve(warm_start and self._prev is not None)
        except WorkbenchError:
            raise
        except Exception:  # a solver's own exception is a failed solve, not a crash
            raw = RawResult(None, None, None, Status.NUMERICAL_ERROR)
        own = raw  # in the backend's (equilibrated) variables, for its warm start
        if self.scaling is not None:
            x, duals, z_box = self.scaling.unscale(raw.x, raw.duals, raw.z_box)
            raw = raw._replace(x=x, duals=duals, z_box=z_box)
        return self._finish(qp, raw, own, _clock() - t0)

    def _finish(self, qp: QP, raw: RawResult, own: RawResult, solve_time: float) -> Solution:
        """The checked Solution of ``raw``; ``own`` (the backend's own variables) kept for
        the next warm start where it is found."""
        sol = self._check(qp, raw, solve_time)
        if sol[4]:  # found
            self._prev = own
            return sol
        self._prev = None
        return sol._replace(status=self._failure(qp, sol.status, solve_time))

    def _failure(self, qp: QP, status: Status, solve_time: float) -> Status:
        """The status of a failed solve: a backend's INFEASIBLE or UNBOUNDED only where the
        workbench's LPs (:mod:`solvers.diagnose`) certify it on the original data, else
        NUMERICAL_ERROR; an uncertified failure that used up the time limit TIME_LIMIT."""
        if status is Status.INFEASIBLE:
            return status if is_infeasible(qp) else Status.NUMERICAL_ERROR
        if status is Status.UNBOUNDED:
            return status if is_unbounded(qp) else Status.NUMERICAL_ERROR
        certified = diagnose(qp)
        if certified is not None:
            return certified
        limit = self.settings.time_limit
        if limit is not None and solve_time >= limit and status is not Status.MAX_ITERATIONS:
            return Status.TIME_LIMIT
        return status

    # -- for subclasses ------------------------------------------------------
    @abstractmethod
    def _setup(self, qp: QP) -> None:
        """Build the workspace for ``qp``."""

    @abstractmethod
    def _solve(self, warm_start: bool) -> RawResult:
        """Solve from the workspace; ``warm_start`` means ``self._prev`` holds a solution."""

    def _update(self, changed: tuple[str, ...]) -> None:
        """Refresh the workspace after ``changed`` fields of ``self.qp`` changed (default:
        rebuild)."""
        self._setup(self._work_qp())

    # -- helpers ---------------------------------------------------------------
    def _lend(self, x: np.ndarray, duals: np.ndarray, z_box: np.ndarray) -> None:
        """Declare the buffers that ``_solve`` writes its answer into and returns, every
        solve (call it from ``_setup``): the check reads them through a compiled call on
        fixed arrays and the Solution gets copies. Without equilibration only (unscaling
        gives new arrays)."""
        if self.scaling is None and self._residuals.lend(x, duals, z_box):
            self._lent = (x, duals, z_box)
            self._check_lent = self._residuals.of_lent
            self._lent_raw = RawResult(x, duals, z_box, Status.SOLVED)

    def _require_qp(self) -> QP:
        """The problem as set up (and updated)."""
        if self.qp is None:
            raise WorkbenchError(
                f"backend {self.name!r}: call setup(problem) before solve or update"
            )
        return self.qp

    def _work_qp(self) -> QP:
        """The problem the backend works on: the equilibrated one where there is one."""
        self._require_qp()
        assert self._work is not None
        return self._work

    def _passes(
        self, x: np.ndarray, duals: np.ndarray, z_box: np.ndarray
    ) -> tuple[bool, Residuals]:
        """The residuals of a point and whether they are within the settings' tolerances
        (:meth:`_judge`)."""
        res = self._residuals(x, duals, z_box)  # compiled: no warnings on NaN
        return self._judge(res, x, duals, z_box), res

    def _judge(
        self, res: tuple[float, ...], x: np.ndarray, duals: np.ndarray, z_box: np.ndarray
    ) -> bool:
        """Whether residuals ``res`` of a point pass: absolute first, each row and variable at
        its own magnitude only where that fails (NaN fails both)."""
        rp, rd, gap, obj = res
        s = self.settings
        tol = s.eps_abs
        if rp <= tol and rd <= tol and gap <= tol:
            return True
        if obj != obj:
            return False
        sg = self._residuals.scales()[2]
        return (gap <= tol or s.accepts(gap, sg)) and all(
            self._residuals.within(x, duals, z_box, tol, s.eps_rel)
        )

    def _check(self, qp: QP, raw: RawResult, solve_time: float) -> Solution:
        """Compute residuals from the problem data and decide ``found``."""
        x, duals, z_box, status, iterations, res = raw
        lent = self._lent
        if lent and x is lent[0] and duals is lent[1] and z_box is lent[2]:
            if res is None:
                res = self._check_lent()  # before the next solve overwrites them
            x, duals, z_box = x.copy(), duals.copy(), z_box.copy()
        elif x is None or x.shape != self._x_shape:
            n, m = qp.n, qp.m
            return _NEW(Solution, (
                np.full(n, np.nan),
                np.full(m, np.nan),
                np.full(n, np.nan),
                Status.NUMERICAL_ERROR if status is Status.SOLVED else status,
                False,
                np.nan,
                np.inf,
                np.inf,
                np.inf,
                iterations,
                self._setup_time,
                solve_time,
                self.name,
                qp.m_ineq,
            ))
        else:
            duals = duals if duals is not None else np.zeros(qp.m)
            z_box = z_box if z_box is not None else np.zeros(qp.n)
            res = self._residuals(x, duals, z_box)  # compiled: no warnings on NaN
        rp, rd, gap, obj = res
        found = False
        if status is _SOLVED:
            tol = self.settings.eps_abs  # the common case first, without the call
            passed = (rp <= tol and rd <= tol and gap <= tol) or self._judge(res, x, duals, z_box)
            accept = self.acceptance
            found = passed and (accept is None or bool(accept(x, duals, z_box)))
            if not found and accept is not None:
                # a formulation's acceptance judges x: loose multipliers fail an x that is
                # right (HiGHS's on the fuzz's force QPs: x within 1e-2 N, multipliers up to
                # 1.6 off DAQP's), so x is judged again with the workbench's own multipliers,
                # which must pass everything (without an acceptance the backend's point is
                # judged as it is)
                better = refined_multipliers(qp, x, self.settings.eps_abs)
                if better is not None:
                    ok, res = self._passes(x, *better)
                    if ok and accept(x, *better):
                        found, (duals, z_box), (rp, rd, gap, obj) = True, better, res
            if not found:
                status = Status.INACCURATE if obj == obj else Status.NUMERICAL_ERROR
        return _NEW(Solution, (
            x, duals, z_box, status, found, obj, rp, rd, gap, iterations, self._setup_time,
            solve_time, self.name, qp.m_ineq,
        ))
