"""Contact forces realising a centroidal wrench inside friction pyramids (000, section 2.1).

Source: 000_98b9b23efc42d050.txt, section 2.1.

000 keeps each foot force inside a linearised friction pyramid (not a cone: the
pyramid decouples the force components) and bounds the joint torques so that the
resultant foot force stays inside it. Here the forces of any number of point
contacts are chosen to best realise a desired centroidal wrench:

    minimise    || S (W f - w_des) ||^2 + reg ||f||^2
    subject to  |f_t1| <= mu f_n,  |f_t2| <= mu f_n,  fz_min <= f_n <= fz_max   (each contact)
                tau_min <= T f <= tau_max                                       (optional)

with ``W = [I ... I; [p_1]x ... [p_n]x]`` the contact-to-centroidal wrench map
(contact points ``p_i`` relative to the centre of mass, world frame), ``S`` diagonal
wrench weights, ``(t1, t2, n)`` the columns of each contact's rotation (world frame), and
``T`` a torque map (e.g. ``-J_c^T`` of the legs at a static posture). The
regularisation ``reg`` (default 1e-8, relative to the largest entry of ``W'S'SW``)
makes ``P`` positive definite, as quadprog and daqp require, and picks the smallest
forces among those that reproduce the wrench; its bias on the wrench is of order
``reg`` (about 1e-5 N for a 100 N wrench on four feet). When the wrench cannot be
produced inside the pyramids the QP returns the constrained least-squares forces and
:attr:`ForceCommand.reproduced` is False.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers

from formulations import _kernels
from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError


class ForceCommand(NamedTuple):
    """Contact forces and how well they realise the wrench.

    Attributes:
        forces: shape (n, 3), the force of each contact in the world frame [N].
        wrench: the wrench they produce about the centre of mass (force [N], moment [N m]).
        residual: ``wrench - w_des`` (6,) [N, N m].
        reproduced: True if ``|residual|_inf <= wrench_tol``; False means the wrench is
            outside what the pyramids (and torque bounds) allow and ``forces`` is the
            constrained least-squares answer.
    """

    forces: np.ndarray
    wrench: np.ndarray
    residual: np.ndarray
    reproduced: bool


def wrench_map(positions: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The 6 x 3n map from stacked contact forces to the wrench about the CoM.

    Args:
        positions: contact points relative to the centre of mass, (n, 3) [m].
        out: optional preallocated (6, 3n) array to fill in place.
    """
    p = np.asarray(positions, dtype=float)
    W = np.zeros((6, 3 * p.shape[0])) if out is None else out
    _kernels.wrench_map(p, W)  # [p]x, so that W[3:, c:c+3] @ f = p x f (a compiled loop)
    return W


def pyramid_rows(mu: float, rotation: np.ndarray) -> np.ndarray:
    """The 6 x 3 rows ``C`` of one contact's pyramid ``C f <= d``, d = (0,0,0,0,fz_max,-fz_min).

    Args:
        mu: friction coefficient [-].
        rotation: 3 x 3 contact frame in the world (columns t1, t2, n).
    """
    t1, t2, nrm = rotation[:, 0], rotation[:, 1], rotation[:, 2]
    return np.vstack([t1 - mu * nrm, -t1 - mu * nrm, t2 - mu * nrm, -t2 - mu * nrm, nrm, -nrm])


class FrictionPyramid(Formulation):
    """Force distribution over point contacts inside linearised friction pyramids (000, 2.1).

    Args:
        n_contacts: number of point contacts.
        mu: friction coefficient [-] (pyramid half-width ``mu f_n`` per tangent axis).
        fz_min: minimum normal force [N] (>= 0; > 0 keeps every contact loaded).
        fz_max: maximum normal force [N].
        rotations: contact frames in the world, (n, 3, 3) with the normal as the third
            column (default: flat ground, identity).
        torque_limits: ``(tau_min, tau_max)``, each shape (m,) [N m], bounding ``T f``
            where ``T`` (m, 3n) is passed to :meth:`update` (000 bounds joint torques so
            the foot forces stay in the pyramid). None: no torque rows.
        wrench_weights: diagonal of ``S`` (6,), default ones ([1/N], [1/(N m)]).
        reg: regularisation, relative to the largest diagonal entry of ``W'S'SW``.
        wrench_tol: tolerance of :attr:`ForceCommand.reproduced` [N, N m], and the
            formulation's acceptance of a solution (:meth:`Formulation.accepts`): pyramid
            rows and the cost gradient in newtons.

    Raises:
        ProblemError: a value outside its valid range.
    """

    def __init__(
        self,
        n_contacts: int,
        mu: float,
        fz_min: float = 0.0,
        fz_max: float = 1e4,
        rotations: np.ndarray | None = None,
        torque_limits: tuple[np.ndarray, np.ndarray] | None = None,
        wrench_weights: np.ndarray | None = None,
        reg: float = 1e-8,
        wrench_tol: float = 1e-3,
    ) -> None:
        if n_contacts < 1:
            raise ProblemError(
                f"n_contacts = {n_contacts}; need at least one contact", field="n_contacts"
            )
        n = int(n_contacts)
        self.n_contacts = n
        self.mu = positive("mu", mu)
        self.fz_min = positive("fz_min", fz_min, allow_zero=True)
        self.fz_max = positive("fz_max", fz_max)
        if self.fz_min > self.fz_max:
            raise ProblemError(
                f"fz_min = {fz_min} > fz_max = {fz_max}; need fz_min <= fz_max", field="fz_min"
            )
        self.rotations = (
            np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
            if rotations is None
            else array("rotations", rotations, (n, 3, 3)).copy()
        )
        self.weights = (
            np.ones(6)
            if wrench_weights is None
            else array("wrench_weights", wrench_weights, (6,)).copy()
        )
        if (self.weights <= 0).any():
            raise ProblemError("wrench_weights must be > 0", field="wrench_weights")
        self.reg = positive("reg", reg)
        self.wrench_tol = positive("wrench_tol", wrench_tol)
        self.acceptance_tol = self.wrench_tol  # rows and stationarity in [N]
        nx = 3 * n
        self.n_torques = 0
        rows = 6 * n
        if torque_limits is not None:
            lo = array("torque_limits[0]", torque_limits[0], (None,))
            hi = array("torque_limits[1]", torque_limits[1], (lo.shape[0],))
            if (lo > hi).any():
                raise ProblemError(
                    "torque_limits: tau_min must be <= tau_max", field="torque_limits"
                )
            self.n_torques = lo.shape[0]
            rows += 2 * self.n_torques
        self._W = np.zeros((6, nx))
        self._SW = np.zeros((6, nx))
        self._P = np.eye(nx)
        self._q = np.zeros(nx)
        self._G = np.zeros((rows, nx))
        self._h = np.zeros(rows)
        self._wdes = np.zeros(6)
        self._have_positions = False
        for i in range(n):
            self._G[6 * i : 6 * i + 6, 3 * i : 3 * i + 3] = pyramid_rows(self.mu, self.rotations[i])
            self._h[6 * i + 4] = self.fz_max
            self._h[6 * i + 5] = -self.fz_min
        if torque_limits is not None:
            m = self.n_torques
            self._h[6 * n : 6 * n + m] = hi
            self._h[6 * n + m :] = -lo
        self._problem = qpsolvers.Problem(self._P, self._q, self._G, self._h)

    @property
    def problem(self) -> qpsolvers.Problem:
        """The force QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    def update(
        self,
        wrench: np.ndarray,
        positions: np.ndarray | None = None,
        torque_map: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Refill the QP for a desired wrench.

        Args:
            wrench: desired centroidal wrench ``(f, m)`` about the CoM, (6,) [N, N m].
            positions: contact points relative to the CoM, (n, 3) [m]; None keeps the
                last ones (must be given on the first call).
            torque_map: ``T`` (m, 3n) with ``tau = T f`` [m]; None keeps the last one.

        Returns:
            The changed QP fields: ``q`` always, ``P`` when ``positions`` are given, ``G``
            when ``torque_map`` is given (``h`` is constant).

        Raises:
            ProblemError: a shape that disagrees, a NaN, or no positions ever given.
        """
        n = self.n_contacts
        if type(wrench) is not np.ndarray or wrench.dtype != np.float64 or wrench.shape != (6,):
            wrench = array("wrench", wrench, (6,))
        have = positions is not None
        pos = self._W  # a placeholder of the kernel's type when no positions are given
        if positions is not None:
            pos = positions
            if type(pos) is not np.ndarray or pos.dtype != np.float64 or pos.shape != (n, 3):
                pos = array("positions", positions, (n, 3))
        elif not self._have_positions:
            raise ProblemError("positions must be given on the first update", field="positions")
        T = None
        if torque_map is not None:
            if self.n_torques == 0:
                raise ProblemError(
                    "torque_map given but the formulation has no torque_limits", field="torque_map"
                )
            T = array("torque_map", torque_map, (self.n_torques, 3 * n))
        status = _kernels.force_update(
            wrench, pos, have, self.weights, self.reg, self._wdes, self._W, self._SW, self._P,
            self._q,
        )
        if status != _kernels.OK:  # a NaN or inf: raise the plain validation's error
            array("wrench", wrench, (6,))
            array("positions", pos, (n, 3))
            raise AssertionError("force_update rejected inputs that the validation accepts")
        if T is not None:
            self._G[6 * n : 6 * n + self.n_torques] = T
            self._G[6 * n + self.n_torques :] = -T
        # P changes only with the positions, G only with the torque map.
        if have:
            self._have_positions = True
            if T is not None:
                return {"P": self._P, "G": self._G, "q": self._q}
            return {"P": self._P, "q": self._q}
        if T is not None:
            return {"G": self._G, "q": self._q}
        return {"q": self._q}

    def wrench_error(self, x: np.ndarray) -> float:
        """``|S (W x - w_des)|_2``, the weighted wrench error the cost minimises [N]."""
        return float(np.linalg.norm(self.weights * (self._W @ x - self._wdes)))

    def gap_tolerance(self, x: np.ndarray) -> float:
        """The suboptimality :meth:`accepts` allows: ``wrench_tol * e / 2`` at a wrench error
        ``e`` (then ``e <= e* + wrench_tol``, ``e*`` the optimum's, since
        ``(e^2 - e*^2) / 2 >= (e - e*) e / 2``); anything where ``e <= wrench_tol``."""
        e = self.wrench_error(x)
        return np.inf if e <= self.wrench_tol else 0.5 * self.wrench_tol * e

    def command(self, x: np.ndarray) -> ForceCommand:
        """The forces of a QP solution and whether they reproduce the wrench."""
        wrench = self._W @ x
        residual = wrench - self._wdes
        ok = bool(np.max(np.abs(residual)) <= self.wrench_tol)
        return ForceCommand(
            np.array(x, dtype=float).reshape(self.n_contacts, 3), wrench, residual, ok
        )

    def cvxpy_values(self) -> dict[str, np.ndarray]:
        """The cvxpy form's Parameter values after the last :meth:`update`, by name."""
        values = {"W": self._W, "w_des": self._wdes}
        if self.n_torques:
            values["T"] = self._G[6 * self.n_contacts : 6 * self.n_contacts + self.n_torques]
        return values

    def cvxpy_form(self) -> CvxpyForm:
        """The same QP in cvxpy: Parameters ``W`` (wrench map), ``w_des``, ``T`` (torque map).

        Values are taken from the last :meth:`update` (:meth:`cvxpy_values`); set new ones
        and re-solve. The regularisation is the one of the positions at this call.
        """
        import cvxpy as cp

        n = self.n_contacts
        f = cp.Variable(3 * n, name="f")
        W = cp.Parameter((6, 3 * n), name="W", value=self._W.copy())
        w_des = cp.Parameter(6, name="w_des", value=self._wdes.copy())
        reg = self.reg * float(np.max(np.sum((self.weights[:, None] * self._W) ** 2, axis=0)))
        S = np.diag(self.weights)
        cost = cp.sum_squares(S @ (W @ f - w_des)) + reg * cp.sum_squares(f)
        constraints = []
        for i in range(n):
            fi = f[3 * i : 3 * i + 3]
            t1, t2, nrm = (self.rotations[i][:, k] for k in range(3))
            fn = nrm @ fi
            constraints += [
                cp.abs(t1 @ fi) <= self.mu * fn,
                cp.abs(t2 @ fi) <= self.mu * fn,
                fn >= self.fz_min,
                fn <= self.fz_max,
            ]
        params = {"W": W, "w_des": w_des}
        if self.n_torques:
            T = cp.Parameter(
                (self.n_torques, 3 * n),
                name="T",
                value=self._G[6 * n : 6 * n + self.n_torques].copy(),
            )
            tau = T @ f
            constraints += [
                tau <= self._h[6 * n : 6 * n + self.n_torques],
                tau >= -self._h[6 * n + self.n_torques :],
            ]
            params["T"] = T
        return CvxpyForm(cp.Problem(cp.Minimize(0.5 * cost), constraints), f, params)
