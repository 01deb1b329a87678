"""Compiled kernels called without numba's dispatcher, for arguments of fixed types.

numba's dispatcher types every argument of every call (about 0.1 us an array here, more
for named tuples); a control loop that calls a kernel on the same arrays every tick can
call the kernel's compiled entry point instead.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba


def entry_point(kernel: Any, *args: Any) -> Callable[..., Any]:
    """``kernel`` compiled (or loaded from the cache) for the types of ``args``, as its
    entry point: a call of it skips the dispatcher's typing of the arguments.

    Call it only with arguments of the types of ``args`` (layout, dtype, dimensions,
    tuple fields): the entry point does not check them (an array that is contiguous at
    one call and strided at another, as MuJoCo's contact arrays are by their count, does
    not qualify). Where this numba has no entry point for them, or the kernel is not
    compiled (``NUMBA_DISABLE_JIT``), ``kernel`` itself.
    """
    if not hasattr(kernel, "compile"):
        return kernel  # type: ignore[no-any-return]
    sig = tuple(numba.typeof(a) for a in args)
    kernel.compile(sig)
    result = getattr(kernel, "overloads", {}).get(sig)
    return getattr(result, "entry_point", kernel)


def preload(kernel: Any, *args: Any, strided: tuple[int, ...] = ()) -> None:
    """Compile (or load from the cache) ``kernel`` for the types of ``args`` before a run,
    so that its first call in the control loop does not (loading a cached kernel takes
    milliseconds); with both layouts ('C' and 'A') of the arrays at positions ``strided``
    (MuJoCo's contact arrays are contiguous for up to one contact, strided beyond)."""
    if not hasattr(kernel, "compile"):
        return
    sig = tuple(numba.typeof(a) for a in args)
    kernel.compile(sig)
    for layout in ("C", "A") if strided else ():
        kernel.compile(tuple(t.copy(layout=layout) if i in strided else t
                             for i, t in enumerate(sig)))
