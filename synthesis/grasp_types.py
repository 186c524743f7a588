"""What each of the nine grasp types means as geometry, measured on a grasp (beside :mod:`.pregrasp`).

A touch code says which hand parts touch which object parts; it does not say how the hand holds the
object: a hammer touched by every finger *along* its handle and one *wrapped round* it satisfy the
same code. :func:`measure` checks the posture each grasp type stands for, on the final hand and the
object's labelled samples (normalised object frame, metres). The definitions, and why:

* **hammer** (power wrap): the handle (the samples the palm touches, else the fingers') is *across
  the palm* - its axis 60-90 deg from the palm's finger direction (+z of ``robot0:palm``) - and the hand
  *encloses* it: the contacts of palm, fingers and thumb cover at least 180 deg round the handle axis
  (seen along the axis). Along-the-handle grasps (fingers 6-20 deg from the axis) fail the first test,
  a palm laid on one side fails the second. More than half the circumference is what keeps a round
  handle from being pulled out sideways without friction.
* **electric_shaver**: the same wrap of the body by palm and the four fingers; the thumb is on the
  switch (its contact is the touch code's business) and is left out of the enclosure.
* **drill** (pistol grip) and **lotion_pump**: the grip / body held by middle, ring and little (and
  palm, thumb) is across the palm and enclosed as above; the index is on the trigger or the pump head
  (touch code).
* **mug** (handle hook): at least two of index, middle and ring pass *through* the handle (a point of
  the finger inside the convex hull of the handle's samples: the loop's opening) or the fingers and
  thumb enclose the handle bar (180 deg round its axis, a closed pitcher handle).
* **mouse** (palm over the top): the palm rests on the object, facing it (the palm touches, its normal
  within 45 deg of the inward surface normal under it), and the thumb opposes the ring or little
  finger across it (their contact normals at least 120 deg apart: the side pinch that lifts a mouse).
* **pen** (tripod): thumb, index and middle distal pads all touch, spread round the shaft (the
  object's long axis) so that no gap between them exceeds 150 deg: three pads enclose the shaft,
  where a flat pinch (thumb against index and middle side by side) leaves a gap of about 180 deg.
  "Near the tip" is the touch code's (the pads' region is the working end's).
* **scissors**: the thumb opposes index and middle (their contact normals at least 105 deg apart):
  the hand can close the two handles against each other.
* **key** (lateral pinch): the thumb pad and the index's middle segment touch and oppose (120 deg),
  and the index touches with its radial side (the contact normal of the index within 60 deg of the
  palm's thumb direction +x), not with its pad.

Hand contact normals are the hand surface's outward normals at each link's point nearest the object
(:meth:`~ccfg.synthesis.hand.shadow_hand.ShadowHand.surface_points`); a link is in contact within
:data:`CONTACT_M`. Measures are in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import Delaunay, QhullError

from ccfg.kg import touch_code as tc

__all__ = ["CONTACT_M", "WRAP_TYPES", "Assessment", "Contacts", "CriterionResult", "across_palm_deg", "assess",
           "contacts", "enclosure_deg", "grip_axis", "measure", "principal_axis", "typical_mass"]

#: A link is in contact when its nearest surface point is this close (m) to the object's samples.
CONTACT_M = 0.01
#: The handle must be at least this far (deg) from the palm's finger direction.
ACROSS_MIN_DEG = 60.0
#: The hand must cover at least this much (deg) round a wrapped handle.
ENCLOSURE_MIN_DEG = 180.0
#: The tripod's largest gap between pads (deg) round the shaft.
TRIPOD_MAX_GAP_DEG = 150.0
#: Opposition: the angle (deg) between two contact normals at least.
PINCH_MIN_DEG = 120.0
SCISSORS_MIN_DEG = 105.0
#: Mouse: the palm's normal within this angle (deg) of the inward surface normal under it.
PALM_FACING_MAX_DEG = 45.0
#: Key: the index contact normal within this angle (deg) of the palm's thumb direction.
RADIAL_MAX_DEG = 60.0

_FINGER = {f: [3 * i + s for s in range(3)] for i, f in enumerate(tc.FINGERS)}
_PALM = 15
_FOUR = _FINGER["index"] + _FINGER["middle"] + _FINGER["ring"] + _FINGER["little"]
_MRL = _FINGER["middle"] + _FINGER["ring"] + _FINGER["little"]


@dataclass
class Contacts:
    """Where each of the 16 touch links (bit order) is nearest the object.

    Attributes:
        distance: ``[16]`` m; hand: ``[16, 3]`` the link's nearest point; hand_normal: ``[16, 3]`` the hand
            surface's outward normal there; obj: ``[16, 3]`` the nearest object sample; obj_normal: its
            outward normal; obj_index: ``[16]`` the sample's index.
        link_points: ``[16, P, 3]`` all surface points of the links.
        palm_rotation: ``[3, 3]`` the palm frame's axes (columns: thumb +x, -palm normal +y, fingers +z).
    """

    distance: np.ndarray
    hand: np.ndarray
    hand_normal: np.ndarray
    obj: np.ndarray
    obj_normal: np.ndarray
    obj_index: np.ndarray
    link_points: np.ndarray
    palm_rotation: np.ndarray

    @property
    def touching(self) -> np.ndarray:
        return self.distance <= CONTACT_M


@dataclass
class CriterionResult:
    """The grasp type's criterion on one grasp: ``met``, the measures (deg, counts) and why not."""

    grasp_type: str
    met: bool
    measures: dict[str, float] = field(default_factory=dict)
    reason: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"grasp_type": self.grasp_type, "met": self.met, "measures": self.measures, "reason": self.reason}


def contacts(link_points: np.ndarray, link_normals: np.ndarray, palm_rotation: np.ndarray, tree,
             points: np.ndarray, normals: np.ndarray) -> Contacts:
    """:class:`Contacts` of one grasp: link surface points and normals ``[16, P, 3]``, the object's
    KD-tree over ``points [N, 3]`` with outward ``normals``."""
    d, idx = tree.query(link_points.reshape(-1, 3))
    d, idx = d.reshape(16, -1), idx.reshape(16, -1)
    best = d.argmin(1)
    rows = np.arange(16)
    oi = idx[rows, best]
    return Contacts(d[rows, best], link_points[rows, best], link_normals[rows, best], points[oi], normals[oi], oi,
                    link_points, np.asarray(palm_rotation, dtype=np.float64))


def principal_axis(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(centre [3], unit axis [3], elongation)``: the centroid, the major principal axis and the ratio
    of the two largest principal spreads (1: round)."""
    c = pts.mean(0)
    w, v = np.linalg.eigh(np.cov((pts - c).T) + 1e-12 * np.eye(3))
    return c, v[:, 2], float(np.sqrt(w[2] / max(w[1], 1e-12)))


def across_palm_deg(axis: np.ndarray, palm_rotation: np.ndarray) -> float:
    """Angle (deg, 0-90) between an axis and the palm's finger direction: 90 is straight across the palm."""
    c = abs(float(axis @ palm_rotation[:, 2]))
    return float(np.degrees(np.arccos(min(1.0, c))))


def enclosure_deg(centre: np.ndarray, axis: np.ndarray, pts: np.ndarray) -> float:
    """How much (deg) of the circle round the line ``centre + t axis`` the points cover, seen along it:
    360 minus the largest angular gap between them (0 for fewer than two points)."""
    if len(pts) < 2:
        return 0.0
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    r = pts - centre
    ang = np.sort(np.degrees(np.arctan2(r @ v, r @ u)) % 360.0)
    gaps = np.diff(np.concatenate((ang, ang[:1] + 360.0)))
    return float(360.0 - gaps.max())


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0))))


def _region(bits: np.ndarray, links: list[int]) -> np.ndarray:
    """Mask of the samples that carry any of ``links``' bits (``bits [N, 16]`` bool)."""
    return np.asarray(bits[:, links].any(1), dtype=bool)


def _wrap(grasp_type: str, c: Contacts, points: np.ndarray, bits: np.ndarray, grip: list[int],
          wrap_links: list[int]) -> CriterionResult:
    region = _region(bits, grip)
    if region.sum() < 8:
        return CriterionResult(grasp_type, False, {}, "no grip region in the touch codes")
    centre, axis, _ = principal_axis(points[region])
    across = across_palm_deg(axis, c.palm_rotation)
    links = [k for k in wrap_links if c.touching[k]]
    # the hand's side of each contact, seen along the handle: the contact points on the object
    enc = enclosure_deg(centre, axis, c.obj[links]) if links else 0.0
    m = {"across_palm_deg": across, "enclosure_deg": enc, "wrap_contacts": float(len(links))}
    why = []
    if across < ACROSS_MIN_DEG:
        why.append(f"handle {across:.0f} deg from the finger direction (< {ACROSS_MIN_DEG:.0f}: along the palm)")
    if enc < ENCLOSURE_MIN_DEG:
        why.append(f"hand covers {enc:.0f} deg round the handle (< {ENCLOSURE_MIN_DEG:.0f})")
    return CriterionResult(grasp_type, not why, m, "; ".join(why) or None)


def _opposed(c: Contacts, a: list[int], b: list[int]) -> float | None:
    """Largest angle (deg) between the hand normals of a touching link of ``a`` and one of ``b``."""
    la, lb = [k for k in a if c.touching[k]], [k for k in b if c.touching[k]]
    if not la or not lb:
        return None
    return max(_angle(c.hand_normal[i], c.hand_normal[j]) for i in la for j in lb)


def _pinch(grasp_type: str, c: Contacts, a: list[int], b: list[int], min_deg: float, what: str
           ) -> CriterionResult:
    ang = _opposed(c, a, b)
    if ang is None:
        return CriterionResult(grasp_type, False, {}, f"{what}: a side does not touch")
    ok = ang >= min_deg
    return CriterionResult(grasp_type, ok, {"opposition_deg": ang},
                           None if ok else f"{what} {ang:.0f} deg apart (< {min_deg:.0f})")


def _mug(c: Contacts, points: np.ndarray, bits: np.ndarray) -> CriterionResult:
    fingers = ["index", "middle", "ring"]
    region = _region(bits, [k for f in fingers for k in _FINGER[f]])
    if region.sum() < 8:
        return CriterionResult("mug", False, {}, "no handle region in the touch codes")
    handle = points[region]
    through = 0
    try:
        hull = Delaunay(handle)
        for f in fingers:
            pts = c.link_points[_FINGER[f]].reshape(-1, 3)
            through += int((hull.find_simplex(pts) >= 0).any())
    except QhullError:  # a flat handle region: nothing passes through it
        pass
    centre, axis, _ = principal_axis(handle)
    links = [k for f in [*fingers, "thumb"] for k in _FINGER[f] if c.touching[k]]
    enc = enclosure_deg(centre, axis, c.obj[links]) if links else 0.0
    ok = through >= 2 or enc >= ENCLOSURE_MIN_DEG
    return CriterionResult("mug", ok, {"fingers_through": float(through), "enclosure_deg": enc},
                           None if ok else f"{through} of index/middle/ring through the handle (< 2) and the hand "
                                           f"covers {enc:.0f} deg round it (< {ENCLOSURE_MIN_DEG:.0f})")


def _mouse(c: Contacts) -> CriterionResult:
    facing = -c.palm_rotation[:, 1]  # the palm normal is -y of robot0:palm
    ang = _angle(facing, -c.obj_normal[_PALM])  # against the surface it rests on
    side = _opposed(c, _FINGER["thumb"], _FINGER["ring"] + _FINGER["little"])
    m = {"palm_facing_deg": ang, **({"opposition_deg": side} if side is not None else {})}
    why = []
    if not c.touching[_PALM]:
        why.append(f"palm {c.distance[_PALM] * 1000:.0f} mm off the object")
    elif ang > PALM_FACING_MAX_DEG:
        why.append(f"palm turned {ang:.0f} deg from the surface under it (> {PALM_FACING_MAX_DEG:.0f})")
    if side is None or side < PINCH_MIN_DEG:
        why.append("thumb does not oppose ring or little" + ("" if side is None else f" ({side:.0f} deg)"))
    return CriterionResult("mouse", not why, m, "; ".join(why) or None)


def _pen(c: Contacts, points: np.ndarray) -> CriterionResult:
    pads = [_FINGER[f][0] for f in ("thumb", "index", "middle")]
    missing = [tc.HAND_PARTS[k] for k in pads if not c.touching[k]]
    _, axis, _ = principal_axis(points)
    contact = c.obj[pads]
    # the shaft's centre where the pads hold it: the samples within 1.5 cm of the pads along the axis
    t = (points - contact.mean(0)) @ axis
    near = points[np.abs(t) < 0.015]
    centre = (near if len(near) >= 4 else points).mean(0)
    gap = 360.0 - enclosure_deg(centre, axis, contact)
    m = {"largest_gap_deg": gap, "pads_touching": float(3 - len(missing))}
    why = []
    if missing:
        why.append("tripod pads not touching: " + ", ".join(missing))
    if gap > TRIPOD_MAX_GAP_DEG:
        why.append(f"pads leave a {gap:.0f} deg gap round the shaft (> {TRIPOD_MAX_GAP_DEG:.0f}: a flat pinch)")
    return CriterionResult("pen", not why, m, "; ".join(why) or None)


def _key(c: Contacts) -> CriterionResult:
    thumb, index = _FINGER["thumb"][0], _FINGER["index"][1]
    if not (c.touching[thumb] and c.touching[index]):
        return CriterionResult("key", False, {}, "thumb pad or index middle segment not touching")
    opp = _angle(c.hand_normal[thumb], c.hand_normal[index])
    radial = _angle(c.hand_normal[index], c.palm_rotation[:, 0])
    m = {"opposition_deg": opp, "index_radial_deg": radial}
    why = []
    if opp < PINCH_MIN_DEG:
        why.append(f"thumb and index {opp:.0f} deg apart (< {PINCH_MIN_DEG:.0f})")
    if radial > RADIAL_MAX_DEG:
        why.append(f"index touches {radial:.0f} deg from its radial side (> {RADIAL_MAX_DEG:.0f}: with its pad)")
    return CriterionResult("key", not why, m, "; ".join(why) or None)


def measure(grasp_type: str, c: Contacts, points: np.ndarray, bits: np.ndarray) -> CriterionResult:
    """The criterion of ``grasp_type`` on one grasp (see the module docstring).

    Args:
        grasp_type: one of the nine.
        c: the grasp's :func:`contacts`.
        points: ``[N, 3]`` object samples (normalised frame); bits: ``[N, 16]`` their touch bits.
    """
    thumb = _FINGER["thumb"]
    if grasp_type == "hammer":
        return _wrap(grasp_type, c, points, bits, [_PALM] if bits[:, _PALM].any() else _FOUR,
                     [*_FOUR, *thumb, _PALM])
    if grasp_type == "electric_shaver":
        return _wrap(grasp_type, c, points, bits, _FOUR, [*_FOUR, _PALM])
    if grasp_type in ("drill", "lotion_pump"):
        return _wrap(grasp_type, c, points, bits, _MRL, [*_MRL, *thumb, _PALM])
    if grasp_type == "mug":
        return _mug(c, points, bits)
    if grasp_type == "mouse":
        return _mouse(c)
    if grasp_type == "pen":
        return _pen(c, points)
    if grasp_type == "scissors":
        return _pinch("scissors", c, thumb, _FINGER["index"] + _FINGER["middle"], SCISSORS_MIN_DEG,
                      "thumb and index/middle")
    if grasp_type == "key":
        return _key(c)
    raise KeyError(f"unknown grasp type {grasp_type!r}")


# ------------------------------------------------------------------------------ judging a grasp
#: Grasp types whose handle must lie across the palm (the candidate rotations are ordered by it).
WRAP_TYPES: dict[str, list[int]] = {"hammer": [_PALM], "electric_shaver": _FOUR, "drill": _MRL, "lotion_pump": _MRL}


def grip_axis(grasp_type: str, points: np.ndarray, bits: np.ndarray) -> np.ndarray | None:
    """The axis (normalised frame) a wrap type's handle runs along, or ``None`` (not a wrap type, no region)."""
    grip = WRAP_TYPES.get(grasp_type)
    if grip is None:
        return None
    if grasp_type == "hammer" and not bits[:, _PALM].any():
        grip = _FOUR
    region = _region(bits, grip)
    return principal_axis(points[region])[1] if region.sum() >= 8 else None


def typical_mass(grasp_type: str) -> float:
    """A mass (kg) for an object known only by its grasp type: the median over the type's categories of
    the geometric middle of their mass ranges (the ontology's ``masses``)."""
    from ccfg.kg.ontology import default_ontology

    onto = default_ontology()
    mids = [float(np.sqrt(onto.masses[c].kg[0] * onto.masses[c].kg[1])) for c, cat in onto.categories.items()
            if cat.grasp_type == grasp_type and c in onto.masses]
    return float(np.median(mids)) if mids else 0.3


@dataclass
class Assessment:
    """The grasp type's criterion and the holding measure of one grasp."""

    criterion: CriterionResult
    holding: Any  # grasp_quality.Holding (the grasp's HoldingRecord)

    @property
    def ok(self) -> bool:
        return bool(self.criterion.met and self.holding.holds)

    def reasons(self) -> list[str]:
        out = [] if self.criterion.met else [f"{self.criterion.grasp_type} criterion: {self.criterion.reason}"]
        return out + ([] if self.holding.holds else [f"holding: {self.holding.reason}"])


def assess(link_points: np.ndarray, link_normals: np.ndarray, palm_rotation: np.ndarray, model, grasp_type: str,
           mass_kg: float) -> Assessment:
    """:class:`Assessment` of one grasp: link surface points and normals ``[16, P, 3]`` and the palm's
    rotation in the normalised frame of ``model`` (an :class:`~ccfg.synthesis.object_model.ObjectModel`)."""
    from ccfg.synthesis.grasp_quality import holding_margin

    pts = model.points.numpy().astype(np.float64)
    nrm = model.normals.numpy().astype(np.float64)
    c = contacts(link_points, link_normals, palm_rotation, model._tree, pts, nrm)
    crit = measure(grasp_type, c, pts, model.bits.numpy())
    touching = np.flatnonzero(c.touching)
    com = pts.mean(0)
    rho = float(np.linalg.norm(pts - com, axis=1).max())
    hold = holding_margin(c.obj[touching], -c.obj_normal[touching], com, rho, mass_kg)
    return Assessment(crit, hold)
