"""Convex MPC of a legged robot's single rigid body over friction pyramids.

Source: Di Carlo, Wensing, Katz, Bledt, Kim, "Dynamic Locomotion in the MIT Cheetah 3
Through Convex Model-Predictive Control", IROS 2018, sections III-IV; the friction
pyramids of 000_98b9b23efc42d050.txt, section 2.1, over a horizon instead of one tick.

State ``x = (Theta, p, omega, v)`` (12,): roll-pitch-yaw [rad], CoM position [m], angular
velocity in the world [rad/s], CoM velocity [m/s]. Input ``u_k``: the world-frame forces
of every foot at step ``k``, (3 n_feet,) [N]. Linearised about the reference yaw
``psi_k`` (Di Carlo's (12)-(16)):

    Theta' = R_z(psi_k)' omega,   p' = v,
    omega' = I_w^-1 sum_i r_i x f_i,   v' = sum_i f_i / m + g,   I_w = R_z I_b R_z'

and discretised exactly over ``dt`` (zero-order hold; the continuous ``A`` is nilpotent,
``A^2 = 0``, so ``exp`` has three terms). The QP over a horizon of ``N`` steps:

    minimise    sum_k (x_k - x_ref,k)' Q (x_k - x_ref,k) + u_{k-1}' R u_{k-1}    k = 1..N
    subject to  x_{k+1} = A_k x_k + B_k u_k + d_k,   x_0 measured
                |f_x| <= mu f_z,  |f_y| <= mu f_z,  fz_min <= f_z <= fz_max   (stance feet)
                f = 0                                                           (swing feet)

Two shapes of one problem. ``sparse``: variables ``(U, E)``, ``E`` the states' errors
from the reference ``e_k = x_k - x_ref,k`` (the cost ``e' Q e``, no linear term), the
dynamics as equalities ``e_{k+1} = A_k e_k + B_k u_k + d_k + A_k x_ref,k - x_ref,k+1``
(what OSQP, PIQP and Clarabel prefer). ``condensed``: ``X = S_x x0 + S_u U + S_d``
substituted, variables ``U`` only, dense (what DAQP, quadprog and qpOASES prefer). In
both, the forces come first in ``x`` and the contact schedule changes only the bounds of
the forces, so the structure is fixed and a backend keeps its workspace.

The sparse shape's states are the errors so that its numbers are of the size of the
tracking errors, wherever the robot is and however fast it goes: with the absolute
states, the CoM height, a walked distance of metres and the CoM velocity, weighted by
``Q``, were the largest entries of the equilibrated problem by far, which a solver's
relative tolerance is taken of (OSQP at the ``mid`` preset stopped with the pyramid row
of a lightly loaded foot 1e-5 N off).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers
import scipy.sparse as sp

from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError

NX = 12
SHAPES = ("sparse", "condensed")


class MpcPlan(NamedTuple):
    """A solved horizon.

    Attributes:
        forces: (N, n_feet, 3) world-frame foot forces per step [N]; ``forces[0]`` is
            what the whole-body controller tracks now.
        states: (N, 12) predicted states ``x_1 .. x_N`` of the model.
    """

    forces: np.ndarray
    states: np.ndarray


class ConvexMpc(Formulation):
    """Di Carlo et al.'s convex MPC over friction pyramids, sparse or condensed.

    Args:
        n_feet: number of point feet.
        horizon: number of steps ``N``.
        dt: step length [s].
        mass: body mass [kg].
        inertia: body-frame inertia about the CoM, (3, 3) [kg m^2].
        mu: friction coefficient of the pyramid [-].
        fz_max: largest normal force per foot [N].
        state_weights: diagonal of ``Q`` (12,).
        force_weight: ``R = force_weight * I`` [1/N^2].
        fz_min: smallest normal force of a stance foot [N].
        shape: ``"sparse"`` or ``"condensed"``.
        gravity: [m/s^2].

    Raises:
        ProblemError: a value outside its valid range.
    """

    def __init__(
        self,
        n_feet: int,
        horizon: int,
        dt: float,
        mass: float,
        inertia: np.ndarray,
        mu: float,
        fz_max: float,
        state_weights: np.ndarray,
        force_weight: float = 1e-6,
        fz_min: float = 0.0,
        shape: str = "condensed",
        gravity: float = 9.81,
    ) -> None:
        if shape not in SHAPES:
            raise ProblemError(
                f"shape = {shape!r}; valid shapes: {', '.join(SHAPES)}", field="shape"
            )
        if n_feet < 1 or horizon < 1:
            raise ProblemError(
                f"n_feet = {n_feet}, horizon = {horizon}; both must be >= 1", field="horizon"
            )
        self.n_feet, self.horizon, self.shape = int(n_feet), int(horizon), shape
        self.dt = positive("dt", dt)
        self.mass = positive("mass", mass)
        self.inertia = array("inertia", inertia, (3, 3)).copy()
        self._inv_inertia = np.linalg.inv(self.inertia)
        self.mu = positive("mu", mu)
        self.fz_max = positive("fz_max", fz_max)
        self.fz_min = positive("fz_min", fz_min, allow_zero=True)
        if self.fz_min > self.fz_max:
            raise ProblemError(f"fz_min = {fz_min} > fz_max = {fz_max}", field="fz_min")
        self.Q = array("state_weights", state_weights, (NX,)).copy()
        if (self.Q < 0).any():
            raise ProblemError("state_weights must be >= 0", field="state_weights")
        self.R = positive("force_weight", force_weight)
        self.gravity = float(gravity)
        N, nu = self.horizon, 3 * self.n_feet
        self.nu = nu
        self.n_forces = N * nu
        # per-step model (A_k, B_k, d_k), refilled by update()
        self.A = np.zeros((N, NX, NX))
        self.B = np.zeros((N, NX, nu))
        self.d = np.zeros((N, NX))
        self.x0 = np.zeros(NX)
        self.x_ref = np.zeros((N, NX))
        self._contacts = np.zeros((N, self.n_feet), dtype=bool)
        G = np.kron(np.eye(N * self.n_feet), _pyramid(self.mu))
        h = np.zeros(G.shape[0])
        self._lb = np.zeros(self.n_forces)
        self._ub = np.zeros(self.n_forces)
        if shape == "condensed":
            self._P = np.eye(self.n_forces)
            self._q = np.zeros(self.n_forces)
            self._G = G
            self._Su = np.zeros((N * NX, self.n_forces))
            self._free = np.zeros((N, NX))
            self._problem = qpsolvers.Problem(self._P, self._q, G, h, lb=self._lb, ub=self._ub)
        else:
            self._build_sparse(G, h)

    # -- structure -----------------------------------------------------------
    def _build_sparse(self, G_forces: np.ndarray, h: np.ndarray) -> None:
        """z = (U, E); P = diag(R, Q); equalities E_{k+1} - A_k E_k - B_k U_k = drift_k."""
        N, nu, nf = self.horizon, self.nu, self.n_forces
        nz = nf + N * NX
        diag = np.concatenate([np.full(nf, 2.0 * self.R), np.tile(2.0 * self.Q, N)])
        # explicit zeros kept: the pattern is the one every tick fills
        idx = np.arange(nz)
        self._P = sp.csc_matrix((diag, (idx, idx)), shape=(nz, nz))
        self._q = np.zeros(nz)
        mask = np.zeros((N * NX, nz), dtype=bool)
        for k in range(N):
            rows = slice(k * NX, (k + 1) * NX)
            mask[rows, k * nu : (k + 1) * nu] = True  # B_k
            mask[rows, nf + k * NX : nf + (k + 1) * NX] |= np.eye(NX, dtype=bool)  # x_{k+1}
            if k:
                mask[rows, nf + (k - 1) * NX : nf + k * NX] = True  # A_k
        r, c = np.nonzero(mask.T)  # column-major: the order of a CSC matrix's data
        self._Aeq = sp.csc_matrix((np.ones(r.size), (c, r)), shape=(N * NX, nz))
        self._Aeq.sort_indices()
        cols = np.repeat(np.arange(nz), np.diff(self._Aeq.indptr))
        self._gather = (self._Aeq.indices, cols)
        self._Adense = np.zeros((N * NX, nz))
        self._beq = np.zeros(N * NX)
        G = sp.csc_matrix(np.hstack([G_forces, np.zeros((G_forces.shape[0], N * NX))]))
        lb = np.concatenate([self._lb, np.full(N * NX, -np.inf)])
        ub = np.concatenate([self._ub, np.full(N * NX, np.inf)])
        self._lb, self._ub = lb[:nf], ub[:nf]
        self._lbz, self._ubz = lb, ub
        self._problem = qpsolvers.Problem(self._P, self._q, G, h, self._Aeq, self._beq, lb, ub)

    @property
    def problem(self) -> qpsolvers.Problem:
        """The MPC QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    # -- model -----------------------------------------------------------------
    def discretise(self, psi: np.ndarray, feet: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(A_d, B_d, d_d)`` of each step about yaw ``psi`` (N,) [rad] with feet (N, n, 3) [m]
        from the CoM, stacked (N, 12, 12), (N, 12, 3n), (N, 12).

        With ``A_c``'s two blocks (``R_z'`` from omega to Theta, ``I`` from v to p) the
        hold is ``A_d = I + A_c dt``, ``B_d = B_c dt + A_c B_c dt^2 / 2``, ``d_d`` alike.
        """
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        feet = np.asarray(feet, dtype=float).reshape(psi.shape[0], self.n_feet, 3)
        N, n, h = psi.shape[0], self.n_feet, self.dt
        c, s = np.cos(psi), np.sin(psi)
        RzT = np.zeros((N, 3, 3))  # R_z(psi)'
        RzT[:, 0, 0] = RzT[:, 1, 1] = c
        RzT[:, 0, 1], RzT[:, 1, 0] = s, -s
        RzT[:, 2, 2] = 1.0
        inv_iw = np.swapaxes(RzT, 1, 2) @ self._inv_inertia @ RzT  # R I^-1 R'
        sk = np.zeros((N, n, 3, 3))  # [r_i]x
        sk[..., 0, 1], sk[..., 0, 2] = -feet[..., 2], feet[..., 1]
        sk[..., 1, 0], sk[..., 1, 2] = feet[..., 2], -feet[..., 0]
        sk[..., 2, 0], sk[..., 2, 1] = -feet[..., 1], feet[..., 0]
        # omega' per force: Bw[k, :, 3f:3f+3] = inv_iw[k] [r_f]x
        Bw = np.swapaxes(inv_iw[:, None] @ sk, 1, 2).reshape(N, 3, 3 * n)
        Bv = np.tile(np.eye(3) / self.mass, (1, n))  # v' per force
        A = np.broadcast_to(np.eye(NX), (N, NX, NX)).copy()
        A[:, 0:3, 6:9] = RzT * h
        A[:, 3:6, 9:12] += np.eye(3) * h
        B = np.zeros((N, NX, 3 * n))
        B[:, 0:3] = RzT @ Bw * (h * h / 2)
        B[:, 3:6] = Bv * (h * h / 2)
        B[:, 6:9] = Bw * h
        B[:, 9:12] = Bv * h
        d = np.zeros((N, NX))
        d[:, 5], d[:, 11] = -self.gravity * h * h / 2, -self.gravity * h
        return A, B, d

    def rollout(self, x0: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """States ``x_1 .. x_N`` of the last :meth:`update`'s model under ``forces`` (N, 3n)."""
        xs = np.empty((self.horizon, NX))
        x = np.asarray(x0, dtype=float)
        for k in range(self.horizon):
            x = self.A[k] @ x + self.B[k] @ forces[k] + self.d[k]
            xs[k] = x
        return xs

    # -- per tick ------------------------------------------------------------
    def update(
        self,
        x0: np.ndarray,
        x_ref: np.ndarray,
        contacts: np.ndarray,
        feet: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """Refill the QP for a measured state, a reference and a contact schedule.

        Args:
            x0: measured state (12,).
            x_ref: reference states ``x_1 .. x_N``, (N, 12); its yaw column is the
                linearisation yaw ``psi_k``.
            contacts: (N, n_feet) bool, True where a foot is in stance at step k.
            feet: (N, n_feet, 3) foot positions relative to the CoM, world frame [m]
                (the planned footholds of each step), or (n_feet, 3) held over the horizon.

        Returns:
            The changed fields (``lb``/``ub`` only when the schedule changed).

        Raises:
            ProblemError: a shape that disagrees or a non-finite entry.
        """
        N, n = self.horizon, self.n_feet
        x0 = array("x0", x0, (NX,))
        x_ref = array("x_ref", x_ref, (N, NX))
        contacts = np.asarray(contacts, dtype=bool)
        if contacts.shape != (N, n):
            raise ProblemError(
                f"contacts has shape {contacts.shape}; expected ({N}, {n})", field="contacts"
            )
        feet = np.asarray(feet, dtype=float)
        if feet.shape == (n, 3):
            feet = np.broadcast_to(feet, (N, n, 3))
        feet = array("feet", feet, (N, n, 3))
        self.x0[:] = x0
        self.x_ref[:] = x_ref
        self.A[:], self.B[:], self.d[:] = self.discretise(x_ref[:, 2], feet)
        changed = self._condensed() if self.shape == "condensed" else self._sparse()
        if not np.array_equal(contacts, self._contacts):
            self._contacts[:] = contacts
            stance = np.repeat(contacts.reshape(-1), 3)
            z = np.tile([False, False, True], N * n)
            self._lb[:] = np.where(stance & z, self.fz_min, np.where(stance, -np.inf, 0.0))
            self._ub[:] = np.where(stance & z, self.fz_max, np.where(stance, np.inf, 0.0))
            if self.shape == "sparse":
                changed |= {"lb": self._lbz, "ub": self._ubz}
            else:
                changed |= {"lb": self._lb, "ub": self._ub}
        return changed

    def _condensed(self) -> dict[str, np.ndarray]:
        """P = 2 (S_u' Qbar S_u + R), q = 2 S_u' Qbar (S_x x0 + S_d - X_ref)."""
        N, nu = self.horizon, self.nu
        Su = np.zeros((N * NX, self.n_forces))
        free = np.empty((N, NX))  # S_x x0 + S_d: the states with no force
        x = self.x0
        for k in range(N):
            rows = slice(k * NX, (k + 1) * NX)
            if k:
                Su[rows, : k * nu] = self.A[k] @ Su[(k - 1) * NX : k * NX, : k * nu]
            Su[rows, k * nu : (k + 1) * nu] = self.B[k]
            x = self.A[k] @ x + self.d[k]
            free[k] = x
        sq = np.sqrt(np.tile(self.Q, N))
        L = sq[:, None] * Su
        np.matmul(L.T, L, out=self._P)
        self._P *= 2.0
        self._P.flat[:: self.n_forces + 1] += 2.0 * self.R
        np.matmul(L.T, sq * (free - self.x_ref).reshape(-1), out=self._q)
        self._q *= 2.0
        self._Su, self._free = Su, free
        return {"P": self._P, "q": self._q}

    def _sparse(self) -> dict[str, np.ndarray]:
        N, nu, nf = self.horizon, self.nu, self.n_forces
        D = self._Adense
        for k in range(N):
            rows = slice(k * NX, (k + 1) * NX)
            D[rows, k * nu : (k + 1) * nu] = -self.B[k]
            D[rows, nf + k * NX : nf + (k + 1) * NX] = np.eye(NX)
            if k:
                D[rows, nf + (k - 1) * NX : nf + k * NX] = -self.A[k]
        self._Aeq.data[:] = D[self._gather]
        self._beq[:] = self._drift().reshape(-1)
        return {"A": self._Aeq, "b": self._beq}

    def _drift(self) -> np.ndarray:
        """The sparse shape's right-hand sides in the states' errors ``e_k = x_k - x_ref,k``
        (N, 12): ``A_0 x_0 + d_0 - x_ref,1`` and ``d_k + A_k x_ref,k - x_ref,k+1``."""
        xr = self.x_ref
        out = self.d - xr
        out[0] += self.A[0] @ self.x0
        out[1:] += np.einsum("kij,kj->ki", self.A[1:], xr[:-1])
        return out

    def plan(self, x: np.ndarray) -> MpcPlan:
        """The forces and predicted states of a QP solution."""
        U = np.asarray(x[: self.n_forces], dtype=float).reshape(self.horizon, self.nu)
        if self.shape == "sparse":  # the errors from the reference
            states = np.asarray(x[self.n_forces :], dtype=float).reshape(self.horizon, NX)
            states = states + self.x_ref
        else:
            states = self._free + (self._Su @ U.reshape(-1)).reshape(self.horizon, NX)
        return MpcPlan(U.reshape(self.horizon, self.n_feet, 3).copy(), states)

    # -- reference form --------------------------------------------------------
    def cvxpy_values(self) -> dict[str, np.ndarray]:
        """The cvxpy form's Parameter values after the last :meth:`update`, by name."""
        values = {"stance": self._contacts * 1.0}
        N, nu = self.horizon, self.nu
        if self.shape == "condensed":
            values |= {"free": self._free, "x_ref": self.x_ref}
            values |= {
                f"Su{k}": self._Su[k * NX : (k + 1) * NX, : (k + 1) * nu] for k in range(N)
            }
        else:
            values["drift"] = self._drift()
            values |= {f"A{k}": self.A[k] for k in range(1, N)}
            values |= {f"B{k}": self.B[k] for k in range(N)}
        return values

    def cvxpy_form(self) -> CvxpyForm:
        """The shape's QP in cvxpy (DPP), ``x`` ordered as the matrix form's; Parameter
        values those of the last :meth:`update` (:meth:`cvxpy_values`).

        ``sparse``: variables ``(U, E)``, Parameters ``A_k``, ``B_k``, ``drift``, ``stance``.
        ``condensed``: variable ``U``, Parameters ``Su{k}`` (block row ``k`` of ``S_u`` up
        to its diagonal, (12, 3n(k+1)): the yaw's and the feet's input map), ``free``
        (``S_x x0 + S_d``), ``x_ref``, ``stance``. The cost is the matrix form's up to a
        constant. In both, the schedule is in the forces' bounds (``stance``: a swing foot's
        forces in ``[0, 0]``), so the structure is fixed.
        """
        import cvxpy as cp

        N, nu = self.horizon, self.nu
        U = cp.Variable(N * nu, name="U")  # (f_x, f_y, f_z) of foot i at step k: 3 (k n + i)
        stance = cp.Parameter((N, self.n_feet), name="stance", value=self._contacts * 1.0)
        on = cp.vec(stance, order="C")
        fx, fy, fz = U[0::3], U[1::3], U[2::3]
        constraints = [fz >= self.fz_min * on, fz <= self.fz_max * on]
        constraints += [cp.abs(fx) <= self.mu * fz, cp.abs(fy) <= self.mu * fz]  # pyramids
        # |f_t| <= mu fz_max: implied in stance, [0, 0] in swing as the matrix form's bounds
        # (else the pyramid rows alone zero f_t, a degenerate vertex quadprog refuses)
        t_max = self.mu * self.fz_max * on
        constraints += [c for f in (fx, fy) for c in (f >= -t_max, f <= t_max)]
        cost = self.R * cp.sum_squares(U)
        params: dict[str, object] = {"stance": stance}
        v = self.cvxpy_values()
        if self.shape == "condensed":
            free = cp.Parameter((N, NX), name="free", value=v["free"].copy())
            x_ref = cp.Parameter((N, NX), name="x_ref", value=v["x_ref"].copy())
            Su = [
                cp.Parameter((NX, (k + 1) * nu), name=f"Su{k}", value=v[f"Su{k}"].copy())
                for k in range(N)
            ]
            sq = np.sqrt(self.Q)
            for k in range(N):  # x_k - x_ref,k = Su_k U_{0..k} + free_k - x_ref,k
                err = Su[k] @ U[: (k + 1) * nu] + free[k] - x_ref[k]
                cost += cp.sum_squares(cp.multiply(sq, err))
            params |= {"free": free, "x_ref": x_ref} | {f"Su{k}": Su[k] for k in range(N)}
            return CvxpyForm(cp.Problem(cp.Minimize(cost), constraints), U, params)
        X = cp.Variable((N, NX), name="X")
        A = {k: cp.Parameter((NX, NX), name=f"A{k}", value=v[f"A{k}"].copy()) for k in range(1, N)}
        B = [cp.Parameter((NX, nu), name=f"B{k}", value=v[f"B{k}"].copy()) for k in range(N)]
        # A_0 x0 + d_0 - x_ref,1 and d_k + A_k x_ref,k - x_ref,k+1: products of Parameters
        # are not DPP
        drift = cp.Parameter((N, NX), name="drift", value=v["drift"])
        for k in range(N):
            prior = drift[k] if k == 0 else A[k] @ X[k - 1] + drift[k]
            constraints.append(X[k] == prior + B[k] @ U[k * nu : (k + 1) * nu])
            cost += cp.sum(cp.multiply(self.Q, cp.square(X[k])))
        z = cp.hstack([U, cp.vec(X, order="C")])
        params |= {"drift": drift} | {f"A{k}": A[k] for k in range(1, N)}
        params |= {f"B{k}": B[k] for k in range(N)}
        return CvxpyForm(cp.Problem(cp.Minimize(cost), constraints), z, params)


def _pyramid(mu: float) -> np.ndarray:
    """Four rows ``C f <= 0`` of one foot's pyramid on flat ground: |f_x|, |f_y| <= mu f_z."""
    return np.array(
        [[1.0, 0.0, -mu], [-1.0, 0.0, -mu], [0.0, 1.0, -mu], [0.0, -1.0, -mu]]
    )
