"""Contacts of the whole-body QP: force variables, friction constraints, acceleration rows.

A contact of ``k`` force components (3 for a point, 6 for a surface) owns ``k`` force
variables ``f``, ``k`` acceleration slacks ``s`` and the rows::

    J dv + dJ v = s                                  (equality, in the QP's A)
    U f <= 0                                         (friction, in G)
    f enters the dynamics as J' f

``J`` is the frame Jacobian in the frame the force is expressed in (world-aligned for a
point, local for a surface); :class:`formulations.wbc.WholeBodyQP` fills ``J`` and ``dJ v``
of all its contacts in one call (:func:`formulations._kernels.wb_terms`, by each
contact's :attr:`Contact.kind`). Its mode changes only bounds and weights, so the QP's
structure never changes and a backend keeps its workspace:

- active, rigid: ``s`` fixed at 0 (``lb = ub = 0``; daqp and quadprog eliminate it), the
  normal force in ``[fz_min, fz_max]``, the friction rows' right side 0;
- active, soft: ``s`` free and pulled to :attr:`Contact.acceleration` with
  ``soft_weight`` (four rigid corners of one flat sole are 12 rows of rank 6, which
  active-set solvers report infeasible: soft corners are not);
- inactive (swing): ``f`` fixed at 0, the friction rows relaxed (right side 1), ``s``
  free and pulled to :attr:`Contact.acceleration` with ``swing_weight`` (a swing foot's
  acceleration task at no cost in ``P``'s dense block).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from formulations._checks import positive
from formulations._kernels import POINT, SURFACE
from formulations.friction_pyramid import pyramid_rows
from workbench.errors import ProblemError


class Contact(ABC):
    """A contact's force variables and constraints (see the module docstring).

    Args:
        frame: the contact frame's name.
        mu: friction coefficient [-].
        fz_min: smallest normal force when active [N].
        fz_max: largest normal force [N].
        soft_weight: ``None`` for a rigid contact, else the weight of its acceleration
            slack when active [1/(m/s^2)^2].
        swing_weight: weight of the slack when inactive.
        force_weight: regularisation ``w |f|^2`` [1/N^2].

    Attributes:
        active: the contact's mode (change it with :meth:`WholeBodyQP.set_active`).
        acceleration: (k,) target of the slack ``s`` (soft or inactive).
        jacobian: (k, nv) the force's Jacobian; a view into the QP's stacked one.
        drift: (k,) ``dJ v``.
    """

    k = 3
    kind = POINT
    """How :func:`formulations._kernels.wb_terms` fills the rows (POINT or SURFACE)."""

    def __init__(self, frame: str, mu: float = 0.6, fz_min: float = 1.0, fz_max: float = 1e4,
                 soft_weight: float | None = None, swing_weight: float = 1e-6,
                 force_weight: float = 1e-4) -> None:
        self.frame = frame
        self.mu = positive("mu", mu)
        self.fz_min = positive("fz_min", fz_min, allow_zero=True)
        self.fz_max = positive("fz_max", fz_max)
        if self.fz_max < self.fz_min:
            raise ProblemError(f"fz_max {fz_max} < fz_min {fz_min}", field="fz_max")
        self.soft_weight = None if soft_weight is None else positive("soft_weight", soft_weight)
        self.swing_weight = positive("swing_weight", swing_weight)
        self.force_weight = positive("force_weight", force_weight)
        self.active = True
        self.acceleration = np.zeros(self.k)
        self.jacobian = np.zeros((self.k, 0))
        self.drift = np.zeros(self.k)
        self.frame_id = -1

    def bind(self, model: pin.Model, jacobian: np.ndarray, drift: np.ndarray,
             acceleration: np.ndarray) -> None:
        """Look the frame up; ``jacobian``, ``drift``, ``acceleration`` become views of the
        QP's stacked arrays (the current target is copied)."""
        if not model.existFrame(self.frame):
            names = [f.name for f in model.frames]
            raise ProblemError(f"unknown contact frame {self.frame!r}; model frames: {names}",
                               field="contacts")
        self.frame_id = model.getFrameId(self.frame)
        acceleration[:] = self.acceleration
        self.jacobian, self.drift, self.acceleration = jacobian, drift, acceleration

    @property
    def normal_index(self) -> int:
        """Index of the normal force among the contact's force components."""
        return 2

    @abstractmethod
    def friction_rows(self) -> np.ndarray:
        """(r, k) ``U`` with ``U f <= 0`` the friction constraint."""


class PointContact(Contact):
    """A point force (world frame) in a friction pyramid or a polygonal cone.

    ``faces = 4`` is 000's linearised pyramid (``|fx|, |fy| <= mu fz``, section 2.1);
    ``faces = n > 4`` is Coulomb's cone by the inscribed regular ``n``-gon
    (``cos(t_i) fx + sin(t_i) fy <= mu cos(pi/n) fz``). Flat ground: normal ``+z``.
    ``J`` is the linear part in ``LOCAL_WORLD_ALIGNED`` (Pinocchio's
    ``getFrameJacobian``), ``drift`` the classical acceleration
    (``getFrameClassicalAcceleration``).
    """

    def __init__(self, frame: str, mu: float = 0.6, faces: int = 4, **kwargs: float | None) -> None:
        if int(faces) < 4:
            raise ProblemError(f"faces = {faces}; a friction polygon needs >= 4", field="faces")
        self.faces = int(faces)
        super().__init__(frame, mu, **kwargs)  # type: ignore[arg-type]

    def friction_rows(self) -> np.ndarray:
        """``U`` (faces, 3)."""
        if self.faces == 4:
            return pyramid_rows(self.mu, np.eye(3))[:4]
        t = 2 * np.pi * np.arange(self.faces) / self.faces
        mu_in = self.mu * np.cos(np.pi / self.faces)
        return np.column_stack([np.cos(t), np.sin(t), np.full(self.faces, -mu_in)])


class SurfaceContact(Contact):
    """A rectangular sole's 6-D wrench (local frame, about its centre) in the contact
    wrench cone of Caron, Pham and Nakamura (ICRA 2015): friction of the net force,
    centre of pressure inside the sole, and the yaw torque's bounds::

        |fx|, |fy| <= mu fz,   |tx| <= Y fz,   |ty| <= X fz,
        -mu (X + Y) fz + |Y fx - mu tx| + |X fy - mu ty| <= tz
                        <= mu (X + Y) fz - |Y fx + mu tx| - |X fy + mu ty|

    (16 rows; the absolute values expand into sign pairs). It is the set of wrenches that
    four corner forces in their pyramids can exert, with 6 variables instead of 12.
    ``J`` is the frame Jacobian in ``LOCAL``, ``drift`` its spatial acceleration at
    ``dv = 0`` (``getFrameAcceleration(LOCAL)``: the derivative of the body twist ``J v``,
    zero for a sole that does not move).

    Args:
        frame: the sole frame (its origin at the sole's centre, z along the normal).
        half_length: ``X`` [m] (along the frame's x).
        half_width: ``Y`` [m].
        mu, **kwargs: as :class:`Contact`.
    """

    k = 6
    kind = SURFACE

    def __init__(self, frame: str, half_length: float, half_width: float, mu: float = 0.6,
                 **kwargs: float | None) -> None:
        self.X = positive("half_length", half_length)
        self.Y = positive("half_width", half_width)
        super().__init__(frame, mu, **kwargs)  # type: ignore[arg-type]

    def friction_rows(self) -> np.ndarray:
        """``U`` (16, 6) on ``(fx, fy, fz, tx, ty, tz)``."""
        mu, X, Y = self.mu, self.X, self.Y
        rows = [[1, 0, -mu, 0, 0, 0], [-1, 0, -mu, 0, 0, 0], [0, 1, -mu, 0, 0, 0],
                [0, -1, -mu, 0, 0, 0], [0, 0, -Y, 1, 0, 0], [0, 0, -Y, -1, 0, 0],
                [0, 0, -X, 0, 1, 0], [0, 0, -X, 0, -1, 0]]
        m = mu * (X + Y)
        for a in (1.0, -1.0):
            for b in (1.0, -1.0):
                # upper yaw bound: a (Y fx + mu tx) + b (X fy + mu ty) + tz <= m fz
                rows.append([a * Y, b * X, -m, a * mu, b * mu, 1.0])
                # lower: a (Y fx - mu tx) + b (X fy - mu ty) - tz <= m fz
                rows.append([a * Y, b * X, -m, -a * mu, -b * mu, -1.0])
        return np.asarray(rows, dtype=float)
