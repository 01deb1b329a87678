"""The composed whole-body QP (formulations.wbc): tasks and contacts against finite
differences, against today's WholeBodyID, reduced against full, and a user's own task."""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

import solvers
from formulations.wbc import (
    ComTask,
    FrameTask,
    JointLimits,
    MomentumTask,
    PointContact,
    PostureTask,
    SurfaceContact,
    Task,
    TorqueLimits,
    WholeBodyQP,
)
from formulations.wbc.data_views import joint_views
from formulations.wbc.whole_body_qp import FORMULATIONS, WholeBodySolution
from formulations.whole_body_id import WholeBodyID, pd_tasks
from workbench.errors import ProblemError

TALOS = example_robot_data.load("talos").model
SOLO = example_robot_data.load("solo12")
FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
SOLES = ("left_sole_link", "right_sole_link")
HALF_SITTING = TALOS.referenceConfigurations["half_sitting"]


class HeadLevel(Task):
    """A user's task: the head's up axis ``z = R e3`` vertical, ``e = (z_x, z_y)``.

    ``de/dt = (omega x z)_xy``, so ``J = -[z]x J_ang`` (world-aligned) and
    ``drift = (domega_0 x z + omega x (omega x z))_xy``.
    """

    def __init__(self, weight: float = 1.0, kp: float = 0.0, kd: float = 0.0) -> None:
        super().__init__(2, weight, kp, kd)

    def bind(self, model: pin.Model) -> None:
        super().bind(model)
        self.frame_id = model.getFrameId("head_2_link")

    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        lwa = pin.LOCAL_WORLD_ALIGNED
        J = pin.getFrameJacobian(model, data, self.frame_id, lwa)[3:]
        z = data.oMf[self.frame_id].rotation[:, 2]
        w = J @ v
        dw = pin.getFrameClassicalAcceleration(model, data, self.frame_id, lwa).angular
        self.error[:] = z[:2]
        self.jacobian[...] = (-pin.skew(z) @ J)[:2]
        self.rate[:] = np.cross(w, z)[:2]
        self.drift[:] = (np.cross(dw, z) + np.cross(w, np.cross(w, z)))[:2]


def random_state(model: pin.Model, q0: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = pin.integrate(model, q0, rng.normal(scale=0.05, size=model.nv))
    return q, rng.normal(scale=0.5, size=model.nv)


def tasks_of_every_kind() -> list[Task]:
    gains = {"kp": 1.0, "kd": 1.0}  # the built-in tasks fill error and rate only when used
    return [ComTask(**gains), FrameTask("left_sole_link", "pose", **gains),
            FrameTask("arm_left_7_link", "position", **gains),
            FrameTask("torso_2_link", "orientation", **gains),
            PostureTask(q_ref=HALF_SITTING, **gains), MomentumTask("linear", kd=1.0),
            MomentumTask("angular", kd=1.0), HeadLevel(**gains)]


def measured(wb: WholeBodyQP, q: np.ndarray, v: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    wb.update(q, v)
    rows = [(t.error.copy(), t.rate.copy(), t.jacobian @ v, t.drift.copy()) for t in wb.tasks]
    return rows + [(c.jacobian @ v, c.drift.copy()) for c in wb.contacts]


@pytest.mark.parametrize("seed", [0, 1])
def test_every_task_and_contact_jacobian_and_drift_against_finite_differences(seed: int) -> None:
    """Along q(t) = q + t v with v held: de/dt = J v, d(J v)/dt = drift (= dJ v)."""
    q, v = random_state(TALOS, HALF_SITTING, seed)
    tasks = tasks_of_every_kind()
    for t in tasks:
        t.set_reference(position=np.full(t.dim, 0.01))
    contacts = [SurfaceContact("right_sole_link", 0.1, 0.06), PointContact("left_sole_link")]
    wb = WholeBodyQP(TALOS, tasks, contacts)
    eps = 1e-6
    now = measured(wb, q, v)
    plus = measured(wb, pin.integrate(TALOS, q, eps * v), v)
    minus = measured(wb, pin.integrate(TALOS, q, -eps * v), v)
    data = TALOS.createData()
    for i, t in enumerate(tasks):
        e, rate, Jv, drift = now[i]
        np.testing.assert_allclose(Jv, rate, atol=1e-12, err_msg=t.name)
        if isinstance(t, MomentumTask):  # a rate task: h = Ag v itself
            h = pin.computeCentroidalMomentum(TALOS, data, q, v).vector
            np.testing.assert_allclose(rate, h[t._r0 : t._r1], atol=1e-9, err_msg=t.name)
        elif isinstance(t, FrameTask) and t.mode != "position":
            # the orientation's rate is the error's derivative in the tangent space at R
            R = [pin.exp3(x[i][0][-3:]) for x in (minus, plus)]
            np.testing.assert_allclose(pin.log3(R[0].T @ R[1])[None] / (2 * eps),
                                       rate[None, -3:], atol=1e-6, err_msg=t.name)
        else:
            np.testing.assert_allclose((plus[i][0] - minus[i][0]) / (2 * eps), rate, atol=1e-6,
                                       err_msg=t.name)
        fd = (plus[i][2] - minus[i][2]) / (2 * eps)
        np.testing.assert_allclose(fd, drift, atol=1e-5 * max(1.0, np.abs(drift).max()),
                                   err_msg=t.name)
    for j, c in enumerate(contacts):
        k = len(tasks) + j
        fd = (plus[k][0] - minus[k][0]) / (2 * eps)
        np.testing.assert_allclose(fd, now[k][1], atol=1e-5, err_msg=type(c).__name__)


@pytest.mark.parametrize("seed", [0, 1])
def test_contact_rows_are_pinocchios_frame_jacobians_and_accelerations(seed: int) -> None:
    """wb_contacts (one call for all contacts) against getFrameJacobian and
    getFrameClassicalAcceleration / getFrameAcceleration, on frames placed at a turn and
    an offset from their joints (the soles' are translations only)."""
    model = TALOS.copy()
    rng = np.random.default_rng(seed)
    for name, parent in (("tilted_point", "arm_left_7_joint"),
                         ("tilted_sole", "leg_right_6_joint")):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.1, size=3))
        model.addFrame(pin.Frame(name, model.getJointId(parent), placement, pin.OP_FRAME))
    q, v = random_state(model, HALF_SITTING, seed)
    contacts = [PointContact("tilted_point"), SurfaceContact("tilted_sole", 0.1, 0.05),
                PointContact("left_sole_link"), SurfaceContact("right_sole_link", 0.1, 0.05)]
    wb = WholeBodyQP(model, [ComTask()], contacts)
    wb.update(q, v)
    data = model.createData()
    pin.computeAllTerms(model, data, q, v)
    for c in contacts:
        if isinstance(c, SurfaceContact):
            J = pin.getFrameJacobian(model, data, c.frame_id, pin.LOCAL)
            drift = pin.getFrameAcceleration(model, data, c.frame_id, pin.LOCAL).vector
        else:
            J = pin.getFrameJacobian(model, data, c.frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
            drift = pin.getFrameClassicalAcceleration(model, data, c.frame_id,
                                                      pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(c.jacobian, J, atol=1e-12, err_msg=c.frame)
        np.testing.assert_allclose(c.drift, drift, atol=1e-11, err_msg=c.frame)


def test_joint_views_read_what_pinocchios_accessors_read() -> None:
    model = SOLO.model
    data = model.createData()
    views = joint_views(model, data)
    q, v = random_state(model, SOLO.q0, 3)
    pin.forwardKinematics(model, data, q, v, np.ones(model.nv))
    for i in range(model.njoints):
        np.testing.assert_array_equal(views.rotation[i], data.oMi[i].rotation)
        np.testing.assert_array_equal(views.translation[i], data.oMi[i].translation)
        np.testing.assert_array_equal(views.velocity[i], data.v[i].vector)
        np.testing.assert_array_equal(views.acceleration[i], data.a[i].vector)
    assert not views.rotation.flags.writeable
    np.testing.assert_array_equal(views.acceleration_gf[2], data.a_gf[2].vector)


class Zero(Task):
    """A user's task of weight zero: it changes no number of the QP, but (a user's task by
    default) it needs all of computeAllTerms."""

    def __init__(self) -> None:
        super().__init__(1, 0.0)

    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        self.jacobian[...] = 0.0


@pytest.mark.parametrize("robot", ["talos", "solo12"])
def test_light_terms_are_compute_all_terms(robot: str) -> None:
    """With built-in tasks only, crba + nonLinearEffects and wb_terms leave in data what
    computeAllTerms and centerOfMass do (M, nle, J, the joints' placements, velocities
    and accelerations at dv = 0, com, vcom, acom, Jcom), and the QP's numbers are those
    of the all-terms path (a user's task of weight zero switches to it)."""
    model, q0 = (TALOS, HALF_SITTING) if robot == "talos" else (SOLO.model, SOLO.q0)
    frame = "left_sole_link" if robot == "talos" else "FL_FOOT"
    q, v = random_state(model, q0, 7)

    def tasks() -> list[Task]:
        return [ComTask(kp=1.0, kd=2.0), FrameTask(frame, "pose", kp=1.0, kd=1.0),
                PostureTask(q_ref=q0, kp=3.0, kd=1.0)]
    light = WholeBodyQP(model, tasks(), formulation="reduced")
    full = WholeBodyQP(model, [*tasks(), Zero()], formulation="reduced")
    assert light._light and not full._light
    assert not WholeBodyQP(model, [MomentumTask()])._light
    for t in light.tasks[:1] + full.tasks[:1]:
        t.reference[:] = (0.1, -0.2, 0.3)
    light.update(q, v)
    full.update(q, v)
    d, ref = light.data, model.createData()
    pin.computeAllTerms(model, ref, q, v)
    pin.centerOfMass(model, ref, pin.KinematicLevel.ACCELERATION, False)
    np.testing.assert_allclose(np.triu(d.M), np.triu(ref.M), rtol=0, atol=1e-12)
    for name in ("nle", "J", "Jcom"):
        np.testing.assert_allclose(getattr(d, name), getattr(ref, name), rtol=0, atol=1e-12,
                                   err_msg=name)
    for name in ("com", "vcom", "acom"):
        np.testing.assert_allclose(getattr(d, name)[0], getattr(ref, name)[0], rtol=0,
                                   atol=1e-12, err_msg=name)
    for i in range(1, model.njoints):
        np.testing.assert_allclose(d.a[i].vector, ref.a[i].vector, rtol=0, atol=1e-11)
        np.testing.assert_allclose(d.v[i].vector, ref.v[i].vector, rtol=0, atol=1e-13)
        np.testing.assert_allclose(d.oMi[i].homogeneous, ref.oMi[i].homogeneous, atol=1e-14)
    assert np.abs(d.acom[0]).max() > 0.01 and np.abs(d.vcom[0]).max() > 0.01  # not zeros
    for k in ("P", "q", "A", "b"):
        np.testing.assert_allclose(getattr(light.problem, k), getattr(full.problem, k),
                                   rtol=0, atol=1e-9, err_msg=k)


def test_posture_error_is_pinocchios_difference_on_any_joint() -> None:
    """The compiled posture error (vector-space joints) and the pinocchio.difference one
    (a spherical joint) against pinocchio.difference."""
    sphere = pin.Model()
    j = sphere.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    sphere.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    j = sphere.addJoint(j, pin.JointModelSpherical(), pin.SE3.Random(), "ball")
    sphere.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    j = sphere.addJoint(j, pin.JointModelRY(), pin.SE3.Random(), "elbow")
    sphere.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    for model, q0 in ((SOLO.model, SOLO.q0), (sphere, pin.neutral(sphere))):
        q, v = random_state(model, q0, 2)
        post = PostureTask(kp=1.0, q_ref=q0)
        WholeBodyQP(model, [post]).update(q, v)
        np.testing.assert_allclose(post.error, pin.difference(model, q0, q)[6:], atol=1e-15)
        np.testing.assert_array_equal(post.rate, v[6:])
        assert np.abs(post.error).max() > 1e-3


@pytest.mark.parametrize("copier", [copy.deepcopy, lambda o: pickle.loads(pickle.dumps(o))])
@pytest.mark.parametrize("formulation", ["reduced", "projected"])
def test_a_copy_fills_its_own_problem(formulation: str,
                                      copier: Callable[[WholeBodyQP], WholeBodyQP]) -> None:
    """A deep copy or an unpickled QP: its views are of its own data and arrays (a copied
    view is an array of its own), so it gives the original's QP at a new state and takes a
    contact target and a task reference written into the copy."""
    def make() -> WholeBodyQP:
        return WholeBodyQP(SOLO.model, [ComTask(kp=1.0), PostureTask(kp=1.0)],
                           [PointContact(f) for f in FEET], [TorqueLimits(np.full(12, 2.7))],
                           formulation=formulation)
    a = make()
    a.set_active([True, False, True, True])
    a.update(SOLO.q0, np.zeros(18))
    b = copier(a)
    q, v = random_state(SOLO.model, SOLO.q0, 5)
    for wb in (a, b):
        wb.contacts[1].acceleration[:] = (0.0, 0.0, 1.0)
        wb.tasks[0].reference[:] = (0.1, 0.0, 0.3)  # read by the copy's compiled call too
    fa, fb = {k: x.copy() for k, x in a.update(q, v).items()}, b.update(q, v)
    assert set(fa) == set(fb)
    for k in fa:
        np.testing.assert_array_equal(fb[k], fa[k], err_msg=k)
        assert fb[k] is not a.problem.P


def test_a_task_vector_assigned_reaches_the_compiled_call() -> None:
    """``task.reference = x`` writes into the array the compiled call holds: the QP is the
    one of ``task.reference[:] = x``, and differs from the reference's default."""
    q, v = random_state(SOLO.model, SOLO.q0, 4)
    qps = []
    for how in ("default", "assign", "in place"):
        com = ComTask(kp=10.0)
        wb = WholeBodyQP(SOLO.model, [com, PostureTask(kp=1.0)], [PointContact(f) for f in FEET])
        if how == "assign":
            com.reference = np.array([0.1, -0.1, 0.3])
            com.weight = 2.0
        elif how == "in place":
            com.reference[:] = (0.1, -0.1, 0.3)
            com.weight[:] = 2.0
        wb.update(q, v)
        qps.append(wb.problem.q.copy())
    np.testing.assert_array_equal(qps[1], qps[2])
    assert np.abs(qps[1] - qps[0]).max() > 1e-3


def old_and_composed(seed: int, stance: tuple[bool, ...],
                     formulation: str = "reduced") -> tuple[np.ndarray, np.ndarray]:
    """Today's WholeBodyID and the same tasks composed; their torques on daqp."""
    model, tau_max = SOLO.model, np.full(12, 2.5)
    q, v = random_state(model, SOLO.q0, seed)
    old = WholeBodyID(model, FEET, mu=0.6, fz_min=0.5, torque_limits=tau_max)
    old.update(q, v, old.zero_tasks(), np.array(stance))
    swing = np.array([old.data.oMf[f].translation + (0.0, 0.0, 0.05) for f in old.frame_ids])
    ref = pd_tasks(old, q, v, old.data.com[0] + (0.01, -0.005, 0.0), np.eye(3), SOLO.q0, swing)
    old.update(q, v, ref, np.array(stance))
    w = old.w
    com, ori = ComTask(w.com), FrameTask("root_joint", "orientation", w.orientation)
    post = PostureTask(w.posture)
    contacts = [PointContact(f, 0.6, fz_min=0.5, fz_max=1e3, swing_weight=w.swing,
                             force_weight=w.force) for f in FEET]
    new = WholeBodyQP(model, [com, ori, post], contacts, [TorqueLimits(tau_max)], reg=w.reg,
                      formulation=formulation)
    new.set_active(stance)
    com.acceleration[:], ori.acceleration[:] = ref.com, ref.orientation
    post.acceleration[:] = ref.posture
    for c, a in zip(contacts, ref.swing, strict=True):
        c.acceleration[:] = a
    new.update(q, v)
    taus = []
    for wb in (old, new):
        backend = solvers.get_backend("daqp", settings="high")
        backend.setup(wb.problem)
        sol = backend.solve()
        assert sol.found
        taus.append(wb.command(sol.x).tau)
    return taus[0], taus[1]


STANCES = [(True,) * 4, (True, False, True, True), (False, True, True, False)]


@pytest.mark.parametrize("formulation", ["reduced", "projected"])
@pytest.mark.parametrize("stance", STANCES)
@pytest.mark.parametrize("seed", [0, 1])
def test_composed_qp_gives_todays_whole_body_id_torques(seed: int, stance: tuple[bool],
                                                        formulation: str) -> None:
    old, new = old_and_composed(seed, stance, formulation)
    np.testing.assert_allclose(new, old, atol=1e-6)
    assert np.abs(old).max() > 0.1  # torques, not zeros


def solve(wb: WholeBodyQP, backend: str = "daqp") -> solvers.Solution:
    b = solvers.get_backend(backend, settings="high")
    b.setup(wb.problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


def talos_problem(formulation: str, tau_max: np.ndarray, seed: int = 0) -> WholeBodyQP:
    q, v = random_state(TALOS, HALF_SITTING, seed)
    com = ComTask(1.0, kp=30.0, kd=11.0)
    com.set_reference(acceleration=[0.3, 1.5, -0.5])
    post = PostureTask(1e-2, kp=10.0, kd=6.0, q_ref=HALF_SITTING)
    soles = [SurfaceContact(f, 0.1, 0.062, mu=0.3, force_weight=1e-7) for f in SOLES]
    wb = WholeBodyQP(TALOS, [com, post, HeadLevel(0.1, kp=10.0)], soles, [TorqueLimits(tau_max)],
                     formulation=formulation, torque_weight=1e-6)
    wb.update(q, v)
    return wb


@pytest.mark.parametrize("backend", ["daqp", "quadprog"])
def test_reduced_and_full_formulations_give_the_same_torques(backend: str) -> None:
    tau_max = TALOS.effortLimit[6:].copy()
    unlimited = talos_problem("reduced", tau_max * 100)
    tau_free = unlimited.command(solve(unlimited, backend).x).tau
    tau_max = np.maximum(0.5 * np.abs(tau_free), 1.0)  # some limits bind
    red, full = talos_problem("reduced", tau_max), talos_problem("full", tau_max)
    assert full.problem.P.shape[0] == red.problem.P.shape[0] + TALOS.nv - 6
    a, b = red.command(solve(red, backend).x), full.command(solve(full, backend).x)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-6 * np.abs(a.tau).max())
    np.testing.assert_allclose(a.dv, b.dv, atol=1e-6 * np.abs(a.dv).max())
    assert np.isclose(np.abs(a.tau) / tau_max, 1.0, atol=1e-6).sum() >= 2  # limits active
    assert (np.abs(a.tau) <= tau_max + 1e-6).all()
    proj = talos_problem("projected", tau_max)
    assert proj.problem.P.shape == (TALOS.nv - 6,) * 2 and proj.problem.A is None
    c = proj.command(solve(proj, backend).x)
    np.testing.assert_allclose(c.tau, a.tau, atol=1e-6 * np.abs(a.tau).max())
    np.testing.assert_allclose(c.dv, a.dv, atol=1e-6 * np.abs(a.dv).max())
    for f, g in zip(c.forces, a.forces, strict=True):
        np.testing.assert_allclose(f, g, atol=1e-5 * np.abs(g).max())


def test_projected_picks_its_columns_again_where_they_went_singular() -> None:
    """Solved for the base and the arms (the soles' rows vanish there: E[:, dep] is
    singular), the projection picks the legs again and gives the same torques."""
    wb = talos_problem("projected", TALOS.effortLimit[6:].copy())
    good = wb.command(solve(wb).x).tau
    arms = [TALOS.joints[TALOS.getJointId(f"arm_{s}_{i}_joint")].idx_v
            for s in ("left", "right") for i in range(1, 7)]
    rigid, dep = wb._proj.rigid, np.array(list(range(6)) + arms)  # (rigid, dep, free, fvar)
    free = np.setdiff1d(np.arange(TALOS.nv), dep)
    wb._proj.idx[:] = np.concatenate([rigid, dep, free, wb._proj.fvar])
    q, v = wb._state
    wb.update(q, v)
    dep = wb._proj.idx[rigid.size : 2 * rigid.size + 6]
    assert set(dep) >= set(range(6)) and not set(dep) & set(arms)
    np.testing.assert_allclose(wb.command(solve(wb).x).tau, good, atol=1e-6 * np.abs(good).max())


def soft_corner_problem(formulation: str) -> WholeBodyQP:
    """Talos on its soles' 8 corners, soft (the walking controller's contacts)."""
    model, corners = TALOS.copy(), []
    for sole in SOLES:
        frame = model.frames[model.getFrameId(sole)]
        for x, y in ((0.1, 0.06), (0.1, -0.06), (-0.1, 0.06), (-0.1, -0.06)):
            place = frame.placement * pin.SE3(np.eye(3), np.array([x, y, 0.0]))
            corners.append(f"{sole}_{x}_{y}")
            model.addFrame(pin.Frame(corners[-1], frame.parentJoint, place, pin.OP_FRAME))
    com = ComTask(1.0, kp=30.0, kd=11.0)
    com.set_reference(acceleration=[0.3, 1.5, -0.5])
    post = PostureTask(1e-2, kp=10.0, kd=6.0, q_ref=HALF_SITTING)
    contacts = [PointContact(c, mu=0.3, soft_weight=1e2, force_weight=1e-5) for c in corners]
    return WholeBodyQP(model, [com, post], contacts, [TorqueLimits(model.effortLimit[6:])],
                       formulation=formulation)


@pytest.mark.parametrize("swing", [(), (4, 5, 6, 7)])
def test_projected_takes_soft_contacts_with_the_reduced_optimum(swing: tuple[int, ...]) -> None:
    """A soft contact's slack eliminated by its own row, its forces kept in y (fixed at
    zero while inactive): the reduced formulation's torques, accelerations and forces, on
    Talos' 8 soft sole corners in double and single support, with a swing target."""
    q, v = random_state(TALOS, HALF_SITTING, 4)
    cmds = []
    for formulation in ("reduced", "projected"):
        wb = soft_corner_problem(formulation)
        wb.set_active([i not in swing for i in range(8)])
        for i in swing:
            wb.contacts[i].acceleration[:] = (0.0, 0.0, 0.5)
        wb.update(q, v)
        cmds.append(wb.command(solve(wb).x))
    a, c = cmds
    assert wb.problem.P.shape == (32 + 24, 32 + 24)
    np.testing.assert_allclose(c.tau, a.tau, atol=1e-6 * np.abs(a.tau).max())
    np.testing.assert_allclose(c.dv, a.dv, atol=1e-6 * np.abs(a.dv).max())
    for i, (f, g) in enumerate(zip(c.forces, a.forces, strict=True)):
        np.testing.assert_allclose(f, g, atol=1e-5 * np.abs(g).max() + 1e-9)
        assert (i in swing) == (not f.any())


def test_projected_switches_contacts_by_bounds_and_keeps_its_shapes() -> None:
    """A swing foot's forces leave y, its accelerations join it: the same arrays, the
    swing force zero, the stance forces above fz_min, WholeBodyID's torques (above)."""
    wb = WholeBodyQP(SOLO.model, [ComTask()], [PointContact(f, fz_min=0.5) for f in FEET],
                     [TorqueLimits(np.full(12, 2.7))], formulation="projected")
    arrays = {k: getattr(wb.problem, k) for k in ("P", "q", "G", "h", "lb", "ub")}
    assert np.isfinite(wb.problem.lb).sum() == 4  # the four normal forces
    fields = wb.update(SOLO.q0, np.zeros(18), active=[True, False, True, True])
    assert set(fields) == {"P", "q", "G", "h", "lb", "ub"}
    assert np.isfinite(wb.problem.lb).sum() == 3
    assert set(wb.update(SOLO.q0, np.zeros(18))) == {"P", "q", "G", "h"}
    for k, a in arrays.items():
        assert getattr(wb.problem, k) is a
    cmd = wb.command(solve(wb).x)
    assert np.all(cmd.forces[1] == 0.0)
    assert min(cmd.forces[i][2] for i in (0, 2, 3)) >= 0.5 - 1e-7


@pytest.mark.parametrize("formulation", ["reduced", "projected"])
def test_a_command_owns_its_arrays_and_its_forces_index_like_a_list(formulation: str) -> None:
    """The forces are views of the command's own array, made on access: indexing, slicing,
    iteration and numpy give each contact's force; the next command writes none of them."""
    wb = WholeBodyQP(SOLO.model, [ComTask(kp=10.0), PostureTask()],
                     [PointContact(f) for f in FEET], [TorqueLimits(np.full(12, 2.7))],
                     formulation=formulation)
    wb.update(SOLO.q0, np.zeros(18))
    a = wb.command(solve(wb).x)
    kept = [a.tau.copy(), a.dv.copy(), np.array(a.forces)]
    assert kept[2].shape == (4, 3) and len(a.forces) == 4 and kept[2][:, 2].min() > 1.0
    for i, f in enumerate(a.forces):
        np.testing.assert_array_equal(f, a.forces[i])
        np.testing.assert_array_equal(a.forces[i - 4], f)
    np.testing.assert_array_equal(np.array(a.forces[1:3]), kept[2][1:3])
    with pytest.raises(IndexError):
        a.forces[4]
    q, v = random_state(SOLO.model, SOLO.q0, 6)
    wb.update(q, v)
    b = wb.command(solve(wb).x)
    assert np.abs(b.tau - kept[0]).max() > 1e-3  # a new command ...
    for x, y in zip((a.tau, a.dv, np.array(a.forces)), kept, strict=True):
        np.testing.assert_array_equal(x, y)  # ... the first one's arrays untouched


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_torques_are_the_commands_and_check_their_output(formulation: str) -> None:
    """``torques(x, out)`` writes ``command(x).tau`` bit for bit into ``out`` (also from a
    strided solution); an ``out`` of the wrong shape or type is refused by name."""
    kw = {"torque_weight": 1e-4} if formulation == "full" else {}
    wb = WholeBodyQP(SOLO.model, [ComTask(kp=10.0), PostureTask()],
                     [PointContact(f) for f in FEET], [TorqueLimits(np.full(12, 2.7))],
                     formulation=formulation, **kw)
    q, v = random_state(SOLO.model, SOLO.q0, 3)
    wb.update(q, v)
    x = solve(wb).x
    out = np.full(12, np.nan)
    assert wb.torques(x, out) is out
    tau = wb.command(x).tau
    assert np.abs(tau).max() > 0.1
    np.testing.assert_array_equal(out, tau)
    strided = np.repeat(x, 2)[::2]
    np.testing.assert_array_equal(wb.torques(strided, np.zeros(12)), tau)
    for bad in (np.zeros(11), np.zeros(12, dtype=np.float32), np.zeros(24)[::2], [0.0] * 12):
        with pytest.raises(ProblemError, match="out must be"):
            wb.torques(x, bad)  # type: ignore[arg-type]


def test_momentum_tasks_compiled_call_is_compute_then_add_cost() -> None:
    """The attached MomentumTask (one compiled call on views of Data's ``Ag``, ``hg``,
    ``dhg``) adds to P and q what ``compute`` then ``add_cost`` add, bit for bit, at two
    states (the views follow Data)."""
    for part in ("angular", "both"):
        task = MomentumTask(part, weight=2.0, kd=3.0)
        wb = WholeBodyQP(TALOS, [ComTask(), task], [SurfaceContact(f, 0.1, 0.06) for f in SOLES])
        model, data = wb.model, wb.data
        for seed in (0, 1):
            q, v = random_state(TALOS, HALF_SITTING, seed)
            wb.dynamics(q, v)
            P, qv = np.zeros((TALOS.nv,) * 2), np.zeros(TALOS.nv)
            task.attach(model, data, P, qv)(q, v)
            P2, q2 = np.zeros_like(P), np.zeros_like(qv)
            task.compute(model, data, q, v)
            task.add_cost(P2, q2)
            assert np.abs(P).max() > 1e-3 and np.abs(qv).max() > 1e-3
            np.testing.assert_array_equal(P, P2)
            np.testing.assert_array_equal(qv, q2)


@pytest.mark.parametrize(("robot", "frame"), [("talos", 1), ("solo12", 1),
                                             ("talos", "arm_left_4_joint")])
def test_joint_frame_orientation_tasks_compiled_call_is_pinocchios(robot: str,
                                                                   frame: int | str) -> None:
    """The attached orientation task of a frame at its joint's origin (the free flyer's, an
    arm joint's) without gains (one compiled call) adds to P and q what ``compute``
    (Pinocchio's getFrameJacobian and getFrameAcceleration) then ``add_cost`` add, bit
    for bit, and leaves ``data.oMf`` as Pinocchio does, at two states; with ``kd`` set it
    is the generic path."""
    model, q0 = (TALOS, HALF_SITTING) if robot == "talos" else (SOLO.model, SOLO.q0)
    name = model.frames[frame].name if isinstance(frame, int) else frame
    task = FrameTask(name, "orientation", weight=[1.0, 2.0, 3.0])
    task.set_reference(acceleration=[0.5, -1.0, 2.0])  # (the base's drift is zero)
    wb = WholeBodyQP(model, [ComTask(), task], [])
    data, fid = wb.data, model.getFrameId(name)
    assert model.frames[fid].placement == pin.SE3.Identity()  # (the compiled call's case)
    for seed, kd in ((0, 0.0), (1, 0.0), (2, 5.0)):
        task.kd = kd
        q, v = random_state(model, q0, seed)
        wb.dynamics(q, v)
        P, qv = np.zeros((model.nv,) * 2), np.zeros(model.nv)
        task.attach(model, data, P, qv)(q, v)
        oMf, drift = data.oMf[fid].copy(), task.drift.copy()
        P2, q2 = np.zeros_like(P), np.zeros_like(qv)
        task.compute(model, data, q, v)
        task.add_cost(P2, q2)
        assert np.abs(P).max() > 0.5 and np.abs(qv).max() > 1e-3
        np.testing.assert_array_equal(P, P2)
        np.testing.assert_array_equal(qv, q2)
        np.testing.assert_array_equal(drift, task.drift)
        assert oMf == data.oMf[fid] and oMf != pin.SE3.Identity()
        assert (np.abs(drift).max() > 1e-3) == (frame != 1)


def test_sole_wrenches_stay_in_the_contact_wrench_cone_and_the_dynamics_hold() -> None:
    wb = talos_problem("reduced", TALOS.effortLimit[6:] * 100)
    cmd = wb.command(solve(wb).x)
    data = TALOS.createData()
    q, v = wb._state
    fext = [pin.Force.Zero() for _ in range(TALOS.njoints)]
    for c, w in zip(wb.contacts, cmd.forces, strict=True):
        assert (c.friction_rows() @ w <= 1e-7).all()
        frame = TALOS.frames[c.frame_id]
        fext[frame.parentJoint] += frame.placement.act(pin.Force(w))
    tau = np.concatenate([np.zeros(6), cmd.tau])
    np.testing.assert_allclose(pin.aba(TALOS, data, q, v, tau, fext), cmd.dv, atol=1e-6)


def test_wrench_cone_is_what_four_corner_pyramids_can_exert() -> None:
    """Random corner forces in their pyramids sum to wrenches inside the cone (it is not
    too small), and the cone's extreme yaw torque is reached by corner forces."""
    X, Y, mu = 0.1, 0.062, 0.3
    U = SurfaceContact("x", X, Y, mu=mu).friction_rows()
    rng = np.random.default_rng(0)
    corners = [(X, Y), (X, -Y), (-X, Y), (-X, -Y)]
    for _ in range(500):
        w = np.zeros(6)
        for px, py in corners:
            fz = rng.uniform(0, 100)
            f = np.array([rng.uniform(-mu, mu) * fz, rng.uniform(-mu, mu) * fz, fz])
            w[:3] += f
            w[3:] += np.cross([px, py, 0.0], f)
        assert (U @ w <= 1e-9 * np.abs(w).max()).all()
    # the cone's largest yaw torque at fz = 1, mu (X + Y), is on its boundary and exerted
    # by corner forces mu fz along (-y, x) at each corner (pyramid vertices)
    w = np.zeros(6)
    for px, py in corners:
        f = np.array([-np.sign(py) * mu * 0.25, np.sign(px) * mu * 0.25, 0.25])
        w[:3] += f
        w[3:] += np.cross([px, py, 0.0], f)
    np.testing.assert_allclose(w, [0, 0, 1, 0, 0, mu * (X + Y)], atol=1e-12)
    assert np.isclose((U @ w).max(), 0.0, atol=1e-12)


def test_user_task_keeps_the_head_level() -> None:
    """The head starts tilted (the torso bent); with the user's task added the head
    comes back level, without it the tilt stays (a weak posture task only)."""
    q0 = HALF_SITTING.copy()
    jid = TALOS.getJointId("torso_2_joint")
    q0[TALOS.joints[jid].idx_q] += 0.15  # torso pitch
    tilt = {}
    for with_task in (False, True):
        com = ComTask(1.0, kp=30.0, kd=11.0)
        tasks: list[Task] = [com, PostureTask(1e-4, kp=1.0, kd=2.0, q_ref=q0)]
        if with_task:
            tasks.append(HeadLevel(1.0, kp=100.0, kd=20.0))
        soles = [SurfaceContact(f, 0.1, 0.062, mu=0.3, force_weight=1e-7) for f in SOLES]
        wb = WholeBodyQP(TALOS, tasks, soles, [TorqueLimits()])
        q, v, dt = q0.copy(), np.zeros(TALOS.nv), 1e-3
        wb.update(q, v)
        com.set_reference(position=wb.data.com[0])
        backend = solvers.get_backend("daqp", settings="mid")
        backend.setup(wb.problem)
        for _ in range(800):
            backend.update(**wb.update(q, v))
            sol = backend.solve()
            assert sol.found
            dv = wb.command(sol.x).dv
            v = v + dt * dv
            q = pin.integrate(TALOS, q, dt * v)
        data = TALOS.createData()
        pin.framesForwardKinematics(TALOS, data, q)
        z = data.oMf[TALOS.getFrameId("head_2_link")].rotation[:, 2]
        tilt[with_task] = float(np.linalg.norm(z[:2]))
    assert tilt[False] > 0.1  # the torso's tilt is kept
    assert tilt[True] < 0.2 * tilt[False]


def test_contact_switch_changes_bounds_not_shapes() -> None:
    contacts = [PointContact(f, fz_min=0.5) for f in FEET]
    wb = WholeBodyQP(SOLO.model, [ComTask()], contacts, [TorqueLimits(np.full(12, 2.7))])
    arrays = {k: getattr(wb.problem, k) for k in ("P", "q", "G", "h", "A", "b", "lb", "ub")}
    fields = wb.update(SOLO.q0, np.zeros(18), active=[True, False, True, True])
    assert {"lb", "ub"} <= set(fields)
    assert set(wb.update(SOLO.q0, np.zeros(18))) == {"P", "q", "A", "b", "G", "h"}
    for k, a in arrays.items():
        assert getattr(wb.problem, k) is a  # the same arrays, refilled
    cmd = wb.command(solve(wb).x)
    np.testing.assert_allclose(cmd.forces[1], 0.0, atol=1e-12)
    assert min(cmd.forces[i][2] for i in (0, 2, 3)) >= 0.5 - 1e-7


def test_joint_limits_hold_one_step_ahead() -> None:
    model, dt = SOLO.model, 1e-3
    q, v = SOLO.q0.copy(), np.zeros(model.nv)
    q_max = q[7:] + 0.0016  # every joint 1.6 mrad below its upper limit, moving up
    v[6:] = 1.5
    post = PostureTask(1.0, q_ref=q)
    lim = JointLimits(dt, q_min=q[7:] - 1.0, q_max=q_max, v_max=np.full(12, 2.0))
    wb = WholeBodyQP(model, [post], [PointContact(f, fz_min=0.1) for f in FEET], [lim])
    post.set_reference(acceleration=np.full(12, 1e3))  # pushes every joint up
    wb.update(q, v)
    dv = wb.command(solve(wb).x).dv[6:]
    q_next = q[7:] + v[6:] * dt + 0.5 * dv * dt**2
    assert (q_next <= q_max + 1e-9).all()
    assert (np.abs(v[6:] + dv * dt) <= 2.0 + 1e-9).all()
    assert np.isclose(q_next, q_max, atol=1e-9).any()  # a bound is active


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(ProblemError, match="unknown contact frame 'NOPE'"):
        WholeBodyQP(SOLO.model, [], [PointContact("NOPE")])
    with pytest.raises(ProblemError, match="unknown frame 'NOPE'"):
        WholeBodyQP(SOLO.model, [FrameTask("NOPE")])
    with pytest.raises(ProblemError, match="needs torque_weight > 0"):
        WholeBodyQP(SOLO.model, [ComTask()], formulation="full")
    with pytest.raises(ProblemError, match="unknown formulation 'half'"):
        WholeBodyQP(SOLO.model, [ComTask()], formulation="half")
    with pytest.raises(ProblemError, match="no JointLimits"):
        WholeBodyQP(SOLO.model, [], [PointContact("FL_FOOT")], [JointLimits(1e-3)],
                    formulation="projected")
    stretched = WholeBodyQP(SOLO.model, [ComTask()], [PointContact(f) for f in FEET],
                            formulation="projected")  # built at the neutral configuration
    with pytest.raises(ProblemError, match="rows are dependent"):
        stretched.update(pin.neutral(SOLO.model), np.zeros(18))  # straight legs
    with pytest.raises(ProblemError, match="no cvxpy form"):
        WholeBodyQP(SOLO.model, [], [PointContact("FL_FOOT")],
                    formulation="projected").cvxpy_form()
    with pytest.raises(ProblemError, match="unknown FrameTask mode 'twist'"):
        FrameTask("FL_FOOT", "twist")
    with pytest.raises(ProblemError, match="first joint must be a free-flyer"):
        WholeBodyQP(example_robot_data.load("ur5").model)
    wb = WholeBodyQP(SOLO.model, [ComTask()], [PointContact(f) for f in FEET])
    with pytest.raises(ProblemError, match="active has 3 flags; expected 4"):
        wb.set_active([True] * 3)
    with pytest.raises(ProblemError, match=r"q has shape \(3,\)"):
        wb.update(np.zeros(3), np.zeros(18))
    wb.update(SOLO.q0, np.zeros(18))
    before = {k: np.array(getattr(wb.problem, k)) for k in ("P", "q", "A", "b")}
    for name, q, v in (("q", np.r_[SOLO.q0[:-1], np.nan], np.zeros(18)),
                       ("v", SOLO.q0, np.r_[np.zeros(17), np.inf])):
        with pytest.raises(ProblemError, match=f"{name} has a non-finite entry"):
            wb.update(q, v)
    for k, a in before.items():  # the QP as it was
        np.testing.assert_array_equal(getattr(wb.problem, k), a, err_msg=k)
    strided = np.zeros((19, 2))
    strided[:, 0] = SOLO.q0
    wb.update(strided[:, 0], np.zeros(36)[::2])  # strided views: the compiled calls take copies
    for k, a in before.items():
        np.testing.assert_array_equal(getattr(wb.problem, k), a, err_msg=k)


@pytest.mark.parametrize("formulation", ["reduced", "full", "projected"])
def test_update_refills_the_same_problem_at_the_same_state(formulation: str) -> None:
    """Nothing accumulates from tick to tick (every block is rewritten or constant)."""
    wb = talos_problem(formulation, TALOS.effortLimit[6:].copy())
    fields = ("P", "q", "G", "h") + (() if wb.problem.A is None else ("A", "b"))
    first = {k: np.array(getattr(wb.problem, k)) for k in fields}
    q, v = wb._state
    for _ in range(3):
        wb.update(q, v)
    for k, a in first.items():
        np.testing.assert_array_equal(getattr(wb.problem, k), a, err_msg=k)
    wb.assemble()  # again without dynamics: the tasks' costs start again, not add up
    for k, a in first.items():
        np.testing.assert_array_equal(getattr(wb.problem, k), a, err_msg=k)


def test_sole_contacts_hold_talos_in_the_plant() -> None:
    """Talos on one rigid 6-D contact per sole (``contacts="soles"``), MuJoCo's corner
    spheres under it: standing 1 s, the plant's centre of pressure stays inside the soles
    (the wrench cone's CoP rows hold in the plant) and the sole sensors agree with it."""
    import sims

    res = sims.run("humanoid-walk", controller="qp", duration=1.0, robot="talos", n_steps=2,
                   contacts="soles")
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["zmp_outside_fraction"] == 0.0 and m["min_support_margin"] > 0.02
    assert m["rms_zmp_check"] < 1e-3


@pytest.mark.parametrize("formulation", ["reduced", "full"])
def test_cvxpy_form_reaches_the_same_optimum(formulation: str) -> None:
    wb = talos_problem(formulation, np.maximum(0.5 * np.abs(TALOS.effortLimit[6:]), 1.0))
    wb.set_active([True, False])
    wb.contacts[1].acceleration[:] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]  # lift the swing sole
    wb.track_forces(np.tile([5.0, -3.0, 400.0, 1.0, 2.0, 0.5], 2), 1e-7)  # cvxpy's term too
    q, v = wb._state
    wb.update(q, v)
    form = wb.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    a, b = wb.command(solve(wb).x), wb.command(np.asarray(form.x.value))
    scale = np.abs(a.tau).max()
    np.testing.assert_allclose(b.tau, a.tau, atol=1e-4 * scale)
    np.testing.assert_allclose(b.dv, a.dv, atol=1e-4 * np.abs(a.dv).max())


def tracking_problem(formulation: str, weight: float, f_ref: np.ndarray) -> WholeBodySolution:
    """Solo12 in three-leg stance, weak tasks, the force regularisation ``w_f = 1`` and
    ``track_forces(f_ref, weight)``: the solution on daqp."""
    q, v = random_state(SOLO.model, SOLO.q0, 3)
    tasks = [ComTask(1e-6, kp=10.0, kd=5.0), PostureTask(1e-7, kp=10.0, kd=5.0, q_ref=SOLO.q0)]
    contacts = [PointContact(f, 0.8, fz_min=0.0, fz_max=1e3, force_weight=1.0) for f in FEET]
    wb = WholeBodyQP(SOLO.model, tasks, contacts, [TorqueLimits(np.full(12, 50.0))],
                     formulation=formulation, torque_weight=1e-6)
    wb.set_active([True, False, True, True])
    wb.track_forces(f_ref, weight)
    wb.update(q, v)
    return wb.command(solve(wb).x)


def test_track_forces_gives_one_optimum_in_every_formulation_and_pulls_the_forces() -> None:
    """``-weight f_ref' f`` in the linear term: the reduced, full and projected forms give
    the same torques and forces; the forces go to ``weight / w_f * f_ref`` (the tasks are
    weak, the reference inside the pyramids), the swing foot's reference is ignored."""
    f_ref = np.array([[1.0, -0.5, 8.0], [3.0, 3.0, 30.0], [-1.0, 0.5, 9.0], [0.5, 0.0, 10.0]])
    sols = {fm: tracking_problem(fm, 1.0, f_ref.ravel()) for fm in FORMULATIONS}
    red = sols["reduced"]
    for fm in ("full", "projected"):
        np.testing.assert_allclose(sols[fm].tau, red.tau, atol=1e-6 * np.abs(red.tau).max())
        np.testing.assert_allclose(np.array(sols[fm].forces), np.array(red.forces), atol=1e-5)
    forces = np.array(red.forces)
    assert not forces[1].any()  # the swing foot: zero whatever its reference
    stance = [0, 2, 3]
    np.testing.assert_allclose(forces[stance], f_ref[stance], atol=0.05)
    half = np.array(tracking_problem("projected", 0.5, f_ref.ravel()).forces)
    np.testing.assert_allclose(half[stance], 0.5 * f_ref[stance], atol=0.05)
    none = np.array(tracking_problem("projected", 0.0, f_ref.ravel()).forces)
    assert np.abs(none[stance] - f_ref[stance]).max() > 1.0  # without the term: elsewhere


def test_track_forces_rejects_bad_input() -> None:
    wb = WholeBodyQP(SOLO.model, [ComTask()], [PointContact(f) for f in FEET])
    with pytest.raises(ProblemError, match=r"f_ref has shape \(3,\)"):
        wb.track_forces(np.zeros(3), 1.0)
    with pytest.raises(ProblemError, match="weight has negative entries"):
        wb.track_forces(np.zeros(12), -1.0)
    with pytest.raises(ProblemError, match="weight"):
        wb.track_forces(np.zeros(12), np.ones(5))
    with pytest.raises(ProblemError, match="f_ref has a non-finite entry"):
        wb.track_forces(np.full(12, np.nan), 1.0)  # the scalar-weight fast path too
    with pytest.raises(ProblemError, match="weight"):
        wb.track_forces(np.zeros(12), float("nan"))
