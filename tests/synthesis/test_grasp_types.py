"""The grasp-type criteria and the holding measure on hand-made contacts with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ccfg.kg import touch_code as tc
from ccfg.synthesis.grasp_quality import holding_margin, wrench_margin
from ccfg.synthesis.grasp_types import (
    Contacts,
    across_palm_deg,
    enclosure_deg,
    measure,
)

BIT = {p: i for i, p in enumerate(tc.HAND_PARTS)}
FAR = np.array([1.0, 1.0, 1.0])  # where untouched links are (1.7 m away)


def cylinder(radius: float, length: float, n: int = 1200, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples of a cylinder along x (mantle only) and their outward normals."""
    rng = np.random.default_rng(seed)
    a, x = rng.uniform(0, 2 * np.pi, n), rng.uniform(-length / 2, length / 2, n)
    nrm = np.stack((np.zeros(n), np.cos(a), np.sin(a)), 1)
    return np.stack((x, radius * np.cos(a), radius * np.sin(a)), 1), nrm


def on_cylinder(radius: float, x: float, deg: float) -> tuple[np.ndarray, np.ndarray]:
    """A point on the cylinder's mantle at angle ``deg`` and the hand normal pressing on it (inward)."""
    a = np.radians(deg)
    out = np.array([0.0, np.cos(a), np.sin(a)])
    return np.array([x, 0.0, 0.0]) + radius * out, -out


def make_contacts(placed: dict[str, tuple[np.ndarray, np.ndarray]], palm_rotation: np.ndarray,
                  points: np.ndarray, normals: np.ndarray) -> Contacts:
    """Contacts with the named links (``"index.distal"``...) at ``(point, hand normal)``, the rest far away."""
    link_pts = np.tile(FAR, (16, 1, 1)).astype(np.float64)
    link_nrm = np.tile([0.0, 0.0, 1.0], (16, 1, 1)).astype(np.float64)
    for name, (p, n) in placed.items():
        link_pts[BIT[name], 0], link_nrm[BIT[name], 0] = p, n
    tree = cKDTree(points)
    d, idx = tree.query(link_pts[:, 0])
    return Contacts(d, link_pts[:, 0], link_nrm[:, 0], points[idx], normals[idx], idx, link_pts, palm_rotation)


def bits_for(n: int, parts: list[str]) -> np.ndarray:
    b = np.zeros((n, 16), bool)
    b[:, [BIT[p] for p in parts]] = True
    return b


WRAP = ["thumb.distal", "thumb.middle", "index.distal", "index.middle", "index.proximal", "middle.distal",
        "middle.middle", "middle.proximal", "ring.distal", "ring.middle", "little.distal", "palm"]


def rotation(x: list[float], z: list[float]) -> np.ndarray:
    """Palm axes as columns: thumb ``x``, ``y = z cross x``, fingers ``z``."""
    xa, za = np.array(x, float), np.array(z, float)
    return np.stack((xa, np.cross(za, xa), za), 1)


def test_helpers_known_numbers():
    palm = rotation([1, 0, 0], [0, 1, 0])
    assert across_palm_deg(np.array([1.0, 0, 0]), palm) == pytest.approx(90.0)
    assert across_palm_deg(np.array([0.0, 1, 0]), palm) == pytest.approx(0.0)
    pts = np.array([[0.0, np.cos(a), np.sin(a)] for a in np.radians([0, 90, 180])])
    assert enclosure_deg(np.zeros(3), np.array([1.0, 0, 0]), pts) == pytest.approx(180.0)
    assert enclosure_deg(np.zeros(3), np.array([1.0, 0, 0]), pts[:1]) == 0.0


def test_power_wrap_is_met_and_along_the_handle_is_not():
    """A handle wrapped with the palm under it and the fingers round it, against the same contacts
    laid along the top of the handle with the fingers pointing along it."""
    r = 0.016
    pts, nrm = cylinder(r, 0.14)
    bits = bits_for(len(pts), WRAP)
    # wrapped: palm below (-z side... at 270 deg), fingers curl over the top to the far side, thumb closes it
    wrapped = {"palm": on_cylinder(r, 0.0, 270), "index.proximal": on_cylinder(r, 0.02, 330),
               "index.middle": on_cylinder(r, 0.02, 30), "index.distal": on_cylinder(r, 0.02, 100),
               "middle.middle": on_cylinder(r, 0.0, 40), "middle.distal": on_cylinder(r, 0.0, 110),
               "ring.distal": on_cylinder(r, -0.02, 105), "little.distal": on_cylinder(r, -0.04, 95),
               "thumb.distal": on_cylinder(r, 0.03, 160), "thumb.middle": on_cylinder(r, 0.035, 200)}
    across = rotation([1, 0, 0], [0, 1, 0])  # fingers along +y: across the x handle
    res = measure("hammer", make_contacts(wrapped, across, pts, nrm), pts, bits)
    assert res.met, res.reason
    assert res.measures["across_palm_deg"] > 80 and res.measures["enclosure_deg"] > 250

    # along: palm and every finger on the top of the handle, fingers pointing along it (12 deg off the axis)
    along = {name: on_cylinder(r, x, 90 + da) for name, x, da in (
        ("palm", -0.04, 0), ("index.proximal", 0.0, -10), ("index.middle", 0.03, -10), ("index.distal", 0.05, -10),
        ("middle.middle", 0.03, 0), ("middle.distal", 0.05, 0), ("ring.distal", 0.05, 10),
        ("little.distal", 0.04, 20), ("thumb.distal", 0.02, -40))}
    tilt = np.radians(12)
    palm_along = rotation([0, 1, 0], [np.cos(tilt), 0, np.sin(tilt)])
    res = measure("hammer", make_contacts(along, palm_along, pts, nrm), pts, bits)
    assert not res.met
    assert res.measures["across_palm_deg"] < 20 and res.measures["enclosure_deg"] < 180
    assert "along the palm" in res.reason and "covers" in res.reason
    # the same contacts with the palm turned across still fail: the hand is only on one side
    res = measure("hammer", make_contacts(along, across, pts, nrm), pts, bits)
    assert not res.met and res.measures["across_palm_deg"] > 60 and "covers" in res.reason


def test_pen_tripod_is_met_and_flat_pinch_is_not():
    r = 0.004
    pts, nrm = cylinder(r, 0.14)
    bits = bits_for(len(pts), ["thumb.distal", "index.distal", "middle.distal"])
    palm = rotation([1, 0, 0], [0, 1, 0])
    tripod = {"thumb.distal": on_cylinder(r, 0.05, 0), "index.distal": on_cylinder(r, 0.052, 125),
              "middle.distal": on_cylinder(r, 0.048, 235)}
    res = measure("pen", make_contacts(tripod, palm, pts, nrm), pts, bits)
    assert res.met, res.reason
    assert res.measures["largest_gap_deg"] == pytest.approx(125, abs=15)  # nearest samples, not the exact points
    flat = {"thumb.distal": on_cylinder(r, 0.05, 0), "index.distal": on_cylinder(r, 0.055, 175),
            "middle.distal": on_cylinder(r, 0.045, 185)}
    res = measure("pen", make_contacts(flat, palm, pts, nrm), pts, bits)
    assert not res.met and res.measures["largest_gap_deg"] > 170 and "flat pinch" in res.reason
    # a pad that does not touch is not a tripod
    res = measure("pen", make_contacts({k: v for k, v in tripod.items() if k != "middle.distal"}, palm, pts, nrm),
                  pts, bits)
    assert not res.met and "middle.distal" in res.reason


def test_key_lateral_pinch_against_pad_pinch():
    # a flat key head in the x-y plane, 3 mm thick; the thumb presses on top, the index's side below
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.012, 0.012, (600, 2))
    top = np.column_stack((xy, np.full(600, 0.0015)))
    pts = np.vstack((top, top * [1, 1, -1]))
    nrm = np.vstack((np.tile([0, 0, 1.0], (600, 1)), np.tile([0, 0, -1.0], (600, 1))))
    bits = bits_for(len(pts), ["thumb.distal", "index.middle"])
    palm = rotation([0, 0, -1], [1, 0, 0])  # thumb direction -z: the index's radial side faces down... and up
    lateral = {"thumb.distal": (np.array([0, 0, 0.0016]), np.array([0, 0, -1.0])),
               "index.middle": (np.array([0, 0, -0.0016]), np.array([0, 0, 1.0]))}
    # the index's radial side is its +x (toward the thumb): here the thumb's side, +z
    res = measure("key", make_contacts(lateral, rotation([0, 0, 1], [1, 0, 0]), pts, nrm), pts, bits)
    assert res.met, res.reason
    # the same pinch made with the index's pad (its normal is the palm's -y, not +x)
    res = measure("key", make_contacts(lateral, palm, pts, nrm), pts, bits)
    assert not res.met and "with its pad" in res.reason


def test_mug_fingers_through_the_handle():
    # a C handle in the x-z plane: a half ring of radius 3 cm, 1 cm thick, around (0.05, 0, 0)
    a = np.linspace(-np.pi / 2, np.pi / 2, 60)
    ring = np.stack((0.05 + 0.03 * np.cos(a), np.zeros_like(a), 0.03 * np.sin(a)), 1)
    pts = np.vstack([ring + [0, dy, 0] for dy in (-0.005, 0.0, 0.005)])
    nrm = np.tile([0, 1.0, 0], (len(pts), 1))
    bits = bits_for(len(pts), ["index.middle", "middle.middle", "ring.middle"])
    palm = rotation([0, 0, 1], [0, 1, 0])
    inside = {f"{f}.middle": (np.array([0.06, 0.0, z]), np.array([1.0, 0, 0]))
              for f, z in (("index", 0.01), ("middle", 0.0), ("ring", -0.01))}
    res = measure("mug", make_contacts(inside, palm, pts, nrm), pts, bits)
    assert res.met and res.measures["fingers_through"] == 3
    outside = {k: (p + [0.1, 0, 0], n) for k, (p, n) in inside.items()}
    res = measure("mug", make_contacts(outside, palm, pts, nrm), pts, bits)
    assert not res.met and res.measures["fingers_through"] == 0


def test_mouse_and_scissors_opposition():
    r = 0.03
    pts, nrm = cylinder(r, 0.1)
    bits = bits_for(len(pts), ["thumb.distal", "ring.distal", "index.distal", "palm"])
    over = rotation([0, 0, -1], [1, 0, 0])  # palm y = +y: its normal (-y) faces the object from the +y side
    c = make_contacts({"palm": (np.array([0, 0.035, 0]), np.array([0, -1.0, 0])),
                       "thumb.distal": on_cylinder(r, 0, 0), "ring.distal": on_cylinder(r, 0, 180)}, over, pts, nrm)
    assert measure("mouse", c, pts, bits).met
    same_side = make_contacts({"palm": (np.array([0, 0.035, 0]), np.array([0, -1.0, 0])),
                               "thumb.distal": on_cylinder(r, 0, 0), "ring.distal": on_cylinder(r, 0.03, 20)},
                              over, pts, nrm)
    assert not measure("mouse", same_side, pts, bits).met
    away = rotation([0, 0, 1], [1, 0, 0])  # palm normal +y: turned away from the object below it
    res = measure("mouse", make_contacts({"palm": (np.array([0, 0.035, 0]), np.array([0, 1.0, 0])),
                                          "thumb.distal": on_cylinder(r, 0, 0), "ring.distal": on_cylinder(r, 0, 180)},
                                         away, pts, nrm), pts, bits)
    assert not res.met and "palm turned" in res.reason
    lifted = make_contacts({"palm": (np.array([0, 0.06, 0]), np.array([0, -1.0, 0])),
                            "thumb.distal": on_cylinder(r, 0, 0), "ring.distal": on_cylinder(r, 0, 180)},
                           over, pts, nrm)
    res = measure("mouse", lifted, pts, bits)
    assert not res.met and "off the object" in res.reason
    sc = make_contacts({"thumb.distal": on_cylinder(r, 0, 90), "index.distal": on_cylinder(r, 0, 270)}, over, pts, nrm)
    assert measure("scissors", sc, pts, bits).met
    sc = make_contacts({"thumb.distal": on_cylinder(r, 0, 90), "index.distal": on_cylinder(r, 0, 120)}, over, pts, nrm)
    assert not measure("scissors", sc, pts, bits).met


def test_holding_margin_known_cases():
    # four contacts at the corners of a tetrahedron on a 3 cm sphere: force closure
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3)
    pts, inward = 0.03 * v, -v
    m = wrench_margin(pts, inward, np.zeros(3), 0.03)
    assert m > 0.1
    assert holding_margin(pts, inward, np.zeros(3), 0.03, 0.2).holds  # 4 N of load, 20 N of squeeze
    heavy = holding_margin(pts, inward, np.zeros(3), 0.03, 5.0)
    assert not heavy.holds and "resists" in heavy.reason
    # three contacts on one side: the object can be pulled away from them
    one_side = holding_margin(pts[:3] * [1, 1, 0] + [0, 0, 0.03], np.tile([0, 0, -1.0], (3, 1)), np.zeros(3), 0.03,
                              0.05)
    assert one_side.margin == 0 and not one_side.holds and "no force closure" in one_side.reason
    # friction matters: without it the tetrahedron still closes, a pinch of two never does
    assert wrench_margin(pts[:2] * [0, 0, 1], np.array([[0, 0, -1.0], [0, 0, 1.0]]), np.zeros(3), 0.03) == 0.0
