"""A user's own quadruped controller in one file: PD on the trunk pose + the force QP of 000.

Run it through a push on go2::

    python -m workbench.cli run quadruped-push --controller examples/go2_stand.py:PdForceStand \
        --set robot=go2 --duration 1.5

or ``sims.run("quadruped-push", controller=PdForceStand(), robot="go2")``. Per tick: a PD law
on the trunk's position and orientation gives the centroidal wrench to apply,
:class:`formulations.FrictionPyramid` (000 section 2.1) shares it among the four feet inside
their friction pyramids, and the joints apply ``tau = h_a - J_a' f`` (the legs' bias forces
minus the feet's forces through the leg Jacobians).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import sims
import solvers
from formulations import FrictionPyramid
from sims.quadruped import QuadrupedSetup

GRAVITY = np.array([0.0, 0.0, 9.81])


class PdForceStand(sims.Controller):
    """Trunk PD -> wrench -> foot forces in friction pyramids -> joint torques (module doc)."""

    kp, kd = 300.0, 35.0  # trunk position [1/s^2], [1/s]
    kp_rot, kd_rot = 300.0, 35.0  # trunk orientation [1/s^2], [1/s]

    def reset(self, setup: sims.Setup) -> None:
        if not isinstance(setup, QuadrupedSetup):
            raise TypeError(f"PdForceStand runs the quadruped scenarios, not {setup.scenario}")
        self.robot, self.feet, self.limits = setup.robot, setup.foot_ids, setup.torque_limits
        self.data = self.robot.model.createData()
        self.mass = setup.mass
        self.qp = FrictionPyramid(len(self.feet), setup.mu_pyramid, fz_min=1.0,
                                  fz_max=2.0 * self.mass * 9.81)
        self.backend = setup.backends()  # the run's QP backend (and settings)
        self.ready = False

    def step(self, obs: sims.Observation) -> sims.Command:
        model, data, q, v, ref = self.robot.model, self.data, obs.q, obs.v, obs.reference
        pin.computeAllTerms(model, data, q, v)  # nle, joint Jacobians, CoM
        pin.ccrba(model, data, q, v)  # the centroidal inertia data.Ig
        pin.updateFramePlacements(model, data)
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        R_ref = pin.rpy.rpyToMatrix(ref.rpy)
        omega_ref = pin.rpy.computeRpyJacobian(ref.rpy, pin.LOCAL_WORLD_ALIGNED) @ ref.rpy_rate
        acc = (self.kp * (ref.base_pos - q[:3]) + self.kd * (ref.base_vel - R @ v[:3])
               + GRAVITY)
        alpha = (self.kp_rot * R @ pin.log3(R.T @ R_ref)
                 + self.kd_rot * (omega_ref - R @ v[3:6]))
        wrench = np.concatenate([self.mass * acc, data.Ig.inertia @ alpha])
        feet = np.array([data.oMf[f].translation for f in self.feet]) - data.com[0]
        fields = self.qp.update(wrench, feet)
        if not self.ready:  # the first tick sets the workspace up
            self.backend.setup(solvers.QP(self.qp.problem, check_psd=False))
            self.ready = True
        else:
            self.backend.update(**fields)
        sol = self.backend.solve()
        tau = data.nle[6:].copy()
        if sol.found:
            forces = self.qp.command(sol.x).forces
            for f, force in zip(self.feet, forces, strict=True):
                J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
                tau -= J.T @ force
        return sims.Command.from_solution(np.clip(tau, -self.limits, self.limits), sol)
