"""Pinocchio's per-joint results as arrays: one view over each ``std::vector`` of ``Data``.

``data.oMi[i]``, ``data.v[i]``, ``data.a[i]`` each cost a Python call (0.6-0.8 us) and
return a view of one element; a kernel that reads every contact's joint needs them all
at once. :func:`joint_views` builds, once, arrays of shape ``(njoints, ...)`` over the
same memory, from the element views Pinocchio's bindings return: the first element's
view, its own strides, and the distance between consecutive elements. Every element's
address is checked against the binding's own view of it, so the arrays read exactly what
``data.oMi[i]`` ... read (or construction fails, naming the field). They stay valid while
``data`` lives (its vectors are sized by ``createData`` and never reallocated).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from workbench.errors import ModelError


class JointViews(NamedTuple):
    """Arrays over ``data``'s joint vectors (index = joint id), read-only but ``acceleration``
    (:class:`formulations.wbc.WholeBodyQP` writes it when Pinocchio's calls leave it out).

    Attributes:
        rotation: (njoints, 3, 3) ``oMi[i].rotation``.
        translation: (njoints, 3) ``oMi[i].translation`` [m].
        velocity: (njoints, 6) ``v[i].vector`` (linear, angular; joint frame).
        acceleration: (njoints, 6) ``a[i].vector`` (joint frame).
        acceleration_gf: (njoints, 6) ``a_gf[i].vector`` (with gravity, joint frame).
    """

    rotation: np.ndarray
    translation: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    acceleration_gf: np.ndarray


def _address(a: np.ndarray) -> int:
    return int(a.__array_interface__["data"][0])


def _over(name: str, n: int, element: Callable[[int], np.ndarray],
          writeable: bool = False) -> np.ndarray:
    """One array over the ``n`` elements that ``element(i)`` views."""
    first = element(0)
    stride = _address(element(1)) - _address(first) if n > 1 else first.nbytes
    for i in range(n):
        e = element(i)
        if e.flags.owndata or e.shape != first.shape or _address(e) != _address(first) + i * stride:
            raise ModelError(f"pinocchio {pin.__version__}: data.{name}[{i}] is not at the "
                             "place of one array of views (the kernels of formulations.wbc "
                             "read the vector as one array)")
    return np.lib.stride_tricks.as_strided(first, (n, *first.shape), (stride, *first.strides),
                                           writeable=writeable)


def joint_views(model: pin.Model, data: pin.Data) -> JointViews:
    """The arrays over ``data.oMi``, ``data.v``, ``data.a`` and ``data.a_gf`` (module
    docstring)."""
    n = model.njoints
    return JointViews(
        _over("oMi rotation", n, lambda i: data.oMi[i].rotation),
        _over("oMi translation", n, lambda i: data.oMi[i].translation),
        _over("v", n, lambda i: data.v[i].vector),
        _over("a", n, lambda i: data.a[i].vector, writeable=True),
        _over("a_gf", n, lambda i: data.a_gf[i].vector),
    )
