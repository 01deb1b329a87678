"""A robust control-Lyapunov-function QP built on the bounds of 000_98b9b23efc42d050.txt.

Instead of adding the robust terms (10)-(11) to a nominal law, choose the torque
closest to a nominal command whose Lyapunov derivative, in the worst case of the
bounded uncertainty (2)-(4), decays at a rate ``c``::

    minimise    1/2 |tau - tau_nom|^2 + p_slack d + 1/2 d^2
    subject to  dV/dt_worst(tau) <= -c V + d,   tau_min <= tau <= tau_max,  d >= 0

With (7) ``M r_dot + C r = Y K - tau - tau_d`` and the skew-symmetry of ``dM/dt - 2C``,
``V = r'Mr/2 + e' Lambda K_V e`` (12) has ``dV/dt = r'(Y K - tau - tau_d) + 2 e' Lambda K_V
e_dot``; its maximum over ``|K - K0| <= rho`` and ``|tau_d| <= w'Q`` is

    dV/dt_worst = r'Y K0 + rho |Y'r| + w'Q |r| - r'tau + 2 e' Lambda K_V e_dot,

affine in ``tau``: one inequality row. The slack ``d`` keeps the QP feasible when the
torque limits cannot meet the decay rate; its linear weight makes it an exact penalty
(``d = 0`` whenever the condition can be met and its multiplier is below ``p_slack``),
the quadratic term keeps ``P`` positive definite. The command reports it.
Decision variables ``x = (tau, d)``, ``n + 1`` of them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers

from formulations import _kernels
from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError

_ND, _F64 = np.ndarray, np.dtype(np.float64)


class ClfCommand(NamedTuple):
    """The filtered torque.

    Attributes:
        tau: joint torques [N m].
        slack: how much the decay condition was relaxed [W] (0 when met).
        worst_case_rate: ``dV/dt_worst`` at ``tau`` [W].
        V: the Lyapunov function (12) [J].
    """

    tau: np.ndarray
    slack: float
    worst_case_rate: float
    V: float


class RobustClfQP(Formulation):
    """Least torque change from a nominal command under a worst-case Lyapunov decrease.

    Args:
        Lambda: diagonal of ``Lambda`` (n,) [1/s] of (5).
        K_V: diagonal of the weight ``K`` in (12) (n,) [N m s/rad].
        K0: nominal parameters (m,) of (2).
        rho: parametric bound of (2).
        w: ``(w1, w2, w3)`` of (3).
        tau_min: lower torque limits (n,) [N m].
        tau_max: upper torque limits (n,) [N m].
        decay: ``c`` [1/s], the required exponential decay rate of V.
        slack_weight: ``p_slack``, linear weight on the relaxation [N^2 m^2 / W].

    Raises:
        ProblemError: shapes that disagree, or a value outside its valid range.
    """

    def __init__(
        self,
        Lambda: np.ndarray,
        K_V: np.ndarray,
        K0: np.ndarray,
        rho: float,
        w: np.ndarray,
        tau_min: np.ndarray,
        tau_max: np.ndarray,
        decay: float = 1.0,
        slack_weight: float = 1e6,
    ) -> None:
        self.Lambda = array("Lambda", Lambda, (None,))
        n = self.n = self.Lambda.shape[0]
        self.K_V = array("K_V", K_V, (n,))
        if (self.Lambda <= 0).any() or (self.K_V <= 0).any():
            raise ProblemError("Lambda and K_V must be > 0", field="Lambda")
        self.K0 = array("K0", K0, (None,))
        self.rho = positive("rho", rho, allow_zero=True)
        self.w = array("w", w, (3,))
        lo, hi = array("tau_min", tau_min, (n,)), array("tau_max", tau_max, (n,))
        if (lo > hi).any():
            raise ProblemError("tau_min must be <= tau_max", field="tau_min")
        self.decay = positive("decay", decay, allow_zero=True)
        self.slack_weight = positive("slack_weight", slack_weight)
        self._P = np.eye(n + 1)
        self._q = np.zeros(n + 1)
        self._q[n] = self.slack_weight
        self._G = np.zeros((1, n + 1))
        self._G[0, n] = -1.0
        self._h = np.zeros(1)
        self._lb = np.concatenate([lo, [0.0]])
        self._ub = np.concatenate([hi, [np.inf]])
        self._problem = qpsolvers.Problem(
            self._P, self._q, self._G, self._h, lb=self._lb, ub=self._ub
        )
        self._free = 0.0  # dV/dt_worst without the -r'tau term
        self._V = 0.0
        self._r = np.zeros(n)

    @property
    def problem(self) -> qpsolvers.Problem:
        """The CLF QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    def update(
        self,
        tau_nominal: np.ndarray,
        e: np.ndarray,
        e_dot: np.ndarray,
        M: np.ndarray,
        Y: np.ndarray,
        q: np.ndarray,
        qd: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """Refill the QP for the current state.

        Args:
            tau_nominal: the nominal command [N m] (n,).
            e: ``q_d - q`` [rad] (n,).
            e_dot: ``qd_d - qd`` [rad/s] (n,).
            M: inertia matrix (n, n) [kg m^2].
            Y: regressor ``Y(q, qd, nu, nu_dot)`` (n, m) of (6).
            q: joint positions [rad] (for ``Q`` of (4)).
            qd: joint velocities [rad/s].

        Returns:
            The changed fields ``q``, ``G``, ``h``.
        """
        f = _F64
        if not (
            type(tau_nominal) is _ND and tau_nominal.dtype is f and type(e) is _ND
            and e.dtype is f and type(e_dot) is _ND and e_dot.dtype is f and type(M) is _ND
            and M.dtype is f and type(Y) is _ND and Y.dtype is f and type(q) is _ND
            and q.dtype is f and type(qd) is _ND and qd.dtype is f
        ):
            tau_nominal, e, e_dot, M, Y = self._validate(tau_nominal, e, e_dot, M, Y)
            q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        status, V, free = _kernels.clf_update(
            tau_nominal, e, e_dot, M, Y, q, qd, self.Lambda, self.K_V, self.K0, self.rho,
            self.w, self.decay, self._r, self._q, self._G, self._h,
        )
        if status != _kernels.OK:
            self._validate(tau_nominal, e, e_dot, M, Y)  # raises the error
            raise AssertionError("clf_update rejected inputs that the validation accepts")
        self._V, self._free = V, free
        return {"q": self._q, "G": self._G, "h": self._h}

    def _validate(
        self, tau_nominal: np.ndarray, e: np.ndarray, e_dot: np.ndarray, M: np.ndarray,
        Y: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The inputs of :meth:`update` as float arrays; raises the error of the first bad one."""
        n = self.n
        tn = array("tau_nominal", tau_nominal, (n,))
        e, e_dot = array("e", e, (n,)), array("e_dot", e_dot, (n,))
        M = array("M", M, (n, n))
        Y = array("Y", Y, (n, self.K0.shape[0]))
        return tn, e, e_dot, M, Y

    def command(self, x: np.ndarray) -> ClfCommand:
        """The torque of a QP solution, with its slack and worst-case rate."""
        tau = np.array(x[: self.n], dtype=float)
        return ClfCommand(
            tau, max(float(x[self.n]), 0.0), self._free - float(self._r @ tau), self._V
        )

    def cvxpy_form(self) -> CvxpyForm:
        """The same QP in cvxpy (Parameters from the last :meth:`update`)."""
        import cvxpy as cp

        n = self.n
        tau = cp.Variable(n, name="tau")
        d = cp.Variable(name="slack")
        tau_nom = cp.Parameter(n, name="tau_nominal", value=-self._q[:n].copy())
        r = cp.Parameter(n, name="r", value=self._r.copy())
        free = cp.Parameter(name="free_rate", value=self._free)
        V = cp.Parameter(nonneg=True, name="V", value=self._V)
        worst = free - r @ tau  # dV/dt in the worst case of (2)-(4)
        cost = 0.5 * cp.sum_squares(tau - tau_nom) + self.slack_weight * d + 0.5 * cp.square(d)
        cons = [worst <= -self.decay * V + d, d >= 0, tau >= self._lb[:n], tau <= self._ub[:n]]
        params = {"tau_nominal": tau_nom, "r": r, "free_rate": free, "V": V}
        return CvxpyForm(cp.Problem(cp.Minimize(cost), cons), cp.hstack([tau, d]), params)
