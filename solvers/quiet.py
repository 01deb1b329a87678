"""Silence for the backends that print from C whatever their verbosity option says."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

_null: list[int] = []  # /dev/null's descriptor, opened once


@contextlib.contextmanager
def c_stdout_silenced() -> Iterator[None]:
    """File descriptor 1 to /dev/null for the block: what a solver prints from C (HiGHS's
    banner, OSQP's "Polishing not needed"), which neither its options nor Python's
    ``sys.stdout`` reach."""
    if not _null:
        _null.append(os.open(os.devnull, os.O_WRONLY))
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(_null[0], 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
