"""Limits of the whole-body QP: joint torques, and joint positions / velocities by one step.

:class:`TorqueLimits` bounds ``tau = M_a dv + h_a - J_a' f`` (the actuated rows of the
dynamics): two-sided inequality rows in the reduced formulation, bounds on the torque
variables in the full one. :class:`JointLimits` bounds the joints' accelerations so that
one step of length ``dt`` keeps the joints inside their position and velocity limits::

    q + v dt + dv dt^2 / 2 in [q_min, q_max],   v + dv dt in [-v_max, v_max]

(bounds on ``dv``; where a joint is already outside, the two are reconciled to the
bound that moves it back).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from formulations._checks import array, positive
from workbench.errors import ProblemError


class TorqueLimits:
    """``|tau| <= tau_max`` on the actuated joints.

    Args:
        tau_max: (nv - 6,) [N m]; default the model's ``effortLimit`` of the joints.
    """

    def __init__(self, tau_max: np.ndarray | None = None) -> None:
        self._given = tau_max
        self.tau_max = np.zeros(0)

    def bind(self, model: pin.Model) -> None:
        """Check against the model (the QP calls this once)."""
        lim = model.effortLimit[6:] if self._given is None else self._given
        self.tau_max = array("tau_max", lim, (model.nv - 6,)).copy()
        if (self.tau_max <= 0).any():
            i = int(np.argmax(self.tau_max <= 0))
            raise ProblemError(f"tau_max[{i}] = {self.tau_max[i]}; torque limits must be > 0",
                               field="tau_max", index=i)


class JointLimits:
    """One-step joint position and velocity bounds on ``dv`` (module docstring).

    Args:
        dt: the step [s] (the control period).
        q_min, q_max: (nv - 6,) joint position limits [rad]; default the model's.
        v_max: (nv - 6,) velocity limits [rad/s]; default the model's.

    Raises:
        ProblemError: a joint with more than one coordinate (the bounds are per joint).
    """

    def __init__(self, dt: float, q_min: np.ndarray | None = None,
                 q_max: np.ndarray | None = None,
                 v_max: np.ndarray | None = None) -> None:
        self.dt = positive("dt", dt)
        self._given = (q_min, q_max, v_max)
        self.q_min = self.q_max = self.v_max = np.zeros(0)

    def bind(self, model: pin.Model) -> None:
        """Limits from the model where not given."""
        if model.nq - 7 != model.nv - 6:
            raise ProblemError("JointLimits needs one coordinate per joint (no continuous or "
                               "spherical joints)", field="limits")
        na = model.nv - 6
        defaults = (model.lowerPositionLimit[7:], model.upperPositionLimit[7:],
                    model.velocityLimit[6:])
        out = []
        for name, given, default in zip(("q_min", "q_max", "v_max"), self._given, defaults,
                                        strict=True):
            a = np.asarray(default if given is None else given, dtype=float)
            if a.shape != (na,) or np.isnan(a).any():
                raise ProblemError(f"{name} has shape {a.shape}; expected ({na},)", field=name)
            out.append(np.where(np.abs(a) < 1e30, a, np.copysign(np.inf, a)))
        self.q_min, self.q_max, self.v_max = out

    def bounds(self, q: np.ndarray, v: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> None:
        """Write the joints' acceleration bounds into ``lb``, ``ub`` (nv - 6,)."""
        dt, qj, vj = self.dt, q[7:], v[6:]
        with np.errstate(invalid="ignore"):
            lo = np.maximum(2 * (self.q_min - qj - vj * dt) / dt**2, (-self.v_max - vj) / dt)
            hi = np.minimum(2 * (self.q_max - qj - vj * dt) / dt**2, (self.v_max - vj) / dt)
        bad = lo > hi  # outside already: the bound that moves the joint back
        lb[:] = np.where(bad, np.minimum(lo, hi), lo)
        ub[:] = np.where(bad, np.maximum(lo, hi), hi)
