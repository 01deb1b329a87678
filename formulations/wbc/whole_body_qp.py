"""The whole-body inverse-dynamics QP composed of tasks, contacts and limits.

Reduced formulation (default), variables ``x = (dv, f, s)``::

    minimise    1/2 sum_tasks |J_t dv + drift_t - a*_t|^2_W  + 1/2 reg |dv|^2
                + 1/2 sum_contacts (w_f |f_c|^2 + w_s |s_c - s*_c|^2)  - w_r f_ref' f
    subject to  M_b dv + h_b = J_b' f                 (the floating base's 6 rows only)
                J_c dv + dJ_c v = s_c                 (every contact; s_c = 0 if rigid)
                U_c f_c <= 0                          (friction pyramid / wrench cone)
                -tau_max <= M_a dv + h_a - J_a' f <= tau_max     (TorqueLimits)
                one-step joint bounds on dv           (JointLimits)

The torques follow from the actuated rows, ``tau = M_a dv + h_a - J_a' f``, as in TSID.
The full formulation (``formulation="full"``) carries them as variables
``x = (dv, f, s, tau)`` with all ``nv`` rows ``M dv + h = J' f + S' tau`` as equalities
and the torque limits as bounds; it needs ``torque_weight > 0`` (the ``tau`` block of
``P``), which the reduced one then adds as ``w |M_a dv + h_a - J_a' f|^2`` so that both
have the same optimum. The force tracking ``- w_r f_ref' f``
(:meth:`WholeBodyQP.track_forces`, zero unless set) pulls each force toward
``(w_r / w_f) f_ref``. Contacts switch by bounds (:mod:`formulations.wbc.contacts`); the
shapes never change.

The projected formulation (``formulation="projected"``) solves the equalities of the
reduced one for ``r = 6 + nfa`` of the accelerations (``nfa``: the active rigid contacts'
force components; the columns a pivoted QR picks at each mode change),
``dv = d0 + B y`` with ``y = (dv_free, f)``, as in the orthogonal-decomposition
inverse dynamics of Mistry, Buchli and Schaal (ICRA 2010) but with the floating base's
rows kept exactly: ``nv - 6`` variables whatever the modes (an inactive rigid contact's
forces leave ``y``, its accelerations join it), no equality, the torque rows
``+-(T y + t0)`` and the friction rows on ``f`` alone. A soft contact's slack is
eliminated by its own row, ``s = J dv + dJ v``: its cost ``w_s |J dv + dJ v - s*|^2``
joins the accelerations' (as an inactive contact's does), and its forces stay in ``y``
(fixed at zero by their bounds while inactive), ``nv - 6 + n_soft`` variables. Its
optimum is the reduced one's. Where those rows
are dependent at the state (legs stretched, as at Pinocchio's neutral configuration)
:meth:`WholeBodyQP.update` raises ``ProblemError``; the constructor's own update at the
neutral configuration then leaves the QP's numbers to the first :meth:`WholeBodyQP.update`.

Per tick (:meth:`WholeBodyQP.update`): Pinocchio's ``crba`` (world convention: ``M``,
the joint Jacobians) and ``nonLinearEffects`` (``h``), from which
:func:`formulations._kernels.wb_terms` completes ``data`` (``data.a`` at ``dv = 0``, the
CoM's position, velocity, acceleration and Jacobian, from ``M`` and ``h``), or, when a
task :attr:`~formulations.wbc.tasks.Task.needs_all_terms`, ``computeAllTerms`` and
``centerOfMass`` at the acceleration level; the same call fills every contact's rows
from the joint Jacobians and the joints' placements, velocities and accelerations (on
:func:`formulations.wbc.data_views.joint_views`, instead of two Pinocchio calls per
contact); each task fills its rows and adds its cost (:meth:`Task.attach`: one compiled
call for a built-in task); then :func:`formulations._kernels.wb_project` (projected) or
:func:`formulations._kernels.wb_dynamics` (reduced, full) writes the QP, all in place.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import qpsolvers
import scipy.linalg

from formulations import _kernels
from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from formulations.wbc.contacts import Contact
from formulations.wbc.data_views import joint_views
from formulations.wbc.limits import JointLimits, TorqueLimits
from formulations.wbc.tasks import Task
from workbench.compiled import entry_point
from workbench.errors import ProblemError

_ACC, _WORLD = pin.KinematicLevel.ACCELERATION, pin.Convention.WORLD
_ND, _F64 = np.ndarray, np.dtype(np.float64)
FORMULATIONS = ("reduced", "full", "projected")


class _ForceLayout(NamedTuple):
    """Where the contacts' forces are in a command's array."""

    slices: list[slice]  # each contact's entries
    block: slice  # all of them
    shape: tuple[int, int] | None  # (contacts, k) when every contact has k entries


def _force_layout(ks: Sequence[int], start: int) -> _ForceLayout:
    """The layout of forces of ``ks`` entries each, stacked from ``start``."""
    ends = np.cumsum(ks, dtype=int) + start
    slices = [slice(int(e) - k, int(e)) for e, k in zip(ends, ks, strict=True)]
    same = len(set(ks)) == 1
    return _ForceLayout(slices, slice(start, start + sum(ks)),
                        (len(ks), ks[0]) if same else None)


class ContactForces(Sequence[np.ndarray]):
    """Per contact its force (3,) [N] (world) or wrench (6,) [N, N m] (local): views of
    one array of the command's own, each made when indexed (building the list of views
    costs more than the rest of the projected formulation's command); ``np.array`` of it
    stacks them (contacts, k), as of the list."""

    __slots__ = ("_f", "_layout")
    _f: np.ndarray
    _layout: _ForceLayout

    def __getitem__(self, i):  # type: ignore[no-untyped-def, override]
        """Contact ``i``'s force (a list of them for a slice of contacts)."""
        if isinstance(i, slice):
            return [self._f[s] for s in self._layout.slices[i]]
        return self._f[self._layout.slices[i]]

    def __len__(self) -> int:
        return len(self._layout.slices)

    def __iter__(self) -> Iterator[np.ndarray]:
        return map(self._f.__getitem__, self._layout.slices)

    def __array__(self, dtype: object = None, copy: object = None) -> np.ndarray:
        """The forces stacked (contacts, k), a new array (ragged: numpy's error)."""
        lay = self._layout
        if lay.shape is None:
            return np.array(list(self), dtype=dtype)  # type: ignore[call-overload]
        return np.array(self._f[lay.block].reshape(lay.shape), dtype=dtype)  # type: ignore[call-overload]

    def __repr__(self) -> str:
        return f"ContactForces({list(self)})"


def _forces(f: np.ndarray, layout: _ForceLayout, new: Callable = object.__new__
            ) -> ContactForces:
    """The :class:`ContactForces` of a command's array ``f``."""
    out = new(ContactForces)
    out._f, out._layout = f, layout
    return out  # type: ignore[no-any-return]


class WholeBodySolution(NamedTuple):
    """The QP's answer as a command (arrays of its own: the next command does not write
    them).

    Attributes:
        tau: actuated joint torques (nv - 6,) [N m].
        dv: generalised accelerations (nv,).
        forces: per contact its force (3,) [N] (world) or wrench (6,) [N, N m] (local)
            (:class:`ContactForces`, a sequence of views of one array).
    """

    tau: np.ndarray
    dv: np.ndarray
    forces: ContactForces


class _Projected:
    """The projected formulation's QP in ``y = (dv_free, f)`` (module docstring) and the map
    back, ``dv = d0 + B y``, ``tau = T y + t0``. ``f`` holds the active rigid contacts'
    forces and every soft contact's (an inactive one's fixed at zero by its bounds), in
    the contacts' order: ``nv - 6 + n_soft`` variables whatever the modes."""

    def __init__(self, nv: int, nf: int, ng: int, ntr: int, contacts: Sequence[Contact],
                 layout: list[tuple[int, int, int]]) -> None:
        ny = nv - 6 + sum(c.k for c in contacts if c.soft_weight is not None)
        self.ntr, self.layout = ntr, layout
        self._dims = (nv, nf, ny, ng)
        # the slacks' weights by mode, the forces', then P, q, G, h, [B d0], [T t0] and
        # wb_project's work arrays: one argument (_kernels.wb_project_layout)
        self._W = np.zeros(_kernels.wb_project_layout(*self._dims)[7])
        self._carve()
        self.weights[1] = [c.force_weight for c in contacts for _ in range(c.k)]
        self.lb, self.ub = np.full(ny, -np.inf), np.full(ny, np.inf)
        self.U = [c.friction_rows() for c in contacts]
        self.rigid = self.fvar = np.zeros(0, dtype=np.intp)
        self.idx = np.zeros(0, dtype=np.intp)  # (rigid, dep, free, fvar)
        self.pivot = True
        self._args: tuple = ()
        self._kernel: Callable[..., int] = _kernels.wb_project  # the entry point for _args
        nav = 2 * nv - 6  # command's array (tau, dv, f): the ends of tau and dv, its size
        self._cuts = (nv - 6, nav, nav + nf)
        self._unproject = entry_point(_kernels.wb_unproject, self.Tt0, self.Bd0, self.q,
                                      self.fvar, np.zeros(nav + nf))
        self._torques = entry_point(_kernels.wb_project_torques, self.Tt0, self.q,
                                    np.zeros(nv - 6))
        self._flayout = _force_layout([c.k for c in contacts], nav)

    def _carve(self) -> None:
        """The views of ``_W``: weights, P, q, G, h, Bd0, Tt0."""
        nv, nf, ny, ng = self._dims
        o, W = _kernels.wb_project_layout(nv, nf, ny, ng), self._W
        self.weights = W[: 2 * nf].reshape(2, nf)  # the slacks' weights by mode, the forces'
        self.P, self.q = W[o[0] : o[1]].reshape(ny, ny), W[o[1] : o[2]]
        self.G, self.h = W[o[2] : o[3]].reshape(ng, ny), W[o[3] : o[4]]
        self.Bd0 = W[o[4] : o[5]].reshape(nv, ny + 1)  # [B d0]
        self.Tt0 = W[o[5] : o[6]].reshape(nv - 6, ny + 1)  # [T t0]
        self._fields = {"P": self.P, "q": self.q} | ({"G": self.G, "h": self.h} if ng else {})

    @property
    def _modes(self) -> dict[str, np.ndarray]:
        """The fields after a mode change."""
        return self._fields | {"lb": self.lb, "ub": self.ub}

    def __getstate__(self) -> dict:
        """The state without the kernel's entry point and arguments (made again)."""
        return self.__dict__ | {"_kernel": _kernels.wb_project, "_args": (), "pivot": True,
                                "_unproject": _kernels.wb_unproject,
                                "_torques": _kernels.wb_project_torques}

    def __setstate__(self, state: dict) -> None:
        """A copy's state, the views of its ``_W`` made again."""
        self.__dict__.update(state)
        self._carve()

    def write_modes(self, contacts: Sequence[Contact], ws: np.ndarray) -> None:
        """Bounds and friction rows of the forces in ``y`` (its last entries); the slack
        weights ``ws`` of the soft and the inactive contacts become costs."""
        rows = [(c, U, f0, r0, nr) for c, U, (f0, r0, nr) in zip(contacts, self.U, self.layout,
                                                                 strict=True)]
        rigid = [np.arange(f0, f0 + c.k) for c, _, f0, _, _ in rows
                 if c.active and c.soft_weight is None]
        inside = [np.arange(f0, f0 + c.k) for c, _, f0, _, _ in rows
                  if c.active or c.soft_weight is not None]
        none = np.zeros(0, dtype=np.intp)
        self.rigid = np.concatenate(rigid) if rigid else none
        self.fvar = np.concatenate(inside) if inside else none
        self.weights[0] = np.where(np.isin(np.arange(ws.size), self.rigid), 0.0, ws)
        col = self.P.shape[0] - self.fvar.size
        self.lb[:], self.ub[:] = -np.inf, np.inf
        self.G[self.ntr :] = 0.0
        for c, U, _, r0, nr in rows:
            self.h[r0 : r0 + nr] = 0.0 if c.active else 1.0  # inactive: 0 <= 1
            if c.active:
                self.G[r0 : r0 + nr, col : col + c.k] = U
                self.lb[col + c.normal_index], self.ub[col + c.normal_index] = c.fz_min, c.fz_max
            elif c.soft_weight is not None:  # in y, fixed at zero
                self.lb[col : col + c.k], self.ub[col : col + c.k] = 0.0, 0.0
            if c.active or c.soft_weight is not None:
                col += c.k
        self.pivot = True

    def _choose_columns(self, wb: WholeBodyQP) -> None:
        """The accelerations the equalities are solved for: a pivoted QR's first ``r``
        columns of ``E = [J_rigid; M_b]`` (the active rigid contacts' rows)."""
        E = np.vstack([wb.Jc[self.rigid], wb._Msym[:6]])
        piv = scipy.linalg.qr(E, mode="r", pivoting=True)[1]
        r = E.shape[0]
        dep = np.sort(piv[:r])  # the base's columns last (dense in every row: eliminated
        dep = np.concatenate([dep[dep >= 6], dep[dep < 6]])  # first, they fill the LU in)
        self.idx = np.concatenate([self.rigid, dep, np.sort(piv[r:]), self.fvar])
        self.pivot = False

    def assemble(self, wb: WholeBodyQP, modes: bool) -> dict[str, np.ndarray]:
        """Project the reduced QP's blocks of this tick (:func:`_kernels.wb_project`)."""
        if not self.pivot and self._kernel(*self._args) == _kernels.OK:
            return self._modes if modes else self._fields
        for _ in range(2):  # a mode changed, or the columns went singular (a leg stretched)
            self._choose_columns(wb)
            self._args = (wb._nle, wb._tau_max, self.idx, self.rigid.size, wb.torque_weight,
                          wb._F, wb._I, wb._Pv, wb._qdyn, self._W, self._dims[3])
            self._kernel = entry_point(_kernels.wb_project, *self._args)
            if self._kernel(*self._args) == _kernels.OK:
                return self._modes if modes else self._fields
        raise ProblemError("projected formulation: the contacts' and the floating base's "
                           "rows are dependent (rank < 6 + contact forces)", field="contacts")

    def command(self, y: np.ndarray) -> WholeBodySolution:
        """``dv = d0 + B y``, ``tau = T y + t0``, the forces (zero where inactive)."""
        na, nav, n = self._cuts
        out = np.empty(n)
        if (type(y) is _ND and y.dtype is _F64 and y.flags.c_contiguous  # the entry point's
                and y.shape == self.q.shape):                             # types
            self._unproject(self.Tt0, self.Bd0, y, self.fvar, out)
        else:
            _kernels.wb_unproject(self.Tt0, self.Bd0, y, self.fvar, out)
        return tuple.__new__(WholeBodySolution, (out[:na], out[na:nav],
                                                 _forces(out, self._flayout)))

    def torques(self, y: np.ndarray, out: np.ndarray) -> None:
        """``tau = T y + t0`` into ``out`` (nv - 6,), C float64 (:meth:`WholeBodyQP.torques`)."""
        if (type(y) is _ND and y.dtype is _F64 and y.flags.c_contiguous  # the entry point's
                and y.shape == self.q.shape):                             # types
            self._torques(self.Tt0, y, out)
        else:
            _kernels.wb_project_torques(self.Tt0, y, out)


def _contact_frames(model: pin.Model, contacts: Sequence[Contact]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`formulations._kernels.wb_terms`' description of the contacts: per contact
    ``(kind, joint, first row, first and last index into cols)``, its frame's placement in
    the joint's frame ``(R_f row-major, t_f)``, and ``cols``, the velocity indices of the
    joints that support it."""
    meta = np.zeros((len(contacts), 5), dtype=np.int64)
    placement = np.zeros((len(contacts), 12))
    cols: list[int] = []
    f0 = 0
    for i, c in enumerate(contacts):
        frame = model.frames[c.frame_id]
        jid = frame.parentJoint
        support = [k for j in model.supports[jid] if j > 0
                   for k in range(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])]
        meta[i] = (c.kind, jid, f0, len(cols), len(cols) + len(support))
        placement[i, :9] = frame.placement.rotation.ravel()
        placement[i, 9:] = frame.placement.translation
        cols += support
        f0 += c.k
    return meta, placement, np.array(cols, dtype=np.int64)


class WholeBodyQP(Formulation):
    """Whole-body inverse dynamics from tasks, contacts and limits (module docstring).

    Args:
        model: a Pinocchio model whose first joint is a free-flyer.
        tasks: the weighted tasks.
        contacts: the contacts (each active at first).
        limits: :class:`TorqueLimits` and / or :class:`JointLimits`.
        formulation: ``"reduced"``, ``"full"`` or ``"projected"``.
        reg: regularisation on every acceleration (keeps ``P`` positive definite).
        torque_weight: ``w |tau|^2`` [1/(N m)^2]; > 0 for the full formulation.

    Raises:
        ProblemError: no free-flyer, an unknown frame or formulation, a value outside
            its range, the full formulation without ``torque_weight``, or the projected
            one with joint limits.
    """

    def __init__(
        self,
        model: pin.Model,
        tasks: Sequence[Task] = (),
        contacts: Sequence[Contact] = (),
        limits: Sequence[TorqueLimits | JointLimits] = (),
        formulation: str = "reduced",
        reg: float = 1e-6,
        torque_weight: float = 0.0,
    ) -> None:
        if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ProblemError("model's first joint must be a free-flyer (load the robot with "
                               "its floating base)", field="model")
        if formulation not in FORMULATIONS:
            raise ProblemError(f"unknown formulation {formulation!r}; valid: "
                               f"{', '.join(FORMULATIONS)}", field="formulation")
        self.model, self.data = model, model.createData()
        self.full = formulation == "full"
        self.projected = formulation == "projected"
        self.reg = positive("reg", reg)
        self.torque_weight = positive("torque_weight", torque_weight, allow_zero=True)
        if self.full and self.torque_weight == 0.0:
            raise ProblemError("the full formulation needs torque_weight > 0 (P must be "
                               "positive definite on the torques)",
                               field="torque_weight")
        self.tasks, self.contacts = list(tasks), list(contacts)
        self.torque_limits: TorqueLimits | None = None
        self.joint_limits: JointLimits | None = None
        for lim in limits:
            lim.bind(model)
            if isinstance(lim, TorqueLimits):
                self.torque_limits = lim
            elif isinstance(lim, JointLimits):
                self.joint_limits = lim
            else:
                raise ProblemError(f"unknown limit {lim!r}", field="limits")
        if self.projected and self.joint_limits is not None:
            raise ProblemError("the projected formulation takes no JointLimits (use "
                               "formulation='reduced')", field="limits")
        nv = self.nv = model.nv
        na = self.na = nv - 6
        nf = self.nf = sum(c.k for c in self.contacts)
        ntau = na if self.full else 0
        nx = self.nx = nv + 2 * nf + ntau
        self.iv, self.if_ = slice(0, nv), slice(nv, nv + nf)
        self.is_, self.itau = slice(nv + nf, nv + 2 * nf), slice(nv + 2 * nf, nx)
        nd = self.n_dyn = nv if self.full else 6
        tau_rows = self.torque_limits is not None and not self.full
        ntr = 2 * na if tau_rows else 0
        self._tau_max = self.torque_limits.tau_max if tau_rows else np.zeros(0)  # type: ignore[union-attr]
        self._tau_dyn = np.zeros(0) if self.projected else self._tau_max  # reduced's G rows
        # Msym, Jc, dc, the contact targets, fq, gravity and the contacts' placements in one
        # array, meta and cols in another (_kernels.wb_layout: two kernel arguments)
        nc = len(self.contacts)
        lay = _kernels.wb_layout(nv, nf, nc)
        self._F = np.zeros(lay[7])
        self._F[lay[5] : lay[6]] = model.gravity.linear
        self._carve()
        rows, self._layout = [], []
        f0 = r0 = 0
        for c in self.contacts:
            c.bind(model, self.Jc[f0 : f0 + c.k], self.dc[f0 : f0 + c.k],
                   self._sref[f0 : f0 + c.k])
            U = c.friction_rows()
            rows.append((r0, U, f0))
            self._layout.append((f0, ntr + r0, U.shape[0]))
            f0, r0 = f0 + c.k, r0 + U.shape[0]
        meta, placement, cols = _contact_frames(model, self.contacts)
        self._F[lay[6] : lay[7]] = placement.ravel()
        self._I = np.concatenate([[nf, nc], meta.ravel(), cols]).astype(np.int64)
        for t in self.tasks:
            t.bind(model)
        ng = ntr + r0
        self._P, self._q = np.zeros((nx, nx)), np.zeros(nx)
        self._A, self._b = np.zeros((nd + nf, nx)), np.zeros(nd + nf)
        self._G, self._h = np.zeros((ng, nx)), np.zeros(ng)
        self._lb, self._ub = np.full(nx, -np.inf), np.full(nx, np.inf)
        if self.projected:  # the accelerations' cost alone, contiguous for the products
            self._Pv, self._qdyn = np.zeros((nv, nv)), np.zeros(nv)
        else:  # reset by wb_terms each tick: P's accelerations' block, all of q
            self._Pv, self._qdyn = self._P[:nv, :nv], self._q
        self._ws = np.zeros(nf)  # the slacks' weights, by mode
        self._qs = self._q[self.is_]
        self._A[nd:, self.is_] = -np.eye(nf)
        if self.full:
            self._A[6:nv, self.itau] = -np.eye(na)
            self._P[self.itau, self.itau] = self.torque_weight * np.eye(na)
            if self.torque_limits is not None:
                self._lb[self.itau] = -self.torque_limits.tau_max
                self._ub[self.itau] = self.torque_limits.tau_max
        for r0, U, f0 in rows:
            self._G[ntr + r0 : ntr + r0 + U.shape[0], nv + f0 : nv + f0 + U.shape[1]] = U
        self._fw = np.array([c.force_weight for c in self.contacts for _ in range(c.k)])
        np.fill_diagonal(self._P[self.if_, self.if_], self._fw)
        reduced_tw = self.torque_weight > 0 and not (self.full or self.projected)
        self._Tw = np.zeros((na, nv + nf)) if reduced_tw else None
        self._jl = (np.zeros(na), np.zeros(na))
        self._flayout = _force_layout([c.k for c in self.contacts], 0)
        self._qv_shape = ((model.nq,), (nv,))
        # crba + nonLinearEffects (and wb_terms) instead of computeAllTerms + centerOfMass
        # when no task reads more and the whole robot hangs from the free-flyer
        self._light = (not any(t.needs_all_terms for t in self.tasks)
                       and all(model.parents[j] >= 1 for j in range(2, model.njoints)))
        self._assembled = False
        self._modes_written = False
        if self.projected:
            self._proj = _Projected(nv, nf, ng, ntr, self.contacts, self._layout)
        self._problem = self._make_problem()
        self._bind_data()
        self._write_modes()
        try:
            self.update(pin.neutral(model), np.zeros(nv))
        except ProblemError:  # projected: stretched legs at the neutral configuration
            if not self.projected:
                raise

    def _make_problem(self) -> qpsolvers.Problem:
        """The QP on this object's arrays."""
        ng = self._G.shape[0]
        if self.projected:
            pr = self._proj
            return qpsolvers.Problem(pr.P, pr.q, pr.G if ng else None, pr.h if ng else None,
                                     None, None, pr.lb, pr.ub)
        return qpsolvers.Problem(self._P, self._q, self._G if ng else None,
                                 self._h if ng else None, self._A, self._b, self._lb, self._ub)

    def _carve(self) -> None:
        """Msym, Jc, dc, the contact targets and ``track_forces``' linear term on the
        forces (-w f_ref) as views of ``_F`` (:func:`formulations._kernels.wb_layout`)."""
        nv, nf, F = self.nv, self.nf, self._F
        o = _kernels.wb_layout(nv, nf, len(self.contacts))
        self._Msym, self.Jc = F[o[0] : o[1]].reshape(nv, nv), F[o[1] : o[2]].reshape(nf, nv)
        self.dc, self._sref, self._fq = F[o[2] : o[3]], F[o[3] : o[4]], F[o[4] : o[5]]

    def _bind_data(self) -> None:
        """Views of :attr:`data`'s arrays, kept (each attribute access builds one), and
        :func:`formulations._kernels.wb_terms`' arguments and entry point."""
        data = self.data
        self._views = joint_views(self.model, data)
        self._M, self._nle, self._J = data.M, data.nle, data.J
        self._terms_args = (self._J, *self._views, self._light, self._M, self._nle, self.reg,
                            self._Pv, self._qdyn, data.com[0], data.vcom[0], data.acom[0],
                            data.Jcom, self._F, self._I)
        self._terms = entry_point(_kernels.wb_terms, np.zeros(self.model.nq),
                                        np.zeros(self.nv), *self._terms_args)
        self._task_calls = [t.attach(self.model, data, self._Pv, self._qdyn) for t in self.tasks]
        if self.projected:
            self._proj.pivot = True  # its kernel's arguments hold data.nle

    def __getstate__(self) -> dict:
        """The state without the views of :attr:`data` (a copy makes its own)."""
        state = self.__dict__.copy()
        for k in ("_views", "_M", "_nle", "_J", "_terms_args", "_terms", "_task_calls"):
            del state[k]
        return state

    def __setstate__(self, state: dict) -> None:
        """A copy's state, its views made again (a copied view is an array of its own)."""
        self.__dict__.update(state)
        self._carve()
        if not self.projected:
            self._Pv = self._P[: self.nv, : self.nv]
        self._problem = self._make_problem()
        self._qs = self._q[self.is_]
        for c, (f0, _, _) in zip(self.contacts, self._layout, strict=True):
            rows = slice(f0, f0 + c.k)
            c.jacobian, c.drift, c.acceleration = self.Jc[rows], self.dc[rows], self._sref[rows]
        self._bind_data()

    @property
    def problem(self) -> qpsolvers.Problem:
        """The QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    @property
    def contact_targets(self) -> np.ndarray:
        """(nf,) every contact's slack target (:attr:`Contact.acceleration` of each, stacked;
        writable in place)."""
        return self._sref

    def track_forces(self, f_ref: np.ndarray, weight: float | np.ndarray) -> None:
        """Add ``-weight * f_ref' f`` to the QP's linear term on the contacts' forces, from
        the next :meth:`assemble` on (until called again; ``weight = 0`` removes it).

        With the contacts' regularisation ``1/2 w_f |f|^2`` (``force_weight``, on ``P``'s
        diagonal) a contact's force cost is ``1/2 w_f |f - (weight / w_f) f_ref|^2`` plus a
        constant: ``weight = w_f`` tracks ``f_ref`` (as in the convex-MPC + WBC of Di Carlo
        et al. 2018). The same in every formulation; inactive contacts' entries are ignored
        (their forces are zero).

        Args:
            f_ref: (nf,) the contacts' stacked reference forces / wrenches.
            weight: >= 0, a scalar or (nf,) one per force component.

        Raises:
            ProblemError: a wrong shape, a non-finite entry or a negative weight.
        """
        if (type(weight) is float and weight >= 0.0 and type(f_ref) is np.ndarray
                and f_ref.shape == self._fq.shape and math.isfinite(float(f_ref @ f_ref))):
            np.multiply(f_ref, -weight, out=self._fq)  # the control loop's case, checked
            return                                     # in one product (14 -> 3 us)
        f_ref = array("f_ref", f_ref, (self.nf,))
        w = array("weight", np.broadcast_to(weight, (self.nf,)) if np.ndim(weight) == 0
                  else weight, (self.nf,))
        if np.any(w < 0):
            raise ProblemError(f"weight has negative entries {w[w < 0]}; it must be >= 0",
                               field="weight")
        np.multiply(f_ref, w, out=self._fq)
        np.negative(self._fq, out=self._fq)

    # -- contact modes ------------------------------------------------------------------
    def set_active(self, active: Sequence[bool] | np.ndarray) -> bool:
        """Switch the contacts (one flag each); True if a mode changed (then the next
        :meth:`update` also returns ``lb``, ``ub``, ``h`` and ``P``'s slack weights)."""
        if len(active) != len(self.contacts):
            raise ProblemError(f"active has {len(active)} flags; expected {len(self.contacts)}, "
                               "one per contact", field="active")
        changed = False
        for c, a in zip(self.contacts, active, strict=True):
            if c.active != bool(a):
                c.active, changed = bool(a), True
        if changed:
            self._write_modes()
        return changed

    def _write_modes(self) -> None:
        """Bounds, friction right sides and slack weights of every contact's mode."""
        lb, ub, h, nv, nf = self._lb, self._ub, self._h, self.nv, self.nf
        for c, (f0, r0, nr) in zip(self.contacts, self._layout, strict=True):
            fs, ss = slice(nv + f0, nv + f0 + c.k), slice(nv + nf + f0, nv + nf + f0 + c.k)
            if c.active:
                lb[fs], ub[fs] = -np.inf, np.inf
                lb[nv + f0 + c.normal_index], ub[nv + f0 + c.normal_index] = c.fz_min, c.fz_max
                h[r0 : r0 + nr] = 0.0
                rigid = c.soft_weight is None
                lb[ss], ub[ss] = (0.0, 0.0) if rigid else (-np.inf, np.inf)
                w = c.swing_weight if c.soft_weight is None else c.soft_weight
            else:
                lb[fs], ub[fs] = 0.0, 0.0
                h[r0 : r0 + nr] = 1.0  # relaxed: the force is fixed at zero by its bounds
                lb[ss], ub[ss] = -np.inf, np.inf
                w = c.swing_weight
            self._ws[f0 : f0 + c.k] = w
        i = np.arange(nv + nf, nv + 2 * nf)
        self._P[i, i] = self._ws
        self._modes_written = True
        if self.projected:
            self._proj.write_modes(self.contacts, self._ws)

    # -- the tick -------------------------------------------------------------------------
    def dynamics(self, q: np.ndarray, v: np.ndarray) -> None:
        """Pinocchio's terms at ``(q, v)`` into :attr:`data` (the first half of :meth:`update`;
        call it alone to read ``data.com``, ``data.oMf`` ... before setting references).

        ``data`` then holds ``M`` (upper triangle), ``nle``, the joint Jacobians ``J``,
        the joints' placements, velocities and accelerations at ``dv = 0`` (``data.a``),
        ``com``, ``vcom``, ``acom`` (at ``dv = 0``) and ``Jcom``; with a task that
        :attr:`~formulations.wbc.tasks.Task.needs_all_terms`, all of ``computeAllTerms``
        (``Ag``, ``hg`` ...), else those from ``crba`` and ``nonLinearEffects``
        (:func:`formulations._kernels.wb_terms`; 2.5 us less on solo12)."""
        # the compiled entry points of wb_terms and of the tasks read q, v contiguous
        sq, sv = self._qv_shape
        if (type(q) is not _ND or q.dtype is not _F64 or q.shape != sq
                or not q.flags.c_contiguous):
            q = np.ascontiguousarray(array("q", q, sq))
        if (type(v) is not _ND or v.dtype is not _F64 or v.shape != sv
                or not v.flags.c_contiguous):
            v = np.ascontiguousarray(array("v", v, sv))
        model, data = self.model, self.data
        if self._light:
            pin.crba(model, data, q, _WORLD)
            pin.nonLinearEffects(model, data, q, v)
        else:
            pin.computeAllTerms(model, data, q, v)
            pin.centerOfMass(model, data, _ACC, False)
        if self._terms(q, v, *self._terms_args) != _kernels.OK:  # the QP's arrays untouched
            array("q", q, sq)
            array("v", v, sv)
        self._state = (q, v)
        self._assembled = False

    def assemble(self) -> dict[str, np.ndarray]:
        """Fill the QP at the state of the last :meth:`dynamics` (the second half of
        :meth:`update`). Returns the fields that changed."""
        q, v = self._state
        if self._assembled:  # again at the same state: the tasks' costs start again
            self._terms(q, v, *self._terms_args)
        self._assembled = True
        for call in self._task_calls:
            call(q, v)
        if self.projected:
            modes, self._modes_written = self._modes_written, False
            return self._proj.assemble(self, modes)
        status = _kernels.wb_dynamics(self._Msym, self._nle, self.Jc, self.dc, self.n_dyn,
                                      self._tau_dyn, self._A, self._b, self._G, self._h)
        if status != _kernels.OK:
            raise RuntimeError("WholeBodyQP's arrays no longer match the model")
        if self._Tw is not None:
            self._torque_cost()
        self._slack_linear()
        self._q[self.if_] += self._fq
        fields = {"P": self._P, "q": self._q, "A": self._A, "b": self._b}
        if self._G.shape[0]:
            fields["G"], fields["h"] = self._G, self._h
        if self.joint_limits is not None:
            lo, hi = self._jl
            self.joint_limits.bounds(q, v, lo, hi)
            self._lb[6 : self.nv], self._ub[6 : self.nv] = lo, hi
        if self._modes_written or self.joint_limits is not None:
            fields["lb"], fields["ub"] = self._lb, self._ub
            self._modes_written = False
        return fields

    def update(
        self, q: np.ndarray, v: np.ndarray, active: Sequence[bool] | np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Refill the QP for a state (and contact modes, if given).

        Returns:
            The QP fields that changed (``lb``, ``ub`` only with a mode change or joint
            limits).

        Raises:
            ProblemError: shapes that disagree, or a non-finite state.
        """
        if active is not None:
            self.set_active(active)
        self.dynamics(q, v)
        return self.assemble()

    def _slack_linear(self) -> None:
        """``-w_s s*`` on the slacks."""
        np.multiply(self._ws, self._sref, out=self._qs)
        np.negative(self._qs, out=self._qs)

    def _torque_cost(self) -> None:
        """Reduced formulation: ``w |tau|^2`` with ``tau = T (dv, f) + h_a`` in P and q."""
        T, w, nv, nf = self._Tw, self.torque_weight, self.nv, self.nf
        if T is None:
            return
        T[:, :nv] = self._Msym[6:]
        T[:, nv:] = -self.Jc[:, 6:].T
        k = nv + nf
        fw = self._P[nv:k, nv:k]
        self._P[:nv, nv:k] = 0.0
        self._P[nv:k, :nv] = 0.0
        fw[...] = 0.0
        np.fill_diagonal(fw, self._fw)
        self._P[:k, :k] += w * (T.T @ T)
        self._q[:k] += w * (T.T @ self.data.nle[6:])

    def command(self, x: np.ndarray) -> WholeBodySolution:
        """Torques, accelerations and contact forces of a QP solution ``x``."""
        if self.projected:
            return self._proj.command(x)
        dv = np.array(x[: self.nv])
        f = np.array(x[self.if_])
        if self.full:
            tau = np.array(x[self.itau])
        else:
            tau = np.empty(self.na)
            _kernels.wb_torques(self._Msym, self.data.nle, self.Jc, x, tau)
        return WholeBodySolution(tau, dv, _forces(f, self._flayout))

    def torques(self, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The torques of a QP solution ``x`` (:meth:`command`'s ``tau``, without its
        accelerations and forces) into ``out``; returns ``out``.

        Raises:
            ProblemError: ``out`` is not a C-contiguous float64 array of shape (nv - 6,).
        """
        if not (type(out) is _ND and out.dtype is _F64 and out.shape == (self.na,)
                and out.flags.c_contiguous):
            raise ProblemError(f"out must be a C-contiguous float64 array of shape "
                               f"({self.na},), got {getattr(out, 'shape', type(out))}",
                               field="out")
        if self.projected:
            self._proj.torques(x, out)
        elif self.full:
            out[:] = x[self.itau]
        else:
            _kernels.wb_torques(self._Msym, self.data.nle, self.Jc, x, out)
        return out

    def cvxpy_values(self) -> dict[str, np.ndarray]:
        """The cvxpy form's Parameter values at the last :meth:`update`, by name."""
        values = {"M": self._Msym, "h": self.data.nle, "Jc": self.Jc, "dJc_v": self.dc,
                  "s_ref": self._sref}
        for i, t in enumerate(self.tasks):
            desired = t.acceleration - t.kp * t.error - t.kd * (t.rate - t.velocity)
            values[f"J_{i}"], values[f"r_{i}"] = t.jacobian, t.drift - desired
        return values

    def cvxpy_form(self) -> CvxpyForm:
        """The last update's QP in cvxpy, written with the dynamics' and the tasks' names.

        Parameters (:meth:`cvxpy_values`, those of the last :meth:`update`): ``M``, ``h``,
        ``Jc``, ``dJc_v``, the contacts' slack targets ``s_ref`` and per task ``J_<i>``,
        ``r_<i>`` (``drift - a*``); weights, bounds and the contacts' modes are numbers
        (a new set of active contacts is a new form).
        """
        import cvxpy as cp

        if self.projected:
            raise ProblemError("the projected formulation has no cvxpy form of its own: "
                               "formulation='reduced' writes the same optimum",
                               field="formulation")
        nv, na, nf = self.nv, self.na, self.nf
        dv, f, s = cp.Variable(nv, name="dv"), cp.Variable(nf, name="f"), cp.Variable(nf, name="s")
        params = {
            k: cp.Parameter(np.shape(val), name=k, value=np.array(val, dtype=float))
            for k, val in self.cvxpy_values().items()
        }
        M, h, Jc, dJc_v = params["M"], params["h"], params["Jc"], params["dJc_v"]
        cost = self.reg * cp.sum_squares(dv) + cp.sum_squares(cp.multiply(np.sqrt(self._fw), f))
        cost += cp.sum_squares(cp.multiply(np.sqrt(self._ws), s - params["s_ref"]))
        for i, t in enumerate(self.tasks):
            J, r = params[f"J_{i}"], params[f"r_{i}"]
            cost += cp.sum_squares(cp.multiply(np.sqrt(t.weight), J @ dv + r))
        tau = M[6:] @ dv + h[6:] - Jc[:, 6:].T @ f
        lo, hi = np.maximum(self._lb[:nv], -1e30), np.minimum(self._ub[:nv], 1e30)
        cons = [Jc @ dv + dJc_v == s, dv >= lo, dv <= hi]
        if self.full:
            tau = cp.Variable(na, name="tau")
            cons.append(M @ dv + h == Jc.T @ f + cp.hstack([np.zeros(6), tau]))
        else:
            cons.append(M[:6] @ dv + h[:6] == Jc[:, :6].T @ f)  # floating-base rows only
        if self.torque_weight > 0:
            cost += self.torque_weight * cp.sum_squares(tau)
        if self.torque_limits is not None:
            cons.append(cp.abs(tau) <= self.torque_limits.tau_max)
        for c, (f0, _, _) in zip(self.contacts, self._layout, strict=True):
            fc, sc = f[f0 : f0 + c.k], s[f0 : f0 + c.k]
            if not c.active:
                cons.append(fc == 0)
                continue
            cons += [c.friction_rows() @ fc <= 0, fc[c.normal_index] >= c.fz_min,
                     fc[c.normal_index] <= c.fz_max]
            if c.soft_weight is None:
                cons.append(sc == 0)
        x = cp.hstack([dv, f, s] + ([tau] if self.full else []))
        objective = 0.5 * cost + (self._fq @ f if self._fq.any() else 0.0)  # track_forces
        return CvxpyForm(cp.Problem(cp.Minimize(objective), cons), x, params)
