"""Where independent runs execute: a local process pool (every core) or a Ray cluster.

Both take a module-level function and a list of argument tuples and yield
``(index, result)`` as runs finish (:meth:`Executor.imap`), so a caller can save each
result at once; :meth:`Executor.map` returns them in order. Worker processes run with
single-threaded BLAS (``OPENBLAS_NUM_THREADS=1``, ...): threaded BLAS on a few shared
cores makes the control loop's small products many times slower.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from workbench.errors import WorkbenchError

WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Environment of every worker process."""

EXECUTORS = ("local", "ray")
"""The executor names of :func:`get_executor`."""


class Executor(ABC):
    """Runs ``fn(*args)`` for each argument tuple, in parallel."""

    @abstractmethod
    def imap(
        self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]
    ) -> Iterator[tuple[int, Any]]:
        """``(index into args, fn(*args[index]))`` in the order the runs finish."""

    def map(self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]) -> list[Any]:
        """``[fn(*a) for a in args]``, run in parallel."""
        out: list[Any] = [None] * len(args)
        for i, result in self.imap(fn, args):
            out[i] = result
        return out


@contextlib.contextmanager
def _worker_env() -> Iterator[None]:
    """Set :data:`WORKER_ENV` (where unset) while worker processes are spawned."""
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    try:
        yield
    finally:
        for k, old in saved.items():
            if old is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = old


def _context() -> multiprocessing.context.BaseContext:
    """Workers forked from a server that imported the scenarios once (``forkserver``).

    A spawned worker re-imports MuJoCo, Pinocchio and the scenarios (about 1.1 s per pool
    here), which two workers cannot share; the fork server pays it once per process. Where
    there is no fork server (not POSIX), workers are spawned.
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["sims", "workbench.sweep"])
    return ctx


class LocalExecutor(Executor):
    """A pool of worker processes on this machine (forked from a fork server, else spawned).

    Args:
        workers: number of processes; None for every core (``os.cpu_count()``).

    Raises:
        WorkbenchError: ``workers`` below 1.
    """

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise WorkbenchError(f"workers must be at least 1, got {workers}")
        self.workers = workers or os.cpu_count() or 1

    def imap(
        self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]
    ) -> Iterator[tuple[int, Any]]:
        if not args:
            return
        n = min(self.workers, len(args))
        with _worker_env(), ProcessPoolExecutor(n, mp_context=_context()) as pool:
            pending = {pool.submit(fn, *a): i for i, a in enumerate(args)}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield pending.pop(future), future.result()


class RayExecutor(Executor):
    """Tasks on a Ray cluster: the running one, the one at ``address``, or a new local one.

    Args:
        address: a cluster address (``ray://host:10001`` or ``host:6379``); None uses an
            already initialised Ray, or starts a local one.
        workers: the most tasks in flight at once; None lets Ray schedule by its CPUs.

    Raises:
        WorkbenchError: ``workers`` below 1.
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise WorkbenchError(f"workers must be at least 1, got {workers}")
        self.address = address
        self.workers = workers

    def imap(
        self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]
    ) -> Iterator[tuple[int, Any]]:
        import ray

        started = not ray.is_initialized()
        if started:
            ray.init(address=self.address, include_dashboard=False, log_to_driver=False)
        try:
            remote = ray.remote(num_cpus=1, runtime_env={"env_vars": WORKER_ENV})(fn)
            limit = self.workers or len(args)
            queue = list(enumerate(args))
            pending: dict[Any, int] = {}
            while queue or pending:
                while queue and len(pending) < limit:
                    i, a = queue.pop(0)
                    pending[remote.remote(*a)] = i
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    yield pending.pop(ref), ray.get(ref)
        finally:
            if started:
                ray.shutdown()


def get_executor(
    name: str = "local", address: str | None = None, workers: int | None = None
) -> Executor:
    """An executor by name.

    Args:
        name: ``local`` (process pool) or ``ray``.
        address: the Ray cluster's address (``ray`` only).
        workers: parallel runs; None for every core (local) or Ray's scheduling.

    Raises:
        WorkbenchError: an unknown name, or an address given to the local executor.
    """
    if name == "local":
        if address is not None:
            raise WorkbenchError("--address is for the ray executor; the local one takes none")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(address, workers)
    raise WorkbenchError(f"unknown executor {name!r}; valid executors: {', '.join(EXECUTORS)}")
