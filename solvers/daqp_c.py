"""DAQP's C entry point ``daqp_quadprog`` called directly on the QP's own arrays.

``daqp.solve`` builds its C structs from Python arguments on every call: 4.2 us of a
7-variable solve whose C part takes 1.3 (measured here, AMD EPYC). The arrays a backend
hands over are the same every tick (the QP's own buffers, updated in place), so the
structs are built once and each solve is one foreign call, 1.8 us.

The struct layouts are those of DAQP 0.11.0's ``csrc/include/types.h`` and ``api.h``
(the sdist the wheel is built from). They are used only for that release and only after
:func:`available` has checked them against the library itself: ``daqp_default_settings``
must fill the settings struct with DAQP's documented defaults, and a small QP must give
``daqp.solve``'s answer bit for bit. Any other release keeps ``daqp.solve``.
"""

from __future__ import annotations

import ctypes as C
from collections.abc import Callable
from functools import cache, partial
from importlib.metadata import version
from typing import Any

import daqp
import numba
import numpy as np
import qpsolvers
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from solvers import kernels
from solvers.qp import QP
from solvers.residuals import ResidualCheck
from workbench.compiled import entry_point

LAYOUT_VERSION = "0.11.0"
"""The DAQP release whose structs are declared here."""
EQUALITY = 5
"""``sense`` of an equality row."""


class _Problem(C.Structure):
    _fields_ = [
        ("n", C.c_int), ("m", C.c_int), ("ms", C.c_int),
        ("H", C.c_void_p), ("f", C.c_void_p), ("A", C.c_void_p),
        ("bupper", C.c_void_p), ("blower", C.c_void_p), ("sense", C.c_void_p),
        ("break_points", C.c_void_p), ("nh", C.c_int), ("problem_type", C.c_int),
    ]


_SETTINGS_F = ("primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol")
_SETTINGS_G = ("eps_prox", "eta_prox", "rho_soft", "rel_subopt", "abs_subopt", "sing_tol",
               "refactor_tol", "time_limit", "w_soft")


class _Settings(C.Structure):
    _fields_ = [
        *((k, C.c_double) for k in _SETTINGS_F),
        ("cycle_tol", C.c_int), ("iter_limit", C.c_int), ("fval_bound", C.c_double),
        *((k, C.c_double) for k in _SETTINGS_G),
        ("eq_reduction", C.c_int), ("presolve", C.c_int),
    ]


SETTINGS = tuple(field[0] for field in _Settings._fields_)
"""The settings DAQP takes (``daqp.solve``'s keyword arguments)."""
_INTEGER = {field[0] for field in _Settings._fields_ if field[1] is C.c_int}

_DEFAULTS = {
    "primal_tol": 1e-6, "dual_tol": 1e-12, "zero_tol": 1e-11, "pivot_tol": 1e-8,
    "progress_tol": 1e-14, "cycle_tol": 10, "iter_limit": 10000, "fval_bound": 1e30,
    "eps_prox": -1e-6, "eta_prox": -1.0, "rho_soft": 1e-6, "rel_subopt": 0.0,
    "abs_subopt": 0.0, "sing_tol": 3.7e-11, "refactor_tol": 1e-9, "time_limit": 0.0,
    "w_soft": 0.0, "eq_reduction": 0, "presolve": 1,
}
"""``daqp_default_settings`` of 0.11.0, as ``daqp.solve``'s keyword defaults give them."""


class _Result(C.Structure):
    _fields_ = [
        ("x", C.c_void_p), ("lam", C.c_void_p), ("fval", C.c_double),
        ("soft_slack", C.c_double), ("exitflag", C.c_int), ("iter", C.c_int),
        ("nodes", C.c_int), ("solve_time", C.c_double), ("setup_time", C.c_double),
    ]


@cache
def _library() -> C.CDLL:
    lib = C.CDLL(daqp.__file__)  # the extension module already loaded: the same handle
    lib.daqp_quadprog.argtypes = [C.c_void_p] * 3
    lib.daqp_quadprog.restype = None
    lib.daqp_default_settings.argtypes = [C.c_void_p]
    lib.daqp_default_settings.restype = None
    return lib


def _address(a: np.ndarray) -> int | None:
    return None if a.size == 0 else int(a.ctypes.data)


_TYPES = (np.float64,) * 5 + (np.intc,)
"""The element types of ``(H, f, A, bu, bl, sense)``."""


def fits(*arrays: np.ndarray) -> bool:
    """Whether ``(H, f, A, bu, bl, sense)`` can be handed to C as they are (contiguous,
    of DAQP's element types)."""
    return all(a.dtype == t and a.flags.c_contiguous for a, t in zip(arrays, _TYPES, strict=True))


Fused = Callable[[], tuple[float, float, float, float, int, int]]
""":meth:`DirectSolve.checked`'s call: (primal, dual, gap, objective, exit flag, iterations)."""


class DirectSolve:
    """``daqp_quadprog`` on fixed arrays: ``min 1/2 x'Hx + f'x  s.t.  bl <= [x_b; A x] <= bu``
    (the first ``nb`` rows bound ``x`` itself; rows flagged 5 in ``sense`` are equalities).

    The arrays must stay alive and in place (they are kept referenced here): an update
    writes new numbers into them and the next call solves those. ``x`` and ``lam`` hold
    the latest answer, overwritten by the next call.
    """

    def __init__(
        self, H: np.ndarray, f: np.ndarray, A: np.ndarray, bu: np.ndarray, bl: np.ndarray,
        sense: np.ndarray, nb: int, options: dict[str, Any],
    ) -> None:
        if not fits(H, f, A, bu, bl, sense):
            raise ValueError("DAQP's arrays must be C-contiguous, float64 (sense: intc)")
        self._keep = (H, f, A, bu, bl, sense)
        n, m = f.size, bu.size
        self.x = np.empty(n)
        self.lam = np.empty(m)
        self._problem = _Problem(
            n, m, nb, _address(H), _address(f), _address(A), _address(bu), _address(bl),
            _address(sense), None, 0, 0,
        )
        self._settings = settings_struct(options)
        self.result = _Result(_address(self.x), _address(self.lam))
        """DAQP's result struct of the latest call (``exitflag``, ``iter``, ``fval``)."""
        self._args = (C.addressof(self.result), C.addressof(self._problem),
                      C.addressof(self._settings))
        self._call = _library().daqp_quadprog

    def __call__(self) -> tuple[int, int]:
        """Solve; DAQP's (exit flag, iterations). ``x`` and ``lam`` hold the answer."""
        self._call(*self._args)
        r = self.result
        return r.exitflag, r.iter

    def checked(self, residual_args: tuple[Any, ...]) -> Fused:
        """This solve and the workbench's residual check of its answer in one compiled call
        (:func:`solve_and_check`): ``residual_args`` are :func:`solvers.kernels.residuals_dense`'s
        arguments, fixed arrays that include ``x`` and ``lam``'s views; the call returns the
        residuals (primal, dual, gap, objective), DAQP's exit flag and its iterations (read
        from :attr:`result` in the same call)."""
        words = np.ctypeslib.as_array((C.c_int32 * (C.sizeof(_Result) // 4)).from_buffer(
            self.result))
        args = (_function_address(), *self._args, words, _Result.exitflag.offset // 4,
                *residual_args)
        return partial(entry_point(solve_and_check, *args), *args)


class DirectReduced(DirectSolve):
    """:class:`DirectSolve` on the buffers of :func:`solvers.kernels.eliminate_fixed`
    (``Hr``, ``Ar``, ``vr = [f, bu, bl]`` for up to ``n`` free variables and ``m`` rows),
    whose offsets move with the number of free variables: :meth:`shape` points the problem
    at them before each call."""

    def __init__(self, Hr: np.ndarray, Ar: np.ndarray, vr: np.ndarray, n: int, m: int,
                 options: dict[str, Any]) -> None:
        super().__init__(Hr, vr[:n], Ar, vr[: n + m], vr[: n + m],
                         np.zeros(n + m, dtype=np.intc), n, options)
        self._vr = int(vr.ctypes.data)
        self._m = m

    def shape(self, nr: int, sense: np.ndarray) -> None:
        """Solve the ``nr`` free variables that ``eliminate_fixed`` wrote, next, with the
        rows' ``sense`` (``nr + m``; kept alive by the caller)."""
        m, p = self._m, self._problem
        p.n, p.m, p.ms = nr, nr + m, nr
        p.bupper = self._vr + 8 * nr
        p.blower = self._vr + 8 * (2 * nr + m)
        p.sense = sense.ctypes.data


@cache
def _function_address() -> int:
    return int(C.cast(_library().daqp_quadprog, C.c_void_p).value or 0)


@intrinsic
def _call_quadprog(typingctx: Any, fn: Any, result: Any, problem: Any, settings: Any) -> Any:
    """``daqp_quadprog(result, problem, settings)`` called at the address ``fn`` (all four
    integers), from compiled code: the address is an argument, so the caller caches."""
    sig = types.void(types.intp, types.intp, types.intp, types.intp)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ptr = ir.IntType(8).as_pointer()
        function = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [ptr] * 3).as_pointer())
        builder.call(function, [builder.inttoptr(a, ptr) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True)
def solve_and_check(
    fn: int, result: int, problem: int, settings: int, words: np.ndarray, flag: int,
    P: np.ndarray, Cm: np.ndarray, V: np.ndarray, has_bounds: bool, x: np.ndarray,
    y: np.ndarray, z: np.ndarray, work: np.ndarray, out: np.ndarray,
) -> tuple[float, float, float, float, int, int]:
    """DAQP's solve on its structs, then :func:`solvers.kernels.residuals_dense` of the answer
    it wrote into ``x``, ``y``, ``z`` (views of its buffers): one call instead of a foreign
    call and a compiled one (2.5 -> 1.9 us on the 7-variable QP). Returns the residuals,
    the exit flag and the iterations (the result struct as 32-bit ``words``, the flag at
    ``flag``, the iterations next to it)."""
    _call_quadprog(fn, result, problem, settings)  # type: ignore[call-arg]
    rp, rd, gap, obj = kernels.residuals_dense(P, Cm, V, has_bounds, x, y, z, work, out)
    return rp, rd, gap, obj, int(words[flag]), int(words[flag + 1])


@cache
def fused_agrees() -> bool:
    """Whether :meth:`DirectSolve.checked` gives the ctypes call's answer and the residual
    kernel's residuals bit for bit on a small QP (checked once, before any backend uses it)."""
    H = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    problem = qpsolvers.Problem(H, np.array([1.0, -2.0, 0.5]), np.array([[1.0, 1.0, 1.0]]),
                                np.array([0.3]), np.array([[1.0, -1.0, 0.0]]), np.array([0.1]),
                                np.full(3, -0.2), np.full(3, 0.2))
    qp = QP(problem)
    sense = np.zeros(3 + qp.m, dtype=np.intc)
    sense[3 + qp.m_ineq :] = EQUALITY
    direct = DirectSolve(qp.P, qp.q, qp.C, qp.upper, qp.lower, sense, 3, {})
    check = ResidualCheck(qp)
    answer = (direct.x, direct.lam[3:], direct.lam[:3])
    if not check.lend(*answer):
        return False
    try:
        res = direct.checked(check.lent_args)()
    except Exception:  # any failure of the compiled path keeps the two calls
        return False
    fused = [a.copy() for a in answer], tuple(res[4:]), tuple(res[:4])
    flag, iters = direct()
    return bool(
        fused[1] == (flag, iters) == (direct.result.exitflag, direct.result.iter) and flag == 1
        and all(np.array_equal(a, b) for a, b in zip(fused[0], answer, strict=True))
        and fused[2] == tuple(check(*answer))
    )


def settings_struct(options: dict[str, Any]) -> _Settings:
    """DAQP's defaults with ``options`` (names from :data:`SETTINGS`) written over them."""
    s = _Settings()
    _library().daqp_default_settings(C.byref(s))
    for key, value in options.items():
        setattr(s, key, int(value) if key in _INTEGER else float(value))
    return s


@cache
def available() -> bool:
    """Whether the installed DAQP is the release declared here and agrees with it."""
    try:
        if version("daqp") != LAYOUT_VERSION:
            return False
        s = settings_struct({})
        if {k: getattr(s, k) for k in SETTINGS} != _DEFAULTS:
            return False
        return _agrees()
    except (OSError, AttributeError, ValueError):
        return False


def _agrees() -> bool:
    """A small QP with a bound, an inequality and an equality row, solved both ways."""
    H = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    f = np.array([1.0, -2.0, 0.5])
    A = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]])
    bu = np.array([0.2, 1e30, 1e30, 0.3, 0.1])
    bl = np.array([-0.2, -1e30, -1e30, -1e30, 0.1])
    sense = np.array([0, 0, 0, 0, 5], dtype=np.intc)
    x, fval, flag, info = daqp.solve(H, f, A, bu, bl, sense.copy())
    direct = DirectSolve(H, f, A, bu, bl, sense.copy(), 3, {})
    flag_c, iters = direct()
    return bool(
        flag == flag_c == 1 and iters == info["iterations"] and direct.result.fval == fval
        and np.array_equal(direct.x, x) and np.array_equal(direct.lam, info["lam"])
    )
