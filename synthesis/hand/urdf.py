"""URDF of the Shadow hand for pybullet, written from MuJoCo's compiled model.

pybullet's ``loadMJCF`` stops at the MJCF's ``<include>`` and mesh geoms, so :func:`write_urdf` writes
the compiled model instead: the body tree below ``robot0:palm`` (the URDF base; pybullet leaves it free
unless loaded with ``useFixedBase``), hinge axes and limits, damping and friction loss, inertia
(principal axes from ``body_iquat``), and the geoms: capsules (pybullet's URDF extension), boxes,
spheres, cylinders, and meshes exported as binary STL in the compiled (recentred) mesh frame. The
gymnasium-robotics ``LICENSE.md`` is copied beside the URDF.

Things the URDF cannot say, and what to do in pybullet:

* no tendons: command each J0 together with its J1 (e.g. the values of
  :meth:`ccfg.synthesis.hand.shadow_hand.ShadowHand.tie_coupled`);
* collision filtering: the MJCF lets only some geom pairs of the hand collide (explicit ``<pair>``
  entries and contype/conaffinity, parent-child pairs excluded); thumb proximal and middle touch at
  the zero pose and must not collide. Load with ``URDF_USE_SELF_COLLISION`` and call
  :func:`apply_self_collision_filter`, which keeps exactly :func:`self_collision_link_pairs`;
* pybullet's base pose (``getBasePositionAndOrientation``, ``resetBasePositionAndOrientation`` and
  the child frame of a fixed constraint) is the base's inertial frame, not the palm frame:
  :func:`base_inertial_frame` gives the offset (``loadURDF``'s ``basePosition`` is the palm frame).

Units: metres, radians, kilograms. URDF ``rpy`` are fixed-axis roll-pitch-yaw; quaternions in this
module are wxyz (MuJoCo), pybullet's are xyzw.
"""

from __future__ import annotations

import itertools
import shutil
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ccfg.synthesis.hand.geometry import GEOM_BOX, GEOM_CAPSULE, GEOM_MESH, GEOM_SPHERE
from ccfg.synthesis.hand.shadow_hand import (
    ROOT_BODY,
    TRN_JOINT,
    license_path,
    load_mjmodel,
)
from ccfg.synthesis.rotation import quat_wxyz_to_matrix, urdf_rpy

#: MuJoCo's cylinder type (the others come from :mod:`.shadow_hand`).
GEOM_CYLINDER = 5
#: Geom groups MuJoCo shows by default; those geoms become URDF visuals.
VISUAL_GROUPS = (0, 1, 2)
#: URDF needs a velocity limit; the MJCF has none (rad/s).
JOINT_VELOCITY_LIMIT = 10.0
URDF_NAME, MESH_SUBDIR = "shadow_hand.urdf", "meshes"
URDF_HEADER = (
    '<?xml version="1.0"?>\n'
    "<!-- Written by ccfg.synthesis.hand.urdf from the gymnasium-robotics Shadow hand MJCF; see LICENSE.md. -->\n"
)


def _fmt(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.atleast_1d(values))


def _origin(parent: ET.Element, xyz, quat_wxyz) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(xyz), rpy=_fmt(urdf_rpy(quat_wxyz)))


def subtree(model, root: str = ROOT_BODY) -> list[int]:
    """Body ids below and including ``root``, parents first (MuJoCo order)."""
    ids = [model.body(root).id]
    for b in range(ids[0] + 1, model.nbody):
        if model.body_parentid[b] in ids:
            ids.append(b)
    return ids


def write_stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Binary STL of a triangle mesh."""
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-300)
    record = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    record["n"], record["v"] = normals, tri
    with open(path, "wb") as f:
        f.write(b"ccfg shadow hand mesh".ljust(80, b" "))
        f.write(struct.pack("<I", len(faces)))
        f.write(record.tobytes())


def _geometry(parent: ET.Element, model, g: int, mesh_files: dict[int, str]) -> None:
    gtype, size = int(model.geom_type[g]), model.geom_size[g]
    geometry = ET.SubElement(parent, "geometry")
    if gtype == GEOM_BOX:
        ET.SubElement(geometry, "box", size=_fmt(2 * size[:3]))
    elif gtype == GEOM_SPHERE:
        ET.SubElement(geometry, "sphere", radius=_fmt(size[0]))
    elif gtype in (GEOM_CAPSULE, GEOM_CYLINDER):
        tag = "capsule" if gtype == GEOM_CAPSULE else "cylinder"
        ET.SubElement(geometry, tag, radius=_fmt(size[0]), length=_fmt(2 * size[1]))
    elif gtype == GEOM_MESH:
        ET.SubElement(geometry, "mesh", filename=mesh_files[int(model.geom_dataid[g])])
    else:
        raise NotImplementedError(f"geom {model.geom(g).name!r}: type {gtype} has no URDF form")


def _export_meshes(model, geoms: list[int], out_dir: Path) -> dict[int, str]:
    """Write each mesh used by ``geoms`` as STL; mesh id -> relative file name."""
    files = {}
    for m in sorted({int(model.geom_dataid[g]) for g in geoms if model.geom_type[g] == GEOM_MESH}):
        va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
        fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
        name = f"{MESH_SUBDIR}/{model.mesh(m).name.replace(':', '_')}.stl"
        (out_dir / MESH_SUBDIR).mkdir(parents=True, exist_ok=True)
        vertices, faces = model.mesh_vert[va : va + vn], model.mesh_face[fa : fa + fn]
        write_stl(out_dir / name, np.asarray(vertices, np.float64), np.asarray(faces))
        files[m] = name
    return files


def _is_collision(model, g: int) -> bool:
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _link(robot: ET.Element, model, b: int, anchor: np.ndarray, mesh_files: dict[int, str]) -> None:
    """A URDF link whose frame is body ``b``'s frame moved to its hinge anchor."""
    link = ET.SubElement(robot, "link", name=model.body(b).name)
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, model.body_ipos[b] - anchor, model.body_iquat[b])
    ET.SubElement(inertial, "mass", value=_fmt(model.body_mass[b]))
    ixx, iyy, izz = model.body_inertia[b]
    ET.SubElement(inertial, "inertia", ixx=_fmt(ixx), iyy=_fmt(iyy), izz=_fmt(izz), ixy="0", ixz="0", iyz="0")
    for g in np.flatnonzero(model.geom_bodyid == b):
        roles = (("visual", model.geom_group[g] in VISUAL_GROUPS), ("collision", _is_collision(model, int(g))))
        for kind in (k for k, on in roles if on):
            element = ET.SubElement(link, kind, name=f"{model.geom(g).name}_{kind}")
            _origin(element, model.geom_pos[g] - anchor, model.geom_quat[g])
            _geometry(element, model, int(g), mesh_files)
            if kind == "visual":
                material = ET.SubElement(element, "material", name=f"{model.geom(g).name}_rgba")
                ET.SubElement(material, "color", rgba=_fmt(model.geom_rgba[g]))


def _joint_effort(model, j: int) -> float:
    """Largest force limit of the actuators driving joint ``j`` (0 for an unactuated joint)."""
    forces = [
        np.abs(model.actuator_forcerange[a]).max()
        for a in range(model.nu)
        if model.actuator_trntype[a] == TRN_JOINT and model.actuator_trnid[a][0] == j and model.actuator_forcelimited[a]
    ]
    return float(max(forces, default=0.0))


def write_urdf(out_dir: str | Path, model=None, root: str = ROOT_BODY) -> Path:
    """Write ``shadow_hand.urdf``, its meshes and ``LICENSE.md`` into ``out_dir``; return the URDF path.

    Args:
        out_dir: output folder (created).
        model: compiled ``mujoco.MjModel`` (default :func:`~ccfg.synthesis.hand.shadow_hand.load_mjmodel`).
        root: the base body; its pose is left to the caller (fixed base or a fixed constraint).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = load_mjmodel() if model is None else model
    bodies = subtree(model, root)
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]
    mesh_files = _export_meshes(model, geoms, out_dir)
    robot = ET.Element("robot", name="shadow_hand")
    anchors = {}
    for b in bodies:
        nj = int(model.body_jntnum[b])
        if b != bodies[0] and nj != 1:
            raise ValueError(f"body {model.body(b).name!r} has {nj} joints; the URDF needs exactly one hinge")
        j = int(model.body_jntadr[b])
        anchors[b] = np.zeros(3) if b == bodies[0] else np.asarray(model.jnt_pos[j], np.float64)
        _link(robot, model, b, anchors[b], mesh_files)
        if b == bodies[0]:
            continue
        parent = int(model.body_parentid[b])
        joint = ET.SubElement(robot, "joint", name=model.joint(j).name, type="revolute")
        offset = model.body_pos[b] + quat_wxyz_to_matrix(model.body_quat[b]) @ anchors[b] - anchors[parent]
        _origin(joint, offset, model.body_quat[b])
        ET.SubElement(joint, "parent", link=model.body(parent).name)
        ET.SubElement(joint, "child", link=model.body(b).name)
        ET.SubElement(joint, "axis", xyz=_fmt(model.jnt_axis[j]))
        lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
        ET.SubElement(joint, "limit", lower=_fmt(lo), upper=_fmt(hi), effort=_fmt(_joint_effort(model, j)),
                      velocity=_fmt(JOINT_VELOCITY_LIMIT))
        dof = int(model.jnt_dofadr[j])
        damping, friction = _fmt(model.dof_damping[dof]), _fmt(model.dof_frictionloss[dof])
        ET.SubElement(joint, "dynamics", damping=damping, friction=friction)
    ET.indent(robot)
    path = out_dir / URDF_NAME
    path.write_text(URDF_HEADER + ET.tostring(robot, encoding="unicode") + "\n")
    shutil.copyfile(license_path(), out_dir / "LICENSE.md")
    return path


def base_inertial_frame(model=None, root: str = ROOT_BODY) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the base's inertial frame in the palm frame: ``(position [3], quaternion wxyz [4])``.

    pybullet reports and sets the base pose at this frame; palm = base_com * inverse(this).
    """
    model = load_mjmodel() if model is None else model
    b = model.body(root).id
    return np.array(model.body_ipos[b]), np.array(model.body_iquat[b])


def self_collision_link_pairs(model=None, root: str = ROOT_BODY) -> set[tuple[str, str]]:
    """Link pairs (sorted names) that MuJoCo lets collide in this hand.

    A geom pair collides if listed as a ``<pair>``, or if ``contype``/``conaffinity`` match and the
    bodies are not parent and child (MuJoCo's default filter) and not excluded by ``<exclude>``.
    """
    model = load_mjmodel() if model is None else model
    bodies = set(subtree(model, root))
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and _is_collision(model, g)]
    excluded = {frozenset(int(v) for v in (model.exclude_signature[e] >> 16, model.exclude_signature[e] & 0xFFFF))
                for e in range(model.nexclude)}
    pairs = set()
    for ga, gb in itertools.combinations(geoms, 2):
        ba, bb = int(model.geom_bodyid[ga]), int(model.geom_bodyid[gb])
        if ba == bb or frozenset((ba, bb)) in excluded:
            continue
        if model.body_parentid[ba] == bb or model.body_parentid[bb] == ba:
            continue
        contype, conaffinity = model.geom_contype, model.geom_conaffinity
        if (contype[ga] & conaffinity[gb]) or (contype[gb] & conaffinity[ga]):
            pairs.add(tuple(sorted((model.body(ba).name, model.body(bb).name))))
    for p in range(model.npair):
        ba, bb = (int(model.geom_bodyid[model.pair_geom1[p]]), int(model.geom_bodyid[model.pair_geom2[p]]))
        if ba in bodies and bb in bodies:
            pairs.add(tuple(sorted((model.body(ba).name, model.body(bb).name))))
    return pairs


def pybullet_indices(body: int, client: int = 0) -> tuple[dict[str, int], dict[str, int]]:
    """``(joint name -> joint index, link name -> link index)`` of a loaded hand (base link: -1)."""
    import pybullet as p

    joints, links = {}, {p.getBodyInfo(body, physicsClientId=client)[0].decode(): -1}
    for i in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, i, physicsClientId=client)
        joints[info[1].decode()] = i
        links[info[12].decode()] = i
    return joints, links


def apply_self_collision_filter(body: int, client: int = 0, model=None) -> int:
    """Enable exactly the MJCF's self-collision link pairs of a hand loaded with self-collision.

    Returns:
        The number of link pairs left enabled.
    """
    import pybullet as p

    allowed = self_collision_link_pairs(model)
    _, links = pybullet_indices(body, client)
    for (na, ia), (nb, ib) in itertools.combinations(links.items(), 2):
        enable = tuple(sorted((na, nb))) in allowed
        p.setCollisionFilterPair(body, body, ia, ib, int(enable), physicsClientId=client)
    return len(allowed)
