"""The three skid-steer controllers of 003_bb7750d12d53ccc7.txt, Section IV.B.

- C1: the kinematic ARC law (20)-(23) gives ``v_d``, (24) the wheel speeds,
  a PI loop on each wheel speed (``k_p = 5.6``, ``k_i = 56``, ``k_d = 0``) the torques.
- C2: the dynamic ARC law (25)-(33) with discontinuous-projection adaptation
  (15)-(16) gives the virtual force and moment ``u_d``; the torque allocation QP of
  (34)-(38) (``formulations.WheelAllocation``, solved by the chosen backend every tick)
  splits them into wheel forces, and (39) adds the wheel dynamics.
- C3: C2 plus the slip compensation (40)-(41), ``k_s = 2``.

Both levels use the output redefinition (7), ``z = (x + L cos phi, y + L sin phi)``.

All three are :class:`SkidSteerController` (a :class:`sims.Controller`): reset with a
:class:`SkidsteerSetup` (the robot model, wheel inertias, torque limits, ``mu_hat``, the
backend factory), stepped with an observation of the chassis and wheels in Pinocchio's
conventions (:func:`planar_state` is the robot's own odometry and gyro read-out) whose
``reference`` is a :class:`Reference`. The wheel loads of the lateral-force estimate and
of the allocation bounds are the nominal static loads of (35), as in the document (the
robot has no load sensors).

What the extracted text garbles and is derived here (the derivations are in the
docstrings of the functions that use them):

- (9): differentiating (7) with (2)-(3) gives ``z' = R(phi) [v_x, L omega + v_y]``, so
  ``A_2 = (-sin phi, cos phi)``, the opposite sign of the text.
- (10)-(12), (27)-(28): the dynamics in ``z`` is written in the heading frame, where
  the inertia is ``diag(m, J / L^2)``; ``sigma = T^-1 s`` is the sliding variable that
  makes ``V = 1/2 sigma' diag(m, J) sigma`` decrease, and ``u_d = T^-1 u_t`` of (30) is
  kept. With ``L = sqrt(J / m)`` the two inertias are equal and the rotation of the
  frame adds no cross term.
- (40): ``tau_ri2 = k_s e_si`` with ``e_si = omega_ri - omega_di`` is positive
  feedback; the compensation that limits the wheel speed (Remark 2) is
  ``tau_ri2 = -k_s e_si``.
- Units: the document's gains act on motor-driver volts; here they are read as rates,
  so the feedback gains ``K_2`` and the disturbance adaptation rates are multiplied by
  the nominal mass and inertia (``u_s = -diag(m, J) K_2 sigma``; ``s' = -K_2 s`` in
  nominal closed loop; the disturbance adaptation of rate 56 with ``K_2 = 5.6`` gives
  ``s'' + 5.6 s' + 56 s = 0``, a PI-like pair of poles at ``-2.8 +- 6.9j``). The wheel
  PI gains of C1 and ``k_s`` are used as N m/(rad/s) and N m/rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, cast

import numpy as np
import pinocchio as pin

import robots
import solvers
from formulations.laws.adaptive_robust import projection
from formulations.wheel_allocation import WheelAllocation, nominal_normal_forces
from sims.controller import Command, Controller, Observation, Setup
from sims.skidsteer.plant import (
    HALF_WIDTH,
    LEFT,
    LF,
    LR,
    MASS,
    RADIUS,
    WHEEL_COULOMB,
    WHEEL_DAMPING,
    WHEEL_POSITIONS,
    YAW_INERTIA,
)
from workbench.errors import ScenarioError

CONTROLLERS = ("C1", "C2", "C3")
"""C1: kinematic + wheel PI; C2: ARC + allocation QP; C3: C2 + slip compensation."""


@dataclass(frozen=True, kw_only=True)
class SkidsteerSetup(Setup):
    """What a skid-steer controller is built for: the robot's model constants.

    Attributes:
        wheel_inertia: ``J_ri`` of (6), (39), wheels 1-4: rotor about its axle plus motor
            armature, the wheel's diagonal entry of the Pinocchio mass matrix [kg m^2].
        torque_limit: motor torque limit per wheel [N m].
        mu_hat: the ground's friction coefficient the controller assumes (allocation
            bounds (35), lateral-force estimate).
    """

    wheel_inertia: np.ndarray
    torque_limit: np.ndarray
    mu_hat: float


class PlanarState(NamedTuple):
    """The robot's state as the controllers of 003 see it (odometry and gyro).

    Attributes:
        x: position of ``o_r`` (between the axles) [m], world frame.
        y: [m].
        phi: heading (yaw) [rad].
        vx: longitudinal velocity in the heading frame [m/s].
        vy: lateral (slip) velocity in the heading frame [m/s].
        omega: yaw rate [rad/s].
        wheel_speed: ``omega_ri``, wheels 1-4 [rad/s] (positive rolls forward).
    """

    x: float
    y: float
    phi: float
    vx: float
    vy: float
    omega: float
    wheel_speed: np.ndarray


def planar_state(q: np.ndarray, v: np.ndarray, wheels: np.ndarray) -> PlanarState:
    """The planar state of (1)-(5) from the chassis's free-flyer state in Pinocchio's conventions.

    ``q = (x, y, z, quaternion x y z w, wheel angles)``, ``v = (linear velocity, angular
    velocity, both in the chassis frame, wheel speeds)``: the heading is the chassis's yaw,
    ``(v_x, v_y)`` its velocity turned into the heading frame, ``omega`` the vertical
    component of its angular velocity.

    Args:
        q: configuration (nq,).
        v: velocity (nv,).
        wheels: the indices in ``v`` of wheels 1-4.
    """
    rot = pin.Quaternion(np.asarray(q[3:7], dtype=float)).normalized().toRotationMatrix()
    phi = math.atan2(rot[1, 0], rot[0, 0])
    c, s = math.cos(phi), math.sin(phi)
    world = rot @ v[0:3]
    return PlanarState(
        float(q[0]), float(q[1]), phi,
        float(c * world[0] + s * world[1]), float(-s * world[0] + c * world[1]),
        float(rot[2] @ v[3:6]), np.asarray(v[wheels], dtype=float).copy(),
    )


def wheel_indices(robot: robots.Robot) -> np.ndarray:
    """The indices in ``v`` of the actuated wheel joints, in control order (wheels 1-4)."""
    model = robot.model
    return np.array(
        [model.joints[model.getJointId(name)].idx_v for name in robot.actuated_joints], dtype=int
    )


class Reference(NamedTuple):
    """The desired motion of ``o_r`` at one instant (what a scenario puts in the observation).

    Attributes:
        p: desired position of ``o_r`` [m], world frame.
        dp: its velocity [m/s].
        ddp: its acceleration [m/s^2].
        phi: desired heading [rad].
        omega: desired yaw rate [rad/s].
        domega: desired yaw acceleration [rad/s^2].
    """

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    phi: float
    omega: float
    domega: float = 0.0


@dataclass(frozen=True)
class ArcReference:
    """A point moving on a circle with the heading turning at a constant rate.

    ``p(t) = c + R e(rate t + phase)``, ``phi(t) = heading0 + rate t``, with
    ``e(a) = (cos a, sin a)``. Set 1 (42): ``c = (0, 1)``, ``R = 1``, ``rate = 0.1``,
    ``phase = -pi/2``, ``heading0 = 0`` (the heading is the tangent). Set 2: ``R = 0``
    (rotation on the spot).

    Attributes:
        center: ``c`` [m].
        radius: ``R`` [m].
        rate: [rad/s].
        phase: [rad].
        heading0: [rad].
    """

    center: tuple[float, float]
    radius: float
    rate: float
    phase: float
    heading0: float

    def __call__(self, t: float) -> Reference:
        """The reference at ``t`` [s]."""
        w, R = self.rate, self.radius
        a = w * t + self.phase
        ca, sa = math.cos(a), math.sin(a)
        p = np.array([self.center[0] + R * ca, self.center[1] + R * sa])
        # d/dt e(a) = w e(a)_perp with e_perp = (-sin, cos); d2/dt2 e = -w^2 e.
        dp = np.array([-w * (R * sa), w * (R * ca)])
        ddp = np.array([-w * w * (R * ca), -w * w * (R * sa)])
        return Reference(p, dp, ddp, self.heading0 + w * t, self.rate)


class OutputReference(NamedTuple):
    """The reference of the redefined output (7) and its derivatives.

    Attributes:
        z: ``z_d = p_d + L e(phi_d)`` [m].
        dz: ``z_d'`` [m/s].
        ddz: ``z_d''`` [m/s^2].
    """

    z: np.ndarray
    dz: np.ndarray
    ddz: np.ndarray


def output_reference(ref: Reference, L: float) -> OutputReference:
    """(7) on the reference: ``z_d = p_d + L e(phi_d)`` and its first two derivatives.

    ``z_d' = p_d' + L omega_d e_perp`` and ``z_d'' = p_d'' + L (omega_d' e_perp - omega_d^2 e)``
    with ``e = (cos phi_d, sin phi_d)``, ``e_perp = (-sin phi_d, cos phi_d)``.
    """
    c, s = math.cos(ref.phi), math.sin(ref.phi)
    w, a = ref.omega, ref.domega
    z = np.array([ref.p[0] + L * c, ref.p[1] + L * s])
    dz = np.array([ref.dp[0] - w * (L * s), ref.dp[1] + w * (L * c)])
    ddz = np.array([ref.ddp[0] - w * w * (L * c) - a * (L * s),
                    ref.ddp[1] - w * w * (L * s) + a * (L * c)])
    return OutputReference(z, dz, ddz)


def adapt(theta: np.ndarray, rate: np.ndarray, lo: np.ndarray, hi: np.ndarray, dt: float) -> None:
    """One Euler step of (15), ``theta += dt Proj(rate)``, in place, kept in ``Omega`` (13).

    ``Proj`` is the discontinuous projection (16) of ``formulations.laws.adaptive_robust``.

    A step that would cross a bound stops on it, the sampled-data form of (16) that keeps
    property P1 (17); an estimate on a bound with its rate pointing out stays there.
    """
    theta += dt * projection(theta, rate, lo, hi)
    np.minimum(np.maximum(theta, lo, out=theta), hi, out=theta)


def smooth_sign(v: np.ndarray | float) -> np.ndarray:
    """``S_f(v) = 2/pi arctan(900 v)``, the smooth sign function of Section IV.B."""
    return 2.0 / np.pi * np.arctan(900.0 * np.asarray(v))


def output(state: PlanarState, L: float) -> tuple[float, float, float, float]:
    """The redefined output (7) and its velocity (8)-(9), ``(z_1, z_2, z_1', z_2')``.

    ``z' = T v + A_2 v_y = R(phi) (v_x, L omega + v_y)`` with
    ``T = [[cos, -L sin], [sin, L cos]]`` and ``A_2 = (-sin phi, cos phi)``.
    """
    c, s = math.cos(state.phi), math.sin(state.phi)
    by = L * state.omega + state.vy
    return (state.x + L * c, state.y + L * s, c * state.vx - s * by, s * state.vx + c * by)


@dataclass(frozen=True)
class Gains:
    """Gains of Section IV.B and the projection bounds of (13).

    Attributes:
        L: output redefinition length of (7) [m]; ``sqrt(J / M)`` by default (see the module).
        Kk: ``K_k`` of (21), kinematic feedback [1/s].
        gamma_k: adaptation rates of ``d_kx, d_ky`` in (15), (23) (``Gamma = diag[25, 25, 0...]``).
        dk_bound: ``|d_k| <= dk_bound`` [m/s], the bound of (13) on the kinematic disturbance.
        kp: wheel speed PI, proportional [N m/(rad/s)].
        ki: wheel speed PI, integral [N m/rad].
        Lam: ``Lambda`` of (25) [1/s].
        K2: ``K_2`` of the robust term ``u_s = -K_2 s`` [1/s] (scaled by ``diag(m, J)``).
        gamma_inertia: adaptation rates of ``m, J`` (``Gamma`` entries 1, 1).
        gamma_dist: adaptation rates of the lumped force and moment (``Gamma`` entries 56, 56)
            [1/s^2] (scaled by the nominal mass and inertia).
        theta_min: ``theta_min`` of (13) for ``(m, J, d_x, d_phi)`` [kg, kg m^2, N, N m].
        theta_max: ``theta_max`` of (13).
        ks: slip compensation gain of (40) [N m/(rad/s)].
    """

    L: float = float(np.sqrt(YAW_INERTIA / MASS))
    Kk: tuple[float, float] = (10.0, 10.0)
    gamma_k: tuple[float, float] = (25.0, 25.0)
    dk_bound: float = 0.2
    kp: float = 5.6
    ki: float = 56.0
    Lam: tuple[float, float] = (5.0, 5.0)
    K2: tuple[float, float] = (5.6, 5.6)
    gamma_inertia: tuple[float, float] = (1.0, 1.0)
    gamma_dist: tuple[float, float] = (56.0, 56.0)
    theta_min: tuple[float, float, float, float] = (60.0, 2.5, -600.0, -600.0)
    theta_max: tuple[float, float, float, float] = (240.0, 20.0, 600.0, 600.0)
    ks: float = 2.0


class KinematicLaw:
    """The kinematic ARC law (20)-(23) and the wheel speeds (24).

    ``e = z - z_d``; with ``d_k`` the unknown kinematic disturbance of (19) (``Psi_k = I``),
    ``u_v = z_d' - A_2 v_y - d_k_hat - K_k e`` (20)-(21) gives ``e' = -K_k e - d_k_tilde``,
    and ``d_k_hat' = Proj(Gamma_k e)`` (15), (23) makes ``V = e'e/2 + d~' Gamma^-1 d~ / 2``
    decrease (the text's ``+Psi_k theta_hat`` is this with ``theta = -d_k``). No
    ``u_vs2`` is used (Section IV.B's experiments merge it into the linear gain).

    Args:
        gains: the gains.
        dt: the control period [s].
    """

    def __init__(self, gains: Gains, dt: float) -> None:
        self.g = gains
        self.dt = dt
        self.dk_hat = np.zeros(2)
        self._hi = np.full(2, gains.dk_bound)
        self._lo = -self._hi

    def __call__(self, state: PlanarState, ref: OutputReference) -> tuple[np.ndarray, np.ndarray]:
        """The desired body velocity ``v_d = (v_xd, omega_d)`` (20) and wheel speeds (24)."""
        g = self.g
        L, phi = g.L, state.phi
        c, sn = math.cos(phi), math.sin(phi)
        z0, z1, _, _ = output(state, L)
        e0, e1 = z0 - ref.z[0], z1 - ref.z[1]
        # u_v = z_d' - A_2 v_y - d_k_hat - K_k e, A_2 = (-sin phi, cos phi); v_d = T^-1 u_v.
        u0 = ref.dz[0] + sn * state.vy - self.dk_hat[0] - g.Kk[0] * e0
        u1 = ref.dz[1] - c * state.vy - self.dk_hat[1] - g.Kk[1] * e1
        v_d = np.array([c * u0 + sn * u1, (-sn * u0 + c * u1) / L])
        adapt(self.dk_hat, np.array([g.gamma_k[0] * e0, g.gamma_k[1] * e1]), self._lo, self._hi,
              self.dt)
        return v_d, wheel_speeds(v_d)


def wheel_speeds(v_d: np.ndarray) -> np.ndarray:
    """(24): ``omega_di = (v_xd -+ omega_d w) / r``, minus on the left (wheels 1, 3)."""
    side = np.where(LEFT, -1.0, 1.0)
    return (v_d[0] + side * v_d[1] * HALF_WIDTH) / RADIUS


class DynamicLaw:
    """The dynamic ARC law (25)-(33): the virtual force and moment ``u_d = (u_xd, u_phid)``.

    In the heading frame, with ``b = R(phi)' (z_d'' - Lambda e')``, reaching
    ``z'' = z_d'' - Lambda e'`` (so ``s' = 0``, (25)) needs, from (4)-(5),

        u_x   = m (b_1 + L omega^2) - d_x
        u_phi = J (b_2 - omega v_x) / L - d_phi

    (the lateral acceleration ``v_y' `` of Assumption 1 is left to the lumped term).
    This is ``u_a = Y theta_hat`` of (28), (30) with ``theta = (m, J, -d_x, -d_phi)`` and
    regressor ``Y = [[b_1 + L omega^2, 0, 1, 0], [0, (b_2 - omega v_x)/L, 0, 1]]``. With
    ``sigma = T^-1 s`` and ``u_s = -diag(m, J) K_2 sigma`` (32),
    ``V = 1/2 sigma' diag(m, J) sigma + 1/2 theta~' Gamma^-1 theta~`` (26) gives
    ``V' = -sigma' diag(m, J) K_2 sigma`` with the adaptation function ``eta = -Y' sigma``
    and ``theta_hat' = Proj(Gamma eta)`` (15)-(16), (29)-(31).

    Args:
        gains: the gains.
        dt: the control period [s].
    """

    def __init__(self, gains: Gains, dt: float) -> None:
        self.g = gains
        self.dt = dt
        self.theta = np.array([MASS, YAW_INERTIA, 0.0, 0.0])
        self._lo = np.asarray(gains.theta_min, dtype=float)
        self._hi = np.asarray(gains.theta_max, dtype=float)
        self._gamma = np.array([
            gains.gamma_inertia[0], gains.gamma_inertia[1],
            gains.gamma_dist[0] * MASS, gains.gamma_dist[1] * YAW_INERTIA,
        ])
        self._kd = np.array([MASS, YAW_INERTIA]) * np.asarray(gains.K2)

    def __call__(self, state: PlanarState, ref: OutputReference) -> np.ndarray:
        """The virtual input ``u_d`` [N, N m] of (30)."""
        g = self.g
        L, phi, w = g.L, state.phi, state.omega
        c, sn = math.cos(phi), math.sin(phi)
        z0, z1, dz0, dz1 = output(state, L)
        e0, e1 = z0 - ref.z[0], z1 - ref.z[1]
        de0, de1 = dz0 - ref.dz[0], dz1 - ref.dz[1]
        s0, s1 = de0 + g.Lam[0] * e0, de1 + g.Lam[1] * e1  # (25)
        a0, a1 = ref.ddz[0] - g.Lam[0] * de0, ref.ddz[1] - g.Lam[1] * de1
        b1, b2 = c * a0 + sn * a1, -sn * a0 + c * a1
        y0, y1 = b1 + L * w * w, (b2 - w * state.vx) / L
        sig0, sig1 = c * s0 + sn * s1, (-sn * s0 + c * s1) / L  # sigma = T^-1 s
        th = self.theta
        u_d = np.array([
            y0 * th[0] + th[2] - self._kd[0] * sig0,
            y1 * th[1] + th[3] - self._kd[1] * sig1,
        ])
        eta = np.array([-y0 * sig0, -y1 * sig1, -sig0, -sig1])
        adapt(self.theta, self._gamma * eta, self._lo, self._hi, self.dt)
        return u_d


def lateral_forces(state: PlanarState, normal: np.ndarray, mu: float) -> np.ndarray:
    """Estimated lateral tyre forces for ``M_d`` of (37): Coulomb friction against sliding.

    The contact of wheel ``i`` slides sideways at ``v_y + x_i omega``; its lateral force
    is ``-mu N_i S_f(v_y + x_i omega)`` with the smooth sign ``S_f`` of Section IV.B
    (the model of the document's reference [1], Kozlowski and Pazderski).
    """
    slip = state.vy + WHEEL_POSITIONS[:, 0] * state.omega
    return -mu * normal * smooth_sign(slip)


class SkidSteerController(Controller):
    """C1, C2 or C3 of Section IV.B: the chassis state and a :class:`Reference` in, torques out.

    Stepped with observations whose ``q``, ``v`` are the free-floating chassis and its four
    wheel joints in Pinocchio's conventions (:func:`planar_state`) and whose ``reference``
    is a :class:`Reference`; reset with a :class:`SkidsteerSetup`. Its internals go to
    :attr:`Command.info`: ``wheel_speed_d`` (``omega_di`` of (24)) and, for C2 and C3,
    ``u_request`` (the ARC's ``u_d`` (30)), ``u_d`` (after the clip to the bounds),
    ``fx`` (the allocation (34)-(38)), ``fy`` (the lateral-force estimate) and
    ``alloc_residual`` (of the equalities (37)).

    Args:
        variant: ``"C1"``, ``"C2"`` or ``"C3"``.
        gains: the gains.
        saturate: clip ``u_d`` to what the allocation bounds can produce before the QP, so
            that the equalities (37) stay feasible; without it a request beyond the bounds
            makes the QP infeasible and the runner's fallback acts.
        form: ``"matrix"`` (the hand-written QP) or ``"cvxpy"`` (the allocation's cvxpy form,
            compiled once: :class:`solvers.CompiledForm`).

    Raises:
        ScenarioError: an unknown variant or form.
    """

    def __init__(
        self, variant: str = "C3", gains: Gains | None = None, saturate: bool = True,
        form: str = "matrix",
    ) -> None:
        if variant not in CONTROLLERS:
            raise ScenarioError(
                f"unknown skid-steer controller {variant!r}; valid: {', '.join(CONTROLLERS)}"
            )
        if form not in ("matrix", "cvxpy"):
            raise ScenarioError(f"unknown form {form!r}; valid forms: matrix, cvxpy")
        self.name = variant
        self.g = Gains() if gains is None else gains
        self.saturate = saturate
        self.form = form

    def reset(self, setup: Setup) -> None:
        """Build the laws, the allocation QP and its backend (``setup.backends()``) afresh.

        Raises:
            ScenarioError: ``setup`` is not a :class:`SkidsteerSetup` with the robot model.
        """
        if not isinstance(setup, SkidsteerSetup) or not isinstance(setup.robot, robots.Robot):
            raise ScenarioError(
                "a skid-steer controller needs a SkidsteerSetup with the robot model, got "
                f"{type(setup).__name__}"
            )
        g = self.g
        self.dt = setup.control_period
        self.wheels = wheel_indices(setup.robot)
        self.torque_limit = np.asarray(setup.torque_limit, dtype=float)
        self.wheel_inertia = np.asarray(setup.wheel_inertia, dtype=float)
        self.mu_hat = setup.mu_hat
        self.kinematic = KinematicLaw(g, self.dt)
        self.integral = np.zeros(4)
        self.omega_d_prev: np.ndarray | None = None
        self.fx = np.zeros(4)
        self.residual = np.zeros(2)
        self.normal = nominal_normal_forces(MASS, LF, LR)
        if self.name == "C1":
            return
        self.dynamic = DynamicLaw(g, self.dt)
        # Positions relative to the centre of mass: o_r is between the axles and the
        # centre of mass of skidsteer4wd is above it (lf = lr).
        self.allocation = WheelAllocation(WHEEL_POSITIONS, RADIUS, self.mu_hat, self.torque_limit)
        self.qp_form: Any = (
            self.allocation
            if self.form == "matrix"  # the form's Parameters are the matrix form's scaled numbers
            else solvers.CompiledForm(self.allocation, scale=False)
        )
        self.backend = setup.backends()
        self.backend.setup(self.qp_form.problem)

    def step(self, obs: Observation) -> Command:
        """The wheel torques for this tick (and the QP's status for C2, C3)."""
        state = planar_state(obs.q, obs.v, self.wheels)
        ref = output_reference(obs.reference, self.g.L)
        v_d, omega_d = self.kinematic(state, ref)
        prev = omega_d if self.omega_d_prev is None else self.omega_d_prev
        domega_d = (omega_d - prev) / self.dt
        self.omega_d_prev = omega_d
        if self.name == "C1":
            return Command(self._wheel_pi(omega_d, state.wheel_speed),
                           info={"wheel_speed_d": omega_d})
        return self._allocate(state, ref, omega_d, domega_d)

    def _wheel_pi(self, omega_d: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """C1's wheel loop: ``tau_i = k_p e_i + k_i int e_i``, ``e_i = omega_di - omega_ri``.

        The integral is clamped to what the motor can deliver (anti-windup, not in the
        document), so a saturated wheel does not wind the loop up.
        """
        g = self.g
        err = omega_d - omega
        self.integral += err * self.dt
        lim = self.torque_limit / g.ki
        np.clip(self.integral, -lim, lim, out=self.integral)
        return np.clip(g.kp * err + g.ki * self.integral, -self.torque_limit, self.torque_limit)

    def _allocate(
        self, state: PlanarState, ref: OutputReference, omega_d: np.ndarray, domega_d: np.ndarray
    ) -> Command:
        """C2/C3: ARC virtual input, allocation QP (34)-(38), wheel dynamics (39), (40)-(41)."""
        g = self.g
        u_request = u_d = self.dynamic(state, ref)
        fy = lateral_forces(state, self.normal, self.mu_hat)
        # (39): tau_ri1 = F_xi r + J_ri omega_di' + c_ri omega_di + f_ri.
        ff = (self.wheel_inertia * domega_d + np.asarray(WHEEL_DAMPING) * omega_d
              + np.asarray(WHEEL_COULOMB) * smooth_sign(omega_d))
        changed = self.qp_form.update(
            np.array([u_d[0], 0.0, u_d[1]]), self.normal, None, lateral_forces=fy, feedforward=ff
        )
        if self.saturate:
            u_sat = self._attainable(u_d, fy)
            if u_sat is not None:
                changed = self.qp_form.update(
                    np.array([u_sat[0], 0.0, u_sat[1]]), self.normal, None,
                    lateral_forces=fy, feedforward=ff,
                )
                u_d = u_sat
        self.backend.update(changed)
        sol = self.backend.solve()
        tau = np.zeros(4)
        if sol.found:
            cmd = self.qp_form.command(sol.x)
            self.fx, self.residual = cmd.fx, cmd.residual
            tau = cmd.torques
            if self.name == "C3":
                # (40)-(41) with the sign that limits the wheel speed (see the module).
                tau = tau - g.ks * (state.wheel_speed - omega_d)
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        info = {"wheel_speed_d": omega_d, "u_request": u_request, "u_d": u_d, "fx": self.fx,
                "fy": fy, "alloc_residual": self.residual}  # fx, residual: the last solved
        return Command.from_solution(tau, sol, info)

    def _attainable(self, u_d: np.ndarray, fy: np.ndarray) -> np.ndarray | None:
        """``u_d`` clipped to the set the bounds of the last update can produce, or None if inside.

        With ``L = F_x1 + F_x3`` and ``R = F_x2 + F_x4`` the equalities (37) read
        ``u_xd = L + R`` and ``M_d = w (R - L)``; each side sum lies between the sums of
        its wheels' bounds, so clipping ``L`` and ``R`` there gives the nearest request the
        QP can meet.
        """
        problem = self.allocation.problem
        # WheelAllocation always has bounds (its own lb, ub arrays).
        lb, ub = cast(np.ndarray, problem.lb), cast(np.ndarray, problem.ub)
        moment_fy = float(WHEEL_POSITIONS[:, 0] @ fy)
        m_d = u_d[1] - moment_fy
        left = 0.5 * (u_d[0] - m_d / HALF_WIDTH)
        right = 0.5 * (u_d[0] + m_d / HALF_WIDTH)
        lo_l, hi_l = lb[0] + lb[2], ub[0] + ub[2]
        lo_r, hi_r = lb[1] + lb[3], ub[1] + ub[3]
        if lo_l <= left <= hi_l and lo_r <= right <= hi_r:
            return None
        left = min(max(left, lo_l), hi_l)
        right = min(max(right, lo_r), hi_r)
        return np.array([left + right, HALF_WIDTH * (right - left) + moment_fy])
