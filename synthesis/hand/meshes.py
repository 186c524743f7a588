"""Shadow hand geometry for pictures and scenes: per-link triangle meshes placed by the FK.

The meshes come from the gymnasium-robotics MJCF (see :mod:`ccfg.synthesis.hand.shadow_hand`; its
``envs/assets/LICENSE.md`` must travel with anything derived that is shipped, e.g. a committed
picture or GLB). Two sources:

* ``"visual"`` (default): the MJCF's visual mesh geoms (class ``robot0:D_Vizual``, the STL meshes of
  the real hand), so pictures look like the Shadow hand;
* ``"collision"``: the collision capsules and boxes that the grasp optimiser uses for contact and
  penetration, triangulated, for checking what the optimiser actually sees.

Every link's geoms are merged into one mesh in the link (MJCF body) frame, placed by the compiled
model's geom local pose (``geom_pos``/``geom_quat``, which MuJoCo already adjusted for its mesh
re-centring), built once per process and cached. :func:`hand_meshes` moves them with the FK link
transforms of :meth:`ShadowHand.forward` and a palm pose (4x4, object frame, metres).

What is drawn: the 23 links of the chain rooted at ``robot0:palm`` (palm, knuckles, phalanges, the
little-finger metacarpal and the thumb; ``robot0:thbase``/``robot0:thhub`` carry only 1 mm placeholder
boxes and come out empty, so they are left out). The forearm is never drawn (it is 0.25 m long and
not part of the optimised chain). The wrist body (``robot0:wrist``, the short link between forearm and
palm) can be added with ``wrist=True``, fixed to the palm at zero wrist joints, to show where the arm
would be; it is *off by default* because grasp synthesis ignores it (it is not collision-checked, so
drawing it could suggest a clash the optimiser never saw).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import cast

import numpy as np
import torch
import trimesh

from ccfg.kg.render.raster import Piece, touch_code_color
from ccfg.kg.touch_code import HAND_PARTS, to_parts
from ccfg.synthesis.hand.geometry import GEOM_BOX, GEOM_CAPSULE, GEOM_MESH, GEOM_SPHERE, MIN_GEOM_SIZE
from ccfg.synthesis.hand.shadow_hand import (
    FINGER_PREFIX,
    ROOT_BODY,
    TOUCH_LINKS,
    ShadowHand,
    load_mjmodel,
)
from ccfg.synthesis.rotation import homogeneous, quat_wxyz_to_matrix

__all__ = [
    "FINGER_LINKS",
    "GROUP_COLORS",
    "HAND_GREY",
    "SOURCES",
    "HandStyle",
    "WRIST_LINK",
    "hand_meshes",
    "hand_pieces",
    "finger_highlight",
    "link_local_meshes",
    "touch_highlight",
]

#: Default hand colour: a neutral, slightly blue metallic grey (distinct from the grey of code 0).
HAND_GREY: tuple[float, float, float, float] = (0.60, 0.63, 0.68, 1.0)
#: Colours of finger groups 1, 2, 3 (Okabe-Ito blue, vermilion, bluish green) for :func:`finger_highlight`.
GROUP_COLORS: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.447, 0.698, 1.0),
    (0.835, 0.369, 0.0, 1.0),
    (0.0, 0.620, 0.451, 1.0),
)
#: The links of each finger (:data:`ccfg.kg.touch_code.FINGERS`), base to tip; the little finger's
#: includes its metacarpal.
FINGER_LINKS: dict[str, tuple[str, ...]] = {
    f: tuple(
        f"robot0:{p}{seg}"
        for seg in (("proximal", "middle", "distal") if f == "thumb" else ("knuckle", "proximal", "middle", "distal"))
    )
    for f, p in FINGER_PREFIX.items()
}
FINGER_LINKS["little"] = ("robot0:lfmetacarpal",) + FINGER_LINKS["little"]
#: Mesh sources of :func:`link_local_meshes`.
SOURCES: tuple[str, ...] = ("visual", "collision")
#: The optional wrist body, drawn fixed to the palm.
WRIST_LINK = "robot0:wrist"
# Triangulation resolution of collision capsules (trimesh ``count``) and spheres (subdivisions).
_CAPSULE_COUNT = (16, 16)
_SPHERE_SUBDIV = 2


def _geom_mesh(model, g: int, source: str) -> trimesh.Trimesh | None:
    """Geom ``g`` as a mesh in its body frame, or ``None`` if it is not of ``source``'s kind."""
    gtype = int(model.geom_type[g])
    collision = bool(model.geom_contype[g] or model.geom_conaffinity[g])
    size = np.asarray(model.geom_size[g], dtype=np.float64)
    if source == "visual":
        if collision or gtype != GEOM_MESH:
            return None
    elif not collision or (gtype != GEOM_MESH and size.max() < MIN_GEOM_SIZE):
        return None
    if gtype == GEOM_MESH:
        d = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[d]), int(model.mesh_vertnum[d])
        fa, fn = int(model.mesh_faceadr[d]), int(model.mesh_facenum[d])
        mesh = trimesh.Trimesh(
            np.array(model.mesh_vert[va : va + vn], np.float64), np.array(model.mesh_face[fa : fa + fn]), process=False
        )
    elif gtype == GEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=_CAPSULE_COUNT)
    elif gtype == GEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size[:3])
    elif gtype == GEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIV, radius=size[0])
    else:
        return None
    mesh.apply_transform(homogeneous(quat_wxyz_to_matrix(model.geom_quat[g]), np.asarray(model.geom_pos[g])))
    return mesh


@lru_cache(maxsize=4)
def link_local_meshes(source: str = "visual") -> dict[str, trimesh.Trimesh]:
    """Per-link meshes in each link's own frame, cached once per process (do not modify them).

    Keys are the hand's link names that carry geometry, plus :data:`WRIST_LINK`, whose mesh is given
    in the *palm* frame (the wrist fixed to the palm at zero wrist joints).

    Args:
        source: ``"visual"`` (the STL meshes) or ``"collision"`` (capsules and boxes).
    """
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    model = load_mjmodel()
    out: dict[str, trimesh.Trimesh] = {}
    for b in range(model.nbody):
        parts = [m for g in np.flatnonzero(model.geom_bodyid == b) if (m := _geom_mesh(model, int(g), source))]
        if parts:
            # concatenate() is annotated as returning any Geometry; of meshes it is a mesh
            out[model.body(b).name] = (
                cast(trimesh.Trimesh, trimesh.util.concatenate(parts)) if len(parts) > 1 else parts[0]
            )
    palm = model.body(ROOT_BODY)
    if WRIST_LINK in out:  # wrist frame -> palm frame: inverse of the palm's pose in the wrist
        palm_in_wrist = homogeneous(quat_wxyz_to_matrix(palm.quat), np.asarray(palm.pos, dtype=np.float64))
        out[WRIST_LINK] = out[WRIST_LINK].copy()
        out[WRIST_LINK].apply_transform(np.linalg.inv(palm_in_wrist))
    keep = {model.body(b).name for b in range(model.nbody)} - {"robot0:forearm", "robot0:hand mount", "world"}
    return {name: mesh for name, mesh in out.items() if name in keep}


def _as_pose(palm_pose) -> np.ndarray:
    pose = np.eye(4) if palm_pose is None else np.asarray(palm_pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.allclose(pose[3], (0, 0, 0, 1)):
        raise ValueError("palm_pose must be a 4x4 homogeneous transform")
    r = pose[:3, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-5) or np.linalg.det(r) < 0:
        raise ValueError("palm_pose rotation must be a proper rotation")
    return pose


def hand_meshes(
    hand: ShadowHand,
    q,
    palm_pose=None,
    *,
    source: str = "visual",
    wrist: bool = False,
) -> list[tuple[str, trimesh.Trimesh]]:
    """The hand's link meshes posed in the object frame.

    Args:
        hand: the hand model (its FK places the links).
        q: ``[22]`` joint angles (tensor, array or list), ``hand.joint_names`` order, radians.
        palm_pose: 4x4 pose of the palm frame in the object frame, metres (default identity).
        source: ``"visual"`` or ``"collision"`` (see :func:`link_local_meshes`).
        wrist: also draw the wrist body fixed to the palm (named :data:`WRIST_LINK`, listed first).

    Returns:
        ``(link name, new mesh in the object frame)`` in ``hand.link_names`` order, for the links
        that carry geometry.
    """
    pose = _as_pose(palm_pose)
    local = link_local_meshes(source)
    dtype, device = hand.lower.dtype, hand.lower.device
    qt = torch.as_tensor(np.asarray(torch.as_tensor(q).detach().cpu(), dtype=np.float64)).reshape(1, -1)
    if qt.shape[1] != hand.n_joints:
        raise ValueError(f"q must have {hand.n_joints} joint angles, got {qt.shape[1]}")
    with torch.no_grad():
        tf = hand.forward(qt.to(dtype=dtype, device=device))[0].detach().cpu().double().numpy()
    out: list[tuple[str, trimesh.Trimesh]] = []
    if wrist and WRIST_LINK in local:
        m = local[WRIST_LINK].copy()
        m.apply_transform(pose)
        out.append((WRIST_LINK, m))
    for k, name in enumerate(hand.link_names):
        if name not in local:
            continue
        m = local[name].copy()
        m.apply_transform(pose @ tf[k])
        out.append((name, m))
    return out


@dataclass(frozen=True)
class HandStyle:
    """How :func:`hand_pieces` draws the hand.

    Attributes:
        color: RGBA (or RGB) of every link not in ``highlight``.
        highlight: per-link colours by link name (e.g. :func:`touch_highlight`); unknown names are an
            error so typos do not pass silently.
        source, wrist: as :func:`hand_meshes`.
    """

    color: Sequence[float] = HAND_GREY
    highlight: Mapping[str, Sequence[float]] | None = None
    source: str = "visual"
    wrist: bool = False


def hand_pieces(
    hand: ShadowHand, q, palm_pose=None, style: HandStyle | None = None, *, prefix: str = "hand/"
) -> list[Piece]:
    """One :class:`~ccfg.kg.render.raster.Piece` per link for :func:`ccfg.kg.render.raster.render` or GLB export.

    Args:
        hand, q, palm_pose: as :func:`hand_meshes`.
        style: colours, mesh source and wrist (default :class:`HandStyle`: grey visual meshes).
        prefix: prepended to the link name to name each piece (GLB node names), e.g. ``hand/robot0:palm``.
    """
    style = HandStyle() if style is None else style
    color, source, wrist = style.color, style.source, style.wrist
    highlight = dict(style.highlight or {})
    known = set(hand.link_names) | {WRIST_LINK}
    unknown = set(highlight) - known
    if unknown:
        raise ValueError(f"highlight names unknown links: {sorted(unknown)}")
    return [
        Piece.from_trimesh(mesh, highlight.get(name, color), name=f"{prefix}{name}")
        for name, mesh in hand_meshes(hand, q, palm_pose, source=source, wrist=wrist)
    ]


def touch_highlight(part_codes: Sequence[int] | int) -> dict[str, tuple[float, float, float, float]]:
    """Link colours showing which hand links a grasp puts where: each touch link in its code's colour.

    Args:
        part_codes: one touch code per object part (or a single code). A link named by several codes
            keeps the colour of the first.

    Returns:
        ``{link name: rgba}`` for the touch links (:data:`~ccfg.synthesis.hand.shadow_hand.TOUCH_LINKS`)
        set in any non-zero code.
    """
    codes = [part_codes] if isinstance(part_codes, (int, np.integer)) else list(part_codes)
    out: dict[str, tuple[float, float, float, float]] = {}
    for code in codes:
        if not int(code):
            continue
        rgba = touch_code_color(int(code))
        for part in to_parts(int(code)):
            out.setdefault(TOUCH_LINKS[HAND_PARTS.index(part)], rgba)
    return out


def finger_highlight(
    groups: Sequence[Sequence[str]], colors: Sequence[Sequence[float]] = GROUP_COLORS
) -> dict[str, tuple[float, ...]]:
    """Link colours for finger groups: every link of the fingers of group ``i`` in ``colors[i]``.

    Args:
        groups: finger names (``thumb``, ``index``, ``middle``, ``ring``, ``little``) per group, e.g. the
            ``finger_groups`` of an ontology grasp type.
        colors: one colour per group (at least as many as groups).
    """
    if len(groups) > len(colors):
        raise ValueError(f"{len(groups)} finger groups but only {len(colors)} colours")
    out: dict[str, tuple[float, ...]] = {}
    for fingers, rgba in zip(groups, colors):
        for f in fingers:
            if f not in FINGER_LINKS:
                raise ValueError(f"unknown finger {f!r}; use one of {sorted(FINGER_LINKS)}")
            out.update({link: tuple(float(c) for c in rgba) for link in FINGER_LINKS[f]})
    return out
