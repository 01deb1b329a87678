"""Low-level control of the legged-wheeled robot, section 4.4.1 of 002_af88d1007f7aae78.txt.

Every 10 ms each leg gets three voltages and one more for its wheel, each saturated at
+-12 V (Table 4.4):

- hip (joint 0): the PD position controller of Fig. 4.8, gains of Table 4.5 (Kp 4, Kd 3);
- driving wheel: the PI speed controller of Fig. 4.9 with feedforward of the reference and
  anti-windup "the integral term only when the control signal ... is not saturated", gains
  of Table 4.6 (Kp 0.2, Ki 0.04, Kf 0.55);
- non-rigid joints 1 and 2: the state-space controller of Fig. 4.10 as Listing 4.5: the
  additional dynamics ``x_a <- Phi_a x_a + Gamma_a (r - theta_abs)`` with
  ``Phi_a = Gamma_a = 1``, saturated at ``+-maxV / K[4]`` (maxV = 24 in Listing 4.5), and
  ``u = -(K[0] theta_rel + K[1] omega_rel + K[2] theta_abs + K[3] omega_abs) + K[4] x_a``
  with the gains (4.9) or, for comparison, (4.45).

SimTwo runs these at the 10 ms period of its ``<controller period='10'>`` elements
(Listings 4.1, 4.2); they are written here in that discrete form: the integral is the sum
of the errors of past periods and the derivative the difference of the last two errors,
both per period (the thesis does not state SimTwo's scaling; this is the reading under
which the gains are used as given).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sims.lwr.plant import LEGS, VMAX
from sims.lwr.setup import LwrJoints
from workbench.errors import ScenarioError

K_TUNED = np.array([10.7110, 0.5160, 2.3263, 0.4410, 0.3118])
"""State-space gains (4.9), tuned in simulation (about 7.5 % overshoot, section 4.6.1)."""
K_PINTO = np.array([10.7110, 0.5160, -2.3263, 0.4410, 0.3118])
"""State-space gains (4.45) of Pinto et al. [54] (about 14.7 % overshoot, section 4.6.1)."""
SS_GAINS = {"4.9": K_TUNED, "4.45": K_PINTO}
"""The two gain vectors by equation number."""
XA_VOLTAGE = 24.0
"""``maxV`` of Listing 4.5 [V]: the additional-dynamics state is held to +-maxV / K[4]."""


@dataclass(frozen=True)
class HipGains:
    """Table 4.5: PD gains of the hip position controller [V/rad, V/(rad/period)]."""

    kp: float = 4.0
    kd: float = 3.0


@dataclass(frozen=True)
class WheelGains:
    """Table 4.6: PI gains of the wheel speed controller with feedforward [V/(rad/s)]."""

    kp: float = 0.20
    ki: float = 0.04
    kf: float = 0.55


class HipPD:
    """Fig. 4.8: ``u_0 = sat(Kp e + Kd (e - e_prev))``, ``e = theta_0_ref - theta_0``, per leg."""

    def __init__(self, gains: HipGains = HipGains(), n: int = len(LEGS)) -> None:
        self.gains = gains
        self._e_prev = np.zeros(n)
        self._started = False

    def __call__(self, ref: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """Hip voltages [V] for reference and measured angles [rad]."""
        e = ref - angle
        de = e - self._e_prev if self._started else np.zeros_like(e)
        self._e_prev, self._started = e, True
        return np.clip(self.gains.kp * e + self.gains.kd * de, -VMAX, VMAX)


class WheelPI:
    """Fig. 4.9: ``u_3 = sat(Kf r + Kp e + Ki sum e)`` with conditional integration.

    The error enters the sum only on periods whose output is not saturated (the
    anti-windup of section 4.4.1.1).
    """

    def __init__(self, gains: WheelGains = WheelGains(), n: int = len(LEGS)) -> None:
        self.gains = gains
        self.integral = np.zeros(n)

    def __call__(self, ref: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """Wheel voltages [V] for reference and measured spin rates [rad/s]."""
        g = self.gains
        e = ref - rate
        trial = g.kf * ref + g.kp * e + g.ki * (self.integral + e)
        free = np.abs(trial) < VMAX
        self.integral = np.where(free, self.integral + e, self.integral)
        return np.clip(g.kf * ref + g.kp * e + g.ki * self.integral, -VMAX, VMAX)


class NonRigidJointController:
    """Fig. 4.10 / Listing 4.5 for every non-rigid joint (both share one gain vector K).

    Args:
        gains: K of (4.9) or (4.45), shape (5,).
        shape: the joints' array shape ((4, 2): legs x joints 1, 2).

    Raises:
        ScenarioError: ``gains`` is not five finite numbers with ``K[4] > 0``.
    """

    def __init__(self, gains: np.ndarray = K_TUNED, shape: tuple[int, ...] = (len(LEGS), 2)
                 ) -> None:
        K = np.asarray(gains, dtype=float)
        if K.shape != (5,) or not np.isfinite(K).all() or K[4] <= 0:
            raise ScenarioError(f"state-space gains must be 5 finite numbers with K[4] > 0, "
                                f"got {gains!r}")
        self.K = K
        self.x_a = np.zeros(shape)
        self._xa_max = XA_VOLTAGE / K[4]

    def __call__(self, ref: np.ndarray, th_rel: np.ndarray, w_rel: np.ndarray,
                 th_abs: np.ndarray, w_abs: np.ndarray) -> np.ndarray:
        """Voltages [V] (within +-12 V) for references [rad] and the states (4.5)-(4.8)."""
        K = self.K
        self.x_a = np.clip(self.x_a + (ref - th_abs), -self._xa_max, self._xa_max)
        u = -(K[0] * th_rel + K[1] * w_rel + K[2] * th_abs + K[3] * w_abs) + K[4] * self.x_a
        return np.clip(u, -VMAX, VMAX)


class LowLevel:
    """The 16 voltages of one 10 ms period from the references of Fig. 4.11.

    Args:
        joints: the joints' places in the measured ``q`` and ``v`` (Pinocchio's).
        ss_gains: K of the non-rigid joints ((4.9) or (4.45)).

    Attributes:
        hip_ref: theta_0 references [rad], (4,).
        wheel_ref: omega_3 references [rad/s], (4,).
        joint_ref: theta_1, theta_2 references [rad], (4, 2).
    """

    def __init__(self, joints: LwrJoints, ss_gains: np.ndarray = K_TUNED) -> None:
        self.map = joints
        self.hip = HipPD()
        self.wheel = WheelPI()
        self.joints = NonRigidJointController(ss_gains)
        self.hip_ref = np.zeros(len(LEGS))
        self.wheel_ref = np.zeros(len(LEGS))
        self.joint_ref = np.zeros((len(LEGS), 2))
        self._ctrl = np.zeros((len(LEGS), 4))

    def __call__(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The voltages in actuator order (per leg: hip, j1, j2, wheel), (16,), for the
        measured ``q``, ``v``."""
        m = self.map
        self._ctrl[:, 0] = self.hip(self.hip_ref, m.hip_angles(q))
        self._ctrl[:, 1:3] = self.joints(self.joint_ref, *m.nonrigid_state(q, v))
        self._ctrl[:, 3] = self.wheel(self.wheel_ref, m.wheel_rates(v))
        return self._ctrl.ravel().copy()
