"""Our side of ``make bench-peers``: :class:`formulations.wbc.WholeBodyQP` on daqp.

Run by ``run.py`` (``python bench/peers/ours.py talos [projected|reduced|full]``); tick =
references, Pinocchio's terms, assembly, backend update and solve (residual-checked),
torques.
"""

from __future__ import annotations

import math
import sys

import example_robot_data
import numpy as np
from problems import COMMON, PROBLEMS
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


class Built:
    """One problem's whole-body QP at its start, and its CoM task's sway reference."""

    def __init__(self, name: str, formulation: str) -> None:
        p, c = PROBLEMS[name], COMMON
        self.spec = p
        self.model = model = example_robot_data.load(p["robot"]).model
        self.q = model.referenceConfigurations[p["q_ref"]].copy()
        kp, kpp = c["kp_com"], c["kp_posture"]
        self.com = ComTask(c["w_com"], kp=kp, kd=2 * np.sqrt(kp))
        post = PostureTask(c["w_posture"], kp=kpp, kd=2 * np.sqrt(kpp), q_ref=self.q)
        kw = {"mu": c["mu"], "fz_min": c["f_min"], "fz_max": c["f_max"],
              "force_weight": c["w_force"]}
        if p["surface"]:
            contacts = [SurfaceContact(f, p["half_length"], p["half_width"], **kw)
                        for f in p["frames"]]
        else:
            contacts = [PointContact(f, **kw) for f in p["frames"]]
        tau_max = None if p["tau_max"] is None else np.full(model.nv - 6, p["tau_max"])
        self.wb = WholeBodyQP(model, [self.com, post], contacts, [TorqueLimits(tau_max)],
                              formulation=formulation,
                              torque_weight=1e-9 if formulation == "full" else 0.0)
        self.wb.update(self.q, np.zeros(model.nv))
        self.c0 = self.wb.data.com[0].copy()
        self._amp, self._w = list(p["sway"]), 2 * math.pi * c["frequency"]
        self._c0 = self.c0.tolist()

    def reference(self, t: float) -> None:
        """The CoM task's reference at time ``t`` (``problems.sway``, entry by entry in place:
        three numpy calls on 3-vectors cost 2.3 us, nine item writes 0.8)."""
        w, com = self._w, self.com
        s, c = math.sin(w * t), math.cos(w * t)
        ref, vel, acc, c0 = com.reference, com.velocity, com.acceleration, self._c0
        for i, a in enumerate(self._amp):
            ref[i], vel[i], acc[i] = c0[i] + a * s, a * w * c, -a * w * w * s

    def sizes(self) -> dict[str, int]:
        """Variables (fixed ones eliminated by the backend not counted), rows."""
        P, A, G = self.wb.problem.P, self.wb.problem.A, self.wb.problem.G
        fixed = int(np.sum(self.wb.problem.lb == self.wb.problem.ub))
        return {"variables": P.shape[0] - fixed, "equalities": 0 if A is None else A.shape[0],
                "inequalities": 0 if G is None else G.shape[0], "fixed_eliminated": fixed}

    def serve(self, tick: object) -> None:
        """Answer ``run.py`` (:func:`worker.serve`)."""
        serve(self.sizes(), tick, self.model, self.q, self.spec, self.c0)  # type: ignore[arg-type]


def main(name: str, formulation: str = "projected") -> None:
    """Build the problem and serve it."""
    b = Built(name, formulation)
    wb = b.wb
    backend = solvers.get_backend(BACKEND, settings="mid", check_psd=False)
    backend.setup(wb.problem)

    def tick(t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b.reference(t)
        backend.update(wb.update(q, v))
        sol = backend.solve()
        if not sol.found:
            raise SystemExit(f"QP failed: {sol.status}")
        cmd = wb.command(sol.x)
        return cmd.tau, cmd.dv

    b.serve(tick)


if __name__ == "__main__":
    main(*sys.argv[1:])
