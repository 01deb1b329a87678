"""Our side of ``make bench-peers``: :class:`formulations.wbc.WholeBodyQP` on daqp.

Run by ``run.py`` (``python bench/peers/ours.py talos``); tick = references, Pinocchio's
terms, assembly, backend update and solve (residual-checked), torques.
"""

from __future__ import annotations

import sys

import example_robot_data
import numpy as np
from problems import COMMON, PROBLEMS, sway
from worker import serve

import solvers
from formulations.wbc import (
    ComTask,
    PointContact,
    PostureTask,
    SurfaceContact,
    TorqueLimits,
    WholeBodyQP,
)

BACKEND = "daqp"


def main(name: str, formulation: str = "reduced") -> None:
    """Build the problem and serve it."""
    p, c = PROBLEMS[name], COMMON
    model = example_robot_data.load(p["robot"]).model
    q = model.referenceConfigurations[p["q_ref"]].copy()
    v = np.zeros(model.nv)
    kp, kpp = c["kp_com"], c["kp_posture"]
    com = ComTask(c["w_com"], kp=kp, kd=2 * np.sqrt(kp))
    post = PostureTask(c["w_posture"], kp=kpp, kd=2 * np.sqrt(kpp), q_ref=q)
    kw = {"mu": c["mu"], "fz_min": c["f_min"], "fz_max": c["f_max"], "force_weight": c["w_force"]}
    if p["surface"]:
        contacts = [SurfaceContact(f, p["half_length"], p["half_width"], **kw) for f in p["frames"]]
    else:
        contacts = [PointContact(f, **kw) for f in p["frames"]]
    tau_max = None if p["tau_max"] is None else np.full(model.nv - 6, p["tau_max"])
    wb = WholeBodyQP(model, [com, post], contacts, [TorqueLimits(tau_max)], formulation=formulation,
                     torque_weight=1e-9 if formulation == "full" else 0.0)
    wb.update(q, v)
    c0 = wb.data.com[0].copy()
    backend = solvers.get_backend(BACKEND, settings="mid", check_psd=False)
    backend.setup(wb.problem)
    def tick(t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dp, dvel, dacc = sway(p, t)
        com.reference[:] = c0 + dp
        com.velocity[:] = dvel
        com.acceleration[:] = dacc
        backend.update(**wb.update(q, v))
        sol = backend.solve()
        if not sol.found:
            raise SystemExit(f"QP failed: {sol.status}")
        cmd = wb.command(sol.x)
        return cmd.tau, cmd.dv

    P, A, G = wb.problem.P, wb.problem.A, wb.problem.G
    fixed = int(np.sum(wb.problem.lb == wb.problem.ub))
    sizes = {"variables": P.shape[0] - fixed, "equalities": A.shape[0],
             "inequalities": 0 if G is None else G.shape[0], "fixed_eliminated": fixed}
    serve(sizes, tick, model, q, p, c0)


if __name__ == "__main__":
    main(*sys.argv[1:])
