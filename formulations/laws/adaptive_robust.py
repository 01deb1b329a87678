"""Adaptive robust control with discontinuous projection (003, (13)-(16), (25)-(33)).

Source: 003_bb7750d12d53ccc7.txt.

The error dynamics (12) of the skid-steer base are linear in the parameters
``theta`` (13), bounded in ``[theta_min, theta_max]``, up to a bounded lumped
uncertainty ``|Delta| <= delta_d`` (14). With ``s = e_dot + Lambda e`` (25) and
``V = s' M_t s / 2`` (26), the derivative is ``dV/dt = s'(u_t + Psi theta + Delta)`` (29).
The ARC law (30), (32) is

    u_t = u_a + u_s,  u_a = -Psi theta_hat,  u_s = -K s + u_s2

and the adaptation (15) ``d theta_hat/dt = Proj(Gamma eta)`` with the discontinuous
projection (16) and ``eta = Psi' s`` (the dynamic-level counterpart of (23); with it the
``theta_tilde`` terms cancel in ``V + theta_tilde' Gamma^-1 theta_tilde / 2``).

The document leaves ``u_s2`` to [27]: any term with (33) ``s'(u_s2 - Psi theta_tilde +
Delta) <= eps`` and ``s' u_s2 <= 0``. The smooth choice of Yao & Tomizuka is used,
``u_s2 = -h^2/(4 eps) s`` with ``h >= |Psi| |theta_max - theta_min| + |delta_d|``, which
meets (33) because ``-h^2 x^2/(4 eps) + h x <= eps``. Then
``dV/dt <= -s'Ks + eps``: V decreases whenever ``lambda_min(K) |s|^2 > eps``.

In discrete time (period ``dt``) the projected Euler step can still cross a bound, so
the estimate is also clipped to ``[theta_min, theta_max]`` (the discrete counterpart of
property P1 (17)).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from formulations._checks import array, positive
from workbench.errors import ProblemError


def projection(
    theta_hat: np.ndarray, rate: np.ndarray, theta_min: np.ndarray, theta_max: np.ndarray
) -> np.ndarray:
    """The discontinuous projection (16): zero a rate that pushes an estimate out of its bounds.

    Args:
        theta_hat: current estimates (p,).
        rate: the unprojected rate ``Gamma eta`` (p,).
        theta_min: lower bounds (p,).
        theta_max: upper bounds (p,).
    """
    out = np.array(rate, dtype=float)
    out[(theta_hat >= theta_max) & (rate > 0)] = 0.0
    out[(theta_hat <= theta_min) & (rate < 0)] = 0.0
    return out


class ArcOutput(NamedTuple):
    """One evaluation of the ARC law.

    Attributes:
        u_t: virtual input ``u_a + u_s`` of (30) (in the output coordinates of (10)).
        s: the switching-function-like quantity (25).
        u_a: adjustable model compensation ``-Psi theta_hat`` (30).
        u_s: robust term ``-K s + u_s2`` (32).
    """

    u_t: np.ndarray
    s: np.ndarray
    u_a: np.ndarray
    u_s: np.ndarray


class AdaptiveRobustControl:
    """The ARC law (25), (30)-(33) with the projected adaptation (15)-(16).

    Args:
        Lambda: diagonal of ``Lambda`` (n,) of (25) [1/s], > 0 (003 uses diag(5, 5)).
        K: (n, n) symmetric positive definite gain of (32).
        Gamma: diagonal of the adaptation rate ``Gamma`` (p,), >= 0 (0 freezes an estimate).
        theta_min: lower parameter bounds (p,) of (13).
        theta_max: upper parameter bounds (p,) of (13).
        delta_d: bound on the lumped uncertainty (n,) of (14).
        eps: the accuracy ``eps`` of (33), > 0.
        theta0: initial estimates (default the middle of the bounds).

    Raises:
        ProblemError: shapes that disagree, bounds in the wrong order, K not PD.
    """

    def __init__(
        self,
        Lambda: np.ndarray,
        K: np.ndarray,
        Gamma: np.ndarray,
        theta_min: np.ndarray,
        theta_max: np.ndarray,
        delta_d: np.ndarray,
        eps: float,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.Lambda = array("Lambda", Lambda, (None,))
        n = self.Lambda.shape[0]
        self.K = array("K", K, (n, n))
        if not np.allclose(self.K, self.K.T) or np.linalg.eigvalsh(self.K)[0] <= 0:
            raise ProblemError("K must be symmetric positive definite (32)", field="K")
        self.theta_min = array("theta_min", theta_min, (None,))
        p = self.theta_min.shape[0]
        self.theta_max = array("theta_max", theta_max, (p,))
        if (self.theta_min > self.theta_max).any():
            raise ProblemError("theta_min must be <= theta_max (13)", field="theta_min")
        self.Gamma = array("Gamma", Gamma, (p,))
        if (self.Gamma < 0).any():
            raise ProblemError("Gamma must be >= 0 (15)", field="Gamma")
        self.delta_d = array("delta_d", delta_d, (n,))
        self.eps = positive("eps", eps)
        mid = 0.5 * (self.theta_min + self.theta_max)
        self.theta_hat = (
            mid.copy()
            if theta0 is None
            else np.clip(array("theta0", theta0, (p,)), self.theta_min, self.theta_max)
        )

    def gain_bound(self, Psi: np.ndarray) -> float:
        """``h = |Psi| |theta_max - theta_min| + |delta_d|``, bounding ``|Psi theta~ - Delta|``."""
        return float(
            np.linalg.norm(Psi, 2) * np.linalg.norm(self.theta_max - self.theta_min)
            + np.linalg.norm(self.delta_d)
        )

    def control(self, e: np.ndarray, e_dot: np.ndarray, Psi: np.ndarray) -> ArcOutput:
        """The virtual input ``u_t`` of (30) for tracking errors and the regressor of (28).

        Args:
            e: tracking error (n,) of (12).
            e_dot: its derivative (n,).
            Psi: regressor (n, p) of (28).
        """
        s = e_dot + self.Lambda * e
        h = self.gain_bound(Psi)
        u_a = -Psi @ self.theta_hat
        u_s = -self.K @ s - (h * h / (4.0 * self.eps)) * s
        return ArcOutput(u_a + u_s, s, u_a, u_s)

    def adapt(self, Psi: np.ndarray, s: np.ndarray, dt: float) -> np.ndarray:
        """One step of (15)-(16) with ``eta = Psi' s``; returns the new estimates."""
        rate = projection(self.theta_hat, self.Gamma * (Psi.T @ s), self.theta_min, self.theta_max)
        np.clip(self.theta_hat + dt * rate, self.theta_min, self.theta_max, out=self.theta_hat)
        return self.theta_hat.copy()
