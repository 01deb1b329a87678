"""The CoM plan of 001_f61f3f659a58f28f.txt: preview ZMP control, LQ law (16) or constrained QP.

Both planners run the cart-table model (1), (14), (17) per horizontal axis with period
``T`` and return the jerk ``u(k)`` of the tick; the state is re-read every tick from the
plant (CoM position and velocity from the robot's model and the measured joint state, as
001's IMU and kinematics give them; the acceleration is the plan's own, which an IMU
would only give noisily), so a push shows up as a state error the planner answers.

- ``lq``: the preview law (16), gains from the Riccati equation
  (:mod:`formulations.laws.preview_control`); the summed ZMP error uses the *measured* ZMP,
  ``e(k) = p_mes(k) - p_ref(k)`` as 001 defines it after (14). Nothing bounds the ZMP
  it plans.
- ``qp``: the index (15) over a finite horizon with the ZMP kept inside the support
  interval (:mod:`formulations.preview_zmp_qp`), solved by a swappable backend and warm
  started tick to tick, plus a terminal cost on the divergent component of motion
  (:class:`TerminalDcmQP`): the ZMP of (1) does not see the cart's unstable mode
  ``x ~ exp(w t)``, ``w = sqrt(g/zc)`` (its ``x - zc/g xdd`` is zero), so the truncated
  index (15) only pays for it through the jerk increments. For a 0.165 m minihumanoid
  (``w = 7.7 /s``) that is enough; for talos' 0.8 m (``w = 3.5 /s``, T = 5 ms) the
  optimum tracks the reference greedily and lets the CoM diverge beyond the horizon.
  The LQ law (16) does not have the problem: its infinite-horizon Riccati solution is
  stabilising. The terminal cost is the standard repair (capture point / DCM at the
  end of the preview equal to the last reference ZMP, as in Wieber-style and
  "intrinsically stable" MPC); it is not in 001.

On a slope the ground frame's gravity ``(gx, 0, gz)`` tilts the cart-table: the ZMP on
the plane is ``p = c - zc (cdd - gx)/(-gz)``, which is (1) with ``g' = -gz = g cos(a)``
for the shifted variable ``x = c + zc gx/(-gz)`` (derived here from the moment balance
about the ZMP; 001 does not write the sloped model). The CoM stands ``zc tan(a)``
uphill of the ZMP.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from formulations.laws.footstep_plan import ZmpPlan
from formulations.laws.preview_control import (
    CartTable,
    PreviewController,
    cart_table,
    preview_gains,
)
from formulations.preview_zmp_qp import PreviewZmpQP
from solvers.factory import BackendFactory
from workbench.errors import ScenarioError

PLANNERS = ("lq", "qp")
"""The selectable CoM planners."""


R_DOC = 1e-6
"""001's weight on the jerk increments of (15) at its T = 10 ms [s^6/m^2]."""

TERMINAL_WEIGHT = 100.0
"""Weight of the terminal DCM error, relative to one step's ZMP error weight ``Qe`` [-]."""


def jerk_weight(T: float) -> float:
    """The weight ``R`` of (15) at period ``T`` that keeps 001's trade-off at 10 ms.

    ``sum_k Qe e^2 + R du^2`` with ``du = T dot(u)`` is ``(1/T) int Qe e^2 + R T^2 dot(u)^2
    dt``: the same continuous-time index at another period needs ``R = R_DOC (0.01/T)^2``.
    At T = 5 ms with 001's 1e-6 the LQ law's gains doubled and talos' closed loop rang at
    about 10 Hz. (Our reading; 001 only uses T = 10 ms.)
    """
    return R_DOC * (0.01 / T) ** 2


class TerminalDcmQP(PreviewZmpQP):
    """:class:`PreviewZmpQP` plus ``1/2 Wt (xi(k+N) - p_ref(k+N))^2`` on the DCM at the horizon.

    ``xi = x + xd / w`` (``w = sqrt(g/zc)``) is the cart's divergent component; keeping it
    on the last reference ZMP bounds the plan (module docstring): the base class's
    ``terminal`` cost on ``e' x = xi``.

    Args:
        model: the cart-table model.
        horizon: ``N`` steps.
        terminal_weight: ``Wt / Qe``.
        R: the jerk increments' weight.
        variables: the QP's variables (:class:`PreviewZmpQP`).
    """

    def __init__(self, model: CartTable, horizon: int, terminal_weight: float = TERMINAL_WEIGHT,
                 R: float = 1e-6, variables: str = "auto") -> None:
        xi = np.array([1.0, 1.0 / np.sqrt(model.g / model.zc), 0.0])
        super().__init__(model, horizon, R=R, variables=variables,
                         terminal=(terminal_weight, xi))  # (Wt = terminal_weight Qe, Qe = 1)


def _held(series: tuple[np.ndarray, ...], n: int) -> tuple[np.ndarray, ...]:
    """Each series followed by ``n`` copies of its last value."""
    return tuple(np.concatenate([x, np.full(n, x[-1])]) for x in series)


class CartState(NamedTuple):
    """The planned cart-table state of both axes after a planning tick.

    Attributes:
        x: (2, 3) per axis (position, velocity, acceleration) of the cart [m, m/s, m/s^2].
        jerk: (2,) the jerk applied over the next period [m/s^3].
        zmp: (2,) the ZMP the plan asks for now, ``C x`` [m].
        qp_found: the QP planner's answer passed its residual checks (True for ``lq``).
    """

    x: np.ndarray
    jerk: np.ndarray
    zmp: np.ndarray
    qp_found: bool


class ComPlanner:
    """Preview ZMP control of the CoM along x and y, LQ (16) or constrained QP.

    Args:
        plan: the ZMP reference and support intervals, sampled every ``T``.
        kind: ``"lq"`` or ``"qp"``.
        zc: CoM height above the ground [m].
        gravity: (3,) gravity in the ground frame [m/s^2].
        T: planning period [s] (10 ms in 001).
        horizon: preview steps (``NL`` of (16), ``N`` of the QP).
        backends: the factory of the QP planner's two backends (one per axis; unused by
            ``lq``).
        margin: the QP keeps the ZMP this far inside the support interval [m].
        feedback: re-read the CoM state every tick (False: the plan runs open loop).

    Raises:
        ScenarioError: an unknown planner kind or a plan sampled at another period.
    """

    def __init__(
        self,
        plan: ZmpPlan,
        kind: str,
        zc: float,
        gravity: np.ndarray,
        T: float,
        horizon: int,
        backends: BackendFactory,
        margin: float = 0.0,
        feedback: bool = True,
    ) -> None:
        if kind not in PLANNERS:
            raise ScenarioError(f"unknown CoM planner {kind!r}; valid: {', '.join(PLANNERS)}")
        if plan.t.shape[0] < 2 or abs(plan.t[1] - plan.t[0] - T) > 1e-9:
            raise ScenarioError(f"the ZMP plan must be sampled every T = {T} s")
        self.kind = kind
        self.feedback = feedback
        self.plan = plan
        self.T = T
        self.horizon = horizon
        g = np.asarray(gravity, dtype=float)
        self.g_normal = -float(g[2])
        self.zc = zc
        # x = c + offset: the cart of (1) on a tilted plane (module docstring)
        self.offset = zc * g[:2] / self.g_normal
        self.model = cart_table(zc, self.g_normal, T)
        self.R = jerk_weight(T)
        # per axis, the plan held at its last value for a horizon past its end: a
        # preview window is then a slice (a view) of these
        self.refs = _held((plan.x_ref, plan.y_ref), horizon + 1)
        self.lows = _held((plan.x_min + margin, plan.y_min + margin), horizon + 1)
        self.highs = _held((plan.x_max - margin, plan.y_max - margin), horizon + 1)
        self.x = np.zeros((2, 3))
        self.jerk = np.zeros(2)
        self._last = len(plan.t) - 1
        if kind == "lq":
            gains = preview_gains(self.model, horizon, R=self.R)
            self.lq = [PreviewController(self.model, gains) for _ in range(2)]
        else:
            self.qp = [TerminalDcmQP(self.model, horizon, R=self.R) for _ in range(2)]
            self.backends = [backends() for _ in range(2)]
            self._U = [np.zeros(horizon) for _ in range(2)]  # the jerks a failure holds
            self._last_x = [np.zeros(horizon) for _ in range(2)]  # each QP's last solution
            self._fresh = [False, False]  # _last_x newer than _U (its jerks not formed yet)
            for qp, b in zip(self.qp, self.backends, strict=True):
                qp.update(np.zeros(3), 0.0, np.zeros(horizon), -np.ones(horizon), np.ones(horizon))
                b.setup(qp.problem)
        self.failures = 0
        self._zmp = np.zeros(2)


    def step(
        self, k: int, com: np.ndarray, vcom: np.ndarray, zmp_measured: np.ndarray
    ) -> CartState:
        """One planning tick: re-read the state, compute the jerk, advance the plan.

        Args:
            k: planning tick (index into the plan).
            com: (2,) measured CoM in the ground frame [m].
            vcom: (2,) measured CoM velocity [m/s].
            zmp_measured: (2,) measured ZMP (12) [m] (used by ``lq``'s summed error).

        Returns:
            The planned state after the tick and its jerk.
        """
        found = True
        A, B, C = self.model.A, self.model.B, self.model.C
        k = min(k, self._last)  # (the plan holds its last sample beyond its end)
        for a in range(2):
            x = self.x[a]
            if self.feedback:
                x[0] = com[a] + self.offset[a]
                x[1] = vcom[a]
            if self.kind == "lq":
                p = float(zmp_measured[a])  # the ZMP of the shifted cart is the real one
                if not (self.feedback and np.isfinite(p)):
                    p = float(C @ x)
                # (a copy: a BLAS dot may round differently at another alignment)
                u = self.lq[a].control(x, p, self.refs[a][k : k + self.horizon + 1].copy())
            else:
                w = slice(k + 1, k + 1 + self.horizon)  # p(k+1..k+N)
                qp, b = self.qp[a], self.backends[a]
                changed = qp.update(x, self.jerk[a], self.refs[a][w], self.lows[a][w],
                                    self.highs[a][w])
                b.update(changed)
                sol = b.solve()
                if sol.found:
                    self._last_x[a][:] = sol.x
                    self._fresh[a] = True
                    u = qp.first_jerk(sol.x)
                else:  # hold the previous plan, shifted by one tick
                    found = False
                    self.failures += 1
                    if self._fresh[a]:
                        self._U[a][:] = qp.jerks(self._last_x[a])
                        self._fresh[a] = False
                    self._U[a][:-1] = self._U[a][1:]
                    u = float(self._U[a][0])
            self.jerk[a] = u
            zmp = float(C @ x)
            self.x[a] = A @ x + B * u
            self._zmp[a] = zmp
        return CartState(self.x.copy(), self.jerk.copy(), self._zmp.copy(), found)

    def com_reference(self, tau: float, out: np.ndarray) -> np.ndarray:
        """The planned CoM ``(c, cd, cdd)`` per axis ``tau`` seconds into the current period.

        Integrates the last jerk over ``tau`` from the state at the start of the period
        and removes the slope offset. ``out`` is (2, 3), written in place.
        """
        # self.x is the state at the end of the period; step back by T - tau
        s = tau - self.T
        (x, xd, xdd), (y, yd, ydd) = self.x.tolist()  # plain floats: a handful of numbers
        ux, uy = self.jerk.tolist()
        ox, oy = self.offset.tolist()
        out[0] = (x + xd * s + xdd * s * s / 2.0 + ux * s**3 / 6.0 - ox,
                  xd + xdd * s + ux * s * s / 2.0, xdd + ux * s)
        out[1] = (y + yd * s + ydd * s * s / 2.0 + uy * s**3 / 6.0 - oy,
                  yd + ydd * s + uy * s * s / 2.0, ydd + uy * s)
        return out
