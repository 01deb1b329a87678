"""The measured ZMP: four sole-corner force sensors per foot, eq. (12) of 001_f61f3f659a58f28f.txt.

Each 7 x 5 cm sole of 001 (section IV.A, Figs. 4-5) carries four strain gauges at its
corners, ``l1`` from the sole centre ``o`` along x and ``l2`` along y. With the
numbering f1 rear-left, f2 front-left, f3 rear-right, f4 front-right (the numbering the
minihumanoid description reads from (12)), ``sum tau_o = 0`` gives the local ZMP::

    px = l1 (f2 + f4 - f1 - f3) / (f1 + f2 + f3 + f4)
    py = l2 (f1 + f2 - f3 - f4) / (f1 + f2 + f3 + f4)                       (12)

The extracted px of (12) is garbled (``f2 + f4 - f2 - f1`` over ``f2 + f4 + f2 + f1``);
the form above is the one the sum of moments about ``o`` gives for that numbering.
In double support the two feet's local ZMPs are combined, weighted by their normal
forces, into one point in the ground frame (the standard two-foot ZMP). The plant's
contact forces (``mj_contactForce``) give the same point as an independent check.

Both are summed per tick in compiled loops (:func:`_sole_sums`, :func:`_cop_sums`, numba):
in Python, walking the handful of sensors and contacts cost about 50 us a tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from sims.walking.plant import is_level
from workbench.compiled import entry_point, preload
from workbench.errors import ScenarioError


def zmp_eq12(f: np.ndarray, l1: float, l2: float) -> tuple[float, float]:
    """The local ZMP (12) of one sole from its four corner forces.

    Args:
        f: normal forces ``(f1, f2, f3, f4)`` [N] (rear-left, front-left, rear-right,
            front-right).
        l1: sensor distance from the sole centre along x [m].
        l2: sensor distance from the sole centre along y [m].

    Returns:
        ``(px, py)`` in the sole frame [m]; ``(0, 0)`` for an unloaded sole.
    """
    total = f[0] + f[1] + f[2] + f[3]
    if total <= 0.0:
        return 0.0, 0.0
    return l1 * (f[1] + f[3] - f[0] - f[2]) / total, l2 * (f[0] + f[1] - f[2] - f[3]) / total


class ZmpMeasurement(NamedTuple):
    """One tick's measured ZMP.

    Attributes:
        zmp: (2,) the combined ZMP in the ground frame [m] (NaN when nothing is loaded).
        local: (n_feet, 2) each sole's ZMP (12) in its own frame [m].
        force: (n_feet,) each sole's summed normal force [N].
        corners: (n_feet, 4) the corner sensors' forces f1..f4 [N].
    """

    zmp: np.ndarray
    local: np.ndarray
    force: np.ndarray
    corners: np.ndarray


class SoleSensors:
    """The corner sensors of every sole of a plant, read into the measured ZMP (12).

    Args:
        model: the compiled plant.
        soles: per foot, the MuJoCo site of the sole centre ``o``.
        corners: per foot, the four touch-sensor names in the order f1..f4 of (12).
        ground_rotation: (3, 3) world-from-ground rotation; the ZMP is expressed in the
            ground frame (identity on flat ground).

    Raises:
        ScenarioError: an unknown site or sensor, or corners that are not a rectangle
            centred on the sole in the order of (12).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        soles: Sequence[str],
        corners: Sequence[Sequence[str]],
        ground_rotation: np.ndarray,
    ) -> None:
        self.n_feet = len(soles)
        self.sole_sites = np.array([_id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in soles])
        adr = []
        for names in corners:
            if len(names) != 4:
                raise ScenarioError(f"each sole needs four corner sensors f1..f4, got {names}")
            ids = [_id(model, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in names]
            adr.append([model.sensor_adr[i] for i in ids])
        self.adr = np.array(adr)
        # l1, l2 from the sensor sites' positions in the sole frame
        self.l1 = np.zeros(self.n_feet)
        self.l2 = np.zeros(self.n_feet)
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        signs = np.array([[-1, 1], [1, 1], [-1, -1], [1, -1]])  # f1..f4 of (12)
        for k, names in enumerate(corners):
            R = data.site_xmat[self.sole_sites[k]].reshape(3, 3)
            o = data.site_xpos[self.sole_sites[k]]
            ids = [model.sensor_objid[_id(model, mujoco.mjtObj.mjOBJ_SENSOR, n)] for n in names]
            local = np.array([R.T @ (data.site_xpos[i] - o) for i in ids])[:, :2]
            half = np.abs(local).mean(axis=0)
            if not np.allclose(local, signs * half, atol=1e-4):
                raise ScenarioError(
                    f"corner sensors {list(names)} are not at (-l1, l2), (l1, l2), (-l1, -l2), "
                    f"(l1, -l2) about sole {soles[k]!r}: {local.round(4).tolist()}"
                )
            self.l1[k], self.l2[k] = half
        self.Rg = np.asarray(ground_rotation, dtype=float)
        self._level = is_level(self.Rg)
        self.measure(data)  # its kernel compiled or loaded now, not at a run's first tick

    def measure(self, data: mujoco.MjData) -> ZmpMeasurement:
        """The measured ZMP (12) of every sole and their force-weighted combination.

        :func:`zmp_eq12` per sole and the force-weighted sums of the soles' points in one
        compiled pass (:func:`_sole_sums`), then their mean in the ground frame.
        """
        local = np.zeros((self.n_feet, 2))
        force = np.zeros(self.n_feet)
        corners = np.empty((self.n_feet, 4))
        sx, sy, sz, total = _sole_sums(data.sensordata, self.adr, self.sole_sites,
                                       data.site_xpos, data.site_xmat, self.l1, self.l2,
                                       local, force, corners)
        if total <= 0.0:
            zmp = np.full(2, np.nan)
        elif self._level:
            zmp = np.array([sx / total, sy / total])
        else:
            zmp = (self.Rg.T @ np.array([sx, sy, sz]) / total)[:2]
        return ZmpMeasurement(zmp, local, force, corners)


@njit(cache=True)
def _sole_sums(
    sensordata: np.ndarray, adr: np.ndarray, sites: np.ndarray, site_xpos: np.ndarray,
    site_xmat: np.ndarray, l1: np.ndarray, l2: np.ndarray, local: np.ndarray,
    force: np.ndarray, corners: np.ndarray,
) -> tuple[float, float, float, float]:  # pragma: no cover - numba
    """Each sole's ZMP (12) into ``local``, its force into ``force`` and its corner forces
    into ``corners``; returns the force-weighted sums of the soles' points in the world
    ``(sx, sy, sz)`` and the total force (the order of operations of the plain-float loop
    it replaces)."""
    sx = sy = sz = total = 0.0
    for k in range(adr.shape[0]):
        f0, f1 = sensordata[adr[k, 0]], sensordata[adr[k, 1]]
        f2, f3 = sensordata[adr[k, 2]], sensordata[adr[k, 3]]
        corners[k, 0], corners[k, 1], corners[k, 2], corners[k, 3] = f0, f1, f2, f3
        fk = f0 + f1 + f2 + f3
        px = py = 0.0
        if fk > 0.0:
            px = l1[k] * (f1 + f3 - f0 - f2) / fk
            py = l2[k] * (f0 + f1 - f2 - f3) / fk
        local[k, 0] = px
        local[k, 1] = py
        force[k] = fk
        o, R = site_xpos[sites[k]], site_xmat[sites[k]]  # R row-major
        sx += fk * (o[0] + R[0] * px + R[1] * py)
        sy += fk * (o[1] + R[3] * px + R[4] * py)
        sz += fk * (o[2] + R[6] * px + R[7] * py)
        total += fk
    return sx, sy, sz, total


class ContactZmp:
    """The centre of pressure of the plant's own contact forces, in the ground frame (the check).

    Args:
        model: the compiled plant.
        geoms: names of the robot's contact geoms.
        ground_rotation: (3, 3) world-from-ground rotation.
    """

    def __init__(
        self, model: mujoco.MjModel, geoms: Sequence[str], ground_rotation: np.ndarray
    ) -> None:
        self.geoms = np.array([_id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms])
        self._is_robot = np.zeros(model.ngeom, dtype=bool)
        self._is_robot[self.geoms] = True
        self.Rg = np.asarray(ground_rotation, dtype=float)
        self._level = is_level(self.Rg)
        self._f6 = np.zeros(6)
        self._fn = np.zeros(0)  # the contacts' normal forces off the pyramid path
        self._normal = self.Rg[:, 2].copy()  # the ground normal in the world
        self._pyramidal = int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        # the kernel compiled or loaded now, for both layouts of the contact arrays
        # (contiguous up to one contact, strided beyond), not at a run's first ticks
        data = mujoco.MjData(model)
        con = data.contact
        preload(_cop_sums, 0, con.frame, con.efc_address, con.geom, con.dim, con.pos,
                data.efc_force, self._is_robot, self._normal, True, self._fn,
                strided=(1, 2, 3, 4, 5))

    def measure(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(2,) the CoP of the contacts on the robot's contact geoms [m] (NaN without contact).

        With pyramidal friction cones (MuJoCo's default) and condim 3 the normal force of a
        contact is the sum of its four pyramid-edge forces in ``efc_force`` (summed in
        :func:`_cop_sums`); otherwise :func:`mujoco.mj_contactForce` per contact.
        """
        n = data.ncon
        if n == 0:
            return np.full(2, np.nan)
        con = data.contact
        normal = self._normal
        if self._fn.shape[0] < n:
            self._fn = np.zeros(2 * n)
        fn = self._fn
        sums = (0.0, 0.0, 0.0, 0.0, -1.0)
        if model.opt.cone == self._pyramidal:
            sums = _cop_sums(n, con.frame, con.efc_address, con.geom, con.dim, con.pos,
                             data.efc_force, self._is_robot, normal, True, fn)
        if sums[4] < 0.0:  # not the pyramid path: each contact's force from MuJoCo
            cos = con.frame[:n, :3] @ normal
            for i in range(n):
                mujoco.mj_contactForce(model, data, i, self._f6)
                frame = con.frame[i].reshape(3, 3)  # rows: contact normal, tangents (world)
                fn[i] = float(normal @ (frame.T @ self._f6[:3])) / (float(cos[i]) or 1.0)
            sums = _cop_sums(n, con.frame, con.efc_address, con.geom, con.dim, con.pos,
                             data.efc_force, self._is_robot, normal, False, fn)
        sx, sy, sz, total, _ = sums
        if total <= 0.0:
            return np.full(2, np.nan)
        if self._level:
            return np.array([sx / total, sy / total])
        return (self.Rg.T @ np.array([sx, sy, sz]) / total)[:2]


@njit(cache=True)
def _cop_sums(
    n: int, frame: np.ndarray, efc_address: np.ndarray, geom: np.ndarray, dim: np.ndarray,
    pos: np.ndarray, efc_force: np.ndarray, is_robot: np.ndarray, normal: np.ndarray,
    pyramid: bool, fn: np.ndarray,
) -> tuple[float, float, float, float, float]:  # pragma: no cover - numba
    """The ground-normal force ``|f_n cos|`` of each of the first ``n`` contacts that touch
    a robot geom, summed and weighted by the contact points: ``(sx, sy, sz, total, 1)``.

    ``f_n``: with ``pyramid`` (pyramidal cones) the sum of the contact's four pyramid-edge
    forces in ``efc_force``, else ``fn[i]``; ``cos`` the contact normal's component along
    the ground ``normal``. With ``pyramid`` and a contact of other than three dimensions,
    ``(0, 0, 0, 0, -1)``: then call again with the forces in ``fn``.
    """
    if pyramid:
        for i in range(n):
            if dim[i] != 3:
                return 0.0, 0.0, 0.0, 0.0, -1.0
    sx = sy = sz = total = 0.0
    for i in range(n):
        if not (is_robot[geom[i, 0]] or is_robot[geom[i, 1]]):
            continue
        cos = frame[i, 0] * normal[0] + frame[i, 1] * normal[1] + frame[i, 2] * normal[2]
        f = fn[i]
        if pyramid:
            a = efc_address[i]
            f = efc_force[a] + efc_force[a + 1] + efc_force[a + 2] + efc_force[a + 3]
        fz = math.fabs(f * cos)
        sx += fz * pos[i, 0]
        sy += fz * pos[i, 1]
        sz += fz * pos[i, 2]
        total += fz
    return sx, sy, sz, total, 1.0


class PlantReadings:
    """A level plant's readings of one tick in one compiled call (:func:`_readings`): the
    measured ZMP (12) of :class:`SoleSensors`, the contact CoP of :class:`ContactZmp`,
    the torque sensors and the sole corners' (x, y); the same numbers as theirs (in
    Python the calls, views and gathers cost about 30 us a tick in the loop).

    Args:
        model: the compiled plant.
        sensors: its sole sensors (level ground).
        contact_zmp: its check on the contacts (level ground).
        tau_adr: the torque sensors' addresses in ``sensordata``.
        corner_sites: the sole corners' site ids.

    Raises:
        ScenarioError: a sloped ground (the ground frame is not the world's).
    """

    def __init__(self, model: mujoco.MjModel, sensors: SoleSensors, contact_zmp: ContactZmp,
                 tau_adr: np.ndarray, corner_sites: np.ndarray) -> None:
        if not (sensors._level and contact_zmp._level):
            raise ScenarioError("PlantReadings reads level plants only (ground = world)")
        self.sensors, self.contact_zmp = sensors, contact_zmp
        self.tau_adr = np.ascontiguousarray(tau_adr)
        self.corner_sites = np.ascontiguousarray(corner_sites)
        self.corners = np.zeros(2 * self.corner_sites.shape[0])  # (x, y) per corner
        n = sensors.n_feet
        self._shapes = ((n, 2), (n,), (n, 4), (self.tau_adr.shape[0],))
        data = mujoco.MjData(model)
        con = data.contact
        # MuJoCo's contact arrays are strided beyond one contact: the entry point is the
        # kernel's for any strides ('A', from strided samples), so it serves both layouts
        strided = [np.zeros((4, *a.shape[1:]), a.dtype)[::2] for a in
                   (con.frame, con.efc_address, con.geom, con.dim, con.pos)]
        self._kernel = entry_point(
            _readings, data.sensordata, sensors.adr, sensors.sole_sites, data.site_xpos,
            data.site_xmat, sensors.l1, sensors.l2, *(np.zeros(s) for s in self._shapes[:3]),
            np.zeros(2), 0, *strided, data.efc_force, contact_zmp._is_robot,
            contact_zmp._normal, contact_zmp._fn, np.zeros(2), self.tau_adr,
            np.zeros(self._shapes[3]), self.corner_sites, self.corners)

    def read(self, model: mujoco.MjModel, data: mujoco.MjData
             ) -> tuple[ZmpMeasurement, np.ndarray, np.ndarray, np.ndarray]:
        """``(SoleSensors.measure(data), ContactZmp.measure(model, data), tau, corners)`` of
        the plant ``model``, ``data`` it was built for: new arrays but ``corners`` (2 n,),
        this object's (rewritten each call)."""
        s, cz, shapes = self.sensors, self.contact_zmp, self._shapes
        local, force, corners = np.empty(shapes[0]), np.empty(shapes[1]), np.empty(shapes[2])
        zmp, check, tau = np.empty(2), np.empty(2), np.empty(shapes[3])
        con, n = data.contact, data.ncon
        if cz._fn.shape[0] < n:
            cz._fn = np.zeros(2 * n)
        if (not self._kernel(data.sensordata, s.adr, s.sole_sites, data.site_xpos,
                             data.site_xmat, s.l1, s.l2, local, force, corners, zmp, n,
                             con.frame, con.efc_address, con.geom, con.dim, con.pos,
                             data.efc_force, cz._is_robot, cz._normal, cz._fn, check,
                             self.tau_adr, tau, self.corner_sites, self.corners)
                or model.opt.cone != cz._pyramidal):  # not the pyramid path
            check = cz.measure(model, data)
        return ZmpMeasurement(zmp, local, force, corners), check, tau, self.corners


@njit(cache=True)
def _readings(
    sensordata: np.ndarray, adr: np.ndarray, sites: np.ndarray, site_xpos: np.ndarray,
    site_xmat: np.ndarray, l1: np.ndarray, l2: np.ndarray, local: np.ndarray,
    force: np.ndarray, corners: np.ndarray, zmp: np.ndarray, n: int, frame: np.ndarray,
    efc_address: np.ndarray, geom: np.ndarray, dim: np.ndarray, pos: np.ndarray,
    efc_force: np.ndarray, is_robot: np.ndarray, normal: np.ndarray, fn: np.ndarray,
    check: np.ndarray, tau_adr: np.ndarray, tau: np.ndarray, corner_sites: np.ndarray,
    corner_xy: np.ndarray,
) -> bool:  # pragma: no cover - numba
    """:class:`PlantReadings`' tick on level ground: :func:`_sole_sums` and their ZMP into
    ``zmp``, the pyramid path of :func:`_cop_sums` and its CoP into ``check`` (NaN where
    nothing is loaded, as :class:`SoleSensors` and :class:`ContactZmp` give), the torque
    sensors into ``tau``, the corner sites' (x, y) into ``corner_xy``. Returns False
    where the pyramid path does not apply (a contact of other than three dimensions)."""
    sx, sy, _, total = _sole_sums(sensordata, adr, sites, site_xpos, site_xmat, l1, l2,
                                  local, force, corners)
    if total <= 0.0:
        zmp[0], zmp[1] = np.nan, np.nan
    else:
        zmp[0], zmp[1] = sx / total, sy / total
    sx, sy, _, total, path = _cop_sums(n, frame, efc_address, geom, dim, pos, efc_force,
                                       is_robot, normal, True, fn)
    if n == 0 or total <= 0.0:
        check[0], check[1] = np.nan, np.nan
    else:
        check[0], check[1] = sx / total, sy / total
    for i in range(tau_adr.shape[0]):
        tau[i] = sensordata[tau_adr[i]]
    for i in range(corner_sites.shape[0]):
        corner_xy[2 * i] = site_xpos[corner_sites[i], 0]
        corner_xy[2 * i + 1] = site_xpos[corner_sites[i], 1]
    return path >= 0.0


def support_margin(points: np.ndarray, zmp: np.ndarray) -> float:
    """Signed distance [m] of ``zmp`` to the convex hull of ``points`` (positive inside).

    Args:
        points: (n, 2) the loaded soles' corners, n >= 3.
        zmp: (2,) the point.
    """
    pts = np.ascontiguousarray(points, dtype=float)
    p = np.asarray(zmp, dtype=float)
    if pts.shape[0] < 3 or not np.all(np.isfinite(p)):
        return float("nan")
    return float(_margin(pts, float(p[0]), float(p[1]), np.empty((2 * pts.shape[0], 2))))


@njit(cache=True, error_model="numpy")
def _margin(
    points: np.ndarray, px: float, py: float, hull: np.ndarray
) -> float:  # pragma: no cover - numba
    """:func:`support_margin` of ``(px, py)``: the points sorted (x, then y), Andrew's
    monotone chain (counter-clockwise) into ``hull`` (2 n, 2), then the signed distance
    to its edges (the operations of the numpy version it replaces, in its order)."""
    n = points.shape[0]
    pts = points.copy()
    for i in range(1, n):  # insertion sort, lexicographic as Python's tuples
        x, y = pts[i, 0], pts[i, 1]
        j = i - 1
        while j >= 0 and (pts[j, 0] > x or (pts[j, 0] == x and pts[j, 1] > y)):
            pts[j + 1, 0], pts[j + 1, 1] = pts[j, 0], pts[j, 1]
            j -= 1
        pts[j + 1, 0], pts[j + 1, 1] = x, y
    h = 0
    for i in range(n):  # lower chain
        while h >= 2 and _cross(hull[h - 2], hull[h - 1], pts[i]) <= 0:
            h -= 1
        hull[h, 0], hull[h, 1] = pts[i, 0], pts[i, 1]
        h += 1
    low = h  # the lower chain's last point is the upper chain's first
    for i in range(n - 2, -1, -1):  # upper chain, its first point the lower's last
        while h - low >= 1 and _cross(hull[h - 2], hull[h - 1], pts[i]) <= 0:
            h -= 1
        hull[h, 0], hull[h, 1] = pts[i, 0], pts[i, 1]
        h += 1
    h -= 1  # the last point is the first
    inside = np.inf
    for i in range(h):
        k = (i + 1) % h
        ex, ey = hull[k, 0] - hull[i, 0], hull[k, 1] - hull[i, 1]
        rx, ry = px - hull[i, 0], py - hull[i, 1]
        d = (ex * ry - ey * rx) / math.sqrt(ex * ex + ey * ey)
        if not d >= 0.0:
            inside = -np.inf
            break
        inside = min(inside, d)
    if inside >= 0.0:
        return inside
    nearest = np.inf  # outside: the distance to the nearest edge segment
    for i in range(h):
        k = (i + 1) % h
        ex, ey = hull[k, 0] - hull[i, 0], hull[k, 1] - hull[i, 1]
        rx, ry = px - hull[i, 0], py - hull[i, 1]
        length = math.sqrt(ex * ex + ey * ey)
        s = min(max((rx * ex + ry * ey) / (length * length), 0.0), 1.0)
        dx, dy = px - (hull[i, 0] + s * ex), py - (hull[i, 1] + s * ey)
        nearest = min(nearest, math.sqrt(dx * dx + dy * dy))
    return -nearest


@njit(cache=True)
def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:  # pragma: no cover - numba
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


@njit(cache=True)
def support_margins_kernel(
    points: np.ndarray, loaded: np.ndarray, zmp: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - numba
    """Per tick ``i``, :func:`_margin` of ``zmp[i]`` over the corners ``points[i]`` (n, f, 4,
    2) of the feet ``loaded[i]`` into ``out[i]`` (NaN where none is loaded)."""
    n_feet = loaded.shape[1]
    sel = np.empty((4 * n_feet, 2))
    hull = np.empty((8 * n_feet, 2))
    for i in range(points.shape[0]):
        m = 0
        for f in range(n_feet):
            if loaded[i, f]:
                for c in range(4):
                    sel[m, 0], sel[m, 1] = points[i, f, c, 0], points[i, f, c, 1]
                    m += 1
        if m < 3 or not (math.isfinite(zmp[i, 0]) and math.isfinite(zmp[i, 1])):
            out[i] = np.nan
        else:
            out[i] = _margin(sel[:m], zmp[i, 0], zmp[i, 1], hull)


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ScenarioError(f"the plant has no {kind.name[6:].lower()} named {name!r}")
    return i
