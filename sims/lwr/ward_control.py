"""The controllers of ``lwr-ward-avoid``: the path tracker through a CBF safety filter.

:class:`WardControl` is the thesis's motion control (:class:`sims.lwr.controllers.MotionControl`)
whose body velocity, every 40 ms, is bounded, turned round obstacles in the way and
filtered by the control-barrier-function QP of ``formulations.CbfSafetyFilter`` (on the
backend the setup's factory gives), then checked as the wheels realise it at once. It
sees the world through the observation's sensors (:mod:`sims.lwr.setup`): ``pose``,
``people`` and ``people_velocity``, ``segments`` and ``segment_offsets``. Controller
``cbf`` filters; ``none`` bounds the lateral pull only, to show what the filter prevents.
The measures and why each is there: :mod:`sims.lwr.ward`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from formulations.cbf_safety_filter import CbfSafetyFilter, closest_on_segments
from sims.controller import Command, Observation, Setup
from sims.lwr.controllers import STOPPED, MotionControl
from sims.lwr.plant import MOTION_PERIOD, ROBOT_RADIUS, PlanarPose
from sims.lwr.tracking import BodyVelocity, Curve, TrackerOutput, toward

if TYPE_CHECKING:
    from sims.lwr.ward import WardAvoidParams

STALL_TIME = 3.0
"""[s] (see :meth:`WardControl._unstick`)."""
STALL_DISTANCE = 0.1
"""[m]."""
PATH_SIDE_MIN = 0.1
"""An obstacle whose nearest point is this far off the path [m] is passed on the path's side."""


class WardControl(MotionControl):
    """The path tracker's body velocity through the CBF filter (``cbf``) or bounded only (``none``).

    Logs also ``filter_active`` (a barrier row held with equality), ``speed_scale`` (the
    wheel rates' scale of the steering check) and ``side_flips`` (times a stalled robot
    turned to go round the other way, so far).

    Args:
        params: the scenario's options (:class:`sims.lwr.ward.WardAvoidParams`).
        filtered: filter through the CBF QP (``cbf``) or not (``none``).
    """

    def __init__(self, params: WardAvoidParams, filtered: bool = True) -> None:
        super().__init__(hysteresis=params.hysteresis, accel=params.accel)
        self.params = params
        self.filtered = filtered
        self.name = "cbf" if filtered else "none"

    def reset(self, setup: Setup) -> None:
        """The drive and tracker, the filter QP for the sensed obstacles, its backend."""
        super().reset(setup)
        p = self.params
        sensors = setup.observation.sensors
        self.filter = CbfSafetyFilter(
            n_circles=len(sensors["people"]), n_segments=len(sensors["segments"]),
            robot_radius=ROBOT_RADIUS, margin=p.clearance + p.lag_margin, alpha=p.alpha,
            v_max=p.v_max, omega_max=p.omega_max,
        )
        self.qp = setup.backends() if self.filtered else None
        self._qp_set = False
        self._active = False
        self._side: dict[int, float] = {}
        self._trail: list[tuple[float, float]] = []
        self.stalls = 0
        self._qp: Command | None = None

    def _gaps(self, p: np.ndarray, circles: np.ndarray, segments: np.ndarray,
              offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gaps to the filter's margin [m] (walls to their faces) and unit gradients."""
        h, grad = self.filter.barriers(p, circles, segments)
        h[len(circles):] -= offsets
        return h, grad

    def _capture(self, pose: PlanarPose, cmd: BodyVelocity) -> BodyVelocity | None:
        """Straight at the final target once within ``capture`` of it or past it."""
        tr = self.tracker
        if tr.done or tr.segment != len(tr.path) - 1:
            return None
        final = tr.path[-1]
        err = final.errors(pose)
        if err.e_dist > self.params.capture and not final.passed(pose):
            return None
        return toward(pose, final.target, self.params.v_final, cmd.omega)

    def _go_round(self, pose: PlanarPose, cmd: BodyVelocity, obs: Observation) -> BodyVelocity:
        """Turn the part of ``cmd`` that pushes into the nearest blocking obstacle along it.

        Within ``tangential_range`` of an obstacle's margin, the share ``tangential *
        (1 - gap / range)`` of the velocity component into it is added along its boundary.
        The side: the one the planned path passes the obstacle on (the path of Table 4.15
        runs beside the bed and the trolley); for an obstacle on the path (a person), the
        side the command already leans to or, head-on, the side with more room. The side
        is kept while the obstacle stays in range.
        """
        p = np.array([pose.x, pose.y])
        s = obs.sensors
        h, grad = self._gaps(p, s["people"], s["segments"], s["segment_offsets"])
        rng, k = self.params.tangential_range, self.params.tangential
        for i in [i for i in self._side if h[i] > rng]:
            del self._side[i]
        c, sn = np.cos(pose.theta), np.sin(pose.theta)
        vw = np.array([c * cmd.v - sn * cmd.v_n, sn * cmd.v + c * cmd.v_n])
        into = -(grad @ vw)
        weight = np.clip(1.0 - h / rng, 0.0, 1.0) * np.maximum(into, 0.0)
        i = int(np.argmax(weight))
        if k <= 0 or weight[i] <= 0:
            return cmd
        t = np.array([-grad[i, 1], grad[i, 0]])
        if i not in self._side:
            self._side[i] = self._pick_side(p, i, t, vw, obs)
        vw = vw + k * weight[i] * self._side[i] * t
        return BodyVelocity(c * vw[0] + sn * vw[1], -sn * vw[0] + c * vw[1], cmd.omega)

    def _unstick(self, pose: PlanarPose) -> None:
        """Go round the other way after ``STALL_TIME`` with less than ``STALL_DISTANCE`` made.

        The side picked for an obstacle can lead into a corner (another obstacle, a wall,
        a person standing aside there); the filter then holds the robot still.
        """
        self._trail.append((pose.x, pose.y))
        n = round(STALL_TIME / MOTION_PERIOD)
        if len(self._trail) <= n:
            return
        self._trail = self._trail[-n - 1 :]
        moved = float(np.hypot(self._trail[-1][0] - self._trail[0][0],
                               self._trail[-1][1] - self._trail[0][1]))
        if moved < STALL_DISTANCE and self._side:
            self._side = {i: -sd for i, sd in self._side.items()}
            self._trail = self._trail[-1:]
            self.stalls += 1

    def _pick_side(self, p: np.ndarray, i: int, t: np.ndarray, vw: np.ndarray,
                   obs: Observation) -> float:
        """+1 to go round obstacle ``i`` along ``t``, -1 along ``-t``."""
        s = obs.sensors
        circles, segments = s["people"], s["segments"]
        n_c = len(circles)
        if i < n_c:
            near = circles[i, :2]
        else:
            near = closest_on_segments(p, segments[i - n_c : i - n_c + 1])[0]
        traj = self.tracker.path[self.tracker.segment]
        err = traj.errors(PlanarPose(float(near[0]), float(near[1]), 0.0))
        # the path's normal at the obstacle, pointing from it to the path
        a = err.alpha
        normal = np.array([-np.sin(a), np.cos(a)]) * np.sign(err.dist)  # dist < 0: left
        if isinstance(traj, Curve):
            normal = np.sign(err.dist) * (near - np.array(traj.circle[:2])) / max(
                float(np.hypot(*(near - np.array(traj.circle[:2])))), 1e-9)
        if abs(err.dist) > PATH_SIDE_MIN and abs(float(t @ normal)) > 0.1:
            return float(np.sign(t @ normal))
        lean = float(t @ vw)
        if abs(lean) > 0.3 * float(np.hypot(*vw)):
            return float(np.sign(lean))
        room = [float(np.min(self._gaps(p + 0.5 * sd * t, circles, segments,
                                        s["segment_offsets"])[0])) for sd in (1, -1)]
        return 1.0 if room[0] >= room[1] else -1.0

    def motion(self, obs: Observation, pose: PlanarPose, out: TrackerOutput) -> BodyVelocity:
        """The tracker's velocity, bounded and (``cbf``) filtered."""
        cmd = out.command
        cmd = cmd._replace(v_n=float(np.clip(cmd.v_n, -self.params.vn_max, self.params.vn_max)))
        self._active = False
        if self.qp is None:
            return cmd
        s = obs.sensors
        circles, segments, offsets = s["people"], s["segments"], s["segment_offsets"]
        speed = float(np.hypot(cmd.v, cmd.v_n))
        w_prev = float(self._cmd.omega) if self._tick > 1 else 0.0
        dw = self.params.yaw_accel * MOTION_PERIOD
        cmd = cmd._replace(omega=float(np.clip(cmd.omega, w_prev - dw, w_prev + dw)))
        v_top = self.params.v_max
        if speed > v_top:  # the P law's lateral pull can ask for metres a second
            cmd = cmd._replace(v=cmd.v * v_top / speed, v_n=cmd.v_n * v_top / speed)
        captured = self._capture(pose, cmd)
        if captured is not None:
            cmd = captured
        elif not out.done:
            self._unstick(pose)
            cmd = self._go_round(pose, cmd, obs)
        fields = self.filter.update(np.array(pose), np.array(cmd), circles, segments)
        # the filter measures to a wall's centre line: take off the half thickness
        n_c = len(circles)
        fields["h"][n_c:] -= self.filter.alpha * offsets
        c, sn = np.cos(pose.theta), np.sin(pose.theta)  # grad from G = -grad' R
        grad = -(fields["G"][:, :2] @ np.array([[c, sn], [-sn, c]]))
        # moving people: + grad h' w, counted only when they come closer (a person walking
        # away may stop at once, and the robot cannot)
        closing = np.zeros(len(grad))
        if n_c:
            closing[:n_c] = np.maximum(np.einsum("ij,ij->i", grad[:n_c],
                                                 s["people_velocity"]), 0.0)
            fields["h"][:n_c] -= closing[:n_c]
        if self.params.lag > 0:  # the approach the lag carries on: off the gap
            world_v = pin.XYZQUATToSE3(obs.q[:7]).rotation @ obs.v[0:3]
            approach = np.maximum(closing - grad @ world_v[:2], 0.0)
            fields["h"] -= self.filter.alpha * self.params.lag * approach
        if not self._qp_set:
            self.qp.setup(self.filter.problem)
            self._qp_set = True
        else:
            self.qp.update(**fields)
        sol = self.qp.solve()
        if not sol.found and np.any(fields["h"] < 0):
            # inside a margin and unable to leave it this period (the wheels point
            # elsewhere): ask only not to go deeper
            np.maximum(fields["h"], 0.0, out=fields["h"])
            self.qp.update(h=fields["h"])
            sol = self.qp.solve()
        self._qp = Command.from_solution(np.zeros(0), sol)
        if not sol.found:
            return STOPPED
        safe = self.filter.command(sol.x)
        slack = fields["h"] - fields["G"] @ sol.x  # a barrier row holds with equality
        self._active = bool(np.min(slack) < 1e-6)
        out_cmd = BodyVelocity(safe.v, safe.v_n, safe.omega)
        self._scale = 1.0
        if self.params.steer_check:
            # the wheels turn slowly: the velocity they give at once must meet the barrier
            # rows too, or the speed (quick to change) waits for the direction
            real = self.drive.realized(out_cmd, self.joints.hip_angles(obs.q))
            lhs = fields["G"] @ real
            over = lhs > np.maximum(fields["h"], 0.0) + 1e-9
            if over.any():
                ratio = np.maximum(fields["h"][over], 0.0) / lhs[over]
                self._scale = float(np.clip(np.min(ratio), 0.0, 1.0))
        return out_cmd

    def command(self, ctrl: np.ndarray, motion_tick: bool) -> Command:
        """The tick's command, carrying the filter QP's outcome on motion ticks."""
        if motion_tick and self._qp is not None:
            return self._qp._replace(ctrl=ctrl, info=self.info())
        return Command(ctrl, info=self.info())

    def info(self) -> dict[str, float | np.ndarray]:
        """The wheeled internals plus ``filter_active``, ``speed_scale``, ``side_flips``."""
        row = super().info()
        row["filter_active"] = float(self._active)
        row["speed_scale"] = self._scale
        row["side_flips"] = float(self.stalls)
        return row
