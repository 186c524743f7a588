"""Grasp scenes: an object coloured by touch code with the Shadow hand posed on it, as pictures and GLB.

The object is a :class:`~ccfg.kg.mesh.labelled.LabelledMesh` in its object frame (metres, z up);
each part is drawn in the colour of its touch code (:func:`ccfg.kg.render.raster.touch_code_color`; code 0
grey). The hand (:mod:`ccfg.synthesis.hand.meshes`) is posed by ``q [22]`` and the palm pose (4x4,
object frame); by default its touch links are drawn in the colour of the code they belong to, so a
thumb that should be on the switch and is on the switch shows the switch's colour on both, and the
rest of the hand is metallic grey.

Views: the named views of :data:`ccfg.kg.render.raster.VIEWS` (object frame: ``"iso"``, ``"front"``,
``"side"``, ``"top"``, ...) and three automatic views that follow the palm (:data:`HAND_VIEWS`):

* ``"palm"``: from the palm's side (along the palm normal, a little toward the thumb and the
  fingertips), looking into the grasp: fingertips curled round a handle, a thumb on a switch on the
  handle's outer face and an index on a trigger all face this camera;
* ``"thumb"``: from the thumb side and a little in front of the palm, the thumb-index profile
  (pinches, the trigger finger);
* ``"back"``: from behind the hand, for what the palm hides.

Pictures and GLBs show the gymnasium-robotics Shadow hand meshes: a file that is *committed* must
travel with that project's ``envs/assets/LICENSE.md``; pass ``license_copy=True`` to write it next to
the output as ``<stem>.LICENSE.md``.

What is drawn is one :class:`GraspScene` (hand, joints, palm pose, object, part codes); how the hand
is drawn a :class:`~ccfg.synthesis.hand.meshes.HandStyle`; a picture's tiles a :class:`SheetLayout`.

Execution stages: a scene made from a grasp record (:meth:`GraspScene.of_grasp`) also carries the
pre-grasp and squeeze joints of its ``execution``. Pictures show the grasp posture only; the GLB adds
the other two stages as translucent hands (:data:`GHOST_ALPHA`) whose nodes are named
``pregrasp/hand/<link>`` and ``squeeze/hand/<link>`` beside the opaque grasp hand's ``hand/<link>``: any
glTF viewer opens it (one scene, the grasp solid, the approach and the squeeze as ghosts), and the page
plays pre-grasp -> grasp -> squeeze by showing one group at a time.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import trimesh

from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.render.raster import (
    VIEWS,
    Camera,
    Piece,
    contact_sheet,
    export_glb,
    legend_for_codes,
    pieces_from_labelled,
    render,
)
from ccfg.synthesis.hand.meshes import HAND_GREY, HandStyle, hand_pieces, touch_highlight
from ccfg.synthesis.hand.shadow_hand import ShadowHand, license_path

if TYPE_CHECKING:
    from torch import Tensor

    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.inputs import GraspInput

__all__ = [
    "DEFAULT_VIEWS",
    "GHOST_ALPHA",
    "HAND_VIEWS",
    "STAGE_PREFIXES",
    "GraspScene",
    "SheetLayout",
    "export_grasp_glb",
    "grasp_pieces",
    "render_grasp_png",
    "view_angles",
]

#: Camera directions (target -> camera) of the automatic views, in the *palm* frame (fingers +z,
#: palm normal -y, thumb +x); rotated into the object frame by the palm pose.
HAND_VIEWS: dict[str, tuple[float, float, float]] = {
    "palm": (0.35, -1.0, 0.25),
    "thumb": (1.0, -0.45, 0.2),
    "back": (-0.2, 1.0, 0.3),
}
#: Views of :func:`render_grasp_png`: the palm side first (where the functional contacts are), then
#: the object-frame iso, front and side views.
DEFAULT_VIEWS: tuple[str, ...] = ("palm", "iso", "front", "side")
#: Prefixes of piece (GLB node) names.
OBJECT_PREFIX, HAND_PREFIX = "object/", "hand/"
#: GLB node prefix of each execution stage's hand (the grasp's is the plain ``hand/``).
STAGE_PREFIXES: dict[str, str] = {"pregrasp": f"pregrasp/{HAND_PREFIX}", "grasp": HAND_PREFIX,
                                  "squeeze": f"squeeze/{HAND_PREFIX}"}
#: Opacity of the pre-grasp and squeeze hands in the GLB (the grasp hand is opaque).
GHOST_ALPHA = 0.35


def _pose(palm_pose) -> np.ndarray:
    pose = np.eye(4) if palm_pose is None else np.asarray(palm_pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise ValueError("palm_pose must be a 4x4 transform")
    return pose


def view_angles(view: str, palm_pose=None) -> tuple[float, float]:
    """``(azimuth, elevation)`` in degrees for :func:`ccfg.kg.render.raster.render` of a named view.

    Args:
        view: a key of :data:`ccfg.kg.render.raster.VIEWS` or of :data:`HAND_VIEWS`.
        palm_pose: the palm pose (needed for the automatic views; default identity).
    """
    if view in VIEWS:
        return VIEWS[view]
    if view not in HAND_VIEWS:
        raise ValueError(f"unknown view {view!r}; use one of {sorted(VIEWS) + sorted(HAND_VIEWS)}")
    d = _pose(palm_pose)[:3, :3] @ np.asarray(HAND_VIEWS[view], dtype=np.float64)
    d /= np.linalg.norm(d)
    return float(np.degrees(np.arctan2(d[1], d[0]))), float(np.degrees(np.arcsin(np.clip(d[2], -1.0, 1.0))))


@dataclass(frozen=True)
class GraspScene:
    """A grasp to draw: the hand posed on the object.

    Attributes:
        hand: the hand model.
        q: ``[22]`` joint angles (``hand.joint_names`` order).
        palm_pose: 4x4 palm pose in the object frame, metres (``None``: identity).
        object_lm: the object, in its object frame.
        part_codes: one touch code per entry of ``object_lm.part_names``.
        stages: joint angles ``[22]`` (rad) of the other execution stages to draw in the GLB, by stage
            (``"pregrasp"``, ``"squeeze"``; empty: the grasp alone).
    """

    hand: ShadowHand
    q: Tensor | np.ndarray
    palm_pose: np.ndarray | None
    object_lm: LabelledMesh
    part_codes: Sequence[int]
    stages: Mapping[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def of_grasp(cls, hand: ShadowHand, grasp: Grasp, object_lm: LabelledMesh, part_codes: Sequence[int]
                 ) -> GraspScene:
        """The scene of a grasp record in its caller frame: its grasp posture and palm pose, and the
        pre-grasp and squeeze stages of its ``execution``."""
        return cls(hand, grasp.q(), grasp.palm_matrix(), object_lm, part_codes,
                   {stage: grasp.stage_q(stage) for stage in ("pregrasp", "squeeze")})


@dataclass(frozen=True)
class SheetLayout:
    """The tiles of :func:`render_grasp_png`.

    Attributes:
        views: view names (see :func:`view_angles`), one tile each.
        tile: tile size in pixels (square).
        title: prefix of every tile label (e.g. the category and grasp type).
        ncols: tiles per row (default: all in one row).
        legend: add the touch-code colour legend (codes present on the object) and the hand colour.
    """

    views: Sequence[str] = DEFAULT_VIEWS
    tile: int = 320
    title: str | None = None
    ncols: int | None = None
    legend: bool = True


def grasp_pieces(scene: GraspScene, style: HandStyle | None = None) -> list[Piece]:
    """The object's parts (coloured by touch code) followed by the hand's links, as pieces.

    Args:
        scene: the hand on the object.
        style: how the hand is drawn (:func:`~ccfg.synthesis.hand.meshes.hand_pieces`); default: grey
            visual meshes with each touch link named in a code in that code's colour
            (:func:`~ccfg.synthesis.hand.meshes.touch_highlight`).

    Returns:
        Pieces named ``object/<part>`` (parts with faces, in part order) then ``hand/<link>``.
    """
    obj = pieces_from_labelled(scene.object_lm, [int(c) for c in scene.part_codes])
    for pc in obj:
        pc.name = f"{OBJECT_PREFIX}{pc.name}"
    return obj + hand_pieces(scene.hand, scene.q, _pose(scene.palm_pose), _hand_style(scene, style), prefix=HAND_PREFIX)


def _hand_style(scene: GraspScene, style: HandStyle | None) -> HandStyle:
    """``style``, or the default: grey, the links the scene's touch codes name highlighted."""
    return HandStyle(highlight=touch_highlight([int(c) for c in scene.part_codes])) if style is None else style


def _copy_license(out: Path) -> None:
    shutil.copyfile(license_path(), out.with_name(f"{out.stem}.LICENSE.md"))


def render_grasp_png(
    scene: GraspScene,
    out: str | os.PathLike[str],
    layout: SheetLayout | None = None,
    *,
    style: HandStyle | None = None,
    license_copy: bool = False,
) -> Path:
    """Write a labelled multi-view PNG of a grasp (object by touch code + hand).

    Args:
        scene: the hand on the object.
        out: the PNG path (parent folders are created).
        layout: views, tile size, title, columns and legend (default :class:`SheetLayout`).
        style: as :func:`grasp_pieces`.
        license_copy: also write the gymnasium-robotics licence as ``<stem>.LICENSE.md`` beside it.

    Returns:
        The PNG path.
    """
    layout = SheetLayout() if layout is None else layout
    if not layout.views:
        raise ValueError("at least one view is needed")
    pose = _pose(scene.palm_pose)
    pieces = grasp_pieces(scene, style)
    images, labels = [], []
    tile, title = layout.tile, layout.title
    for v in layout.views:
        az, el = view_angles(v, pose)
        images.append(render(pieces, tile, tile, Camera(azimuth=az, elevation=el)))
        labels.append(f"{title} - {v}" if title else v)
    entries = None
    if layout.legend:
        present = sorted({int(scene.part_codes[k]) for k in np.unique(scene.object_lm.face_part)})
        entries = legend_for_codes(present) + [(tuple(HAND_GREY if style is None else style.color), "hand")]
    sheet = contact_sheet(images, labels, layout.ncols or len(images), entries)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    if license_copy:
        _copy_license(out)
    return out


def export_grasp_glb(
    scene: GraspScene,
    out: str | os.PathLike[str],
    *,
    style: HandStyle | None = None,
    y_up: bool = False,
    license_copy: bool = False,
) -> Path:
    """Write the grasp as a GLB: one named node per object part (``object/<part>``) and per hand link
    (``hand/<link>``), in the object frame (metres; ``y_up`` turns it to glTF's y-up); each stage of
    ``scene.stages`` adds a translucent hand (``pregrasp/hand/<link>``, ``squeeze/hand/<link>``).

    Args:
        scene, style: as :func:`grasp_pieces`.
        out: the ``.glb`` path (parent folders are created).
        y_up: rotate z-up to y-up for viewers that expect it.
        license_copy: also write the gymnasium-robotics licence as ``<stem>.LICENSE.md`` beside it.

    Returns:
        The GLB path.
    """
    pieces = grasp_pieces(scene, style)
    base = _hand_style(scene, style)
    for stage, q in scene.stages.items():
        if stage not in STAGE_PREFIXES or stage == "grasp":
            raise ValueError(f"unknown extra stage {stage!r}; use pregrasp or squeeze")
        pieces += hand_pieces(scene.hand, q, _pose(scene.palm_pose), _ghost(base), prefix=STAGE_PREFIXES[stage])
    path = export_glb(pieces, out, y_up=y_up)
    if license_copy:
        _copy_license(path)
    return path


def _ghost(style: HandStyle) -> HandStyle:
    """The same style at :data:`GHOST_ALPHA` opacity."""
    def faded(rgba: Sequence[float]) -> tuple[float, ...]:
        return (*[float(v) for v in rgba][:3], GHOST_ALPHA)

    highlight = None if style.highlight is None else {k: faded(v) for k, v in style.highlight.items()}
    return replace(style, color=faded(style.color), highlight=highlight)


def load_glb_nodes(path: str | os.PathLike[str]) -> list[str]:
    """Names of the geometry nodes of a GLB (for checks), sorted."""
    scene = cast(trimesh.Scene, trimesh.load(str(path), force="scene"))  # annotated as any Geometry
    return sorted(scene.graph.nodes_geometry)


def write_grasp_outputs(gi: GraspInput, grasp: Grasp, png: Path | None = None, glb: Path | None = None) -> None:
    """Write the picture and/or the GLB scene of one grasp of ``gi`` (its frame, metres).

    An unwritable path becomes a one-line :class:`~ccfg.kg.errors.CcfgError`.
    """
    from ccfg.synthesis.synthesize import default_hand

    scene = GraspScene.of_grasp(default_hand(), grasp, gi.mesh_in_metres(), gi.touch_codes)
    what = gi.category or "touch codes predicted"
    title = f"{gi.name} ({what}, {gi.grasp_type} grasp): " + (
        "success" if grasp.success else f"FAILED: {grasp.reason}")
    try:
        if png:
            render_grasp_png(scene, png, SheetLayout(title=title))
        if glb:
            export_grasp_glb(scene, glb)
    except OSError as exc:
        raise CcfgError(f"cannot write {exc.filename}: {exc.strerror}") from exc
