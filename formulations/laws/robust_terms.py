"""Bounded-gain robust tracking terms, (2)-(11) and (24)-(29) of 000_98b9b23efc42d050.txt.

The robot (1) ``M(q) qdd + C(q, qd) qd + F(q, qd, t) = tau + tau_d`` is linear in its
parameters, ``M nu_dot + C nu + F = Y(q, qd, nu, nu_dot) K`` (6), with the errors
``e = q_d - q``, ``r = e_dot + Lambda e``, ``nu = qd_d + Lambda e`` (5). The parameter
error is bounded, ``|K - K0| <= rho`` (2), and so is the unstructured disturbance,
``|tau_d| <= w1 + w2 |q| + w3 |qd| = w'Q`` (3)-(4). The law (9) is

    tau = Y K0 + K_r r + u_rho + u_d

with the discontinuous terms (10)-(11) or their boundary-layer versions (24)-(25)
(widths ``eps`` on ``|Y'r|`` and ``delta`` on ``|r|``). With the Lyapunov function (12)
``V = r'Mr/2 + e' Lambda K_r e`` the discontinuous law gives ``dV/dt <= -V1`` (20),
``V1 = e' Lambda K_r Lambda e + e_dot' K_r e_dot`` (16), and the continuous law gives
``dV/dt <= -V1 + (delta w'Q + rho eps)/4`` (26), hence ``dV/dt < 0`` outside the
ball (29) ``|x| > ((delta w'Q + rho eps) / (4 lambda_min(P)))^0.5``, ``x = (e, e_dot)``.

The extracted text of (12), (16), (26)-(29) is garbled; the forms above are the
standard Spong-style derivation they come from (``P = diag(Lambda K_r Lambda, K_r)``
in (27), diagonal ``Lambda`` and ``K_r``), with the constant 1/4 the maximum of
``rho |Y'r| - rho |Y'r|^2 / eps`` over ``|Y'r|``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from formulations._checks import array, positive
from workbench.errors import ProblemError


class RobustTerms(NamedTuple):
    """The two robust terms of (9).

    Attributes:
        u_rho: compensation of the parametric uncertainty [N m], (10) or (24).
        u_d: compensation of the unstructured uncertainty [N m], (11) or (25).
    """

    u_rho: np.ndarray
    u_d: np.ndarray


def uncertainty_basis(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``Q = (1, |q|, |qd|)`` of (4), so that ``|tau_d| <= w'Q``."""
    return np.array([1.0, float(np.linalg.norm(q)), float(np.linalg.norm(qd))])


@njit(cache=True)
def disturbance_bound(w: np.ndarray, q: np.ndarray, qd: np.ndarray) -> float:  # pragma: no cover
    """``w'Q = w1 + w2 |q| + w3 |qd|`` of (3)-(4) [N m] (compiled)."""
    return w[0] + w[1] * np.sqrt(np.sum(q * q)) + w[2] * np.sqrt(np.sum(qd * qd))


@njit(cache=True)
def terms_into(
    Y: np.ndarray, r: np.ndarray, rho: float, wQ: float, eps: float, delta: float,
    u_rho: np.ndarray, u_d: np.ndarray,
) -> None:  # pragma: no cover - numba
    """``u_rho = rho Y Y'r / max(|Y'r|, eps)``, ``u_d = w'Q r / max(|r|, delta)`` into
    ``u_rho``, ``u_d`` (n,), each zero where its denominator is; ``eps = delta = 0`` gives
    (10)-(11), positive ones (24)-(25). Each row's sum ``Y[i] . Y'r`` runs in column order,
    the rows interleaved (a strict floating-point sum of one row at a time cannot
    pipeline; the same bits)."""
    n, m = Y.shape
    Ytr = np.zeros(m)
    for i in range(n):
        for j in range(m):
            Ytr[j] += Y[i, j] * r[i]
    den_rho = max(np.sqrt(np.sum(Ytr * Ytr)), eps)
    den_d = max(np.sqrt(np.sum(r * r)), delta)
    for i in range(n):
        u_rho[i] = 0.0
        u_d[i] = 0.0
    if den_rho > 0.0:
        for j in range(m):
            y = Ytr[j]
            for i in range(n):
                u_rho[i] += Y[i, j] * y
        for i in range(n):
            u_rho[i] = rho * u_rho[i] / den_rho
    if den_d > 0.0:
        for i in range(n):
            u_d[i] = wQ * r[i] / den_d


@njit(cache=True)
def _terms(
    Y: np.ndarray, r: np.ndarray, rho: float, wQ: float, eps: float, delta: float
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - numba
    """:func:`terms_into` into new arrays."""
    u_rho, u_d = np.empty(Y.shape[0]), np.empty(Y.shape[0])
    terms_into(Y, r, rho, wQ, eps, delta, u_rho, u_d)
    return u_rho, u_d


def discontinuous_terms(Y: np.ndarray, r: np.ndarray, rho: float, wQ: float) -> RobustTerms:
    """(10)-(11): ``u_rho = rho Y Y'r / |Y'r|``, ``u_d = w'Q r / |r|`` (zero where the norm is).

    Args:
        Y: regressor (n, m) of (6).
        r: filtered error (n,) of (5) [rad/s].
        rho: bound on ``|K - K0|`` of (2).
        wQ: the disturbance bound ``w'Q`` of (3)-(4) [N m].
    """
    return RobustTerms(*_terms(_f64(Y), _f64(r), float(rho), float(wQ), 0.0, 0.0))


def boundary_layer_terms(
    Y: np.ndarray, r: np.ndarray, rho: float, wQ: float, eps: float, delta: float
) -> RobustTerms:
    """(24)-(25): (10)-(11) outside the boundary layers, linear inside them.

    ``u_rho = rho Y Y'r / max(|Y'r|, eps)``, ``u_d = w'Q r / max(|r|, delta)``.

    Args:
        Y: regressor (n, m) of (6).
        r: filtered error (n,) of (5) [rad/s].
        rho: bound on ``|K - K0|`` of (2).
        wQ: the disturbance bound ``w'Q`` [N m].
        eps: boundary layer on ``|Y'r|`` (> 0).
        delta: boundary layer on ``|r|`` [rad/s] (> 0).
    """
    return RobustTerms(*_terms(_f64(Y), _f64(r), float(rho), float(wQ), float(eps), float(delta)))


def _f64(x: np.ndarray) -> np.ndarray:
    """``x`` as a float64 array (no copy when it is one)."""
    return np.asarray(x, dtype=np.float64)


class RobustTrackingLaw:
    """The robust tracking law (9) with the terms (10)-(11) or (24)-(25).

    Args:
        Lambda: diagonal of ``Lambda`` (n,) of (5) [1/s], > 0.
        K_r: diagonal of the PD gain ``K`` (n,) of (8) [N m s/rad], > 0.
        K0: nominal parameters (m,) of (2), (8).
        rho: parametric bound of (2).
        w: ``(w1, w2, w3)`` of (3) [N m, N m/rad, N m s/rad], >= 0.
        eps: boundary layer of (24); None selects the discontinuous law (10).
        delta: boundary layer of (25) [rad/s]; None selects the discontinuous law (11).

    Raises:
        ProblemError: a gain or bound outside its valid range.
    """

    def __init__(
        self,
        Lambda: np.ndarray,
        K_r: np.ndarray,
        K0: np.ndarray,
        rho: float,
        w: np.ndarray,
        eps: float | None = None,
        delta: float | None = None,
    ) -> None:
        self.Lambda = array("Lambda", Lambda, (None,))
        n = self.Lambda.shape[0]
        self.K_r = array("K_r", K_r, (n,))
        if (self.Lambda <= 0).any() or (self.K_r <= 0).any():
            raise ProblemError(
                "Lambda and K_r must be > 0 (diagonal positive definite)", field="Lambda"
            )
        self.K0 = array("K0", K0, (None,))
        self.rho = positive("rho", rho, allow_zero=True)
        self.w = array("w", w, (3,))
        if (self.w < 0).any():
            raise ProblemError("w = (w1, w2, w3) of (3) must be >= 0", field="w")
        if (eps is None) != (delta is None):
            raise ProblemError("give both eps and delta (continuous law) or neither", field="eps")
        self.eps = None if eps is None else positive("eps", eps)
        self.delta = None if delta is None else positive("delta", delta)

    def errors(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """``r = e_dot + Lambda e`` of (5)."""
        return e_dot + self.Lambda * e

    def torque(
        self, Y: np.ndarray, e: np.ndarray, e_dot: np.ndarray, q: np.ndarray, qd: np.ndarray
    ) -> np.ndarray:
        """``tau = Y K0 + K_r r + u_rho + u_d`` (9) [N m].

        Args:
            Y: regressor ``Y(q, qd, nu, nu_dot)`` (n, m) of (6).
            e: position error ``q_d - q`` [rad].
            e_dot: velocity error [rad/s].
            q: joint positions [rad] (for ``Q`` of (4)).
            qd: joint velocities [rad/s].
        """
        r = self.errors(e, e_dot)
        wQ = disturbance_bound(self.w, _f64(q), _f64(qd))
        if self.eps is None or self.delta is None:
            terms = discontinuous_terms(Y, r, self.rho, wQ)
        else:
            terms = boundary_layer_terms(Y, r, self.rho, wQ, self.eps, self.delta)
        return Y @ self.K0 + self.K_r * r + terms.u_rho + terms.u_d

    def lyapunov(self, M: np.ndarray, e: np.ndarray, e_dot: np.ndarray) -> float:
        """``V = r'Mr/2 + e' Lambda K_r e`` (12)."""
        r = self.errors(e, e_dot)
        return float(0.5 * r @ M @ r + e @ (self.Lambda * self.K_r * e))

    def ultimate_bound(self, q: np.ndarray, qd: np.ndarray) -> float:
        """The radius of (29) on ``|(e, e_dot)|`` outside which ``dV/dt < 0`` [rad, rad/s].

        Zero for the discontinuous law (20).
        """
        if self.eps is None or self.delta is None:
            return 0.0
        wQ = disturbance_bound(self.w, _f64(q), _f64(qd))
        lam = float(min(np.min(self.Lambda * self.K_r * self.Lambda), np.min(self.K_r)))
        return float(np.sqrt((self.delta * wQ + self.rho * self.eps) / (4.0 * lam)))
