"""PIQP's preset mapping on recorded whole-body QPs of the solo12 trot.

``data/solo12_trot_wholebody_qps_piqp.npz``: two ticks (518 and 880 of 3000) of the trot's
whole-body QP (42 variables: 18 accelerations, 12 forces, 12 swing slacks; 18 equalities,
40 rows; P's diagonal 1e-3 to 10) recorded with PIQP in the loop (``workbench.recorded``,
``quadruped-trot``, 3 s, seed 0, ``mid``). With PIQP's relative tolerance at 1/100 of the
check's (1e-8), PIQP called them solved: its dual residual, relative to its largest term
(~5e2), passed, while the workbench's, each variable at its own terms, missed in the
stance forces (518) and the base's yaw acceleration (880) by up to 1.7x.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import qpsolvers

import solvers

DATA = Path(__file__).parent / "data" / "solo12_trot_wholebody_qps_piqp.npz"
NA = 12  # solo12's joints: G's first 12 rows are M_a dv - J_a' f <= tau_max - h_a
CASES = [(b, i) for b in ("piqp", "piqp_sparse") for i in (0, 1)]


def _problem(i: int) -> qpsolvers.Problem:
    with np.load(DATA) as d:
        return qpsolvers.Problem(**{k: d[k][i] for k in ("P", "q", "G", "h", "A", "b", "lb", "ub")})


def _torques(p: qpsolvers.Problem, x: np.ndarray) -> np.ndarray:
    """``tau = M_a dv - J_a' f + h_a`` from the torque rows ``+-(M_a dv - J_a' f) <=
    tau_max -+ h_a`` (:func:`formulations._kernels.wb_dynamics`)."""
    h_a = (p.h[NA : 2 * NA] - p.h[:NA]) / 2
    return p.G[:NA] @ x + h_a


@pytest.mark.parametrize(("backend", "i"), CASES)
def test_piqp_at_mid_solves_the_trots_whole_body_qp_to_daqps_torques(backend, i):
    p = _problem(i)
    ref = solvers.solve(p, "daqp", "high")
    b = solvers.get_backend(backend, settings="mid", check_psd=False)
    b.setup(p)
    sol = b.solve()
    assert ref.found and sol.found, sol.status
    np.testing.assert_allclose(_torques(p, sol.x), _torques(p, ref.x), rtol=0, atol=1e-5)
    # forces [N]; at eps_rel 1e-8 1.9e-4 and 1e-3 off, torques 4e-5 and 1e-4
    np.testing.assert_allclose(sol.x[18:30], ref.x[18:30], rtol=0, atol=5e-5)


@pytest.mark.parametrize(("backend", "i"), CASES)
def test_a_relative_tolerance_of_1e_8_misses_the_check(backend, i):
    """What the mapping fixed (piqp 0.7.0): at 1/100 of ``mid``'s tolerance PIQP stops on
    its relative dual test with an absolute dual residual above the workbench's."""
    p = _problem(i)
    b = solvers.get_backend(backend, settings="mid", check_psd=False, eps_rel=1e-8)
    b.setup(p)
    sol = b.solve()
    info = b.solver.result.info
    assert not sol.found and sol.status is solvers.Status.INACCURATE
    assert sol.primal_residual < 1e-9  # the rows hold: what misses is stationarity
    assert info.dual_res_rel <= 1e-8 < 1e-6 < info.dual_res
