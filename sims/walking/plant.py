"""The walking plant of 001_f61f3f659a58f28f.txt: a biped on level or sloped ground.

- The ground is MuJoCo's floor plane tilted about the world y axis: a slope of
  ``slope_deg`` rises along +x (uphill walking; negative: downhill). The controller works
  in the *ground frame* (x along the slope, z along its normal): :class:`GroundFrame`
  rotates the plant's state into it, and its Pinocchio model gets the gravity of that
  frame, so level and sloped walking run the same code.
- Sole sensors: each foot has four touch sensors at its sole corners (minihumanoid's
  description has them; for talos they are added on the contact sites) and a site at the
  sole centre ``o`` of eq. (12).
- Actuators: the robot's torque motors, or the proportional position servos of section
  III.C (:func:`robots.actuators.use_position_servos`: gain from the 18.56 deg
  proportional zone, saturation at the stall torque) with the back-EMF damping of a DC
  motor (stall torque / no-load speed) and the 0.29 deg dead zone applied to the command
  (:func:`dead_zone`). An ``actuatorfrc`` sensor per joint reads the servo's output
  torque (the AX-12's "present load").
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from robots import Robot, actuators
from sims.scenario import Physics
from sims.walking.kernels import mj_to_pin_floating
from workbench.compiled import entry_point

AX12_NO_LOAD_SPEED = 59.0 * 2.0 * np.pi / 60.0
"""AX-12 no-load speed at 12 V [rad/s] (59 rpm, ROBOTIS datasheet; not in 001)."""


@dataclass(frozen=True)
class WalkerSpec:
    """What the walking code needs to know of a biped beyond its :class:`robots.Robot`.

    Attributes:
        robot: catalogue name.
        sole_frames: Pinocchio frames at the sole centres ``o`` (left, right).
        corners: per foot, the contact frames f1..f4 of (12) (rear-left, front-left,
            rear-right, front-right); each is also a MuJoCo site.
        foot_length: sole length along x [m].
        foot_width: sole width along y [m].
        com_height: walking CoM height ``zc`` above the sole plane [m].
        step_length: [m].
        step_width: lateral distance of the feet's centres [m].
        step_duration: single plus double support [s].
        double_support: [s].
        swing_height: swing-foot apex [m].
        plan_period: the preview controller's period T [s].
        servo_damping: back-EMF damping of the servos [N m s/rad].
        preview: the CoM planners' preview horizon [s] (1.6 s as Kajita's).
        initial_time: standing on both feet before the first step [s].
    """

    robot: str
    sole_frames: tuple[str, str]
    corners: tuple[tuple[str, str, str, str], tuple[str, str, str, str]]
    foot_length: float
    foot_width: float
    com_height: float
    step_length: float
    step_width: float
    step_duration: float
    double_support: float
    swing_height: float
    plan_period: float
    servo_damping: float
    preview: float = 1.6
    initial_time: float = 0.5


WALKERS: dict[str, WalkerSpec] = {
    # 001's robot: 7 x 5 cm soles, T = 10 ms. zc is 0.165 m, not Table I's 0.18 m: the
    # description's CoM is at 0.18 m with straight knees, a singular pose to walk in.
    "minihumanoid": WalkerSpec(
        "minihumanoid", ("l_sole", "r_sole"),
        (("l_sole_f1", "l_sole_f2", "l_sole_f3", "l_sole_f4"),
         ("r_sole_f1", "r_sole_f2", "r_sole_f3", "r_sole_f4")),
        foot_length=0.07, foot_width=0.05, com_height=0.165, step_length=0.04,
        step_width=0.074, step_duration=0.6, double_support=0.15, swing_height=0.015,
        plan_period=0.01, servo_damping=1.5 / AX12_NO_LOAD_SPEED,
    ),
    # Talos: corners 0.21 x 0.124 m inside the sole (robots.catalogue), T = 5 ms.
    "talos": WalkerSpec(
        "talos", ("left_sole_link", "right_sole_link"),
        (("left_sole_rl", "left_sole_fl", "left_sole_rr", "left_sole_fr"),
         ("right_sole_rl", "right_sole_fl", "right_sole_rr", "right_sole_fr")),
        foot_length=0.21, foot_width=0.124, com_height=0.80, step_length=0.15,
        step_width=0.17, step_duration=0.8, double_support=0.2, swing_height=0.05,
        plan_period=0.005, servo_damping=0.0, preview=1.2, initial_time=1.2,
    ),
}
"""Walker parameters by robot name."""

SOLE_SITE_PREFIX = "zmp_o_"
"""MuJoCo sites added at each sole centre (the mean of its four corners)."""


def ground_rotation(slope_deg: float) -> np.ndarray:
    """World-from-ground rotation of a plane rising along +x by ``slope_deg`` [deg]."""
    a = np.radians(slope_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def is_level(rotation: np.ndarray) -> bool:
    """Whether a world-from-ground rotation is the identity (level ground): products with it
    return their operands exactly (but for the sign of a zero), so they can be skipped."""
    return bool(np.array_equal(rotation, np.eye(3)))


def sole_sites(walker: WalkerSpec) -> tuple[str, str]:
    """Names of the MuJoCo sites at the sole centres ``o``."""
    return (SOLE_SITE_PREFIX + "left", SOLE_SITE_PREFIX + "right")


def torque_sensor(joint: str) -> str:
    """Name of the ``actuatorfrc`` sensor of a joint's actuator."""
    return f"tau_{joint}"


def build_physics(
    robot: Robot,
    walker: WalkerSpec,
    slope_deg: float = 0.0,
    servo_kp: np.ndarray | None = None,
    friction: float | None = None,
) -> Physics:
    """Compile the walking plant.

    Args:
        robot: the robot.
        walker: its walking parameters.
        slope_deg: ground slope [deg], rising along +x.
        servo_kp: per actuated joint, the position-servo gain [N m/rad]; None keeps the
            torque motors.
        friction: sliding friction of the floor and the sole corners; None keeps the
            description's.

    Returns:
        The plant with sole-centre sites, corner touch sensors and joint torque sensors.
    """
    spec = robot.mj_spec()
    floor = spec.geom("floor")
    a = np.radians(slope_deg)
    floor.quat = [np.cos(a / 2.0), 0.0, -np.sin(a / 2.0), 0.0]  # about y by -a: rises along +x
    if friction is not None:
        floor.friction[0] = friction
        for geom in robot.mj_contact_geoms.values():
            spec.geom(geom).friction[0] = friction
    existing = {s.name for s in spec.sensors}
    for side, corners in zip(("left", "right"), walker.corners, strict=True):
        sites = [spec.site(c) for c in corners]
        parent = sites[0].parent
        centre = np.mean([s.pos for s in sites], axis=0)
        parent.add_site(name=SOLE_SITE_PREFIX + side, pos=centre.tolist(), quat=sites[0].quat)
        for c, s in zip(corners, sites, strict=True):
            if c not in existing:
                s.size = [0.01, 0.01, 0.01]
                spec.add_sensor(name=c, type=mujoco.mjtSensor.mjSENS_TOUCH,
                                objtype=mujoco.mjtObj.mjOBJ_SITE, objname=c)
    if servo_kp is not None:
        actuators.use_position_servos(
            spec, servo_kp, robot.torque_limits, walker.servo_damping, robot.actuated_joints
        )
    for joint in robot.actuated_joints:
        spec.add_sensor(name=torque_sensor(joint), type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                        objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=joint)
    model = spec.compile()
    return Physics(model, mujoco.MjData(model))


def dead_zone(error: np.ndarray, width: float, out: np.ndarray) -> np.ndarray:
    """The servo's dead zone on its position error: zero inside ``+-width``, shifted outside.

    Args:
        error: commanded minus measured position [rad].
        width: half-width of the dead zone [rad] (0.29 deg, section III.C "B zone").
        out: written in place and returned.
    """
    np.copyto(out, error)
    np.clip(np.abs(error) - width, 0.0, None, out=out)
    out *= np.sign(error)
    return out


class GroundFrame:
    """Plant state in the ground frame (x along the slope, z along its normal).

    Args:
        robot: the robot (its state map).
        rotation: world-from-ground rotation (:func:`ground_rotation`).
    """

    def __init__(self, robot: Robot, rotation: np.ndarray) -> None:
        self.robot = robot
        self.R = np.asarray(rotation, dtype=float)
        self.level = is_level(self.R)
        self._qpos = np.zeros(robot.mj_model.nq)
        self._qvel = np.zeros(robot.mj_model.nv)
        self._rot = np.zeros(9)
        self._quat = np.zeros(4)
        ground_quat = np.zeros(4)
        mujoco.mju_mat2Quat(ground_quat, self.R.reshape(-1))
        self._ground_quat_inv = np.zeros(4)
        mujoco.mju_negQuat(self._ground_quat_inv, ground_quat)
        self._ground_quat = ground_quat
        # on level ground a free flyer's conversion in one compiled call (its entry point
        # on MuJoCo's qpos, qvel) on robots.StateMap's gathers
        sm = robot.state_map
        self._fast = None
        if sm.floating:
            gq, gv = sm.gathers
            self._fast = (entry_point(mj_to_pin_floating, self._qpos, self._qvel, gq, gv,
                                      np.zeros(sm.nq), np.zeros(sm.nv)), gq, gv)

    def to_pin(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo world state to Pinocchio ``(q, v)`` in the ground frame (on level ground the
        world's: no rotation, the same numbers); new arrays."""
        if self.level:
            fast, qp, qv = self._fast, self._qpos, self._qvel
            if (fast is not None and type(qpos) is np.ndarray and type(qvel) is np.ndarray
                    and qpos.dtype == qp.dtype and qvel.dtype == qv.dtype
                    and qpos.shape == qp.shape and qvel.shape == qv.shape
                    and qpos.flags.c_contiguous and qvel.flags.c_contiguous):
                kernel, gq, gv = fast
                q, v = np.empty(gq.shape[0]), np.empty(gv.shape[0])
                kernel(qpos, qvel, gq, gv, q, v)
                return q, v
            return self.robot.mj_to_pin(qpos, qvel)
        qp, qv = self._qpos, self._qvel
        np.copyto(qp, qpos)
        np.copyto(qv, qvel)
        qp[0:3] = self.R.T @ qpos[0:3]
        mujoco.mju_mulQuat(self._quat, self._ground_quat_inv, qpos[3:7])
        qp[3:7] = self._quat
        qv[0:3] = self.R.T @ qvel[0:3]  # the free joint's angular velocity is in the body frame
        return self.robot.mj_to_pin(qp, qv)

    def to_mj(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio ``(q, v)`` in the ground frame to the MuJoCo world state."""
        qpos, qvel = self.robot.pin_to_mj(q, v)
        qpos[0:3] = self.R @ qpos[0:3]
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, self._ground_quat, qpos[3:7])
        qpos[3:7] = quat
        qvel[0:3] = self.R @ qvel[0:3]
        return qpos, qvel
