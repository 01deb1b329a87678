"""TSID's side of ``make bench-peers`` (run in the TSID venv: tsid 1.7.1, pin 3.4.0).

The same problem as ``ours.py``: ``Contact6d`` per sole (its four corners) or
``ContactPoint`` per foot, ``TaskComEquality`` and ``TaskJointPosture`` at weight and
gains of ``problems.py``, ``TaskActuationBounds``, eiquadprog (``SolverHQuadProgFast``).
Tick = references, ``computeProblemData`` (Pinocchio inside), solve, torques.
"""

from __future__ import annotations

import sys

import example_robot_data
import numpy as np
from problems import COMMON, PROBLEMS, sway
from worker import serve

try:
    import tsid

    tsid.TrajectorySample  # noqa: B018
except AttributeError:  # the cmeel wheel's layout
    from tsid import tsid_pywrap as tsid  # type: ignore[no-redef]


_KEEP: list[object] = []


def main(name: str) -> None:
    """Build the problem and serve it."""
    p, c = PROBLEMS[name], COMMON
    erd = example_robot_data.load(p["robot"])
    robot = tsid.RobotWrapper(erd.model, tsid.FLOATING_BASE_SYSTEM, False)  # has its free-flyer
    model = robot.model()
    q = model.referenceConfigurations[p["q_ref"]].copy()
    v = np.zeros(model.nv)
    form = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
    form.computeProblemData(0.0, q, v)
    data = form.data()
    normal = np.array([0.0, 0.0, 1.0])
    keep = _KEEP  # TSID holds raw pointers: the Python objects must outlive the loop
    for f in p["frames"]:
        if p["surface"]:
            X, Y = p["half_length"], p["half_width"]
            pts = np.array([[X, X, -X, -X], [Y, -Y, Y, -Y], [0.0, 0.0, 0.0, 0.0]])
            ct = tsid.Contact6d("c_" + f, robot, f, pts, normal, c["mu"], c["f_min"], c["f_max"])
            ct.setKp(np.zeros(6))
            ct.setKd(np.zeros(6))
            ct.setReference(robot.framePosition(data, model.getFrameId(f)))
        else:
            ct = tsid.ContactPoint("c_" + f, robot, f, normal, c["mu"], c["f_min"], c["f_max"])
            ct.useLocalFrame(False)
            ct.setKp(np.zeros(3))
            ct.setKd(np.zeros(3))
            ct.setReference(robot.framePosition(data, model.getFrameId(f)))
        form.addRigidContact(ct, c["w_force"])
        keep.append(ct)
    kp, kpp = c["kp_com"], c["kp_posture"]
    com_task = tsid.TaskComEquality("com", robot)
    com_task.setKp(kp * np.ones(3))
    com_task.setKd(2 * np.sqrt(kp) * np.ones(3))
    form.addMotionTask(com_task, c["w_com"], 1, 0.0)
    post = tsid.TaskJointPosture("posture", robot)
    post.setKp(kpp * np.ones(model.nv - 6))
    post.setKd(2 * np.sqrt(kpp) * np.ones(model.nv - 6))
    form.addMotionTask(post, c["w_posture"], 1, 0.0)
    ps = tsid.TrajectorySample(model.nv - 6)
    ps.value(q[7:])
    ps.derivative(np.zeros(model.nv - 6))
    ps.second_derivative(np.zeros(model.nv - 6))
    post.setReference(ps)
    tau_max = model.effortLimit[6:] if p["tau_max"] is None else np.full(model.nv - 6, p["tau_max"])
    bounds = tsid.TaskActuationBounds("actuation", robot)
    bounds.setBounds(-tau_max, tau_max)
    form.addActuationTask(bounds, 1.0, 0, 0.0)
    solver = tsid.SolverHQuadProgFast("qp")
    solver.resize(form.nVar, form.nEq, form.nIn)
    c0 = robot.com(data).copy()
    sample = tsid.TrajectorySample(3)
    def tick(t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dp, dvel, dacc = sway(p, t)
        sample.value(c0 + dp)
        sample.derivative(np.array(dvel))
        sample.second_derivative(np.array(dacc))
        com_task.setReference(sample)
        hqp = form.computeProblemData(t, q, v)
        sol = solver.solve(hqp)
        if sol.status != 0:
            raise SystemExit(f"TSID QP failed: {sol.status}")
        return form.getActuatorForces(sol), form.getAccelerations(sol)

    keep += [robot, com_task, post, ps, bounds, solver, sample]
    sizes = {"variables": form.nVar, "equalities": form.nEq, "inequalities": form.nIn}
    serve(sizes, tick, model, q, p, c0)


if __name__ == "__main__":
    main(*sys.argv[1:])
