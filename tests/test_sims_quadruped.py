"""The quadruped of 000: plant mismatch, crawl geometry, regressor, closed-loop stand/push/crawl."""

from __future__ import annotations

import math
from functools import partial

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from numba import njit

import robots
import sims
import solvers
from sims.compare import compare
from sims.quadruped import kernels
from sims.quadruped.controller import (
    RobustWholeBody,
    leg_columns,
    pinocchio_views,
    robust_torque,
)
from sims.quadruped.gait import (
    CrawlGait,
    PoseSinusoids,
    bump,
    closest_in_shrunk_triangle,
    min_jerk,
    stance_margins,
    support_margin,
)
from sims.quadruped.plant import PAYLOAD_BODY, ModelMismatch, build_plant
from sims.quadruped.setup import QuadrupedSetup
from sims.quadruped.terrain import Terrain
from sims.quadruped.trot import TrotController
from workbench.compiled import entry_point
from workbench.errors import ScenarioError

# -- plant, bounds, geometry (no closed loop) ----------------------------------------------


@pytest.mark.parametrize("entry", [False, True])
def test_task_law_is_the_pd_law_and_the_errors_5(entry: bool) -> None:
    """The compiled PD law against its formula in numpy: e, e_dot, the backward-difference
    feed-forward (zero on the first tick), the tasks' accelerations, r and nu_dot of (5);
    called through numba's dispatcher and through its entry point (entry_point)."""
    rng = np.random.default_rng(2)
    n, na, period, lam = 18, 12, 0.001, 10.0
    kp, kd = rng.uniform(1, 100, n), rng.uniform(1, 20, n)
    acc = [np.zeros(3), np.zeros(3), np.zeros(na)]
    law = kernels.TaskLaw(kp, kd, lam, period, np.full(n, np.nan), np.zeros(n), np.zeros(n),
                          np.zeros(n), *acc, np.zeros(na), np.zeros(na))
    prev = None
    for _ in range(2):
        m = kernels.TrunkState(*rng.normal(size=(2, 3)), rng.normal(size=19), rng.normal(size=18))
        d = kernels.TrunkState(*rng.normal(size=(2, 3)), rng.normal(size=19), rng.normal(size=18))
        rot, RtRd = rng.normal(size=3), pin.rpy.rpyToMatrix(rng.normal(size=3))
        law_fn = entry_point(kernels.task_law, law, m, d, rot, RtRd) if entry else None
        assert entry == (law_fn is not kernels.task_law and law_fn is not None)
        (law_fn or kernels.task_law)(law, m, d, rot, RtRd)
        e = np.r_[d.com - m.com, rot, d.q[7:] - m.q[7:]]
        e_dot = np.r_[d.vcom - m.vcom, RtRd @ d.v[3:6] - m.v[3:6], d.v[6:] - m.v[6:]]
        desired = np.r_[d.vcom, d.v[3:]]
        a_ff = np.zeros(n) if prev is None else (desired - prev) / period
        prev = desired
        np.testing.assert_allclose(law.e, e, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(law.e_dot, e_dot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.concatenate(acc), a_ff + kp * e + kd * e_dot, rtol=1e-12)
        np.testing.assert_allclose(law.r, e_dot[6:] + lam * e[6:], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(law.nu_dot, a_ff[6:] + lam * e_dot[6:], rtol=1e-12,
                                   atol=1e-9)


def test_leg_frames_is_pinocchios_frame_jacobian_bit_for_bit() -> None:
    """The kernel's LOCAL_WORLD_ALIGNED linear rows from ``data.J`` and the live views of
    ``data.oMf`` equal ``pin.getFrameJacobian``'s exactly, at several configurations."""
    robot = robots.load("solo12")
    model, data = robot.model, robot.model.createData()
    fids = [model.getFrameId(f) for f in robot.contact_frames]
    J, feet = pinocchio_views(data, fids)
    legs = kernels.Legs(leg_columns(model, robot.q0, fids), np.zeros((4, 3, 18)),
                        np.zeros((4, 3)))
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = pin.integrate(model, robot.q0, rng.normal(scale=0.5, size=18))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        kernels.leg_frames(J, feet, legs)
        for i, fid in enumerate(fids):
            ref = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            np.testing.assert_array_equal(legs.jac[i], ref)
            np.testing.assert_array_equal(legs.feet[i], data.oMf[fid].translation)


def test_leg_ik_kernels_solve_each_leg() -> None:
    """One Newton step and the leg velocities against ``np.linalg.solve`` per leg, from
    Pinocchio's frame Jacobians."""
    robot = robots.load("solo12")
    model, data = robot.model, robot.model.createData()
    fids = [model.getFrameId(f) for f in robot.contact_frames]
    q = pin.integrate(model, robot.q0, np.random.default_rng(4).normal(scale=0.05, size=18))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    legs = kernels.Legs(leg_columns(model, robot.q0, fids), np.zeros((4, 3, 18)),
                        np.zeros((4, 3)))
    kernels.leg_frames(*pinocchio_views(data, fids), legs)
    target, feet_vel = legs.feet + 0.01, np.ones((4, 3)) * 0.1
    v = np.r_[np.random.default_rng(5).normal(size=6), np.zeros(12)]
    q1, v1 = q.copy(), v.copy()
    kernels.leg_ik_step(legs, target, q1)
    kernels.leg_velocities(legs, feet_vel, v1)
    for i, cols in enumerate(legs.cols):
        J = legs.jac[i, :3]
        np.testing.assert_allclose(q1[cols + 1] - q[cols + 1],
                                   np.linalg.solve(J[:, cols], target[i] - legs.feet[i]))
        rhs = feet_vel[i] - J[:, :6] @ v[:6]
        np.testing.assert_allclose(v1[cols], np.linalg.solve(J[:, cols], rhs))
        np.testing.assert_allclose(J[:, cols] @ v1[cols] + J[:, :6] @ v[:6], feet_vel[i])


def test_kernel_solves_are_np_linalg_solve() -> None:
    """The kernels' inlined dgesv (the legs' 3 x 3, the stance regressor's 6 x 6 with 12
    right-hand sides: OpenBLAS's operations in its order) and their products give numba's
    np.linalg.solve's and A.T @ B's answers, and its errors on a singular or non-finite
    system. Bit for bit where OpenBLAS runs its SKYLAKEX kernels with FMA (the AMD EPYC
    they were written on); another CPU's kernels round differently, so rounding is what
    is asserted."""

    def close(got, want, cond=1.0):
        err = np.max(np.abs(got - want))
        assert err <= 1e-13 * cond * max(np.max(np.abs(want)), 1e-300), (err, cond)

    solve = njit(lambda a, b: np.linalg.solve(a, b))
    tn = njit(lambda a, b: a.T @ b)
    rng = np.random.default_rng(11)
    cols = np.array([[6, 7, 8], [9, 10, 11], [12, 13, 14], [15, 16, 17]])
    for k in range(400):
        jac, rhs = rng.normal(size=(4, 3, 18)) * 10.0 ** rng.uniform(-3, 2), rng.normal(size=3)
        if k % 2:  # (an exact zero in each leg's matrix: the zeros' signs)
            legs4 = np.arange(4)
            jac[legs4, rng.integers(0, 3, 4), cols[legs4, rng.integers(0, 3, 4)]] = 0.0
        legs = kernels.Legs(cols, jac, np.zeros((4, 3)))
        for i in range(4):
            Jl = np.ascontiguousarray(jac[i][:, cols[i]])
            close(kernels._leg_solve(legs, i, rhs), solve(Jl, rhs), np.linalg.cond(Jl))
        Jb, Ja = rng.normal(size=(3 * (3 + k % 2), 6)), rng.normal(size=(3 * (3 + k % 2), 12))
        G, X = np.empty((6, 6)), np.empty((6, 12))
        kernels._tn_product(Jb, Jb, G)
        kernels._tn_product(Jb, Ja, X)
        close(G, tn(Jb, Jb), 10.0)
        close(X, tn(Jb, Ja), 10.0)
        A, B = G + 1e-9 * np.eye(6), X.copy()
        kernels._gesv6(A.copy(), X)
        close(X, solve(A, B), np.linalg.cond(A))
    jac[0][:, cols[0]] = 0.0
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        kernels._leg_solve(kernels.Legs(cols, jac, np.zeros((4, 3))), 0, rhs)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        kernels._gesv6(np.zeros((6, 6)), B.copy())
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        kernels._gesv6(np.full((6, 6), np.nan), B.copy())


def test_robust_command_and_swing_kernels_match_numpy() -> None:
    """robust_command: the stance regressor, robust_torque's terms and their clipped sum;
    swing_targets: the swing feet's PD law, zero on the stance feet (all bit for bit)."""
    robot = robots.load("solo12")
    bounds = ModelMismatch().bounds(robot)
    rng = np.random.default_rng(12)
    for layers, stance in ((None, [True, True, True, False]), ((0.3, 0.2), [True] * 4),
                           ((0.3, 0.2), [True, False, True, False])):
        Yf, Jc = rng.normal(size=(18, 130)), rng.normal(size=(4, 3, 18))
        scale, down = rng.uniform(0.5, 2.0, 130), np.array(stance)
        r, tau0 = rng.normal(size=12), rng.normal(size=12)
        qj, vj = rng.normal(size=12), rng.normal(size=12)
        Y = kernels.stance_joint_regressor(Yf, scale, Jc, down)
        terms = robust_torque(Y, r, bounds, qj, vj, layers)
        limits = np.full(12, np.median(np.abs(tau0 + terms.u_rho + terms.u_d)))
        Yk, out, norms = np.full((12, 130), np.nan), np.full((3, 12), np.nan), np.full(2, np.nan)
        kernels.robust_command(Yf, scale, Jc, down, tau0, r, np.asarray(bounds.w, float), qj,
                               vj, float(bounds.rho), *(layers or (0.0, 0.0)), limits, Yk, out,
                               norms)
        tau, u_rho, u_d = out
        np.testing.assert_array_equal(Yk, Y)
        np.testing.assert_array_equal(u_rho, terms.u_rho)
        np.testing.assert_array_equal(u_d, terms.u_d)
        assert norms.tolist() == [math.sqrt(u_rho.dot(u_rho)), math.sqrt(u_d.dot(u_d))]
        np.testing.assert_array_equal(tau, np.clip(tau0 + terms.u_rho + terms.u_d, -limits,
                                                   limits))
        assert np.any(np.abs(tau) == limits) and np.any(np.abs(tau) < limits)  # both cases
    acc, feet, feet_vel, pos, vel = (rng.normal(size=(4, 3)) for _ in range(5))
    stance = np.array([True, False, True, False])
    want = acc + 600.0 * (feet - pos) + 50.0 * (feet_vel - vel)
    for p in (pos, tuple(pos)):  # (the feet's positions an array or views of Pinocchio's)
        targets = np.full((4, 3), np.nan)
        kernels.swing_targets(targets, stance, acc, feet, feet_vel, p, vel, 600.0, 50.0)
        np.testing.assert_array_equal(targets[~stance], want[~stance])
        assert not targets[stance].any()


def test_trunk_kernels_are_numpy() -> None:
    """trunk_reference and trunk_error: the products numpy's ``@`` gives on Pinocchio's
    rotations and rpy Jacobians (bit for bit with OpenBLAS's SKYLAKEX kernels and FMA; to
    rounding asserted, as another CPU's kernels round differently), the quaternion
    reordered, the arrays copied."""
    near = partial(np.testing.assert_allclose, rtol=0.0, atol=1e-14)
    rng = np.random.default_rng(13)
    for _ in range(3000):
        rpy, rpy_d = rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3)
        R, Rd = pin.rpy.rpyToMatrix(rpy), pin.rpy.rpyToMatrix(rpy_d)
        J, wxyz = pin.rpy.computeRpyJacobian(rpy), rng.normal(size=4)
        pos, vel, rate = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        plan = [rng.normal(size=(4, 3)) for _ in range(3)]
        q, v = np.full(19, np.nan), np.full(18, np.nan)
        out = [np.full((4, 3), np.nan) for _ in range(3)]
        kernels.trunk_reference(R, J, wxyz, pos, vel, rate, *plan, q, v, *out)
        np.testing.assert_array_equal(q[:7], np.r_[pos, wxyz[[1, 2, 3, 0]]])
        near(v[:3], R.T @ vel, atol=1e-14 * np.abs(vel).sum())
        near(v[3:6], J @ rate, atol=1e-14 * np.abs(J).max() * np.abs(rate).sum())
        assert np.isnan(q[7:]).all() and np.isnan(v[6:]).all()
        for got, want in zip(out, plan, strict=True):
            np.testing.assert_array_equal(got, want)
        mat, RtRd = np.empty(9), np.full((3, 3), np.nan)
        mujoco.mju_quat2Mat(mat, wxyz / np.linalg.norm(wxyz))
        qm, vm, q_out, v_out = rng.normal(size=19), rng.normal(size=18), q.copy(), v.copy()
        kernels.trunk_error(mat.reshape(3, 3), Rd, RtRd, qm, vm, q_out, v_out)
        near(RtRd, mat.reshape(3, 3).T @ Rd)
        np.testing.assert_array_equal(q_out, qm)
        np.testing.assert_array_equal(v_out, vm)


def test_plant_carries_the_mismatch() -> None:
    robot = robots.load("solo12")
    mm = ModelMismatch(payload=0.3, link_mass_error=0.1, friction_scale=0.75)
    model, factors = build_plant(robot, mm, Terrain(), 0.6, np.random.default_rng(3))
    trunk = robot.model.inertias[1].mass
    assert model.body(PAYLOAD_BODY).mass[0] == pytest.approx(0.3 * trunk)
    assert np.all(np.abs(factors - 1.0) <= 0.1) and np.ptp(factors) > 0.01
    plant_mass = float(model.body_subtreemass[1])
    assert plant_mass == pytest.approx(
        1.3 * trunk + sum(robot.model.inertias[j].mass * f for j, f in enumerate(factors, 2))
    )
    for frame in robot.contact_frames:
        assert model.geom(robot.mj_contact_geoms[frame]).friction[0] == pytest.approx(0.45)
    knee = model.joint(robot.actuated_joints[2])
    assert knee.frictionloss[0] == pytest.approx(0.004 * robot.torque_limits[2])


def test_bounds_grow_with_the_payload() -> None:
    robot = robots.load("go2")
    none, full = ModelMismatch(payload=0.0).bounds(robot), ModelMismatch(payload=0.3).bounds(robot)
    assert full.rho > none.rho > 0.0
    assert none.w[0] == pytest.approx(np.linalg.norm(0.004 * robot.torque_limits))
    assert full.scale.shape == (10 * (robot.model.njoints - 1),)


def test_mismatch_and_terrain_refuse_bad_values() -> None:
    with pytest.raises(ScenarioError, match=r"payload = 1.5; valid range \[0.0, 1.0\]"):
        ModelMismatch(payload=1.5)
    with pytest.raises(ScenarioError, match="unknown terrain 'ice'; valid terrains: flat, rough"):
        Terrain(kind="ice")


def test_rough_terrain_has_steps_and_a_flat_start() -> None:
    t = Terrain(kind="rough", step_height=0.03)
    h = t.heights(np.random.default_rng(0))
    axis = np.linspace(-t.half_size, t.half_size, t.cells)
    near = np.hypot(axis[None, :], axis[:, None]) < t.flat_radius
    assert np.all(h[near] == 0.0) and 0.025 < h.max() <= 0.03
    assert len(np.unique(np.round(h[~near], 6))) > 100


def test_support_margin_of_a_square() -> None:
    square = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    assert support_margin(np.zeros(2), square) == pytest.approx(1.0)
    assert support_margin(np.array([1.5, 0.0]), square) == pytest.approx(-0.5)
    tri = square[:3]
    p = closest_in_shrunk_triangle(np.array([1.0, -1.0]), tri, 0.1)
    assert support_margin(p, tri) == pytest.approx(0.1)
    with pytest.raises(ScenarioError, match="not below the support triangle's inradius"):
        closest_in_shrunk_triangle(np.zeros(2), tri, 1.0)


@pytest.mark.parametrize("velocity", [(0.06, 0.0, 0.0), (0.0, 0.06, 0.0), (0.06, 0.0, 0.06)])
def test_crawl_plan_keeps_the_com_inside_each_triangle(velocity: tuple[float, ...]) -> None:
    robot = robots.load("solo12")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    feet = np.array([data.oMf[robot.model.getFrameId(f)].translation for f in robot.contact_frames])
    offset = np.array([0.01, -0.005])
    gait = CrawlGait(robot.q0[:3], feet, offset, velocity, cycles=3, margin=0.03)
    for ph in gait.phases:
        if ph.leg < 0:
            continue
        ref = gait(0.5 * (ph.t0 + ph.t1))
        assert ref.stance.sum() == 3 and not ref.stance[ph.leg]
        yaw = ref.rpy[2]
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        com = ref.base_pos[:2] + rot @ offset
        assert support_margin(com, ref.feet[ref.stance, :2]) >= 0.03 - 1e-9
        assert ref.feet[ph.leg, 2] > feet[ph.leg, 2] + 0.01  # lifted mid-swing
    assert gait.distance > 0.3


def test_anchor_replans_the_shift_around_the_measured_feet() -> None:
    robot = robots.load("solo12")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    feet = np.array([data.oMf[robot.model.getFrameId(f)].translation for f in robot.contact_frames])
    gait = CrawlGait(robot.q0[:3], feet, np.zeros(2), (0.0, 0.06, 0.0), cycles=1, margin=0.03)
    k = 2  # the second shift: one foot has landed
    ph = gait.phases[k]
    before = gait(ph.t0)
    measured = ph.feet.copy()
    measured[:, 1] -= 0.02  # every foot 2 cm short of its planned foothold
    measured[gait.phases[k + 1].leg, 0] += 0.01
    gait.anchor(k, measured)
    after = gait(ph.t0)
    np.testing.assert_allclose(after.base_pos, before.base_pos)  # continuous at the start
    np.testing.assert_allclose(after.feet, measured)
    swing = gait.phases[k + 1]
    mid = gait(0.5 * (swing.t0 + swing.t1))
    assert support_margin(mid.base_pos[:2], measured[mid.stance, :2]) >= 0.03 - 1e-9
    assert support_margin(mid.base_pos[:2], ph.feet[mid.stance, :2]) < 0.03 - 1e-3  # moved
    np.testing.assert_allclose(gait(swing.t1 - 1e-9).feet[swing.leg], swing.foot1, atol=1e-6)
    np.testing.assert_allclose(gait.phases[k + 2].base0, swing.base1)
    with pytest.raises(ScenarioError, match="phase 1 is a swing phase; anchor a shift phase"):
        gait.anchor(1, measured)


def home_setup(robot: robots.Robot, mismatch: ModelMismatch) -> QuadrupedSetup:
    """The setup of ``robot`` at rest at home (no plant)."""
    obs = sims.Observation(0.0, robot.q0.copy(), np.zeros(robot.model.nv))
    return QuadrupedSetup.for_robot(robot, solvers.Backends("daqp"), obs, mu_pyramid=0.3,
                                    bounds=mismatch.bounds(robot))


def static_forces(robot: robots.Robot, q: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, float]:
    """The foot forces (4, 3) [N] that best hold ``robot`` still at ``q`` with the joint
    torques ``tau`` (``g(q) = S'tau + Jc'f``, least squares), and the residual [N, N m]."""
    model, data = robot.model, robot.model.createData()
    g = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    Jc = np.vstack([pin.getFrameJacobian(model, data, model.getFrameId(f),
                                         pin.LOCAL_WORLD_ALIGNED)[:3]
                    for f in robot.contact_frames])
    rhs = g - np.concatenate([np.zeros(6), tau])
    f = np.linalg.lstsq(Jc.T, rhs, rcond=None)[0]
    return f.reshape(4, 3), float(np.linalg.norm(Jc.T @ f - rhs))


@pytest.mark.parametrize("robot_name", ["solo12", "go2"])
def test_controllers_run_on_a_hand_made_observation(robot_name: str) -> None:
    """The stand and trot controllers need an Observation only (no plant): at rest at home
    they hold the robot up: foot forces exist that balance gravity with their torques."""
    robot = robots.load(robot_name)
    setup = home_setup(robot, ModelMismatch())
    ref = PoseSinusoids(setup.base0, setup.feet0, amplitude=(0.0, 0.0, 0.0, 0.0))(0.0)
    obs = sims.Observation(0.0, robot.q0.copy(), np.zeros(robot.model.nv), {}, ref)
    weight = setup.mass * 9.81
    for ctl in (RobustWholeBody("off"), RobustWholeBody("continuous"),
                TrotController()):
        ctl.reset(setup)
        cmd = ctl.step(obs)
        assert cmd.qp_found and cmd.ctrl.shape == (robot.model.nv - 6,)
        f, residual = static_forces(robot, robot.q0, cmd.ctrl)
        assert residual < 0.02 * weight  # (the QPs accelerate the trunk a little)
        assert f[:, 2].sum() == pytest.approx(weight, rel=1e-3)
        assert np.all(f[:, 2] > 0.1 * weight)  # every foot carries its share
        assert float(np.asarray(cmd.info["u_d"])) >= 0.0
    with pytest.raises(ScenarioError, match="needs a QuadrupedSetup"):
        RobustWholeBody().reset(sims.Setup("x", 1e-3, solvers.Backends("daqp"), (), obs))


def test_regressor_gives_the_least_norm_stance_torques() -> None:
    """``Y_s K0_s`` (module docstring of quadruped_controller) against a pseudo-inverse."""
    robot = robots.load("solo12")
    ctl = RobustWholeBody("continuous")
    ctl.reset(home_setup(robot, ModelMismatch(payload=0.3)))
    rng = np.random.default_rng(1)
    q = pin.integrate(robot.model, robot.q0, rng.normal(scale=0.05, size=robot.model.nv))
    v, a = rng.normal(size=robot.model.nv), rng.normal(size=robot.model.nv)
    stance = np.array([True, True, False, True])
    ctl.wbid.update(q, v)  # the QP's contact Jacobians at q, which the regressor reads
    Y = ctl.regressor(q, v, a, stance)
    rnea = pin.rnea(robot.model, robot.model.createData(), q, v, a)
    d = robot.model.createData()
    pin.computeJointJacobians(robot.model, d, q)
    Jc = np.vstack([
        pin.getFrameJacobian(robot.model, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        for fid, s in zip(ctl.fids, stance, strict=True) if s
    ])
    f = np.linalg.pinv(Jc[:, :6].T) @ rnea[:6]
    np.testing.assert_allclose(Y @ ctl.K0, rnea[6:] - Jc[:, 6:].T @ f, atol=1e-6)


# -- closed loop ---------------------------------------------------------------------------


# Each closed-loop outcome below is asserted on the seeded run and on a perturbed one
# (sims.PERTURBATIONS): over the seeded and four perturbed runs the stand's rms errors moved
# by under 2% (the CLF's and the discontinuous law's by up to 16%), the short crawls' margins
# by under 0.2 mm, the small push's final error between 0.75 and 1.05 mm.


def perturbed(perturbation: str) -> dict:
    """The run options of ``perturbation`` (a key of :data:`sims.PERTURBATIONS`, or "")."""
    return sims.PERTURBATIONS.get(perturbation, {})


@pytest.fixture(scope="module", params=["", "timestep -1%"])
def stand_payload(request: pytest.FixtureRequest) -> dict:
    """The three controllers' runs, and under "perturbation" the perturbation's name."""
    runs = {
        c: sims.run("quadruped-stand", controller=c, duration=1.5, payload=0.3,
                    **perturbed(request.param))
        for c in ("nominal", "continuous", "clf")
    }
    runs["perturbation"] = request.param
    return runs


def test_stand_with_payload_robust_term_tracks_better(stand_payload: dict) -> None:
    off, on, clf = (stand_payload[c].metrics for c in ("nominal", "continuous", "clf"))
    for m in (off, on, clf):
        assert m["fell"] == 0 and m["fallbacks"] == 0
    assert off["rms_height_error"] > 0.008  # the payload sags the nominal controller
    assert on["rms_height_error"] < 0.5 * off["rms_height_error"]
    assert on["rms_pitch_error"] < off["rms_pitch_error"]
    assert clf["rms_height_error"] < 0.2 * off["rms_height_error"]
    assert clf["clf_failures"] == 0


def test_discontinuous_law_chatters_more_than_the_boundary_layer(stand_payload: dict) -> None:
    disc = sims.run("quadruped-stand", controller="discontinuous", duration=0.8, payload=0.3,
                    **perturbed(stand_payload["perturbation"]))
    assert disc.status == "ok"
    cont = stand_payload["continuous"].metrics["chattering_index"]
    assert disc.metrics["chattering_index"] > 50.0 * cont


@pytest.mark.parametrize("perturbation", ["", "timestep -1%"])
def test_crawl_forward_on_flat_ground(perturbation: str) -> None:
    res = sims.run("quadruped-crawl", controller="continuous", duration=3.2,
                   **perturbed(perturbation))
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0
    assert m["distance"] > 0.1  # the first steps of the 2 m plan
    assert m["min_support_margin"] > 0.005 and m["com_outside_ticks"] == 0
    assert m["min_swing_margin"] > 0.01 and m["swing_outside_ticks"] == 0
    assert m["pyramid_violations"] == 0
    assert m["slip_ticks"] < 0.15 * 3200
    assert m["rms_xy_error"] < 0.01 and m["rms_height_error"] < 0.005
    stance = res.columns["stance"]
    assert stance.sum(axis=1).min() == 3  # one leg at a time


@pytest.mark.parametrize("perturbation", ["", "start +1 mm, +1 mrad"])
def test_crawl_sideways_keeps_the_plant_com_inside_the_triangle(perturbation: str) -> None:
    """The true CoM (payload included) in the triangle of the feet where MuJoCo has them."""
    res = sims.run("quadruped-crawl", direction="sideways", payload=0.3, duration=3.2,
                   **perturbed(perturbation))
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0
    assert m["min_swing_margin"] > 0.008 and m["swing_outside_ticks"] == 0
    assert m["unloaded_stance_ticks"] < 20
    margin = res.columns["swing_margin"]
    assert np.isfinite(margin).sum() > 1000  # three swings of 0.3 s measured
    assert m["primal_residual_max"] < 1e-5


@pytest.mark.parametrize("perturbation", ["", "start -1 mm, -1 mrad"])
def test_push_small_survived_large_falls(perturbation: str) -> None:
    small = sims.run("quadruped-push", impulse=0.3, direction="lateral", duration=1.0,
                     **perturbed(perturbation))
    large = sims.run("quadruped-push", impulse=8.0, direction="frontal", duration=1.0,
                     **perturbed(perturbation))
    assert small.metrics["fell"] == 0 and small.metrics["final_error"] < 0.03
    assert large.metrics["fell"] == 1 or large.status == "failed"


def test_scenario_options_are_checked() -> None:
    with pytest.raises(ScenarioError, match="unknown robot 'anymal'; valid robots: solo12, go2"):
        sims.run("quadruped-stand", robot="anymal", duration=0.0)
    with pytest.raises(ScenarioError, match="unknown crawl direction 'up'; valid: forward"):
        sims.run("quadruped-crawl", direction="up", duration=0.0)
    with pytest.raises(ScenarioError, match="unknown push direction 'down'"):
        sims.run("quadruped-push", direction="down", duration=0.0)


def test_compare_runs_the_same_seeded_scenario_on_each_backend() -> None:
    comp = compare("quadruped-stand", ["daqp", "quadprog"], duration=0.3, payload=0.3)
    rows = {r["backend"]: r for r in comp.rows()}
    assert set(rows) == {"daqp", "quadprog"}
    for r in rows.values():
        assert r["status"] == "ok" and r["qp_failures"] == 0
        assert r["solve_time_median"] > 0
    assert rows["daqp"]["rms_height_error"] == pytest.approx(
        rows["quadprog"]["rms_height_error"], rel=1e-3, abs=1e-6
    )
    table = comp.markdown()
    assert table.splitlines()[0].startswith("| backend | status | fell | rms_height_error")
    assert "| daqp | ok |" in table and "| quadprog | ok |" in table


def test_compare_crawl_quadprog_solves_every_tick() -> None:
    """The schedule-fixed variables as equality rows: quadprog no longer fails in swing."""
    comp = compare("quadruped-crawl", ["daqp", "quadprog"], duration=1.0, payload=0.3)
    rows = {r["backend"]: r for r in comp.rows()}
    for r in rows.values():
        assert r["status"] == "ok" and r["qp_failures"] == 0 and r["fallbacks"] == 0
        assert 0.0 <= r["primal_residual_max"] < 1e-5 and 0.0 <= r["dual_residual_max"] < 1e-5
    assert rows["daqp"]["rms_xy_error"] == pytest.approx(
        rows["quadprog"]["rms_xy_error"], rel=1e-3, abs=1e-6
    )
    assert "| quadprog | ok |" in comp.markdown()


def test_plant_payload_changes_the_mujoco_mass() -> None:
    res_model = build_plant(
        robots.load("solo12"), ModelMismatch(payload=0.0), Terrain(), 0.6, np.random.default_rng(0)
    )[0]
    assert mujoco.mj_name2id(res_model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY) == -1


# -- compiled per-tick kernels against the library calls they replace ---------------------


def test_desired_trajectory_realises_the_plan() -> None:
    """``q_d`` puts the trunk at the plan's pose and the feet on their targets; ``v_d`` is
    the trunk's twist (base frame) and moves the feet at the planned velocities."""
    robot = robots.load("solo12")
    model = robot.model
    ctl = RobustWholeBody("continuous")
    setup = home_setup(robot, ModelMismatch())
    ctl.reset(setup)
    gait = CrawlGait(setup.base0, setup.feet0, np.zeros(2), (0.06, 0.0, 0.06), cycles=1)
    swing = gait.phases[1]
    for t in np.arange(swing.t0 - 0.05, 0.5 * (swing.t0 + swing.t1), 1e-3):  # 1 kHz ticks
        ref = gait(float(t))
        qd, vd = ctl.desired(ref)
    data = model.createData()
    pin.forwardKinematics(model, data, qd, vd)
    pin.updateFramePlacements(model, data)
    R = pin.rpy.rpyToMatrix(ref.rpy)
    np.testing.assert_allclose(qd[:3], ref.base_pos, atol=1e-15)
    np.testing.assert_allclose(pin.Quaternion(qd[3:7]).toRotationMatrix(), R, atol=1e-12)
    for i, fid in enumerate(ctl.fids):
        np.testing.assert_allclose(data.oMf[fid].translation, ref.feet[i], atol=2e-6)
        vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        # (the Jacobians of the step before: off by the 1 ms of motion, 0.5% at most)
        tol = 5e-3 * np.abs(ref.feet_vel).max()
        np.testing.assert_allclose(vel, ref.feet_vel[i], atol=tol)
    assert np.abs(ref.feet_vel).max() > 0.05
    ref = PoseSinusoids(setup.base0, setup.feet0)(1.3)  # the trunk sways on four feet
    _, vd = ctl.desired(ref)
    R = pin.rpy.rpyToMatrix(ref.rpy)
    assert np.abs(ref.rpy_rate).min() > 0.01 and abs(ref.base_vel[2]) > 0.01
    np.testing.assert_allclose(R @ vd[:3], ref.base_vel, atol=1e-15)
    h = 1e-6  # the angular velocity is the derivative of the plan's rotation
    dR = pin.rpy.rpyToMatrix(ref.rpy + h * ref.rpy_rate)
    np.testing.assert_allclose(pin.log3(R.T @ dR) / h, vd[3:6], atol=1e-6)


def test_quadruped_robust_term_is_equations_10_11_and_24_25() -> None:
    """The robust term the quadruped controllers add, against 000's (10)-(11), (24)-(25)
    written out, on random regressors and errors inside and outside the boundary layers."""
    robot = robots.load("solo12")
    bounds = ModelMismatch(payload=0.3).bounds(robot)
    rng = np.random.default_rng(7)
    for k in range(60):
        Y = rng.normal(size=(12, 130)) * 10.0 ** rng.uniform(-2, 1)
        r = rng.normal(size=12) * 10.0 ** rng.uniform(-4, 0)
        qj, vj = rng.normal(size=12), rng.normal(size=12)
        wQ = bounds.w[0] + bounds.w[1] * np.linalg.norm(qj) + bounds.w[2] * np.linalg.norm(vj)
        Ytr = Y.T @ r
        eps = np.linalg.norm(Ytr) * (0.5 if k % 2 else 2.0)  # outside, then inside
        delta = np.linalg.norm(r) * (0.5 if k % 3 else 2.0)
        disc = robust_torque(Y, r, bounds, qj, vj, None)
        np.testing.assert_allclose(disc.u_rho, bounds.rho * Y @ Ytr / np.linalg.norm(Ytr))
        np.testing.assert_allclose(disc.u_d, wQ * r / np.linalg.norm(r))  # (10), (11)
        cont = robust_torque(Y, r, bounds, qj, vj, (eps, delta))
        inside_y, inside_r = np.linalg.norm(Ytr) <= eps, np.linalg.norm(r) <= delta
        want_rho = bounds.rho * Y @ Ytr / (eps if inside_y else np.linalg.norm(Ytr))
        want_d = wQ * r / (delta if inside_r else np.linalg.norm(r))
        np.testing.assert_allclose(cont.u_rho, want_rho)  # (24)
        np.testing.assert_allclose(cont.u_d, want_d)  # (25)
    zero = robust_torque(Y, np.zeros(12), bounds, qj, vj, None)
    assert not zero.u_rho.any() and not zero.u_d.any()


def test_plant_contact_kernel_matches_mujoco_calls() -> None:
    """foot_contacts against mj_contactForce / mj_objectVelocity per contact (the formulas of
    QuadrupedScenario.foot_contacts), on a crawl state with its feet loaded and moving."""
    sc = sims.api.scenario_class("quadruped-crawl")(duration=0.5)
    seen: dict[str, object] = {}

    def grab(physics: object) -> bool:
        seen["physics"] = physics
        return True

    sims.runner.run_scenario(sc, on_tick=grab)
    physics = seen["physics"]
    model, data = physics.model, physics.data  # type: ignore[attr-defined]
    fn, util, slip = sc.foot_contacts(physics)  # type: ignore[arg-type]
    want = np.zeros((4, 4))  # fn, tx, ty, slip
    force, vel = np.zeros(6), np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        leg, sign = int(sc._leg_of_geom[c.geom[1]]), 1.0
        if leg < 0:
            leg, sign = int(sc._leg_of_geom[c.geom[0]]), -1.0
        if leg < 0:
            continue
        mujoco.mj_contactForce(model, data, i, force)
        frame = c.frame.reshape(3, 3)
        f, n = sign * (frame.T @ force[:3]), sign * frame[0]
        ft = f - n * (f @ n)
        want[0, leg] += force[0]
        want[1, leg] += ft[0] / np.sqrt(1.0 - n[0] ** 2)
        want[2, leg] += ft[1] / np.sqrt(1.0 - n[1] ** 2)
        g = int(sc.foot_geoms[leg])
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, g, vel, 0)
        vp = vel[3:] + np.cross(vel[:3], c.pos - data.geom_xpos[g])
        want[3, leg] = max(want[3, leg], np.linalg.norm(vp - n * (vp @ n)))
    assert np.sum(want[0] > 0.5) >= 3
    np.testing.assert_allclose(fn, want[0], rtol=1e-12, atol=1e-12)
    use = np.maximum(np.abs(want[1]), np.abs(want[2])) / (sc.mu_plant * np.maximum(want[0], 1e-6))
    np.testing.assert_allclose(util, np.where(want[0] > 1e-6, use, 0.0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(slip, want[3], rtol=1e-8, atol=1e-12)
    # the per-tick log's one call: the same three rows and the support margins
    com, stance = data.subtree_com[1], np.array([True, False, True, True])
    rows, margins = sc._foot_row(physics, com, stance)  # type: ignore[arg-type]
    np.testing.assert_array_equal(rows, np.array([fn, util, slip, fn > 0.5]))
    assert margins[:3] == tuple(stance_margins(com, data.geom_xpos[sc.foot_geoms, :2], stance,
                                               fn > 0.5))
    assert np.isfinite(margins[0]) and margins[2] >= 2
    assert math.isnan(margins[3])  # no q_des: no joint error
    trunk_rpy = pin.rpy.matrixToRpy(data.xmat[1].reshape(3, 3))
    np.testing.assert_array_equal(sc._rpy, trunk_rpy)  # the same call wrote the trunk's rpy
    # the joint error: numpy's norm of q_des - q_joints bit for bit, a list computed aside
    q_joints = data.qpos[sc._q_idx]
    q_des = q_joints + np.linspace(-0.2, 0.3, q_joints.size)
    want = float(np.linalg.norm(q_des - q_joints))
    assert want > 0.1
    assert sc._foot_row(physics, com, stance, q_des)[1][3] == want  # type: ignore[arg-type]
    assert sc._foot_row(physics, com, stance, list(q_des))[1][3] == want  # type: ignore
    with pytest.raises(ValueError, match="differ in length"):
        sc._foot_row(physics, com, stance, q_des[:-1])  # type: ignore[arg-type]


def test_kept_contact_views_are_mujocos_contacts() -> None:
    """The contact field views the log keeps per contact count read what ``data.contact``
    holds at every tick (the same memory), on rough ground where the count changes."""
    sc = sims.api.scenario_class("quadruped-crawl")(duration=0.6, terrain="rough")
    counts: set[int] = set()

    def check(physics: object) -> bool:
        data = physics.data  # type: ignore[attr-defined]
        kept = sc._contact_views.get(data.ncon)
        if kept is not None:
            con = data.contact
            for view, fresh in zip(kept, (con.geom, con.efc_address, con.dim, con.frame,
                                          con.pos), strict=True):
                assert np.shares_memory(view, fresh) or view.size == 0
                np.testing.assert_array_equal(view, fresh)
            counts.add(data.ncon)
        return True

    sims.runner.run_scenario(sc, on_tick=check)
    assert len(counts) >= 2


def test_matrix_to_rpy_is_pinocchios_bit_for_bit() -> None:
    """The foot-row kernel's roll, pitch, yaw against ``pin.rpy.matrixToRpy`` exactly, on
    rotations of every orientation (both of Eigen's yaw branches, Pinocchio's pitch shift)
    and on slightly non-orthonormal ones (MuJoCo's xmat)."""
    rng = np.random.default_rng(7)
    out = np.empty(3)
    flips = 0
    for k in range(3000):
        quat = rng.standard_normal(4)
        quat /= np.linalg.norm(quat)
        R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
        if k % 2:
            R = R + 1e-7 * rng.standard_normal((3, 3))
        R = np.ascontiguousarray(R)
        kernels._matrix_to_rpy(R, out)
        want = pin.rpy.matrixToRpy(R)
        assert out.tobytes() == want.tobytes(), (R, out, want)
        flips += int(R[1, 0] < 0.0)  # (Eigen's yaw shifted by pi, then Pinocchio's back)
    assert 1000 < flips < 2000


def test_crawl_reference_is_the_phase_formulas() -> None:
    """The compiled crawl reference against its definition from the phases, min_jerk and
    bump (exactly: the same operations), before, in and after the plan, on rough ground
    and after re-anchoring shift phases on displaced feet."""
    base0 = np.array([0.0, 0.0, 0.25])
    feet0 = np.array([[0.2, 0.15, 0.02], [0.2, -0.15, 0.02], [-0.2, 0.15, 0.02],
                      [-0.2, -0.15, 0.02]])
    gait = CrawlGait(base0, feet0, np.array([0.01, -0.005]), (0.06, 0.02, 0.1), cycles=2,
                     height_map=lambda x, y: 0.01 * np.sin(7 * x) * np.cos(5 * y))
    rng = np.random.default_rng(3)
    swings = 0
    for t in np.linspace(-0.2, gait.end_time + 0.2, 3001):
        k = gait.phase_index(t)
        if k >= 0 and gait.phases[k].leg < 0 and rng.random() < 0.02:
            gait.anchor(k, feet0 + rng.normal(scale=0.005, size=(4, 3)))
        ph = gait.phases[max(k, 0)]
        base, dbase, leg, tau = ph.base0.tolist(), [0.0] * 4, -1, 0.0
        if k >= 0:
            dur = ph.t1 - ph.t0
            tau = (t - ph.t0) / dur
            s, ds, _ = min_jerk(tau)
            base = [p + s * (q - p) for p, q in zip(ph.base0, ph.base1, strict=True)]
            dbase = [ds / dur * (q - p) for p, q in zip(ph.base0, ph.base1, strict=True)]
            leg = ph.leg if t < ph.t1 else -1
        feet, vel, acc = ph.feet.copy(), np.zeros((4, 3)), np.zeros((4, 3))
        if leg >= 0:
            swings += 1
            s, ds, dds = min_jerk(tau)
            b, db, ddb = bump(tau)
            d = ph.foot1 - ph.feet[leg]
            feet[leg] = ph.feet[leg] + s * d + np.array([0.0, 0.0, ph.height * b])
            vel[leg] = ds / dur * d + np.array([0.0, 0.0, ph.height * db / dur])
            acc[leg] = dds / dur**2 * d + np.array([0.0, 0.0, ph.height * ddb / dur**2])
        ref = gait(float(t))
        np.testing.assert_array_equal(ref.base_pos, base[:3])
        np.testing.assert_array_equal(ref.base_vel, dbase[:3])
        np.testing.assert_array_equal(ref.rpy, [0.0, 0.0, base[3]])
        np.testing.assert_array_equal(ref.rpy_rate, [0.0, 0.0, dbase[3]])
        np.testing.assert_array_equal(ref.feet, feet)
        np.testing.assert_array_equal(ref.feet_vel, vel)
        np.testing.assert_array_equal(ref.feet_acc, acc)
        np.testing.assert_array_equal(ref.stance, np.arange(4) != leg)
    assert swings > 1000
