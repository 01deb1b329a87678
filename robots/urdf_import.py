"""Robots from example-robot-data: one URDF, read by Pinocchio and by MuJoCo.

The raw URDFs do not load into MuJoCo as they are. Before either library sees it, the URDF text is
rewritten once (:func:`prepare_urdf`) and that same text goes to both:

- ``package://`` mesh paths are resolved against the package directories; visual meshes in a
  format MuJoCo cannot decode (COLLADA ``.dae``) are dropped, and the notes say how many;
- ``<collision>`` elements are dropped: the plant touches the ground only through the contact
  geoms added at the contact frames (spheres at feet, small spheres at sole corners);
- inertias that MuJoCo rejects (not positive definite, or violating the triangle inequality
  ``A + B >= C``) are replaced by the nearest valid one (eigenvalues clamped, then the largest
  lowered to the sum of the other two), so Pinocchio gets the corrected inertia too;
- a ``<mujoco><compiler>`` block keeps every link as a body (``fusestatic="false"``: MuJoCo would
  otherwise fuse fixed links, contact frames among them), keeps the remaining visual meshes, and
  takes inertias from the ``<inertial>`` elements only (``inertiafromgeom="false"``).

MuJoCo welds the URDF root to the world; a free joint is added to it in the spec, and Pinocchio
gets a ``JointModelFreeFlyer`` root.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots.actuators import use_torque_motors
from robots.plant import add_world
from robots.robot import Robot, assemble
from workbench.errors import ModelError

MESH_FORMATS = (".stl", ".obj", ".msh")
"""Mesh file formats MuJoCo decodes; visual meshes in others are dropped."""

_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class ContactPoint:
    """A contact frame of a URDF robot and the geom that touches the ground there.

    Attributes:
        frame: Pinocchio frame name (an existing one, or a new one added on ``link``).
        link: the URDF link the frame is fixed to.
        offset: frame position in the link frame [m]; a new frame if ``frame != link``.
        radius: radius of the contact sphere [m].
        sphere_offset: sphere centre in the contact frame [m].
    """

    frame: str
    link: str
    radius: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sphere_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _resolve(uri: str, package_dirs: Sequence[Path]) -> Path | None:
    """The file a ``package://`` (or plain) URI names, or None if no package directory has it."""
    if not uri.startswith("package://"):
        return Path(uri) if Path(uri).is_file() else None
    relative = uri[len("package://") :]
    for directory in package_dirs:
        candidate = Path(directory) / relative
        if candidate.is_file():
            return candidate
    return None


def valid_inertia(inertia: np.ndarray, floor: float = 1e-9) -> np.ndarray:
    """The nearest rotational inertia MuJoCo accepts, in the same frame.

    Eigenvalues are clamped to at least ``floor`` [kg m^2]; if the largest exceeds the sum of the
    other two (no rigid body has such an inertia) it is lowered to that sum.

    Args:
        inertia: symmetric 3x3 inertia [kg m^2].
        floor: the smallest principal moment kept.

    Returns:
        The corrected inertia; ``inertia`` itself if it was valid.
    """
    values, vectors = np.linalg.eigh(inertia)
    fixed = np.maximum(values, floor)
    fixed[2] = min(fixed[2], fixed[0] + fixed[1])
    if np.array_equal(fixed, values):
        return inertia
    return vectors @ np.diag(fixed) @ vectors.T


def prepare_urdf(path: Path, package_dirs: Sequence[Path]) -> tuple[str, tuple[str, ...]]:
    """Rewrite a URDF so that Pinocchio and MuJoCo read the same robot from it.

    Args:
        path: the URDF file.
        package_dirs: directories under which ``package://<pkg>/...`` is looked up.

    Returns:
        The rewritten URDF text, and notes on what was changed or dropped.

    Raises:
        ModelError: if the file is not a URDF, or a kept mesh cannot be found.
    """
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ModelError(f"cannot parse the URDF: {exc}", path=str(path)) from exc
    if root.tag != "robot":
        raise ModelError(f"root element is <{root.tag}>, not <robot>", path=str(path))
    notes: list[str] = []
    dropped_meshes = 0
    dropped_collisions = 0
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
            dropped_collisions += 1
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            uri = mesh.get("filename", "")
            if not uri.lower().endswith(MESH_FORMATS):
                link.remove(visual)
                dropped_meshes += 1
                continue
            resolved = _resolve(uri, package_dirs)
            if resolved is None:
                raise ModelError(f"mesh {uri!r} not found under {list(package_dirs)}", str(path))
            mesh.set("filename", str(resolved))
        inertia_el = link.find("inertial/inertia")
        mass_el = link.find("inertial/mass")
        if inertia_el is not None and mass_el is not None and float(mass_el.get("value", 0)) > 0:
            ixx, ixy, ixz, iyy, iyz, izz = (float(inertia_el.get(k, 0.0)) for k in _INERTIA_KEYS)
            inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            fixed = valid_inertia(inertia)
            if fixed is not inertia:
                for key, (i, j) in zip(
                    _INERTIA_KEYS, [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)], strict=True
                ):
                    inertia_el.set(key, repr(float(fixed[i, j])))
                notes.append(
                    f"inertia of link {link.get('name')!r} had principal moments "
                    f"{np.linalg.eigvalsh(inertia).round(9).tolist()}, replaced by the nearest "
                    f"valid one {np.linalg.eigvalsh(fixed).round(9).tolist()} in both models"
                )
    if dropped_meshes:
        notes.append(f"{dropped_meshes} visual meshes in formats MuJoCo cannot read were dropped")
    if dropped_collisions:
        notes.append(
            f"{dropped_collisions} URDF collision geometries are not used: the plant touches the "
            "ground through the contact geoms at the contact frames only"
        )
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        fusestatic="false",
        discardvisual="false",
        strippath="false",
        inertiafromgeom="false",
    )
    return ET.tostring(root, encoding="unicode"), tuple(notes)


def load_urdf(
    name: str,
    loader_name: str,
    contacts: Sequence[ContactPoint],
    posture: str | None,
    torque_limit: float | None = None,
) -> Robot:
    """Load an example-robot-data robot into Pinocchio (free-flyer root) and MuJoCo (free joint).

    Args:
        name: the catalogue name.
        loader_name: the robot's key in ``example_robot_data.robots_loader.ROBOTS``.
        contacts: the contact frames and their contact spheres.
        posture: the SRDF ``group_state`` used as home pose (None: all joints zero).
        torque_limit: torque limit [N m] for every joint, replacing the URDF's ``effort``.

    Returns:
        The robot, torque motors on every revolute joint.

    Raises:
        ModelError: if the URDF cannot be read by either library, or the models do not pair up.
    """
    path, package_dirs, srdf = example_robot_data_urdf(loader_name)
    text, notes = prepare_urdf(path, package_dirs)
    try:
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio cannot read the URDF: {exc}", path=str(path)) from exc
    for contact in contacts:
        if contact.frame == contact.link:
            continue
        link_frame = model.frames[model.getFrameId(contact.link)]
        placement = link_frame.placement * pin.SE3(np.eye(3), np.array(contact.offset))
        model.addFrame(
            pin.Frame(
                contact.frame,
                link_frame.parentJoint,
                model.getFrameId(contact.link),
                placement,
                pin.FrameType.OP_FRAME,
            )
        )
    home_joints = {} if posture is None or srdf is None else srdf_posture(model, srdf, posture)
    joints = [model.names[j] for j in range(2, model.njoints)]
    limits = np.array(
        [
            torque_limit if torque_limit is not None else model.effortLimit[model.joints[j].idx_v]
            for j in range(2, model.njoints)
        ]
    )

    def base_spec() -> mujoco.MjSpec:
        try:
            spec = mujoco.MjSpec.from_string(text)
        except ValueError as exc:
            raise ModelError(f"MuJoCo cannot read the URDF: {exc}", path=str(path)) from exc
        spec.worldbody.first_body().add_freejoint(name="root_joint")
        for geom in spec.geoms:
            geom.contype, geom.conaffinity, geom.group = 0, 0, 1
        for contact in contacts:
            body = spec.body(contact.link)
            if body is None:
                raise ModelError(f"MuJoCo has no body for link {contact.link!r}", path=str(path))
            body.add_site(name=contact.frame, pos=list(contact.offset))
            body.add_geom(
                name=contact.frame,
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[contact.radius, 0.0, 0.0],
                pos=(np.array(contact.offset) + contact.sphere_offset).tolist(),
                rgba=[0.9, 0.3, 0.2, 1.0],
            )
        use_torque_motors(spec, joints, limits)
        add_world(spec)
        return spec

    return assemble(
        name,
        path,
        model,
        base_spec,
        {contact.frame: contact.frame for contact in contacts},
        home_joints,
        notes,
    )


def example_robot_data_urdf(loader_name: str) -> tuple[Path, list[Path], Path | None]:
    """Paths of an example-robot-data robot: URDF, package directories, SRDF.

    Args:
        loader_name: the key in ``example_robot_data.robots_loader.ROBOTS``.

    Returns:
        ``(urdf, package_dirs, srdf or None)``.

    Raises:
        ModelError: if the installed example-robot-data has no such robot.
    """
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    if loader_name not in ROBOTS:
        raise ModelError(f"example-robot-data has no robot {loader_name!r}")
    loader = ROBOTS[loader_name]
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_dir = Path(getModelPath(relative))
    urdf = model_dir / relative
    srdf = (
        model_dir / loader.path / loader.srdf_subpath / loader.srdf_filename
        if loader.srdf_filename
        else None
    )
    return urdf, [model_dir.parent.parent, model_dir.parent, model_dir], srdf


def srdf_posture(model: pin.Model, srdf: Path, posture: str) -> dict[str, float]:
    """Joint angles [rad] of a named ``group_state`` of an SRDF.

    Args:
        model: the Pinocchio model the SRDF refers to.
        srdf: the SRDF file.
        posture: the ``group_state`` name.

    Returns:
        Joint name -> angle for every 1-DoF joint of ``model``.
    """
    pin.loadReferenceConfigurations(model, str(srdf), False)
    if posture not in model.referenceConfigurations:
        raise ModelError(f"SRDF has no group_state {posture!r}", path=str(srdf))
    q = model.referenceConfigurations[posture]
    return {
        model.names[j]: float(q[model.joints[j].idx_q])
        for j in range(1, model.njoints)
        if model.joints[j].nq == 1
    }
