"""The workbench's own check of a primal-dual point, fused into one matrix-vector product.

With ``w = [x; y; z_box; 1]`` one product ``r = S w`` yields, block by block,

    +-(Px + q + C'y + z_box)            stationarity, both signs       (n + n rows)
    Cx - u, l - Cx, x - ub, lb - x      primal violations             (2m + 2n rows)
    -y (rows with l = -inf), ...        dual sign violations          (rows as needed)
    Px                                  for x'Px                      (n rows)
    u'y+ - ... linear support terms     for the duality gap           (1 row)

so that one ``maximum.reduceat`` gives the dual, primal and sign residuals and two
dots give the gap and the objective. Infinite bounds stay in the product as
``-inf`` (they never bind); the finite parts of ``u, l, ub, lb`` enter the gap row.
This costs a few microseconds on a robot-sized QP, which is what lets the check run
on every control tick.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from solvers.qp import QP


class Residuals(NamedTuple):
    """Primal residual, dual residual, duality gap and objective of a point."""

    primal: float
    dual: float
    gap: float
    objective: float


def _finite_or_zero(v: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(v), v, 0.0)


class ResidualCheck:
    """Residuals of points for one :class:`QP`, refreshed when its numbers change.

    Args:
        qp: the problem; the check reads its arrays on :meth:`refresh`.
    """

    def __init__(self, qp: QP) -> None:
        self.qp = qp
        self._build()

    # -- structure -----------------------------------------------------------
    def _masks(self) -> tuple[bytes, bytes, bytes, bytes]:
        qp = self.qp
        return (
            np.isinf(qp.u).tobytes(),
            np.isinf(qp.l).tobytes(),
            np.isinf(qp.ub).tobytes(),
            np.isinf(qp.lb).tobytes(),
        )

    def _build(self) -> None:
        qp = self.qp
        n, m = qp.n, qp.m
        nb = n if qp.has_bounds else 0
        self.nb = nb
        N = n + m + nb + 1
        self.N = N
        self._nm = n + m
        self._dense = not qp.sparse
        self.w = np.zeros(N)
        self.w[-1] = 1.0
        self._mask = self._masks()
        self._all_finite = not any(b"\x01" in mk for mk in self._mask)
        u_inf, l_inf = np.isinf(qp.u), np.isinf(qp.l)
        ub_inf, lb_inf = np.isinf(qp.ub), np.isinf(qp.lb)
        # dual sign rows: y_i <= 0 where u_i = inf, y_i >= 0 where l_i = -inf (likewise z_box)
        sign_y_pos = np.flatnonzero(u_inf)  # rows giving +y_i (must be <= 0)
        sign_y_neg = np.flatnonzero(l_inf)  # rows giving -y_i
        sign_z_pos = np.flatnonzero(ub_inf) if nb else np.zeros(0, dtype=int)
        sign_z_neg = np.flatnonzero(lb_inf) if nb else np.zeros(0, dtype=int)
        ns = len(sign_y_pos) + len(sign_y_neg) + len(sign_z_pos) + len(sign_z_neg)
        rows_stat = 2 * n
        rows_viol = 2 * m + 2 * nb
        self.offsets = np.array([0, rows_stat, rows_stat + rows_viol], dtype=np.intp)
        self._has_sign = ns > 0
        # after the sign rows: Px, Cx and C'y (for x'Px and the magnitudes), then the gap row
        self._o_px = rows_stat + rows_viol + max(ns, 1)
        self._o_cx = self._o_px + n
        self._o_cty = self._o_cx + m
        self._o_gap = self._o_cty + n
        n_rows = self._o_gap + 1
        # the fused product repeats C six times: past ~80k extra entries (e.g. the 160-step
        # ZMP QP: 275 us fused vs 35 us plain) the plain formulas of QP.residuals win
        self._lean = n_rows * N - (n * n + 2 * m * n) > 80_000
        if self._lean:
            return
        dense = not qp.sparse
        P = qp.dense("P") if dense else sp.csc_matrix(qp.P)
        C = qp.dense("C") if dense else sp.csc_matrix(qp.C)
        cy, cz, c1 = n, n + m, N - 1
        if dense:
            S = np.zeros((n_rows, N))
            S[:n, :n] = P
            S[:n, cy:cz] = C.T
            if nb:
                S[:n, cz:c1] = np.eye(n)
            S[n : 2 * n] = -S[:n]
            o = rows_stat
            S[o : o + m, :n] = C
            S[o + m : o + 2 * m, :n] = -C
            if nb:
                S[o + 2 * m : o + 2 * m + n, :n] = np.eye(n)
                S[o + 2 * m + n : o + 2 * m + 2 * n, :n] = -np.eye(n)
            o = self.offsets[2]
            for idx, col0, sign in (
                (sign_y_pos, cy, 1.0),
                (sign_y_neg, cy, -1.0),
                (sign_z_pos, cz, 1.0),
                (sign_z_neg, cz, -1.0),
            ):
                for k, i in enumerate(idx):
                    S[o + k, col0 + i] = sign
                o += len(idx)
            S[self._o_px : self._o_px + n, :n] = P
            S[self._o_cx : self._o_cty, :n] = C
            S[self._o_cty : self._o_gap, cy:cz] = C.T
            self.S: np.ndarray | sp.csr_matrix = S
        else:
            I_n = sp.identity(n, format="csc")
            stat = sp.hstack([P, C.T, I_n if nb else sp.csc_matrix((n, 0)), sp.csc_matrix((n, 1))])
            viol_blocks = [
                sp.hstack([C, sp.csc_matrix((m, N - n))]),
                sp.hstack([-C, sp.csc_matrix((m, N - n))]),
            ]
            if nb:
                viol_blocks += [
                    sp.hstack([I_n, sp.csc_matrix((n, N - n))]),
                    sp.hstack([-I_n, sp.csc_matrix((n, N - n))]),
                ]
            sign_rows = []
            for idx, col0, sign in (
                (sign_y_pos, cy, 1.0),
                (sign_y_neg, cy, -1.0),
                (sign_z_pos, cz, 1.0),
                (sign_z_neg, cz, -1.0),
            ):
                k = len(idx)
                sign_rows.append(
                    sp.csc_matrix((np.full(k, sign), (np.arange(k), col0 + idx)), shape=(k, N))
                )
            if not self._has_sign:
                sign_rows.append(sp.csc_matrix((1, N)))
            pxb = sp.hstack([P, sp.csc_matrix((n, N - n))])
            cxb = sp.hstack([C, sp.csc_matrix((m, N - n))])
            ctyb = sp.hstack([sp.csc_matrix((n, n)), C.T, sp.csc_matrix((n, N - n - m))])
            S = sp.vstack(
                [stat, -stat, *viol_blocks, *sign_rows, pxb, cxb, ctyb, sp.csc_matrix((1, N))],
                format="lil",
            )
            self.S = S
        self._half = np.zeros(nb)
        self.refresh_vectors()

    def refresh(self, changed: tuple[str, ...]) -> None:
        """Follow the QP after ``changed`` fields were updated (in place where dense)."""
        if self._lean:
            return  # the plain formulas read the QP's arrays as they are
        dense = isinstance(self.S, np.ndarray)
        if not dense and {"P", "G", "A"}.intersection(changed):
            self._build()
            return
        qp = self.qp
        n, m = qp.n, qp.m
        S = self.S
        if "P" in changed:
            P = qp.P
            S[:n, :n] = P
            np.negative(P, out=S[n : 2 * n, :n])
            S[self._o_px : self._o_px + n, :n] = P
        if "G" in changed or "A" in changed:
            C = qp.C
            o = self.offsets[1]
            S[:n, n : n + m] = C.T
            np.negative(C.T, out=S[n : 2 * n, n : n + m])
            S[o : o + m, :n] = C
            np.negative(C, out=S[o + m : o + 2 * m, :n])
            S[self._o_cx : self._o_cty, :n] = C
            S[self._o_cty : self._o_gap, n : n + m] = C.T
        if "q" in changed:
            if dense:
                S[:n, -1] = qp.q
                np.negative(qp.q, out=S[n : 2 * n, -1])
            else:
                self.refresh_vectors()
                return
        if {"h", "b", "lb", "ub"}.intersection(changed):
            self.refresh_vectors()

    def refresh_vectors(self) -> None:
        """Copy q and the bounds into the product's last column and the gap row."""
        qp = self.qp
        # fast path: no infinite entry now nor at build time, so no mask can have changed
        all_finite = (qp.m == 0 or (qp.u.max() < np.inf and qp.l.min() > -np.inf)) and (
            not self.nb or (qp.ub.max() < np.inf and qp.lb.min() > -np.inf)
        )
        if not (all_finite and self._all_finite) and self._masks() != self._mask:
            self._build()
            return
        n, m, nb = qp.n, qp.m, self.nb
        S = self.S
        o = self.offsets[1]
        if isinstance(S, np.ndarray):
            col = S[:, -1]
            col[:n] = qp.q
            col[n : 2 * n] = -qp.q
            np.negative(qp.u, out=col[o : o + m])
            col[o + m : o + 2 * m] = qp.l
            if nb:
                np.negative(qp.ub, out=col[o + 2 * m : o + 2 * m + n])
                col[o + 2 * m + n : o + 2 * m + 2 * n] = qp.lb
            gap_row = S[self._o_gap]
        else:
            vals = np.concatenate([qp.q, -qp.q, -qp.u, qp.l] + ([-qp.ub, qp.lb] if nb else []))
            S[: len(vals), -1] = vals.reshape(-1, 1)
            gap_row = np.zeros(self.N)
        # gap row: y_i u_i for rows bound above, y_i l_i for rows bound below (one is finite
        # unless the dual must vanish); equality rows have u = l = b.
        if all_finite:
            gap_row[n : n + m] = qp.u
            if nb:
                np.add(qp.ub, qp.lb, out=gap_row[n + m : n + m + nb])
                gap_row[n + m : n + m + nb] *= 0.5
                np.subtract(qp.ub, qp.lb, out=self._half)
                self._half *= 0.5
        else:
            uf, lf = _finite_or_zero(qp.u), _finite_or_zero(qp.l)
            gap_row[n : n + m] = np.where(np.isinf(qp.u), lf, uf)
            if nb:
                ubf, lbf = _finite_or_zero(qp.ub), _finite_or_zero(qp.lb)
                both = np.isfinite(qp.ub) & np.isfinite(qp.lb)
                gap_row[n + m : n + m + nb] = np.where(both, 0.5 * (ubf + lbf), ubf + lbf)
                self._half[:] = np.where(both, 0.5 * (ubf - lbf), 0.0)
        if not isinstance(S, np.ndarray):
            S[self._o_gap] = gap_row
            self._S_csr = sp.csr_matrix(S)

    # -- evaluation ------------------------------------------------------------
    def __call__(self, x: np.ndarray, y: np.ndarray, z_box: np.ndarray) -> Residuals:
        """Residuals of the point (NaN anywhere in it gives NaN residuals)."""
        if self._lean:
            qp = self.qp
            prods = qp.products(x, y)
            self._point = (x, y, z_box, prods)
            self._lean_scales: tuple[float, float, float] | None = None
            primal, dual, gap = qp.residuals(x, y, z_box, prods)
            return Residuals(primal, dual, gap, float(0.5 * x @ prods[0] + qp.q @ x))
        n, nm, nb = self.qp.n, self._nm, self.nb
        w = self.w
        w[:n] = x
        w[n:nm] = y
        if nb:
            w[nm : nm + nb] = z_box
        r = self.S @ w if self._dense else self._S_csr @ w
        self._r = r
        o_px, o_gap = self._o_px, self._o_gap
        dual, primal, sign = np.maximum.reduceat(r[:o_px], self.offsets)
        xPx = x @ r[o_px : self._o_cx]
        qx = self.qp.q @ x
        self._xPx, self._qx = xPx, qx
        gap = xPx + qx + r[o_gap]
        if nb:
            gap += self._half @ np.abs(z_box)
        if not self._has_sign:
            sign = 0.0
        return Residuals(
            primal if primal > 0.0 else 0.0,
            max(dual, sign, 0.0),
            gap if gap >= 0.0 else -gap,
            0.5 * xPx + qx,
        )

    def primal_scale(self, x: np.ndarray) -> float:
        """max(|Cx|, |finite u, l|, |x| if bounded) at the last evaluated point."""
        qp = self.qp
        if self._lean:
            return self._scales_of_point()[0]
        cx = float(np.abs(self._r[self._o_cx : self._o_cty]).max(initial=0.0))
        bounds = np.concatenate([qp.u, qp.l])
        scale = max(cx, float(np.abs(bounds[np.isfinite(bounds)]).max(initial=0.0)))
        return max(scale, float(np.abs(x).max(initial=0.0))) if self.nb else scale

    def dual_scale(self, z_box: np.ndarray) -> float:
        """max(|Px|, |q|, |C'y|, |z_box|) at the last evaluated point."""
        if self._lean:
            return self._scales_of_point()[1]
        r = self._r
        return max(
            float(np.abs(r[self._o_px : self._o_cx]).max(initial=0.0)),
            float(np.abs(r[self._o_cty : self._o_gap]).max(initial=0.0)),
            float(np.abs(self.qp.q).max(initial=0.0)),
            float(np.abs(z_box).max(initial=0.0)),
        )

    def _scales_of_point(self) -> tuple[float, float, float]:
        if self._lean_scales is None:
            x, y, z_box, prods = self._point
            self._lean_scales = self.qp.scales(x, y, z_box, prods)
        return self._lean_scales

    def gap_scale(self) -> float:
        """max(|x'Px|, |q'x|) at the last evaluated point."""
        if self._lean:
            return self._scales_of_point()[2]
        return max(abs(float(self._xPx)), abs(float(self._qx)))

    def scales(self, x: np.ndarray, z_box: np.ndarray) -> tuple[float, float, float]:
        """(primal, dual, gap) magnitudes at the last evaluated point (see the three above)."""
        return self.primal_scale(x), self.dual_scale(z_box), self.gap_scale()
