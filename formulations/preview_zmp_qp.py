"""Preview ZMP control as a finite-horizon condensed QP with the ZMP in the support polygon.

The index (15) of 001_f61f3f659a58f28f.txt over a finite horizon of ``N`` steps, on
the cart-table model (14), (17) (see :mod:`formulations.laws.preview_control`), with the
jerks ``U = (u(k), ..., u(k+N-1))`` as decision variables::

    minimise    Qe sum_{i=1}^{N} (p(k+i) - p_ref(k+i))^2 + R sum_{i=0}^{N-1} (u(k+i) - u(k+i-1))^2
    subject to  p_min(k+i) <= p(k+i) <= p_max(k+i),  i = 1..N

with ``p = Z x(k) + Zu U`` the condensed ZMP predictions. ``P`` and ``G`` are
precomputed (the cost scaled by :attr:`PreviewZmpQP.cost_scale` to make ``P`` of order
one, the rows of ``G`` to unit norm); per tick only ``q`` (state, previous jerk,
reference) and ``h`` (the support intervals) change. With ``Qx = 0`` and no constraint
active this is the index (15) behind the LQ law (16) truncated at ``N`` steps, so for a long horizon
(the reference held at its last value beyond the preview) the first jerk equals the
LQ law's. ``P`` is positive definite (the jerk increments' weight ``R D'D`` is), so
no regularisation is needed. One axis per instance; the x and y axes of the
cart-table model are independent, as are their per-axis support intervals.

``variables="zmp"`` poses the same QP in the predicted ZMPs instead of the jerks:
``W = s (p - p_free) = s Zu U`` (``s`` the row scales below; ``Zu`` is lower triangular
with ``C B != 0`` on its diagonal, so the map is invertible), and the support rows
become bounds on ``W``. ``P_W = Si' P Si`` (``Si = Zu^-1 diag(1/s)``) is formed once;
per tick ``q_W = Si' q`` and the bounds cost ``O(N)`` (``Si' Zu' = diag(1/s)``), and a
backend works on ``N`` bounds instead of ``2N`` dense rows, so DAQP's update, its warm
solve and the workbench's check read a third of the memory. ``Zu^-1`` carries the cart's
unstable mode ``exp(w T)`` per step, so the map can condition ``P_W`` far worse than ``P``:
talos' 240 steps at 5 ms give 1.1e5 against 1.7e5, the 0.165 m minihumanoid's 160 at
10 ms 1.3e11 against 4.3e6. ``variables="auto"`` takes the zmp form where its ``P`` is not
worse conditioned than the jerks'.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers
import scipy.linalg

from formulations import _kernels
from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from formulations.laws.preview_control import CartTable
from workbench.compiled import entry_point
from workbench.errors import ProblemError

_ND, _F64 = np.ndarray, np.dtype(np.float64)

VARIABLES = ("jerk", "zmp", "auto")
"""The QP's selectable decision variables (:class:`PreviewZmpQP`)."""


def _symmetric(P: np.ndarray) -> np.ndarray:
    """``(P + P') / 2``, contiguous."""
    return np.ascontiguousarray(0.5 * (P + P.T))


def _condition(P: np.ndarray) -> float:
    """The 2-norm condition number of a symmetric positive definite ``P``."""
    w = np.linalg.eigvalsh(P)
    return float(w[-1] / w[0]) if w[0] > 0.0 else np.inf


class ZmpCommand(NamedTuple):
    """The first jerk of the plan and what the plan predicts.

    Attributes:
        jerk: ``u(k)`` to apply [m/s^3].
        zmp: predicted ZMP ``p(k+1..k+N)`` [m].
        states: predicted states ``x(k+1..k+N)``, shape (N, 3) [m, m/s, m/s^2].
    """

    jerk: float
    zmp: np.ndarray
    states: np.ndarray


def condensed_matrices(model: CartTable, horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The condensed predictions ``X = Sx x0 + Su U`` over ``horizon`` steps.

    Returns:
        ``(Sx, Su, Cn)``: ``Sx`` (3N, 3) and ``Su`` (3N, N) stack the states
        ``x(k+1..k+N)``; ``Cn = I_N kron C`` (N, 3N) maps them to the ZMPs, so that
        ``p = Cn Sx x0 + Cn Su U``.
    """
    A, B = model.A, model.B
    N = horizon
    Sx = np.zeros((3 * N, 3))
    Su = np.zeros((3 * N, N))
    Ai = np.eye(3)
    AiB = [B]
    for i in range(N):
        Ai = A @ Ai
        Sx[3 * i : 3 * i + 3] = Ai
        if i > 0:
            AiB.append(A @ AiB[-1])
    for i in range(N):
        for j in range(i + 1):
            Su[3 * i : 3 * i + 3, j] = AiB[i - j]
    return Sx, Su, np.kron(np.eye(N), model.C[None, :])


class PreviewZmpQP(Formulation):
    """Finite-horizon preview ZMP control with the ZMP inside per-tick support intervals.

    Args:
        model: the cart-table model (:func:`formulations.laws.preview_control.cart_table`).
        horizon: ``N`` steps (160 = 1.6 s at 10 ms).
        Qe: weight on the ZMP error [1/m^2].
        R: weight on the jerk increments [s^6/m^2].
        variables: ``"jerk"`` (``x = U``, the support as ``2N`` rows ``G x <= h``),
            ``"zmp"`` (``x = W``, the support as bounds ``lb <= x <= ub``) or ``"auto"``
            (the better conditioned of the two; module docstring). :attr:`variables` is
            the one chosen.
        terminal: ``(weight, e)``: ``weight (e' x(k+N) - p_ref(k+N))^2`` added to the
            index (15), a terminal cost on a linear function of the last predicted state
            (``weight`` on the scale of ``Qe``; ``P`` gets its constant share once, each
            :meth:`update` ``q`` its state- and reference-dependent one). None: none.

    Raises:
        ProblemError: a horizon, weight or variables name outside its valid range.
    """

    def __init__(
        self, model: CartTable, horizon: int = 160, Qe: float = 1.0, R: float = 1e-6,
        variables: str = "jerk", terminal: tuple[float, np.ndarray] | None = None,
    ) -> None:
        if horizon < 1:
            raise ProblemError(f"horizon = {horizon}; need at least 1 step", field="horizon")
        if variables not in VARIABLES:
            raise ProblemError(f"variables = {variables!r}; valid: {', '.join(VARIABLES)}",
                               field="variables")
        self.model = model
        self.horizon = N = int(horizon)
        self.Qe, self.R = positive("Qe", Qe), positive("R", R)
        Sx, Su, Cn = condensed_matrices(model, N)
        self._Sx, self._Su = Sx, Su
        self._Z = Cn @ Sx  # (N, 3)
        self._Zu = Cn @ Su  # (N, N)
        D = np.eye(N) - np.eye(N, k=-1)  # jerk increments D U - e1 u_prev
        P = self.Qe * self._Zu.T @ self._Zu + self.R * D.T @ D
        # Scale the cost to order one (the optimum is unchanged): with the document's
        # weights P's entries are ~1e-6, below the absolute tolerances of some backends.
        self.cost_scale = 1.0 / float(np.max(np.diag(P)))
        self._P = self.cost_scale * 0.5 * (P + P.T)
        # q = cost_scale Qe Zu' (p_free - p_ref) - RD0 u_prev; the update applies Zu' by a
        # backward recursion on the model (formulations._kernels.zmp_update), not as a matrix.
        self._qscale = self.cost_scale * self.Qe
        self._A = np.ascontiguousarray(model.A, dtype=float)
        self._B = np.ascontiguousarray(model.B, dtype=float).reshape(3)
        self._C = np.ascontiguousarray(model.C, dtype=float).reshape(3)
        self._RD0 = self.cost_scale * self.R * D[0]  # D' e1 = first row of D
        self._gx, self._gt, self._wt = np.zeros(3), np.zeros(N), 0.0  # no terminal cost
        if terminal is not None:
            e = array("terminal's e", terminal[1], (3,))
            self._wt = self.cost_scale * positive("terminal weight", terminal[0])
            self._gx, self._gt = e @ Sx[-3:], e @ Su[-3:]
            self._P += self._wt * np.outer(self._gt, self._gt)
        self._q = np.zeros(N)
        # Rows of G scaled to unit norm (h likewise in update): Zu's entries are
        # 1e-4..1e-2 m per m/s^3, which some backends mistake for infeasibility.
        self._row_scale = s = 1.0 / np.linalg.norm(self._Zu, axis=1)
        self._p_free = np.zeros(N)
        self._ref = np.zeros(N)
        self._x0 = np.zeros(3)
        self._u_prev = 0.0
        if variables != "jerk":
            Si = scipy.linalg.solve_triangular(self._Zu, np.diag(1.0 / s), lower=True)
            PW = _symmetric(Si.T @ self._P @ Si)
            if variables == "auto":
                variables = "zmp" if _condition(PW) <= _condition(self._P) else "jerk"
        self.variables = variables
        if variables == "zmp":
            self._Si, self._P = Si, PW
            self._q_scale = self._qscale / s  # Si' Zu' = diag(1/s)
            self._r0 = Si.T @ self._RD0
            self._gt = Si.T @ self._gt
            self._lb, self._ub = np.zeros(N), np.zeros(N)
            self._problem = qpsolvers.Problem(self._P, self._q, lb=self._lb, ub=self._ub)
            self._fields = {"q": self._q, "lb": self._lb, "ub": self._ub}
        else:
            s2 = np.concatenate([s, s])
            self._G = s2[:, None] * np.vstack([self._Zu, -self._Zu])
            self._h = np.zeros(2 * N)
            self._problem = qpsolvers.Problem(self._P, self._q, self._G, self._h)
            self._fields = {"q": self._q, "h": self._h}
        self._kernel = _kernels.zmp_update if variables == "jerk" else _kernels.zmp_update_bounds
        # the update kernel's arguments after the caller's five
        self._args = (
            (self._A, self._B, self._C, self._qscale, self._Z, self._RD0, s, self._gx,
             self._gt, self._wt, self._x0, self._ref, self._p_free, self._q, self._h)
            if variables == "jerk" else
            (self._Z, self._q_scale, self._r0, s, self._gx, self._gt, self._wt, self._x0,
             self._ref, self._p_free, self._q, self._lb, self._ub)
        )
        self._entry = entry_point(self._kernel, self._x0, 0.0, self._ref, self._ref, self._ref,
                                  *self._args)

    def first_jerk(self, x: np.ndarray) -> float:
        """``u(k)`` of a QP solution ``x`` (``Si[0, 0] x[0]`` for ``"zmp"``: ``Si`` is
        lower triangular)."""
        return float(x[0]) if self.variables == "jerk" else float(self._Si[0, 0] * x[0])

    def jerks(self, x: np.ndarray) -> np.ndarray:
        """The planned jerks ``U`` of a QP solution ``x`` (a new array)."""
        return np.array(x, dtype=float) if self.variables == "jerk" else self._Si @ x

    @property
    def problem(self) -> qpsolvers.Problem:
        """The condensed QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    def update(
        self,
        x: np.ndarray,
        u_prev: float,
        p_ref: np.ndarray,
        p_min: np.ndarray,
        p_max: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """Refill ``q`` and ``h`` for the current state and the preview window.

        Args:
            x: state ``(x, xd, xdd)`` at tick k [m, m/s, m/s^2].
            u_prev: jerk applied at tick k-1 [m/s^3].
            p_ref: ZMP reference ``p_ref(k+1..k+N)`` [m], shape (N,).
            p_min: lower support bound on ``p(k+1..k+N)`` [m], shape (N,).
            p_max: upper support bound [m], shape (N,).

        Returns:
            ``{"q": ..., "h": ...}`` (``{"q", "lb", "ub"}`` for ``variables="zmp"``): this
            object's own arrays, the same every tick.

        Raises:
            ProblemError: shapes that disagree with the horizon, or ``p_min > p_max``.
        """
        if not (
            type(x) is _ND and x.dtype is _F64 and type(p_ref) is _ND and p_ref.dtype is _F64
            and type(p_min) is _ND and p_min.dtype is _F64 and type(p_max) is _ND
            and p_max.dtype is _F64
        ):
            x, p_ref, p_min, p_max = self._validate(x, p_ref, p_min, p_max)
        u = float(u_prev)
        # the entry point (no typing of 20 arguments) for what it is compiled for
        kernel = self._entry if (
            x.ndim == p_ref.ndim == p_min.ndim == p_max.ndim == 1 and x.flags.c_contiguous
            and p_ref.flags.c_contiguous and p_min.flags.c_contiguous
            and p_max.flags.c_contiguous
        ) else self._kernel
        status = kernel(x, u, p_ref, p_min, p_max, *self._args)
        if status != _kernels.OK:
            self._validate(x, p_ref, p_min, p_max)  # raises the error
            raise AssertionError("zmp_update rejected inputs that the validation accepts")
        self._u_prev = u
        return self._fields

    def _validate(
        self, x: np.ndarray, p_ref: np.ndarray, p_min: np.ndarray, p_max: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The inputs of :meth:`update` as float arrays; raises the error of the first bad one."""
        N = self.horizon
        x = array("x", x, (3,))
        p_ref = array("p_ref", p_ref, (N,))
        lo = array("p_min", p_min, (N,))
        hi = array("p_max", p_max, (N,))
        if np.any(lo > hi):
            i = int(np.argmax(lo > hi))
            raise ProblemError(
                f"p_min[{i}] = {lo[i]} > p_max[{i}] = {hi[i]}", field="p_min", index=i
            )
        return x, p_ref, lo, hi

    def command(self, x: np.ndarray) -> ZmpCommand:
        """The first jerk and the predicted ZMP and states of a QP solution ``x``."""
        U = self.jerks(x)
        states = (self._Sx @ self._x0 + self._Su @ U).reshape(self.horizon, 3)
        return ZmpCommand(float(U[0]), self._p_free + self._Zu @ U, states)

    def cvxpy_values(self) -> dict[str, np.ndarray | float]:
        """The cvxpy form's Parameter values after the last :meth:`update`, by name."""
        N, s = self.horizon, self._row_scale
        if self.variables == "zmp":
            lo, hi = self._lb / s + self._p_free, self._ub / s + self._p_free
        else:
            lo, hi = self._p_free - self._h[N:] / s, self._h[:N] / s + self._p_free
        return {"x0": self._x0, "u_prev": self._u_prev, "p_ref": self._ref, "p_min": lo,
                "p_max": hi}

    def cvxpy_form(self) -> CvxpyForm:
        """The same QP in cvxpy, written on the dynamics (14) as constraints (not condensed).

        Parameters ``x0``, ``u_prev``, ``p_ref``, ``p_min``, ``p_max`` take the values of
        the last :meth:`update`. The cost carries a constant offset relative to the
        matrix form's ``1/2 x'Px + q'x``. For ``variables="zmp"`` the form's ``x`` is the
        variable ``W``, tied to the dynamics by ``W = s (p - Z x0)``.
        """
        import cvxpy as cp

        N, m = self.horizon, self.model
        U = cp.Variable(N, name="U")
        X = cp.Variable((N + 1, 3), name="X")
        v = self.cvxpy_values()
        x0 = cp.Parameter(3, name="x0", value=self._x0.copy())
        u_prev = cp.Parameter(name="u_prev", value=self._u_prev)
        p_ref = cp.Parameter(N, name="p_ref", value=self._ref.copy())
        lo = cp.Parameter(N, name="p_min", value=v["p_min"])
        hi = cp.Parameter(N, name="p_max", value=v["p_max"])
        p = X[1:] @ m.C  # (1): p = x - zc/g xdd
        dU = cp.hstack([U[0] - u_prev, U[1:] - U[:-1]])
        cost = self.Qe * cp.sum_squares(p - p_ref) + self.R * cp.sum_squares(dU)  # (15)
        constraints = [X[0] == x0, p >= lo, p <= hi]
        constraints += [
            X[1:] == X[:-1] @ m.A.T + cp.reshape(U, (N, 1), order="C") @ m.B[None, :]
        ]  # (14)
        params = {"x0": x0, "u_prev": u_prev, "p_ref": p_ref, "p_min": lo, "p_max": hi}
        x = U
        if self.variables == "zmp":
            x = cp.Variable(N, name="W")
            constraints.append(x == cp.multiply(self._row_scale, p - self._Z @ x0))
        return CvxpyForm(cp.Problem(cp.Minimize(0.5 * cost), constraints), x, params)
