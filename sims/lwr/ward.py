"""The inpatient-unit runs: the path of Table 4.15 in 002, and past it, with obstacles.

- ``lwr-ward`` (section 4.6.4.1): the 11 trajectories of Table 4.15 through the ward of
  :mod:`sims.lwr.ward_map`, handing over at 21 cm and stopping at 3 cm from
  (0.710, 4.555); the thesis reached it in about 60 s with 0.005 m and -0.027 rad error.
- ``lwr-ward-avoid`` (beyond the thesis): the same path blocked by a bed in the west leg of
  the corridor and a trolley in the south leg, and walked by people (seeded lanes, speeds
  and phases). The path follower's body velocity goes through the control-barrier-function
  filter of ``formulations.CbfSafetyFilter`` (one QP per 40 ms motion period on the chosen
  backend), which keeps the robot's covering disc ``clearance`` away from every wall,
  piece of furniture, obstacle and person. Controller ``cbf`` filters; ``none`` runs the
  same world unfiltered, to show what the filter prevents (both
  :class:`sims.lwr.ward_control.WardControl`).

Sensors (:mod:`sims.lwr.setup`): ``pose``, ``segments`` and ``segment_offsets`` (walls,
furniture, the bed and the trolley) and, in ``lwr-ward-avoid``, ``people`` and
``people_velocity``. The people walk on at the first observation of every motion period
(before the controller sees them), as they did when the scenario computed the command.

Moving people enter the barrier condition with their velocity ``w``:
``dh/dt = grad h' (R u - w) >= -alpha h`` (the filter's static condition plus
``grad h' w``), counted only while they come closer (a person walking away may stop at
once). People make way: near the robot a person stops and steps aside.

The filter assumes the robot realises its command at once; this robot does not. Its
hips steer slowly (the PD of Table 4.5 against the motor's back-emf: a time constant of
about 0.7 s) while its wheels spin up in a few periods, so right after the command turns
the wheels drive at the new speed along the old directions. What makes the run reach the
goal with the margin kept, each measured on seeds 0-5:

- the filtered command is checked again as the wheels realise it now (commanded rates
  along the measured hip directions, :meth:`sims.lwr.drive.WheeledDrive.realized`) and
  the wheel rates are scaled down until that velocity meets every barrier row too; the
  hips keep turning towards the command (without it the plant's clearance fell to
  0.04 m against the filter's 0.15 m);
- ``alpha`` 1/s, under ``1 / (4 tau)`` for the 0.2-0.25 s the wheel loop and the 40 ms
  hold take (2/s oscillated), and ``lag_margin``;
- the drive keeps a wheel at the +-90 deg hip limit rather than swinging it through
  180 deg when the sign of ``v_x`` wavers, and bounds the change of the wheel references
  (steps through the feedforward fold the non-rigid legs: the robot tipped over);
- the nominal lateral pull of (4.17) and the change of the nominal yaw rate are bounded
  (far off the path they swung the wheels side to side and the yaw rate between its
  bounds until the robot tipped);
- round an obstacle in the way (the CBF-QP's local minimum: a filter that changes the
  nominal velocity minimally stops in front of it) part of the blocked velocity is
  turned along its boundary, on the side the planned path passes it, flipped when the
  robot stalls;
- within 0.5 m of the goal, or past it, the omnidirectional base drives straight at it
  (the line law passes beside a goal the filter has pushed the robot off).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np

from formulations.cbf_safety_filter import closest_on_segments
from sims.controller import Command, Controller
from sims.lwr.plant import MOTION_PERIOD, ROBOT_RADIUS, world_geom
from sims.lwr.scenarios import LwrWheeled, TrackingParams
from sims.lwr.tracking import PathReference, Trajectory
from sims.lwr.ward_control import WardControl
from sims.lwr.ward_map import (
    ROOMS,
    START,
    WALL_THICKNESS,
    Box,
    add_ward,
    furniture,
    walls,
    ward_path,
)
from sims.scenario import Fallback, LogRow, Physics

PERSON_RADIUS = 0.25
"""A person as a cylinder [m]."""
PERSON_STOP = 0.35
"""A person makes way while the robot's disc is within this of them [m]."""
SIDESTEP_SPEED = 0.4
"""How fast a person steps aside [m/s]."""
SIDESTEP_MAX = 0.9
"""How far a person steps aside from their lane at most [m] (the corridor is 2.96 m)."""
OBSTACLES = (
    Box("bed", -4.80, 6.10, -3.90, 8.20, 0.60),
    Box("trolley", -1.10, -1.95, -0.30, -1.30, 0.90),
)
"""Static obstacles in the robot's way: a bed along the west leg of the corridor, a trolley
in the south leg, each overlapping the disc the robot sweeps along the path."""


@dataclass(frozen=True)
class Lane:
    """A person walking back and forth between two points.

    Attributes:
        a, b: the ends (x, y) [m].
        speed: [m/s].
        phase: start position as a fraction of the way from ``a`` to ``b`` and back (0-1).
    """

    a: tuple[float, float]
    b: tuple[float, float]
    speed: float
    phase: float


def people_lanes(random_state: np.random.Generator, n: int) -> list[Lane]:
    """``n`` seeded lanes along the legs of the corridor ring (east, north, west, ...)."""
    base = (((1.6, -0.6), (1.6, 6.4)), ((-3.0, 8.6), (2.8, 8.6)), ((-3.2, 0.0), (-3.2, 5.5)))
    lanes = []
    for i in range(n):
        (ax, ay), (bx, by) = base[i % len(base)]
        dx, dy = (0.0, 0.0)
        off = random_state.uniform(-0.4, 0.4)
        if ax == bx:
            dx = off
        else:
            dy = off
        lanes.append(Lane((ax + dx, ay + dy), (bx + dx, by + dy),
                          float(random_state.uniform(0.3, 0.6)),
                          float(random_state.uniform(0.0, 1.0))))
    return lanes


class People:
    """People walking their lanes (mocap bodies) who make way for the robot.

    A person whose gap to the robot's disc is below ``PERSON_STOP`` stops and steps
    sideways, away from the robot, at ``SIDESTEP_SPEED`` and at most ``SIDESTEP_MAX`` off
    the lane; once clear they walk on and drift back to the lane.

    Args:
        lanes: one per person.
    """

    def __init__(self, lanes: Sequence[Lane]) -> None:
        self.lanes = list(lanes)
        n = len(self.lanes)
        self.s = np.array([ln.phase for ln in self.lanes]) * 2.0  # arc parameter in [0, 2)
        self.side = np.zeros(n)  # lateral offset from the lane [m]
        self.pos = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self._place()

    def _frame(self, i: int) -> tuple[np.ndarray, np.ndarray, float]:
        ln = self.lanes[i]
        a, b = np.asarray(ln.a), np.asarray(ln.b)
        length = float(np.hypot(*(b - a)))
        return a, (b - a) / length, length

    def _place(self) -> None:
        for i in range(len(self.lanes)):
            a, u, length = self._frame(i)
            f = self.s[i] if self.s[i] <= 1.0 else 2.0 - self.s[i]
            self.pos[i] = a + f * length * u + self.side[i] * np.array([-u[1], u[0]])

    def step(self, dt: float, robot_xy: np.ndarray) -> None:
        """Advance ``dt`` [s]."""
        old = self.pos.copy()
        for i, ln in enumerate(self.lanes):
            a, u, length = self._frame(i)
            n = np.array([-u[1], u[0]])
            gap = float(np.hypot(*(self.pos[i] - robot_xy))) - PERSON_RADIUS - ROBOT_RADIUS
            if gap < PERSON_STOP:
                away = 1.0 if float(n @ (self.pos[i] - robot_xy)) >= 0 else -1.0
                self.side[i] = np.clip(self.side[i] + away * SIDESTEP_SPEED * dt,
                                       -SIDESTEP_MAX, SIDESTEP_MAX)
                continue
            self.side[i] -= np.clip(self.side[i], -SIDESTEP_SPEED * dt, SIDESTEP_SPEED * dt)
            self.s[i] = (self.s[i] + ln.speed * dt / length) % 2.0
        self._place()
        self.vel = (self.pos - old) / dt

    def circles(self) -> np.ndarray:
        """``(x, y, radius)`` rows [m], (n, 3)."""
        return np.column_stack([self.pos, np.full(len(self.lanes), PERSON_RADIUS)])


@dataclass(frozen=True)
class WardParams(TrackingParams):
    """Options of ``lwr-ward``: the tracking ones, starting at (2.604, 10.444), -90 deg."""

    start: tuple[float, float, float] = START


class LwrWard(LwrWheeled):
    """Section 4.6.4.1: the path of Table 4.15 through the inpatient unit."""

    name: ClassVar[str] = "lwr-ward"
    summary: ClassVar[str] = "002 4.6.4.1: the 11-segment path through the inpatient unit"
    default_duration: ClassVar[float] = 70.0
    obstacles: ClassVar[tuple[Box, ...]] = ()
    Params: ClassVar[type] = WardParams

    def world(self, spec: mujoco.MjSpec) -> None:
        """Walls, doors, furniture (Table 4.14) and this scenario's obstacles."""
        add_ward(spec, self.obstacles)

    def make_path(self) -> Sequence[Trajectory]:
        """Table 4.15."""
        return ward_path()

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """The wheeled start plus the wall segments for the clearance metric."""
        super().initialize_episode(physics, random_state)
        boxes = [*furniture(), *self.obstacles]
        self.segments = np.vstack([walls(), *(b.segments() for b in boxes)])
        # wall centre lines are half a thickness from the wall face; boxes are faces
        self.seg_offset = np.concatenate([np.full(len(walls()), WALL_THICKNESS / 2),
                                          np.zeros(4 * len(boxes))])
        self.segments.setflags(write=False)  # handed to the controller as sensors
        self.seg_offset.setflags(write=False)

    def sensors(self, physics: Physics) -> dict[str, np.ndarray]:
        """``pose``, the map as ``segments`` and ``segment_offsets``."""
        return {**super().sensors(physics), "segments": self.segments,
                "segment_offsets": self.seg_offset}

    def clearance(self, x: float, y: float, circles: np.ndarray) -> float:
        """Gap [m] between the robot's covering disc and the nearest wall, box or person."""
        p = np.array([x, y])
        d = np.hypot(*(closest_on_segments(p, self.segments) - p).T) - self.seg_offset
        gap = float(np.min(d))
        if circles.size:
            gap = min(gap, float(np.min(np.hypot(*(circles[:, :2] - p).T) - circles[:, 2])))
        return gap - ROBOT_RADIUS

    def after_step(self, physics: Physics, random_state: np.random.Generator,
                   command: Command) -> LogRow:
        """The wheeled row plus the clearance."""
        row = dict(super().after_step(physics, random_state, command))
        pose = np.asarray(row["pose"])
        row["clearance"] = self.clearance(float(pose[0]), float(pose[1]), self.moving_obstacles())
        return row

    def moving_obstacles(self) -> np.ndarray:
        """``(x, y, radius)`` rows of the people [m] (none here)."""
        return np.zeros((0, 3))

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The tracking metrics plus ``min_clearance`` [m] of the covering disc."""
        out = super().metrics(columns)
        out["min_clearance"] = float(np.min(columns["clearance"]))
        return out

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """Fig. 4.35 (the path over the floor plan) and the Figs. 4.29-4.30 charts."""
        from sims.lwr.plots import tracking_figures, ward_figure

        seg = np.vstack([walls(), *(b.segments() for b in (*furniture(), *self.obstacles))])
        files = [ward_figure(columns, self.reference.path, seg, ROOMS,
                             f"{self.name}: path over the floor plan (Fig. 4.35)", out,
                             self.obstacle_tracks(columns))]
        return files + tracking_figures(columns, self.reference.path, self.name, out)

    def obstacle_tracks(self, columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Moving obstacles' logged tracks (none here)."""
        return {}


@dataclass(frozen=True)
class WardAvoidParams(WardParams):
    """Options of ``lwr-ward-avoid`` (besides the tracking ones).

    Attributes:
        clearance: kept between the robot's covering disc and everything [m].
        alpha: class-K gain of the barrier condition [1/s] (``alpha * 0.04 s <= 1``).
        people: number of people walking the corridor.
        static_obstacles: put the bed and the trolley on the path.
        vn_max: bound on the nominal lateral speed [m/s]: the P law (4.17) asks 7 m/s per
            metre off the path, which, pressed against an obstacle beside the path, cancels
            the forward speed that carries the filtered robot round it (a deadlock), and,
            once an obstacle has pushed the robot half a metre off the path, swings the
            slowly steered wheels from side to side until the robot tips over.
        hysteresis: the drive keeps the hip representation nearest its reference instead
            of swinging a wheel through 180 deg (:class:`sims.lwr.drive.WheeledDrive`).
        lag: the robot's velocity follows the command this late [s] (steering and the
            wheel PI loop): the filter takes ``lag`` times the measured speed towards each
            obstacle off its gap, the distance covered before a new command takes hold.
            Off by default: fed back from the measured velocity, 0.5 s made the robot
            stop and go at doors and corners (it tipped on two seeds of four); the lag is
            taken instead in ``alpha`` (1/s, below ``1 / (4 tau)`` for the 0.2-0.25 s
            the wheel loop and the 40 ms hold take) and in ``lag_margin``.
        lag_margin: extra margin the filter keeps [m] for what ``lag`` does not cover.
        tangential: share of the blocked part of the nominal velocity turned along the
            obstacle (0 to 1) within ``tangential_range`` of its margin: the way round an
            obstacle (a person) straight ahead, where the plain filter stops (the CBF-QP's
            local minimum).
        tangential_range: [m].
        accel: the drive's bound on the change of the wheels' speed references [m/s^2].
        yaw_accel: bound on the change of the nominal yaw rate [rad/s^2]: the PD law
            (4.36) with its derivative over one 40 ms period, saturated at ``omega_max``
            far off the path, otherwise swings the yaw rate between its bounds every few
            periods, which the slowly steered wheels cannot follow (the legs fold). The
            barriers do not depend on the yaw rate, so this does not touch safety.
        steer_check: check the filtered command also as the wheels realise it at once
            (commanded rates along the directions they point now,
            :meth:`sims.lwr.drive.WheeledDrive.realized`) and scale the wheel rates down
            until that meets every barrier row, while the hips turn.
        capture: within this of the final target, or once past it, the omnidirectional
            base drives straight at it (at most ``v_final``), where the line law (4.17)
            would pass beside it when the filter has pushed the robot off the line.
    """

    clearance: float = 0.10
    alpha: float = 1.0
    people: int = 3
    static_obstacles: bool = True
    vn_max: float = 0.25
    hysteresis: bool = True
    lag: float = 0.0
    lag_margin: float = 0.05
    omega_max: float = 1.0
    v_max: float = 0.7
    accel: float = 1.5
    yaw_accel: float = 1.5
    steer_check: bool = True
    tangential: float = 1.0
    tangential_range: float = 0.4
    capture: float = 0.5


class LwrWardAvoid(LwrWard):
    """Beyond the thesis: the ward path with obstacles and people, through a CBF filter."""

    name: ClassVar[str] = "lwr-ward-avoid"
    summary: ClassVar[str] = "beyond 002: ward path with a bed, a trolley and people; CBF filter"
    controllers: ClassVar[tuple[str, ...]] = ("cbf", "none")
    default_controller: ClassVar[str] = "cbf"
    default_duration: ClassVar[float] = 120.0
    fallback: ClassVar[Fallback] = Fallback.STOP
    Params: ClassVar[type] = WardAvoidParams
    params: WardAvoidParams

    @property
    def obstacles(self) -> tuple[Box, ...]:  # type: ignore[override]
        """The bed and the trolley, or none."""
        return OBSTACLES if self.params.static_obstacles else ()

    def make_reference(self) -> PathReference:
        """Table 4.15's path, handing over also once past a target (obstacles push aside)."""
        return dataclasses.replace(super().make_reference(), handover_on_pass=True)

    def make_controller(self, name: str) -> Controller:
        """The path tracker through the CBF filter (``cbf``) or bounded only (``none``)."""
        return WardControl(self.params, filtered=name == "cbf")

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The ward with the obstacles and one mocap body per person, lanes drawn from the seed."""
        self.people = People(people_lanes(random_state, self.params.people))
        return super().build_physics(random_state)

    def world(self, spec: mujoco.MjSpec) -> None:
        """The ward, the obstacles and the people."""
        super().world(spec)
        for i, (x, y) in enumerate(self.people.pos):
            body = spec.worldbody.add_body(name=f"person{i}", mocap=True, pos=[x, y, 0.85])
            world_geom(spec, body, f"person{i}", [PERSON_RADIUS, 0.85], [0.0, 0.0, 0.0],
                       [0.6, 0.2, 0.6, 1.0], mujoco.mjtGeom.mjGEOM_CYLINDER)

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """The ward run plus the people's mocap bodies."""
        super().initialize_episode(physics, random_state)
        n_p = len(self.people.lanes)
        self._mocap = [int(physics.model.body(f"person{i}").mocapid[0]) for i in range(n_p)]

    def advance(self, physics: Physics, random_state: np.random.Generator, tick: int) -> None:
        """The progress and, every motion period, the people walk on (they see the robot)."""
        super().advance(physics, random_state, tick)
        if tick % self.every == 0:
            pose = self.plant.pose(physics)
            self.people.step(MOTION_PERIOD, np.array([pose.x, pose.y]))
            for i, mid in enumerate(self._mocap):
                physics.data.mocap_pos[mid, :2] = self.people.pos[i]

    def sensors(self, physics: Physics) -> dict[str, np.ndarray]:
        """The ward's sensors plus ``people`` (x, y, radius) and ``people_velocity``."""
        return {**super().sensors(physics), "people": self.people.circles(),
                "people_velocity": self.people.vel.copy()}

    def after_step(self, physics: Physics, random_state: np.random.Generator,
                   command: Command) -> LogRow:
        """The ward row with the people."""
        row = dict(super().after_step(physics, random_state, command))
        row["people"] = self.people.circles().ravel().copy()
        return row

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The ward metrics plus ``filter_active_fraction`` (share of ticks filtered) and
        ``side_flips`` (times a stalled robot turned to go round the other way)."""
        out = super().metrics(columns)
        active, flips = columns.get("filter_active"), columns.get("side_flips")
        out["filter_active_fraction"] = (float(np.mean(active)) if active is not None
                                         else float("nan"))
        out["side_flips"] = float(flips[-1]) if flips is not None else float("nan")
        return out

    def moving_obstacles(self) -> np.ndarray:
        """The people as ``(x, y, radius)`` rows [m]."""
        return self.people.circles()

    def obstacle_tracks(self, columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Each person's logged ``(x, y, radius)`` track."""
        ppl = columns["people"].reshape(len(columns["t"]), -1, 3)
        return {f"person {i}": ppl[:, i, :] for i in range(ppl.shape[1])}
