"""Cached simulator assets: the hand URDF keeps the MJCF's joints, limits and links; decompositions are
cached by content and tightened to the mesh."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest
import trimesh

from ccfg.synthesis.hand.shadow_hand import ShadowHand, load_mjmodel
from ccfg.synthesis.physics.assets import convex_decomposition, convex_decomposition_file, hand_urdf, tighten
from ccfg.synthesis.physics.penetration import MeshQuery


def test_hand_urdf_cached_and_faithful(tmp_path):
    path = hand_urdf(tmp_path)
    assert hand_urdf(tmp_path) == path and (path.parent / "LICENSE.md").is_file()
    model = load_mjmodel()
    hand = ShadowHand(n_surface_points=4, model=model)
    robot = ET.parse(path).getroot()
    joints = {j.get("name"): j for j in robot.iter("joint")}
    assert list(joints) == list(hand.joint_names)  # 22 finger joints, MJCF order
    for name, j in joints.items():
        lim = j.find("limit")
        np.testing.assert_allclose([float(lim.get("lower")), float(lim.get("upper"))], model.joint(name).range)
    assert {link.get("name") for link in robot.iter("link")} == set(hand.link_names)
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
        assert p.getNumJoints(body, physicsClientId=cid) == 22
    finally:
        p.disconnect(cid)


def test_decomposition_cached_by_content(tmp_path):
    box = trimesh.creation.box((0.05, 0.03, 0.02))
    f1 = convex_decomposition_file(box, tmp_path)
    assert convex_decomposition_file(box.copy(), tmp_path) == f1
    moved = box.copy()
    moved.apply_translation([0.01, 0, 0])
    assert convex_decomposition_file(moved, tmp_path) != f1
    pieces = convex_decomposition(box, tmp_path)
    assert len(pieces) == 1
    np.testing.assert_allclose(trimesh.convex.convex_hull(pieces[0]).volume, box.volume, rtol=1e-6)


def test_tighten_removes_voxel_inflation():
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64)
    inflated = [np.asarray(cyl.vertices) * 1.08]  # what a voxel-based hull looks like: a little too big
    tight = tighten(cyl, inflated)[0]
    q = MeshQuery.from_trimesh(cyl)
    assert q.distance(tight).max() < 1e-6  # every hull vertex lies on the mesh
    assert trimesh.convex.convex_hull(tight).volume == pytest.approx(cyl.volume, rel=1e-6)


def test_refine_splits_a_ring_until_its_pieces_are_full():
    """A torus as one convex piece (V-HACD's early stop on a handle loop) is about half full; refine cuts it
    until every piece is at least REFINE_MIN_FILL inside the object (or the piece budget is spent)."""
    from ccfg.synthesis.physics.assets import REFINE_MAX_PIECES, REFINE_MIN_FILL, hull_fill, refine
    from ccfg.synthesis.physics.penetration import MeshQuery

    ring = trimesh.creation.torus(0.04, 0.01)
    query = MeshQuery.from_trimesh(ring)
    whole = np.asarray(ring.convex_hull.vertices)
    assert hull_fill(query, whole) < REFINE_MIN_FILL
    pieces = refine(ring, [whole])
    assert 4 <= len(pieces) <= REFINE_MAX_PIECES
    fills = [hull_fill(query, p_) for p_ in pieces]
    assert min(fills) >= REFINE_MIN_FILL or len(pieces) == REFINE_MAX_PIECES
    again = refine(ring, [whole])  # deterministic
    assert len(again) == len(pieces) and all(np.array_equal(a, b) for a, b in zip(again, pieces, strict=True))
