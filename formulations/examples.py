"""A user-defined formulation, written twice: as matrices and as a cvxpy model.

The example is a damped least-squares velocity IK step with joint velocity limits::

    minimise    1/2 |J dq - v_des|^2 + 1/2 lambda |dq|^2
    subject to  dq_min <= dq <= dq_max

Matrix form: expand the squares, ``P = J'J + lambda I`` and ``q = -J' v_des``, and
subclass :class:`~formulations.formulation.Formulation` (preallocate in ``__init__``,
fill in place in ``update``, return the changed fields). Reference form: write the
same math in cvxpy with Parameters. Either one goes to any backend::

    ik = VelocityIK(n=6, damping=1e-3, dq_max=np.full(6, 1.0))
    backend = solvers.get_backend("daqp")
    backend.setup(ik.problem)
    backend.update(ik.update(J, v_des))
    dq = backend.solve().x
"""

from __future__ import annotations

import numpy as np
import qpsolvers

from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation


class VelocityIK(Formulation):
    """Damped least-squares velocity IK with joint velocity limits (the matrix form).

    Args:
        n: number of joints.
        damping: ``lambda`` [-], > 0 (keeps P positive definite).
        dq_max: joint velocity limits ``|dq| <= dq_max`` (n,) [rad/s].
        task_dim: rows of the task Jacobian (6 for a full twist).
    """

    def __init__(self, n: int, damping: float, dq_max: np.ndarray, task_dim: int = 6) -> None:
        self.n, self.task_dim = n, task_dim
        self.damping = positive("damping", damping)
        self.dq_max = array("dq_max", dq_max, (n,))
        self._P = np.eye(n)
        self._q = np.zeros(n)
        self._J = np.zeros((task_dim, n))
        self._v = np.zeros(task_dim)
        self._problem = qpsolvers.Problem(self._P, self._q, lb=-self.dq_max, ub=self.dq_max.copy())

    @property
    def problem(self) -> qpsolvers.Problem:
        """The IK QP (arrays owned by this object)."""
        return self._problem

    def update(self, J: np.ndarray, v_des: np.ndarray) -> dict[str, np.ndarray]:
        """P = J'J + lambda I, q = -J' v_des for a task Jacobian (task_dim, n) and a twist."""
        np.copyto(self._J, array("J", J, (self.task_dim, self.n)))
        np.copyto(self._v, array("v_des", v_des, (self.task_dim,)))
        np.matmul(self._J.T, self._J, out=self._P)
        self._P.flat[:: self.n + 1] += self.damping
        np.matmul(self._J.T, self._v, out=self._q)
        np.negative(self._q, out=self._q)
        return {"P": self._P, "q": self._q}

    def cvxpy_form(self) -> CvxpyForm:
        """The reference form; Parameters ``J``, ``v_des`` hold the last update's values."""
        return velocity_ik_cvxpy(self.n, self.damping, self.dq_max, self._J, self._v)


def velocity_ik_cvxpy(
    n: int, damping: float, dq_max: np.ndarray, J0: np.ndarray, v0: np.ndarray
) -> CvxpyForm:
    """The same IK step as a cvxpy model, the way a user prototypes a new formulation."""
    import cvxpy as cp

    dq = cp.Variable(n, name="dq")
    J = cp.Parameter(J0.shape, name="J", value=J0.copy())
    v_des = cp.Parameter(v0.shape[0], name="v_des", value=v0.copy())
    cost = 0.5 * cp.sum_squares(J @ dq - v_des) + 0.5 * damping * cp.sum_squares(dq)
    problem = cp.Problem(cp.Minimize(cost), [cp.abs(dq) <= dq_max])
    return CvxpyForm(problem, dq, {"J": J, "v_des": v_des})


def torque_limited_forces(
    n_contacts: int, mu: float, fz_min: float, fz_max: float, tau_max: np.ndarray
) -> CvxpyForm:
    """A new formulation written only in cvxpy: contact forces realising a wrench inside
    friction pyramids (000, section 2.1) with the joint torques ``tau = T f`` bounded.

    Parameters (give them values every tick): ``W`` (6, 3n) the wrench map
    (:func:`formulations.friction_pyramid.wrench_map`), ``w_des`` (6,), ``T`` (m, 3n)::

        minimise    1/2 |W f - w_des|^2 + 1/2 reg |f|^2
        subject to  |f_x|, |f_y| <= mu f_z,  fz_min <= f_z <= fz_max,  |T f| <= tau_max
    """
    import cvxpy as cp

    m = tau_max.shape[0]
    f = cp.Variable(3 * n_contacts, name="f")
    W = cp.Parameter((6, 3 * n_contacts), name="W", value=np.zeros((6, 3 * n_contacts)))
    w_des = cp.Parameter(6, name="w_des", value=np.zeros(6))
    T = cp.Parameter((m, 3 * n_contacts), name="T", value=np.zeros((m, 3 * n_contacts)))
    fx, fy, fz = f[0::3], f[1::3], f[2::3]
    cost = 0.5 * cp.sum_squares(W @ f - w_des) + 0.5 * 1e-6 * cp.sum_squares(f)
    constraints = [cp.abs(fx) <= mu * fz, cp.abs(fy) <= mu * fz, fz >= fz_min, fz <= fz_max,
                   cp.abs(T @ f) <= tau_max]
    params = {"W": W, "w_des": w_des, "T": T}
    return CvxpyForm(cp.Problem(cp.Minimize(cost), constraints), f, params)
