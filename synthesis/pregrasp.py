"""Pre-grasp hand shapes: one opening pose per functional grasp type of the ontology.

A pre-grasp is the shape the hand takes on the way to the object, before it closes: it already
separates the finger groups the grasp type asks for (which finger presses, which wraps, where the
thumb goes), so a grasp optimiser started from it lands in the right family of grasps, and a person
looking at it recognises the grasp. Poses are joint angles by MJCF joint name (radians); joints not
listed are 0 (straight, centred). Every pose is inside the joint limits and inside the J0/J1 tendon
band (each finger's distal J0 within ``ratio * J1 +- 0.142`` rad), as written, so
:func:`pregrasp_q` returns exactly these numbers.

Joint conventions of the MJCF (palm frame: fingers +z, palm normal -y, thumb +x):

* fingers ``FF``/``MF``/``RF``/``LF``: ``J3`` spreads (``+`` toward the thumb side, +x), ``J2`` (MCP),
  ``J1`` (PIP) and ``J0`` (DIP) flex toward the palm (-y); ``LFJ4`` cups the little-finger metacarpal
  across the palm;
* thumb: ``THJ4`` turns it about its own base axis (``+`` swings an abducted thumb toward the
  fingers, i.e. into opposition), ``THJ3`` lifts it out of the palm plane toward the palm side (-y),
  ``THJ2`` is a small extra lift, ``THJ1`` and ``THJ0`` flex its middle and distal joints (``-``
  toward the palm / the fingers).

The picture ``docs/pregrasps.png`` (palm view and side view of each pose) is made by
:func:`render_pregrasp_sheet`; regenerate it with::

    .venv/bin/python -c "from ccfg.synthesis.pregrasp import render_pregrasp_sheet as r; r('docs/pregrasps.png')"

It is a picture of the gymnasium-robotics Shadow hand meshes: ``envs/assets/LICENSE.md`` of
gymnasium-robotics travels with it (``docs/pregrasps.LICENSE.md``, written alongside).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from ccfg.synthesis.hand.shadow_hand import ShadowHand, license_path

__all__ = [
    "COUPLING_RATIO", "GRASP_TYPES_ORDER", "PREGRASPS", "SHEET_VIEWS", "SUMMARIES", "describe", "pregrasp_q",
    "render_pregrasp_sheet",
]

#: ``d J0 / d J1`` at the centre of the tendon band (0.00805 / 0.00705, the MJCF's coefficients).
COUPLING_RATIO = 0.00805 / 0.00705
# Half width of the band in J0 radians (0.001 / 0.00705 = 0.142), less a margin for rounding.
_BAND = 0.001 / 0.00705 - 0.005

_P = "robot0:"


def _finger(f: str, spread: float, mcp: float, pip: float, dip: float | None = None) -> dict[str, float]:
    """Joint angles of one finger (``f`` in FF, MF, RF, LF); ``dip`` defaults to the band centre.

    A ``dip`` given outside the tendon band (``COUPLING_RATIO * pip +- _BAND``) is a data error.
    """
    if dip is not None and abs(dip - COUPLING_RATIO * pip) > _BAND:
        raise ValueError(f"{f}: J0 {dip} is outside the tendon band around {COUPLING_RATIO * pip:.3f}")
    dip = COUPLING_RATIO * pip if dip is None else dip
    return {f"{_P}{f}J3": spread, f"{_P}{f}J2": mcp, f"{_P}{f}J1": pip, f"{_P}{f}J0": round(min(dip, 1.571), 3)}


def _thumb(rotate: float, lift: float, hub: float, flex: float, tip: float) -> dict[str, float]:
    """Thumb joints THJ4 (rotate into opposition), THJ3 (lift off the palm), THJ2, THJ1, THJ0 (flex)."""
    return {f"{_P}THJ4": rotate, f"{_P}THJ3": lift, f"{_P}THJ2": hub, f"{_P}THJ1": flex, f"{_P}THJ0": tip}


def _pose(*parts: dict[str, float], cup: float = 0.0) -> dict[str, float]:
    """A pose from finger and thumb parts plus the little finger's metacarpal ``cup`` (``LFJ4``)."""
    out: dict[str, float] = {}
    for p in parts:
        if f"{_P}LFJ3" in p:
            out[f"{_P}LFJ4"] = cup  # MJCF order: LFJ4 before LFJ3
        out.update(p)
    return {k: float(v) for k, v in out.items() if v != 0.0}


#: The nine grasp types, in ontology order.
GRASP_TYPES_ORDER: tuple[str, ...] = (
    "hammer", "electric_shaver", "drill", "lotion_pump", "mug", "mouse", "pen", "scissors", "key",
)  # fmt: skip

#: Pre-grasp joint angles (radians) by grasp type and MJCF joint name; unlisted joints are 0.
PREGRASPS: dict[str, dict[str, float]] = {
    # open power pre-shape: four fingers evenly half curled round an imagined 4-5 cm handle, thumb
    # lifted off the palm and turned to face the fingers from the other side of the handle
    "hammer": _pose(
        _finger("FF", 0.05, 0.55, 0.65),
        _finger("MF", 0.0, 0.55, 0.65),
        _finger("RF", -0.05, 0.55, 0.65),
        _finger("LF", -0.1, 0.55, 0.65),
        _thumb(0.55, 1.05, 0.15, 0.15, -0.2),
        cup=0.25,
    ),
    # same four-finger wrap, thumb straight and laid along the top of the handle (on the switch)
    "electric_shaver": _pose(
        _finger("FF", 0.05, 0.55, 0.65),
        _finger("MF", 0.0, 0.55, 0.65),
        _finger("RF", -0.05, 0.55, 0.65),
        _finger("LF", -0.1, 0.55, 0.65),
        _thumb(0.3, 0.65, 0.0, -0.05, 0.0),
        cup=0.25,
    ),
    # pistol grip: middle/ring/little curled open round the grip, index held out ahead of them and
    # hooked (trigger finger), thumb across over the top of the grip
    "drill": _pose(
        _finger("FF", 0.2, 0.3, 1.05),
        _finger("MF", -0.05, 0.75, 0.9),
        _finger("RF", -0.1, 0.75, 0.9),
        _finger("LF", -0.15, 0.75, 0.9),
        _thumb(0.6, 1.1, 0.1, 0.1, -0.15),
        cup=0.3,
    ),
    # index raised: nearly straight, spread to the radial side, pad ready to press down on a pump
    # head; middle/ring/little curled round the body, thumb opposed from the side
    "lotion_pump": _pose(
        _finger("FF", 0.3, 0.1, 0.3, 0.45),
        _finger("MF", -0.05, 0.65, 0.7),
        _finger("RF", -0.1, 0.65, 0.7),
        _finger("LF", -0.15, 0.65, 0.7),
        _thumb(0.6, 1.0, 0.1, 0.1, -0.2),
        cup=0.3,
    ),
    # handle hook: index-ring flexed at the middle joints as hooks with the knuckles fairly straight,
    # little tucked further in, thumb straight and up, over the index
    "mug": _pose(
        _finger("FF", 0.0, 0.35, 1.2),
        _finger("MF", 0.0, 0.35, 1.2),
        _finger("RF", -0.05, 0.35, 1.2),
        _finger("LF", -0.1, 0.7, 1.25),
        _thumb(0.7, 0.5, 0.05, -0.35, -0.15),
        cup=0.2,
    ),
    # palm over the top: fingers almost straight and slightly spread, index and middle forward on
    # the buttons, ring/little a little more bent to reach the side, thumb out to the side
    "mouse": _pose(
        _finger("FF", 0.1, 0.2, 0.25),
        _finger("MF", 0.0, 0.2, 0.25),
        _finger("RF", -0.12, 0.35, 0.4),
        _finger("LF", -0.22, 0.4, 0.45),
        _thumb(0.0, 0.65, 0.1, 0.25, -0.15),
        cup=0.15,
    ),
    # tripod: thumb, index and middle pads converging on one point ahead of the palm, ring and
    # little curled in out of the way
    "pen": _pose(
        _finger("FF", 0.0, 0.8, 0.8, 0.78),
        _finger("MF", 0.1, 0.85, 0.85, 0.84),
        _finger("RF", -0.1, 1.3, 1.35),
        _finger("LF", -0.2, 1.3, 1.35),
        _thumb(0.8, 1.1, 0.0, 0.0, -0.1),
        cup=0.5,
    ),
    # scissors: thumb opposed to index + middle with a hand-wide opening between them (the two
    # handles), ring and little curled further to steady the lower handle
    "scissors": _pose(
        _finger("FF", 0.05, 0.4, 0.55),
        _finger("MF", 0.0, 0.4, 0.55),
        _finger("RF", -0.1, 0.9, 1.0),
        _finger("LF", -0.15, 1.0, 1.05),
        _thumb(0.55, 1.1, 0.1, 0.1, -0.1),
        cup=0.35,
    ),
    # lateral pinch: index curled so the radial side of its middle segment faces the thumb, the
    # others curled into the palm, thumb straight and pad held just above that side
    "key": _pose(
        _finger("FF", 0.15, 0.8, 1.25),
        _finger("MF", 0.0, 1.15, 1.35),
        _finger("RF", -0.05, 1.2, 1.35),
        _finger("LF", -0.1, 1.25, 1.35),
        _thumb(0.75, 0.55, 0.0, 0.0, 0.0),
        cup=0.35,
    ),
}

#: One line per pre-grasp: what the hand is doing.
SUMMARIES: dict[str, str] = {
    "hammer": "open power pre-shape: four fingers half curled round a handle, thumb lifted to face them",
    "electric_shaver": "the same wrap, thumb straight along the top of the handle, on the switch",
    "drill": "middle/ring/little curled round a grip, index ahead of them and hooked, thumb over the grip",
    "lotion_pump": "index raised nearly straight and spread to the radial side over the others, thumb opposed",
    "mug": "index to ring hooked at the middle joints, little tucked, thumb straight and up over the index",
    "mouse": "fingers nearly straight and slightly spread, index and middle forward, thumb to the side",
    "pen": "tripod: thumb, index and middle pads converge ahead of the palm, ring and little curled in",
    "scissors": "thumb opposed to index + middle with a wide opening between, ring and little curled",
    "key": "index curled to present the radial side of its middle segment, thumb pad held over it",
}


def pregrasp_q(hand: ShadowHand, grasp_type: str) -> Tensor:
    """The pre-grasp of a grasp type as ``q [22]`` in ``hand.joint_names`` order (hand's dtype/device).

    The stored angles already satisfy the joint limits and the tendon band and are returned as they
    are; only against a different hand model would they be clamped and projected onto the band.
    """
    if grasp_type not in PREGRASPS:
        raise KeyError(f"no pre-grasp for grasp type {grasp_type!r}; known: {sorted(PREGRASPS)}")
    pose = PREGRASPS[grasp_type]
    unknown = set(pose) - set(hand.joint_names)
    if unknown:
        raise KeyError(f"pre-grasp {grasp_type!r} names joints the hand lacks: {sorted(unknown)}")
    q = torch.zeros(1, hand.n_joints, dtype=hand.lower.dtype, device=hand.lower.device)
    for k, name in enumerate(hand.joint_names):
        q[0, k] = pose.get(name, 0.0)
    q = hand.clamp(q)
    if float(hand.coupling_violation(q).max()) > 0.0:
        q = hand.project_coupling(q)
    return q[0]


def describe() -> str:
    """A short text table: each grasp type, its summary and its non-zero joint angles (degrees)."""
    lines = []
    for g in GRASP_TYPES_ORDER:
        joints = ", ".join(f"{n.removeprefix(_P)}={np.degrees(v):.0f}" for n, v in PREGRASPS[g].items())
        lines.append(f"{g}: {SUMMARIES[g]}\n    {joints}")
    return "\n".join(lines)


#: Views of the pre-grasp sheet as (label, azimuth, elevation) in the palm frame (z up = fingers):
#: the palm seen from in front and a little from the thumb side and above (camera mostly on the palm
#: side, -y, so curled fingers are not foreshortened away), and the hand seen from the thumb side
#: (+x), which shows the finger curl and the thumb's opposition in profile.
SHEET_VIEWS: tuple[tuple[str, float, float], ...] = (("palm view", -60.0, 15.0), ("side view", -10.0, 10.0))


def pregrasp_images(hand: ShadowHand, grasp_type: str, finger_groups: Sequence[Sequence[str]], tile: int = 300,
                    *, wrist: bool = False) -> list[np.ndarray]:
    """The :data:`SHEET_VIEWS` of ``grasp_type``'s pre-grasp, fingers coloured by ``finger_groups``.

    Every pose is drawn in its palm frame with the same camera (fixed centre and distance), so sizes
    compare between grasp types.
    """
    from ccfg.kg.render.raster import Camera, render
    from ccfg.synthesis.hand.meshes import HandStyle, finger_highlight, hand_pieces

    style = HandStyle(highlight=finger_highlight(finger_groups), wrist=wrist)
    pieces = hand_pieces(hand, pregrasp_q(hand, grasp_type), style=style)
    return [render(pieces, tile, tile,
                   Camera(azimuth=az, elevation=el, center=SHEET_CENTER, radius=SHEET_RADIUS))
            for _label, az, el in SHEET_VIEWS]


def render_pregrasp_sheet(
    out: str | os.PathLike[str], tile: int = 300, hand: ShadowHand | None = None, *, wrist: bool = False
) -> Path:
    """Write the labelled contact sheet of all nine pre-grasps (palm view and side view each).

    Each pose is drawn in its palm frame with the same camera (:data:`SHEET_VIEWS`, fixed centre and
    distance), so sizes compare. The fingers are coloured by the grasp type's finger groups in the
    ontology (group 1 blue, 2 vermilion, 3 green; palm grey), and each label lists the groups. The
    gymnasium-robotics ``LICENSE.md`` is copied next to the picture as ``<stem>.LICENSE.md``.

    Args:
        out: the PNG to write (parent folders are created).
        tile: tile size in pixels.
        hand: the hand model (default: a new float64 :class:`ShadowHand`).
        wrist: also draw the wrist stub (see :mod:`ccfg.synthesis.hand.meshes`).

    Returns:
        The PNG path.
    """
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.render.raster import contact_sheet
    from ccfg.synthesis.hand.meshes import GROUP_COLORS

    hand = ShadowHand(dtype=torch.float64) if hand is None else hand
    onto = default_ontology()
    images, labels = [], []
    for g in GRASP_TYPES_ORDER:
        groups = [fg.fingers for fg in onto.grasp_types[g].finger_groups]
        images += pregrasp_images(hand, g, groups, tile, wrist=wrist)
        names = "  ".join(f"{i + 1}: {' '.join(_SHORT.get(f, f) for f in fs)}" for i, fs in enumerate(groups))
        labels += [f"{g} - {SHEET_VIEWS[0][0]}", f"{g} - {SHEET_VIEWS[1][0]} ({names})"]
    legend = [(GROUP_COLORS[i], f"finger group {i + 1} of the grasp type (ontology order)") for i in range(3)]
    sheet = contact_sheet(images, labels, ncols=2 * 3, legend=legend)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    shutil.copyfile(license_path(), out.with_name(f"{out.stem}.LICENSE.md"))
    return out


#: Camera target (palm frame, m) and distance of every pre-grasp view.
SHEET_CENTER, SHEET_RADIUS = (0.035, -0.035, 0.09), 0.105
_SHORT = {"thumb": "T", "index": "I", "middle": "M", "ring": "R", "little": "L"}
