"""Input validation shared by the formulations: errors that name what is wrong and what is valid."""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.errors import ProblemError


def array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (``None`` matches any length).

    Raises:
        ProblemError: wrong shape, or a NaN or inf entry.
    """
    arr = np.asarray(value, dtype=float)
    ok = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=True)
    )
    if not ok:
        want = (
            "("
            + ", ".join("n" if s is None else str(s) for s in shape)
            + ("," if len(shape) == 1 else "")
            + ")"
        )
        raise ProblemError(f"{name} has shape {arr.shape}; expected {want}", field=name)
    if not np.isfinite(arr).all():
        raise ProblemError(f"{name} has a non-finite entry; {name} must be finite", field=name)
    return arr


def positive(name: str, value: float, allow_zero: bool = False) -> float:
    """``value`` as a float that is > 0 (or >= 0).

    Raises:
        ProblemError: not finite, or not positive.
    """
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        rel = ">= 0" if allow_zero else "> 0"
        raise ProblemError(f"{name} = {value}; {name} must be finite and {rel}", field=name)
    return v


def nonnegative_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Like :func:`array` and every entry >= 0."""
    arr = array(name, value, shape)
    if (arr < 0).any():
        i = int(np.argmax(arr < 0))
        raise ProblemError(f"{name}[{i}] = {arr.flat[i]}; {name} must be >= 0", field=name, index=i)
    return arr
