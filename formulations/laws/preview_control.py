"""Preview ZMP control of the cart-table model, (1), (2), (14)-(17) in 001_f61f3f659a58f28f.txt.

The cart-table model (1) puts the whole mass in a cart at constant height ``zc`` on a
massless table; its ZMP is ``p = x - zc/g * xdd``. With the jerk ``u`` as input and the
state ``x = (x, xd, xdd)``, the discrete model (14) with period ``T`` is the triple
integrator (17)::

    x(k+1) = A x(k) + B u(k),  p(k) = C x(k)
    A = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],  B = [T^3/6, T^2/2, T],  C = [1, 0, -zc/g]

The preview law (16) minimises the index (15)
``J = sum_k Qe e(k)^2 + dx(k)' Qx dx(k) + R du(k)^2`` (``e = p - p_ref``, increments
``dx(k) = x(k) - x(k-1)``, ``du(k) = u(k) - u(k-1)``)::

    u(k) = -Gi sum_{i<=k} e(i) - Gx x(k) - sum_{j=1}^{NL} Gp(j) p_ref(k+j)

The extracted text of (15)-(16) is garbled and the document cites Kajita 2003 [5] for
the gains; they are derived here as in Kajita et al. 2003 (after Katayama 1985), from
the augmented incremental system ``X(k) = (e(k), dx(k))``::

    At = [[1, C A], [0, A]],  Bt = [C B; B],  Qt = diag(Qe, Qx),  It = (1, 0, 0, 0)
    P solves the discrete algebraic Riccati equation of (At, Bt, Qt, R)
    [Gi, Gx] = (R + Bt' P Bt)^-1 Bt' P At
    Gp(1) = -Gi,  Gp(j) = (R + Bt' P Bt)^-1 Bt' X(j-1),
    X(1) = -Ac' P It,  X(j) = Ac' X(j-1),  Ac = At - Bt [Gi, Gx]

Defaults are 001's Table I (zc 0.18 m, g 9.81 m/s^2, T 10 ms) and Kajita's weights
(Qe 1, Qx 0, R 1e-6) with a 1.6 s preview.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg

from formulations._checks import array, positive
from workbench.errors import ProblemError


class CartTable(NamedTuple):
    """The discrete cart-table model (14), (17).

    Attributes:
        A: (3, 3) state transition over one period.
        B: (3,) jerk input [m/s^3] to state.
        C: (3,) state to ZMP [m].
        T: control period [s].
        zc: CoM height [m].
        g: gravity [m/s^2].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    T: float
    zc: float
    g: float


def cart_table(zc: float = 0.18, g: float = 9.81, T: float = 0.01) -> CartTable:
    """The cart-table model (1) discretised with period ``T`` as in (14), (17).

    Args:
        zc: CoM height [m] (0.18 in 001, Table I).
        g: gravity [m/s^2].
        T: sample period [s] (10 ms in 001).
    """
    zc, g, T = positive("zc", zc), positive("g", g), positive("T", T)
    A = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6.0, T * T / 2.0, T])
    C = np.array([1.0, 0.0, -zc / g])
    return CartTable(A, B, C, T, zc, g)


class PreviewGains(NamedTuple):
    """The gains of the preview law (16).

    Attributes:
        Gi: integral gain on the summed ZMP error [m/s^3 per m].
        Gx: (3,) state feedback gain.
        Gp: (NL,) preview gains ``Gp(1..NL)`` on ``p_ref(k+1..k+NL)``.
        P: (4, 4) solution of the Riccati equation of the augmented system.
    """

    Gi: float
    Gx: np.ndarray
    Gp: np.ndarray
    P: np.ndarray


def augmented_system(model: CartTable) -> tuple[np.ndarray, np.ndarray]:
    """``(At, Bt)`` of the incremental system ``X = (e, dx)`` (Katayama's form)."""
    A, B, C = model.A, model.B, model.C
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate([[C @ B], B])
    return At, Bt


def preview_gains(
    model: CartTable,
    n_preview: int = 160,
    Qe: float = 1.0,
    Qx: np.ndarray | None = None,
    R: float = 1e-6,
) -> PreviewGains:
    """Gains Gi, Gx, Gp(j) of (16) from the Riccati equation (scipy's DARE solver).

    Args:
        model: the cart-table model.
        n_preview: ``NL``, preview steps (160 = 1.6 s at 10 ms).
        Qe: weight on the ZMP error of (15) [1/m^2].
        Qx: (3, 3) weight on the state increments (default zero).
        R: weight on the jerk increments [s^6/m^2].

    Raises:
        ProblemError: a weight outside its valid range.
    """
    if n_preview < 1:
        raise ProblemError(
            f"n_preview = {n_preview}; need at least 1 preview step", field="n_preview"
        )
    Qe, R = positive("Qe", Qe), positive("R", R)
    Qx_ = np.zeros((3, 3)) if Qx is None else array("Qx", Qx, (3, 3))
    At, Bt = augmented_system(model)
    Qt = np.zeros((4, 4))
    Qt[0, 0] = Qe
    Qt[1:, 1:] = Qx_
    Bc = Bt[:, None]
    P = scipy.linalg.solve_discrete_are(At, Bc, Qt, np.array([[R]]))
    return gains_from_riccati(At, Bt, P, R, n_preview)


def gains_from_riccati(
    At: np.ndarray, Bt: np.ndarray, P: np.ndarray, R: float, n_preview: int
) -> PreviewGains:
    """Gi, Gx, Gp(j) from a Riccati solution ``P`` of the augmented system (Kajita 2003)."""
    s = 1.0 / (R + Bt @ P @ Bt)
    K = s * (Bt @ P @ At)
    Ac = At - np.outer(Bt, K)
    Gp = np.empty(n_preview)
    Gp[0] = -K[0]
    X = -Ac.T @ P[:, 0]
    for j in range(1, n_preview):
        Gp[j] = s * (Bt @ X)
        X = Ac.T @ X
    return PreviewGains(float(K[0]), K[1:].copy(), Gp, P)


class PreviewController:
    """The LQ preview law (16), with the summed ZMP error as its state.

    Args:
        model: the cart-table model.
        gains: from :func:`preview_gains`.
    """

    def __init__(self, model: CartTable, gains: PreviewGains) -> None:
        self.model = model
        self.gains = gains
        self.n_preview = gains.Gp.shape[0]
        self.error_sum = 0.0

    def reset(self) -> None:
        """Forget the summed error (start of a new run)."""
        self.error_sum = 0.0

    def control(self, x: np.ndarray, p: float, p_ref: np.ndarray) -> float:
        """The jerk ``u(k)`` of (16) [m/s^3].

        Args:
            x: state ``(x, xd, xdd)`` [m, m/s, m/s^2].
            p: ZMP at tick k [m] (measured, as in 001's (12), or ``C x``).
            p_ref: ``p_ref(k), ..., p_ref(k+NL)``, shape (NL + 1,) [m].

        Raises:
            ProblemError: ``p_ref`` of the wrong length.
        """
        g = self.gains
        if p_ref.shape != (self.n_preview + 1,):
            raise ProblemError(
                f"p_ref has shape {p_ref.shape}; expected ({self.n_preview + 1},) = p_ref(k..k+NL)",
                field="p_ref",
            )
        self.error_sum += p - p_ref[0]
        return float(-g.Gi * self.error_sum - g.Gx @ x - g.Gp @ p_ref[1:])
