"""workbench.compiled.entry_point: a kernel's compiled entry point for fixed argument types."""

import numba
import numpy as np

from solvers import kernels
from workbench.compiled import entry_point


def test_entry_point_gives_the_dispatchers_answer_without_it() -> None:
    a, b = np.array([0.0, 2.0, 1.0]), np.array([1.0, 1.0, 1.0])
    entry = entry_point(kernels.first_greater, a, b)
    assert entry is not kernels.first_greater  # the overload's entry point, not the dispatcher
    assert entry(a, b) == kernels.first_greater(a, b) == 1
    assert entry(b, b) == -1


def test_a_function_numba_does_not_compile_is_returned_as_it_is() -> None:
    def plain(x: np.ndarray) -> float:
        return float(x.sum())

    assert entry_point(plain, np.ones(2)) is plain
    assert entry_point(numba.njit(plain), np.ones(2))(np.ones(2)) == 2.0
