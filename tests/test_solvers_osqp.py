"""OSQP's preset mapping on recorded whole-body QPs of the solo12 trot.

``data/solo12_trot_wholebody_qps.npz``: two ticks (319 and 370 of 500) of the trot's
whole-body QP (42 variables: accelerations, forces, swing slacks; 18 equalities, 40 rows;
P's diagonal 1e-3 to 10) recorded with DAQP in the loop (``workbench.recorded``,
``quadruped-trot``, 0.5 s, seed 0). With OSQP's 3 refinement steps of the polish, its
polished answer passed OSQP's own dual tolerance (relative to the largest term) but missed
the workbench's, row by row, in the flat joint accelerations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import qpsolvers

import solvers

DATA = Path(__file__).parent / "data" / "solo12_trot_wholebody_qps.npz"
NA = 12  # solo12's joints: G's first 12 rows are M_a dv - J_a' f <= tau_max - h_a


def _problems() -> list[qpsolvers.Problem]:
    with np.load(DATA) as d:
        fields = {k: d[k] for k in ("P", "q", "G", "h", "A", "b", "lb", "ub")}
    return [qpsolvers.Problem(**{k: v[i] for k, v in fields.items()})
            for i in range(fields["q"].shape[0])]


def _torques(p: qpsolvers.Problem, x: np.ndarray) -> np.ndarray:
    """``tau = M_a dv - J_a' f + h_a``, from the torque rows ``+-(M_a dv - J_a' f) <=
    tau_max -+ h_a`` (:func:`formulations._kernels.wb_dynamics`)."""
    h_a = (p.h[NA : 2 * NA] - p.h[:NA]) / 2
    return p.G[:NA] @ x + h_a


@pytest.mark.parametrize("i", [0, 1])
def test_osqp_at_mid_solves_the_trots_whole_body_qp_to_daqps_torques(i):
    p = _problems()[i]
    ref = solvers.solve(p, "daqp", "high")
    b = solvers.get_backend("osqp", settings="mid", check_psd=False)
    b.setup(p)
    sol = b.solve()
    assert ref.found and sol.found, sol.status
    np.testing.assert_allclose(_torques(p, sol.x), _torques(p, ref.x), rtol=0, atol=1e-5)
    np.testing.assert_allclose(sol.x[18:30], ref.x[18:30], rtol=0, atol=1e-5)  # forces [N]


@pytest.mark.parametrize("i", [0, 1])
def test_three_refinement_steps_of_the_polish_miss_the_check(i):
    """What the mapping fixed (osqp 1.1.3): OSQP's default 3 steps leave the flat
    accelerations' stationarity error above the workbench's tolerance at ``mid``."""
    p = _problems()[i]
    b = solvers.get_backend("osqp", settings="mid", check_psd=False, polish_refine_iter=3)
    b.setup(p)
    sol = b.solve()
    assert not sol.found and sol.status is solvers.Status.INACCURATE
    assert sol.primal_residual < 1e-9  # the polish's active set is right: the rows hold
