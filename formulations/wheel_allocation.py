"""Wheel torque allocation for an over-actuated wheeled base, (34)-(39) in 003_bb7750d12d53ccc7.txt.

The ARC controller of 003 asks for a longitudinal force ``u_xd`` and a yaw moment
``u_phi_d`` (and, for a base that can push sideways, a lateral force). The allocation
splits them over the wheels by minimising the tyre-load-weighted effort (34)

    J = sum_i W_i (Fx_i^2 + Fy_i^2) / N_i^2

under the virtual force/moment equalities (36)-(37), which the paper solves in closed
form with Lagrange multipliers (38). The QP adds what the closed form cannot: the
friction limit ``|Fx_i| <= mu N_i`` (or a friction circle, as a polygon, with the lateral
forces), motor torque saturation through (39) ``tau_i = r Fx_i + ff_i``, and a lifted
wheel (``N_i = 0``) that carries no force. Any number of wheels, any geometry.

Wheel ``i`` sits at ``positions[i] = (x_i, y_i)`` [m] from the centre of mass, x forward
and y to the left, so that its forces make the yaw moment ``x_i Fy_i - y_i Fx_i``;
the paper's four wheels are ``(lf, w), (lf, -w), (-lr, w), (-lr, -w)`` (wheels 1-4 of (36)).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers

from formulations import _kernels
from formulations._checks import array, nonnegative_array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError


class AllocationCommand(NamedTuple):
    """The allocated wheel forces and motor torques.

    Attributes:
        fx: longitudinal tyre force per wheel [N].
        fy: lateral tyre force per wheel [N] (the given lateral forces when they are
            not allocated).
        torques: motor torque per wheel by (39), ``r Fx_i + ff_i`` [N m].
        residual: virtual input achieved minus requested, ``(fx, mz)`` or ``(fx, fy, mz)``
            [N, N m]; zero when the equalities (37) hold.
    """

    fx: np.ndarray
    fy: np.ndarray
    torques: np.ndarray
    residual: np.ndarray


class ClosedForm(NamedTuple):
    """The Lagrange-multiplier solution of (38).

    Attributes:
        fx: longitudinal force per wheel [N].
        fy: lateral force per wheel [N] (zeros when lateral forces are not allocated).
        multipliers: the Lagrange multipliers ``lambda`` of the equalities, in the
            units of the scaled cost (one per equality row).
    """

    fx: np.ndarray
    fy: np.ndarray
    multipliers: np.ndarray


def _f64(value: object, shape: tuple[int, ...]) -> np.ndarray | None:
    """``value`` if it is already a contiguous float array of ``shape`` (the kernel checks
    its numbers), else None (the caller validates and converts it)."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == shape
        and value.flags.c_contiguous
    ):
        return value
    return None


def skid_steer_positions(half_width: float, lf: float, lr: float) -> np.ndarray:
    """The four wheel positions of 003's robot, ordered as wheels 1-4 of (36) [m].

    Args:
        half_width: ``w``, half the track width [m] (0.25 in 003).
        lf: centre of mass to front axle [m] (0.2 in 003).
        lr: centre of mass to rear axle [m] (0.2 in 003).
    """
    w = positive("half_width", half_width)
    return np.array([[lf, w], [lf, -w], [-lr, w], [-lr, -w]], dtype=float)


def nominal_normal_forces(mass: float, lf: float, lr: float, g: float = 9.81) -> np.ndarray:
    """The nominal vertical tyre forces of (35) for the four wheels of 003 [N]."""
    m = positive("mass", mass)
    front = m * g * lr / (2.0 * (lf + lr))
    rear = m * g * lf / (2.0 * (lf + lr))
    return np.array([front, front, rear, rear])


def _equality_matrix(positions: np.ndarray, lateral: bool) -> np.ndarray:
    """Rows of the virtual-input equalities (36)-(37): sum Fx, (sum Fy,) yaw moment."""
    x, y = positions[:, 0], positions[:, 1]
    n = positions.shape[0]
    if lateral:
        A = np.zeros((3, 2 * n))
        A[0, :n] = 1.0
        A[1, n:] = 1.0
        A[2, :n] = -y
        A[2, n:] = x
    else:
        A = np.vstack([np.ones(n), -y])
    return A


class WheelAllocation(Formulation):
    """Wheel torque allocation as a QP: (34) under (36)-(37), friction and torque limits.

    Decision variables: ``x = Fx`` (``n`` wheels) or, with ``lateral=True``,
    ``x = [Fx; Fy]`` (``2n``). The cost (34) is scaled by the mean normal force squared
    (the optimum is unchanged) so that ``P`` is of order one.

    Without lateral allocation (the paper's case, a skid-steer base whose lateral forces
    are not commanded) the given lateral forces enter the moment balance as in (37):
    ``M_d = u_phi_d - sum_i x_i Fy_i``. With lateral allocation each wheel's force stays
    in a friction circle approximated by the inscribed regular polygon with
    ``polygon_sides`` sides.

    Args:
        positions: wheel contact points relative to the centre of mass, shape (n, 2) [m].
        radius: wheel radius ``r`` of (39) [m].
        mu: friction coefficient [-].
        tau_max: motor torque limit per wheel (scalar or shape (n,)) [N m].
        lateral: allocate lateral forces too (needs steerable or omnidirectional wheels).
        polygon_sides: sides of the friction polygon (with ``lateral=True``), >= 3.
        lift_threshold: normal force below which a wheel counts as lifted [N].
        force_tol: the formulation's acceptance of a solution (:meth:`Formulation.accepts`):
            force balance (36)-(37), friction and torque bounds and the cost gradient [N].

    Raises:
        ProblemError: a shape or value outside its valid range, or a geometry whose
            equalities are rank-deficient (e.g. all wheels on one line along x).
    """

    def __init__(
        self,
        positions: np.ndarray,
        radius: float,
        mu: float,
        tau_max: float | np.ndarray,
        lateral: bool = False,
        polygon_sides: int = 8,
        lift_threshold: float = 1e-6,
        force_tol: float = 1e-3,
    ) -> None:
        self.positions = array("positions", positions, (None, 2)).copy()
        n = self.positions.shape[0]
        if n < 2:
            raise ProblemError(
                f"positions has {n} wheel(s); allocation needs at least 2", field="positions"
            )
        self.n_wheels = n
        self.radius = positive("radius", radius)
        self.mu = positive("mu", mu)
        self.tau_max = np.broadcast_to(
            nonnegative_array("tau_max", np.atleast_1d(tau_max), (None,)), (n,)
        ).copy()
        self.lateral = bool(lateral)
        if polygon_sides < 3:
            raise ProblemError(
                f"polygon_sides = {polygon_sides}; a polygon needs >= 3 sides",
                field="polygon_sides",
            )
        self.polygon_sides = int(polygon_sides)
        self.lift_threshold = positive("lift_threshold", lift_threshold)
        self.acceptance_tol = positive("force_tol", force_tol)
        self._A = _equality_matrix(self.positions, self.lateral)
        if np.linalg.matrix_rank(self._A) < self._A.shape[0]:
            raise ProblemError(
                "the wheel positions make the force/moment equalities rank-deficient "
                "(e.g. every wheel at the same lateral offset); place wheels on both sides",
                field="positions",
            )
        nx = 2 * n if self.lateral else n
        self._P = np.eye(nx)
        self._q = np.zeros(nx)
        self._b = np.zeros(self._A.shape[0])
        self._lb = np.zeros(nx)
        self._ub = np.zeros(nx)
        self._fy_given = np.zeros(n)
        self._ff = np.zeros(n)
        self._normal = np.full(n, np.nan)
        self._weights = np.full(n, np.nan)
        self._ones = np.ones(n)
        self._x = np.ascontiguousarray(self.positions[:, 0])
        self._cos_half = float(np.cos(np.pi / self.polygon_sides))
        self._G: np.ndarray | None = None
        self._h: np.ndarray | None = None
        if self.lateral:
            k = self.polygon_sides
            ang = 2.0 * np.pi * np.arange(k) / k
            G = np.zeros((k * n, nx))
            for i in range(n):
                G[i * k : (i + 1) * k, i] = np.cos(ang)
                G[i * k : (i + 1) * k, n + i] = np.sin(ang)
            self._G = G
            self._h = np.zeros(k * n)
        self._h_k = np.zeros(0) if self._h is None else self._h  # the kernel's h
        self._problem = qpsolvers.Problem(
            self._P, self._q, self._G, self._h, self._A, self._b, self._lb, self._ub
        )
        self.update(np.zeros(3), np.ones(n))

    @property
    def problem(self) -> qpsolvers.Problem:
        """The allocation QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    def update(
        self,
        F_des: np.ndarray,
        normal_forces: np.ndarray,
        weights: np.ndarray | None = None,
        lateral_forces: np.ndarray | None = None,
        feedforward: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Refill the QP for a new virtual input.

        Args:
            F_des: ``(fx, fy, mz)``: longitudinal force [N], lateral force [N] and yaw
                moment [N m] from the motion controller (``u_xd``, ``u_y``, ``u_phi_d``
                of (30), (36)). ``fy`` is used only with ``lateral=True``.
            normal_forces: ``N_i`` [N], shape (n,), e.g. (35); ``N_i = 0`` lifts wheel i.
            weights: ``W_i`` of (34), shape (n,), > 0 (default ones).
            lateral_forces: the lateral tyre forces [N] when they are not allocated
                (they enter ``M_d`` of (37)); default zero.
            feedforward: ``ff_i = J_ri dw_di + c_ri w_di + f_ri`` of (39) [N m], the wheel
                dynamics part of the motor torque (default zero); it shifts the torque
                saturation bounds on ``Fx_i``.

        Returns:
            The changed QP fields: ``b`` always; ``P`` when the normal forces or weights
            differ from the last update's; ``lb``, ``ub`` (and ``h`` with lateral
            allocation) when the normal forces changed or a ``feedforward`` is given (a
            given feedforward always counts as changed, so that of two updates in one tick
            the second still reports the bounds the first one moved).

        Raises:
            ProblemError: a shape or value outside its valid range.
        """
        n = self.n_wheels
        fd, N = _f64(F_des, (3,)), _f64(normal_forces, (n,))
        W = self._ones if weights is None else _f64(weights, (n,))
        fy = None if lateral_forces is None else _f64(lateral_forces, (n,))
        ff = None if feedforward is None else _f64(feedforward, (n,))
        if (
            fd is None
            or N is None
            or W is None
            or (fy is None and lateral_forces is not None)
            or (ff is None and feedforward is not None)
        ):
            fd, N, W, fy, ff = self._validate(F_des, normal_forces, weights, lateral_forces,
                                              feedforward)
        status = _kernels.allocation_update(
            fd, N, W, self._fy_given if fy is None else fy, fy is not None,
            self._ff if ff is None else ff, ff is not None, self._x, self.tau_max, self.radius,
            self.mu, self.lift_threshold, self.polygon_sides, self._cos_half, self._normal,
            self._weights, self._fy_given, self._ff, self._P, self._lb, self._ub, self._b,
            self._h_k,
        )
        if status < 0:
            self._validate(F_des, normal_forces, weights, lateral_forces, feedforward)
            raise ProblemError(
                "every wheel is lifted (all normal forces 0); nothing can carry force",
                field="normal_forces",
            )
        if status == 0:
            return {"b": self._b}
        changed: dict[str, np.ndarray] = {}
        if status & _kernels.P_CHANGED:
            changed["P"] = self._P
        changed["b"] = self._b
        if status & _kernels.BOUNDS_CHANGED:
            if self._h is not None:
                changed["h"] = self._h
            changed.update(lb=self._lb, ub=self._ub)
        return changed

    def _validate(
        self,
        F_des: np.ndarray,
        normal_forces: np.ndarray,
        weights: np.ndarray | None,
        lateral_forces: np.ndarray | None,
        feedforward: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The inputs of :meth:`update` as float arrays; raises the error of the first bad one."""
        n = self.n_wheels
        fd = np.ascontiguousarray(array("F_des", F_des, (3,)))
        N = np.ascontiguousarray(nonnegative_array("normal_forces", normal_forces, (n,)))
        W = self._ones if weights is None else np.ascontiguousarray(array("weights", weights, (n,)))
        if (W <= 0).any():
            raise ProblemError("weights must be > 0 (W_i of (34))", field="weights")
        fy = ff = None
        if lateral_forces is not None:
            fy = np.ascontiguousarray(array("lateral_forces", lateral_forces, (n,)))
        if feedforward is not None:
            ff = np.ascontiguousarray(array("feedforward", feedforward, (n,)))
        return fd, N, W, fy, ff

    def command(self, x: np.ndarray) -> AllocationCommand:
        """Wheel forces and the motor torques of (39) from a QP solution ``x``."""
        n = self.n_wheels
        fx = np.array(x[:n], dtype=float)
        fy = np.array(x[n:], dtype=float) if self.lateral else self._fy_given.copy()
        torques = self.radius * fx + self._ff
        return AllocationCommand(fx, fy, torques, self._A @ x - self._b)

    def closed_form(
        self, F_des: np.ndarray, normal_forces: np.ndarray, weights: np.ndarray | None = None
    ) -> ClosedForm:
        """The Lagrange-multiplier solution of (38), no bounds (uses the given lateral forces).

        Minimising ``sum_i c_i F_i^2`` with ``c_i = W_i / N_i^2`` under ``A F = b`` gives
        ``F = C^-1 A' (A C^-1 A')^-1 b``; ``C^-1 = diag(N_i^2 / W_i)`` has no division by
        ``N_i``, so a lifted wheel (``N_i = 0``) gets zero force. Same arguments as
        :meth:`update` (lateral forces and feedforward as last set there).
        """
        n = self.n_wheels
        fd = array("F_des", F_des, (3,))
        N = nonnegative_array("normal_forces", normal_forces, (n,))
        W = np.ones(n) if weights is None else array("weights", weights, (n,))
        if (W <= 0).any():
            raise ProblemError("weights must be > 0 (W_i of (34))", field="weights")
        forces, lam = closed_form(self.positions, fd, N, W, self.lateral, self._fy_given)
        if self.lateral:
            return ClosedForm(forces[:n], forces[n:], lam)
        return ClosedForm(forces, self._fy_given.copy(), lam)

    def cvxpy_values(self) -> dict[str, np.ndarray]:
        """The cvxpy form's Parameter values after the last :meth:`update`, by name."""
        values = {"cost_weight": self._P.diagonal() * 0.5, "b": self._b, "lb": self._lb,
                  "ub": self._ub}
        if self._h is not None:
            values["h"] = self._h
        return values

    def cvxpy_form(self) -> CvxpyForm:
        """The allocation QP written in cvxpy; parameters ``cost_weight`` (``W_i/N_i^2``
        scaled), ``b`` (the equality right-hand side), ``lb``, ``ub`` (and ``h`` with lateral
        forces) take their values from the last :meth:`update` (:meth:`cvxpy_values`)."""
        import cvxpy as cp

        n = self.n_wheels
        nx = 2 * n if self.lateral else n
        v = self.cvxpy_values()
        F = cp.Variable(nx, name="F")
        cost_w = cp.Parameter(nx, nonneg=True, name="cost_weight", value=v["cost_weight"])
        b = cp.Parameter(self._b.shape[0], name="b", value=v["b"].copy())
        lb = cp.Parameter(nx, name="lb", value=v["lb"].copy())
        ub = cp.Parameter(nx, name="ub", value=v["ub"].copy())
        params = {"cost_weight": cost_w, "b": b, "lb": lb, "ub": ub}
        # (34): sum_i W_i (Fx_i^2 + Fy_i^2) / N_i^2, (37): the virtual inputs, bounds.
        constraints = [self._A @ F == b, F >= lb, F <= ub]
        if self._G is not None and self._h is not None:
            h = cp.Parameter(self._h.shape[0], name="h", value=v["h"].copy())
            params["h"] = h
            constraints.append(self._G @ F <= h)  # friction polygon
        problem = cp.Problem(cp.Minimize(cp.sum(cp.multiply(cost_w, cp.square(F)))), constraints)
        return CvxpyForm(problem, F, params)


def closed_form(
    positions: np.ndarray,
    F_des: np.ndarray,
    normal_forces: np.ndarray,
    weights: np.ndarray,
    lateral: bool = False,
    lateral_forces: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form allocation (38): ``F = C^-1 A' (A C^-1 A')^-1 b``, ``C = diag(W/N^2)``.

    Args:
        positions: wheel positions (n, 2) [m].
        F_des: ``(fx, fy, mz)`` [N, N, N m] (fy used only with ``lateral``).
        normal_forces: ``N_i`` [N]; a zero gives that wheel zero force.
        weights: ``W_i`` [-], > 0.
        lateral: allocate lateral forces too.
        lateral_forces: given lateral forces [N] (without ``lateral``), in ``M_d`` of (37).

    Returns:
        (forces, multipliers): ``Fx`` (or ``[Fx; Fy]``) [N] and the Lagrange multipliers
        of ``2 C F + A' lambda = 0`` (the unscaled cost (34)).
    """
    n = positions.shape[0]
    A = _equality_matrix(positions, lateral)
    cinv = normal_forces**2 / weights
    if lateral:
        cinv = np.concatenate([cinv, cinv])
        b = np.asarray(F_des, dtype=float)
    else:
        fy = np.zeros(n) if lateral_forces is None else lateral_forces
        b = np.array([F_des[0], F_des[2] - positions[:, 0] @ fy])
    S = (A * cinv) @ A.T
    nu = np.linalg.solve(S, b)
    forces = cinv * (A.T @ nu)
    return forces, -2.0 * nu
