"""Whole-body inverse dynamics: torques reproduce accelerations, rigid contacts, Jacobians vs FD."""

from __future__ import annotations

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
from conftest import found_or_honest_miss

import solvers
from formulations.whole_body_id import TaskWeights, WholeBodyID, pd_tasks
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
ROBOT = example_robot_data.load("solo12")
MODEL = ROBOT.model
FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
TAU_MAX = np.full(12, 2.5)


def perturbed_state(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = pin.integrate(MODEL, ROBOT.q0, rng.normal(scale=0.05, size=MODEL.nv))
    v = rng.normal(scale=0.3, size=MODEL.nv)
    return q, v


def solved(wb: WholeBodyID, backend: str = "daqp"):
    b = solvers.get_backend(backend, settings="mid")
    b.setup(wb.problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


def setup(seed: int, stance=(True, True, True, True)):
    q, v = perturbed_state(seed)
    wb = WholeBodyID(MODEL, FEET, mu=0.6, fz_min=0.5, torque_limits=TAU_MAX)
    wb.update(q, v, wb.zero_tasks(), np.array(stance))
    com = wb.data.com[0].copy()
    swing_ref = np.array([wb.data.oMf[f].translation + (0.0, 0.0, 0.05) for f in wb.frame_ids])
    tasks = pd_tasks(wb, q, v, com + (0.01, -0.005, 0.0), np.eye(3), ROBOT.q0, swing_ref)
    wb.update(q, v, tasks, np.array(stance))
    return wb, q, v, tasks


def external_forces(wb: WholeBodyID, q: np.ndarray, forces: np.ndarray) -> list:
    """Contact forces (world frame, at the contact points) as joint-frame spatial forces."""
    data = MODEL.createData()
    pin.framesForwardKinematics(MODEL, data, q)
    fext = [pin.Force.Zero() for _ in range(MODEL.njoints)]
    for fid, f in zip(wb.frame_ids, forces, strict=True):
        frame = MODEL.frames[fid]
        local = pin.Force(data.oMf[fid].rotation.T @ f, np.zeros(3))
        fext[frame.parentJoint] += frame.placement.act(local)
    return fext


@pytest.mark.parametrize("stance", [(True, True, True, True), (True, False, False, True)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_torques_reproduce_accelerations_through_aba(seed, stance):
    wb, q, v, _ = setup(seed, stance)
    cmd = wb.command(solved(wb).x)
    tau_full = np.concatenate([np.zeros(6), cmd.tau])
    vdot = pin.aba(MODEL, MODEL.createData(), q, v, tau_full, external_forces(wb, q, cmd.forces))
    np.testing.assert_allclose(vdot, cmd.vdot, atol=1e-6 * max(1.0, np.abs(cmd.vdot).max()))
    assert np.all(np.abs(cmd.tau) <= TAU_MAX + 1e-6)


@pytest.mark.parametrize("stance", [(True, True, True, True), (True, False, False, True)])
def test_stance_contacts_do_not_accelerate_and_forces_stay_in_pyramids(stance):
    wb, q, v, tasks = setup(3, stance)
    cmd = wb.command(solved(wb).x)
    data = MODEL.createData()
    pin.forwardKinematics(MODEL, data, q, v, cmd.vdot)
    for i, fid in enumerate(wb.frame_ids):
        acc = pin.getFrameClassicalAcceleration(MODEL, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(acc, cmd.contact_acc[i], atol=1e-6)
        f = cmd.forces[i]
        if stance[i]:
            np.testing.assert_allclose(acc, 0.0, atol=1e-6)
            assert abs(f[0]) <= 0.6 * f[2] + 1e-6 and abs(f[1]) <= 0.6 * f[2] + 1e-6
            assert f[2] >= 0.5 - 1e-6
        else:
            np.testing.assert_allclose(f, 0.0, atol=1e-9)
            # a swing foot follows its task: it is the least-squares target where feasible
            assert np.linalg.norm(acc - tasks.swing[i]) < np.linalg.norm(tasks.swing[i])


def test_com_and_orientation_tasks_are_met_when_feasible():
    q, v = perturbed_state(4)
    wb = WholeBodyID(MODEL, FEET, torque_limits=TAU_MAX, weights=TaskWeights(posture=0.0))
    tasks = wb.zero_tasks()._replace(
        com=np.array([0.2, -0.1, 0.3]), orientation=np.array([0.5, 0, 0])
    )
    wb.update(q, v, tasks, np.ones(4, dtype=bool))
    cmd = wb.command(solved(wb).x)
    d = MODEL.createData()
    pin.centerOfMass(MODEL, d, q, v, cmd.vdot)
    np.testing.assert_allclose(
        d.acom[0], tasks.com, atol=5e-3
    )  # the force regularisation biases it
    np.testing.assert_allclose(cmd.vdot[3:6], tasks.orientation, atol=5e-3)


def test_jacobians_and_drift_against_finite_differences():
    wb, q, v, _ = setup(5)
    eps = 1e-7
    data = MODEL.createData()
    rng = np.random.default_rng(0)
    dq = rng.normal(size=MODEL.nv)
    q2 = pin.integrate(MODEL, q, eps * dq)
    pin.framesForwardKinematics(MODEL, data, q)
    p1 = np.array([data.oMf[f].translation for f in wb.frame_ids]).ravel()
    c1 = pin.centerOfMass(MODEL, data, q).copy()
    pin.framesForwardKinematics(MODEL, data, q2)
    p2 = np.array([data.oMf[f].translation for f in wb.frame_ids]).ravel()
    c2 = pin.centerOfMass(MODEL, data, q2).copy()
    np.testing.assert_allclose((p2 - p1) / eps, wb._Jc @ dq, atol=1e-5)
    np.testing.assert_allclose((c2 - c1) / eps, wb.data.Jcom @ dq, atol=1e-5)
    # Jdot v: derivative of J(q(t)) v along q(t) = q + t v (v held)
    wb2 = WholeBodyID(MODEL, FEET, torque_limits=TAU_MAX)
    wb2.update(pin.integrate(MODEL, q, eps * v), v, wb2.zero_tasks(), np.ones(4, dtype=bool))
    wb3 = WholeBodyID(MODEL, FEET, torque_limits=TAU_MAX)
    wb3.update(pin.integrate(MODEL, q, -eps * v), v, wb3.zero_tasks(), np.ones(4, dtype=bool))
    fd = (wb2._Jc @ v - wb3._Jc @ v) / (2 * eps)
    np.testing.assert_allclose(fd, wb._drift, atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_cvxpy_form_reaches_the_same_optimum(backend):
    wb, q, v, tasks = setup(6, (True, True, False, True))
    form = wb.cvxpy_form(tasks)
    form.problem.solve(solver="CLARABEL")
    bk = solvers.get_backend(backend, settings="mid")
    bk.setup(wb.problem)
    sol = bk.solve()
    if not found_or_honest_miss(sol, backend):
        return
    a, b = wb.command(sol.x), wb.command(np.asarray(form.x.value))
    np.testing.assert_allclose(a.tau, b.tau, atol=5e-3)
    np.testing.assert_allclose(a.forces, b.forces, atol=5e-3)
    np.testing.assert_allclose(a.vdot, b.vdot, atol=5e-3)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ProblemError, match="unknown contact frame 'NOPE'"):
        WholeBodyID(MODEL, ["NOPE"])
    with pytest.raises(ProblemError, match="first joint must be a free-flyer"):
        WholeBodyID(example_robot_data.load("ur5").model, ["tool0"])
    wb = WholeBodyID(MODEL, FEET, torque_limits=TAU_MAX)
    with pytest.raises(ProblemError, match=r"stance has shape \(3,\); expected \(4,\)"):
        wb.update(ROBOT.q0, np.zeros(MODEL.nv), wb.zero_tasks(), np.ones(3, dtype=bool))


def test_contact_schedule_bounds_follow_the_stance_and_fields_are_all_returned():
    wb = WholeBodyID(MODEL, FEET, mu=0.6, fz_min=0.5, torque_limits=TAU_MAX)
    q, v = perturbed_state(7)
    fields = wb.update(q, v, wb.zero_tasks(), np.array([True, False, True, True]))
    assert set(fields) == {"P", "q", "G", "h", "A", "b", "lb", "ub"}
    nv, nc, na = wb.nv, wb.n_contacts, wb.na
    f1, s1 = slice(nv + 3, nv + 6), slice(nv + 3 * nc + 3, nv + 3 * nc + 6)
    np.testing.assert_array_equal(wb.problem.lb[f1], 0.0)
    assert np.isinf(wb.problem.lb[s1]).all()
    np.testing.assert_array_equal(wb.problem.h[2 * na + 4 : 2 * na + 8], 1.0)
    wb.update(q, v, wb.zero_tasks(), [True, True, True, True])  # a list is fine too
    np.testing.assert_array_equal(wb.problem.lb[f1], (-np.inf, -np.inf, 0.5))
    np.testing.assert_array_equal(wb.problem.lb[s1], 0.0)
    np.testing.assert_array_equal(wb.problem.h[2 * na + 4 : 2 * na + 8], 0.0)
    # the QP blocks equal Pinocchio's quantities
    data = MODEL.createData()
    pin.computeAllTerms(MODEL, data, q, v)
    M = np.triu(data.M) + np.triu(data.M, 1).T
    np.testing.assert_allclose(wb.problem.A[:6, :nv], M[:6], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(wb.problem.G[:na, :nv], M[6:], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(wb.problem.b[:6], -data.nle[:6], rtol=1e-14, atol=1e-14)
    with pytest.raises(ProblemError, match="task shapes"):
        wb.set_tasks(wb.zero_tasks()._replace(posture=np.zeros(3)))
