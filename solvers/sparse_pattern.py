"""CSC matrices with a pattern fixed at set-up, refreshed in place from a dense or sparse source.

Sparse backends (OSQP, Clarabel, SCS, HiGHS, sparse ProxQP and PIQP) update matrix
values only when the sparsity pattern is unchanged. A dense source gets the full
pattern (zeros stored), so any later numbers fit it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solvers.qp import Matrix


class FixedPattern:
    """A CSC copy of a matrix whose ``data`` follows the source's new numbers.

    Args:
        M: the source, dense or sparse.
        triangle: ``"upper"`` or ``"lower"`` keeps only that triangle (for Hessians),
            None keeps all.
    """

    def __init__(self, M: Matrix, triangle: str | None = None) -> None:
        self.triangle = triangle
        if sp.issparse(M):
            S = sp.csc_matrix(M)
            S = self._tri(S)
            S.sort_indices()
            self._rows = self._cols = None
            self.csc = sp.csc_matrix(S, copy=True)
        else:
            D = np.asarray(M)
            mask = np.ones(D.shape, dtype=bool)
            if triangle == "upper":
                mask = np.triu(mask)
            elif triangle == "lower":
                mask = np.tril(mask)
            cols, rows = np.nonzero(mask.T)  # column-major order, as CSC stores
            self._rows, self._cols = rows, cols
            indptr = np.zeros(D.shape[1] + 1, dtype=np.int64)
            np.cumsum(np.bincount(cols, minlength=D.shape[1]), out=indptr[1:])
            self.csc = sp.csc_matrix((D[rows, cols], rows, indptr), shape=D.shape)

    def _tri(self, S: sp.csc_matrix) -> sp.csc_matrix:
        if self.triangle == "upper":
            return sp.triu(S, format="csc")
        if self.triangle == "lower":
            return sp.tril(S, format="csc")
        return S

    def refresh(self, M: Matrix) -> np.ndarray:
        """Write the source's numbers into ``csc.data`` and return it."""
        if self._rows is None:
            S = self._tri(sp.csc_matrix(M))
            S.sort_indices()
            np.copyto(self.csc.data, S.data)
        else:
            np.copyto(self.csc.data, np.asarray(M)[self._rows, self._cols])
        return self.csc.data


def bound_rows(lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the finite upper and lower bounds (the rows a backend without bounds needs)."""
    return np.flatnonzero(np.isfinite(ub)), np.flatnonzero(np.isfinite(lb))


def selector(idx: np.ndarray, n: int, sign: float = 1.0) -> sp.csc_matrix:
    """Rows ``sign * e_i'`` for i in idx, as a CSC matrix of shape (len(idx), n)."""
    k = len(idx)
    return sp.csc_matrix((np.full(k, sign), (np.arange(k), idx)), shape=(k, n))


class PatternCache:
    """One :class:`FixedPattern` per name: the first matrix of a name fixes its pattern,
    later ones refresh its numbers."""

    def __init__(self) -> None:
        self._patterns: dict[str, FixedPattern] = {}

    def csc(self, name: str, M: Matrix) -> sp.csc_matrix:
        """``M`` in the pattern fixed for ``name``."""
        pat = self._patterns.get(name)
        if pat is None:
            pat = self._patterns[name] = FixedPattern(M)
        else:
            pat.refresh(M)
        return pat.csc
