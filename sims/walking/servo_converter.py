"""The adaptive position-to-torque converter of 001_f61f3f659a58f28f.txt, section III.C.

An AX-12 servo takes a position command ``u`` and, inside its proportional (AC) zone,
outputs ``tau = f(u - q)`` (3), linear in the error but with an unknown built-in
controller (gain, the motor's back-EMF damping, a bias) and a 0.29 deg dead zone. With
the joint's dynamics (4) ``tau = I qdd + Fv qd + Q(q)`` this gives (5)-(7) and, for
slowly varying parameters, the linear nominal model (8)
``qdd = -a1 q - a2 qd + k u``. The extracted text of (6), (7) and (9)-(11) is garbled;
what is readable is the control law ``u = -phi' theta_hat`` with the adaptive update
``theta_hat' = gamma phi F' P e`` (after [6], a Lyapunov-based adaptive law with
``gamma > 0`` and ``P`` positive definite) on the model (11) ``e' = E e + F (u + phi'
theta)``. It is written here on the servo's torque map rather than the joint's motion
(the whole-body controller gives the torque each joint must produce):

- model, per joint, the servo law (3) with the built-in controller's unknowns::

      tau = kp dz(u - q) - kv qd + b  =  phi' theta,
      phi = (dz(u - q), -qd, 1),  theta = (kp, kv, b)

  (``dz``: the dead zone); ``tau`` is the servo's measured output torque (the AX-12's
  "present load" register; an ``actuatorfrc`` sensor in the plant);
- identification (8): batch least squares of ``theta`` over a first window
  (``identify_time``), regularised toward the datasheet values;
- control (9): ``u = q + dz^-1((tau_d + kv_hat qd - b_hat) / kp_hat)``, the inverse of
  the model, limited to the proportional zone (outside it the servo saturates and
  "the original actuator controller will take care of the servo");
- adaptation (10): ``theta_hat' = P phi e`` with the prediction error
  ``e = tau - phi' theta_hat`` and ``P`` the least-squares covariance (started from the
  identification's, updated recursively with forgetting rate ``gamma``): the readable
  law's ``gamma P`` in its least-squares form, with ``kp_hat`` kept above half its
  datasheet value (projection).
"""

from __future__ import annotations

import numpy as np

from robots.actuators import AX12_DEAD_ZONE_DEG, AX12_PROPORTIONAL_ZONE_DEG
from workbench.errors import ScenarioError

N_PARAMS = 3
"""``theta = (kp, kv, b)`` per joint."""


class AdaptiveTorqueConverter:
    """Joint torques through position commands, per joint (see the module docstring).

    Args:
        kp_nominal: (n,) datasheet gain [N m/rad] (stall torque / proportional zone).
        adaptive: identify and adapt ``theta``; False keeps the datasheet model
            ``(kp_nominal, 0, 0)`` without dead-zone inverse (the open-loop conversion).
        dead_zone_deg: the servo's dead zone [deg] (0.29 in 001).
        zone_deg: the proportional (AC) zone [deg] (18.56 in 001).
        identify_time: length of the least-squares window (8) [s].
        gamma: forgetting rate of the adaptive law (10) [1/s] (memory ``1/gamma``).
        prior: weight pulling the identification toward the datasheet values.

    Raises:
        ScenarioError: a non-positive gain or zone.
    """

    def __init__(
        self,
        kp_nominal: np.ndarray,
        adaptive: bool = True,
        dead_zone_deg: float = AX12_DEAD_ZONE_DEG,
        zone_deg: float = AX12_PROPORTIONAL_ZONE_DEG,
        identify_time: float = 0.5,
        gamma: float = 0.5,
        prior: float = 1e-6,
    ) -> None:
        kp = np.asarray(kp_nominal, dtype=float)
        if np.any(kp <= 0.0) or zone_deg <= 0.0 or dead_zone_deg < 0.0 or gamma < 0.0:
            raise ScenarioError(
                "need kp_nominal > 0, zone_deg > 0, dead_zone_deg >= 0 and gamma >= 0; got "
                f"kp_nominal={kp.tolist()}, zone_deg={zone_deg}, dead_zone_deg={dead_zone_deg}, "
                f"gamma={gamma}"
            )
        n = kp.shape[0]
        self.n = n
        self.adaptive = adaptive
        self.kp_nominal = kp
        self.dead = np.radians(dead_zone_deg)
        self.zone = np.radians(zone_deg)
        self.identify_time = identify_time
        self.gamma = gamma
        self.prior = prior
        self.theta = np.zeros((n, N_PARAMS))
        self.theta[:, 0] = kp
        self._nominal = self.theta.copy()
        self._H = np.zeros((n, N_PARAMS, N_PARAMS))  # sum phi phi' (the normal equations)
        self._g = np.zeros((n, N_PARAMS))  # sum phi tau
        self._phi = np.zeros((n, N_PARAMS))
        self._phi[:, 2] = 1.0
        self._P = np.zeros((n, N_PARAMS, N_PARAMS))  # the covariance of (10)
        self._identified = False
        self.u = np.zeros(n)
        self.error = np.zeros(n)

    def command(self, tau_d: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The position command (9) that makes each servo output ``tau_d`` [rad].

        Args:
            tau_d: (n,) desired joint torques [N m].
            q: (n,) joint positions [rad].
            qd: (n,) joint velocities [rad/s].
        """
        th = self.theta
        e = (tau_d + th[:, 1] * qd - th[:, 2]) / th[:, 0]
        if self.adaptive:
            e = e + np.sign(e) * self.dead  # dead-zone inverse
        np.clip(e, -self.zone, self.zone, out=e)
        np.add(q, e, out=self.u)
        return self.u

    def observe(self, t: float, tau: np.ndarray, u: np.ndarray, q: np.ndarray,
                qd: np.ndarray, dt: float) -> None:
        """Identify (8) or adapt (10) from the servos' measured torques after a tick.

        Args:
            t: time since the start [s].
            tau: (n,) measured servo torques [N m].
            u: (n,) the position commands applied over the tick [rad].
            q: (n,) joint positions at the start of the tick [rad].
            qd: (n,) joint velocities at the start of the tick [rad/s].
            dt: the tick [s].
        """
        if not self.adaptive:
            return
        phi = self._phi
        err = u - q
        np.clip(np.abs(err) - self.dead, 0.0, None, out=phi[:, 0])
        phi[:, 0] *= np.sign(err)
        phi[:, 1] = -qd
        pred = np.einsum("ij,ij->i", phi, self.theta)
        np.subtract(tau, pred, out=self.error)
        if t < self.identify_time:
            self._H += phi[:, :, None] * phi[:, None, :]
            self._g += phi * tau[:, None]
            return
        if not self._identified:
            self._identified = True
            scale = self.prior * np.maximum(np.trace(self._H, axis1=1, axis2=2), 1e-12)
            for j in range(self.n):
                A = self._H[j] + scale[j] * np.eye(N_PARAMS)
                self.theta[j] = np.linalg.solve(A, self._g[j] + scale[j] * self._nominal[j])
                self._P[j] = np.linalg.inv(A)
        # (10) with P the least-squares covariance, forgetting over 1/gamma seconds
        lam = 1.0 - min(self.gamma * dt, 0.5)
        P = self._P
        Pphi = np.einsum("ijk,ik->ij", P, phi)
        den = lam + np.einsum("ij,ij->i", phi, Pphi)
        gain = Pphi / den[:, None]
        self.theta += gain * self.error[:, None]
        P -= gain[:, :, None] * Pphi[:, None, :]
        P /= lam
        np.maximum(self.theta[:, 0], 0.5 * self.kp_nominal, out=self.theta[:, 0])
