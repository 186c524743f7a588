"""Hand meshes placed by the FK, hand pieces, and grasp scenes (pictures and GLB)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.render.raster import Camera, render, touch_code_color
from ccfg.kg.touch_code import from_parts
from ccfg.synthesis.hand.meshes import (
    FINGER_LINKS,
    HAND_GREY,
    WRIST_LINK,
    HandStyle,
    finger_highlight,
    hand_meshes,
    hand_pieces,
    link_local_meshes,
    touch_highlight,
)
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.pregrasp import pregrasp_q
from ccfg.synthesis.scene import (
    HAND_VIEWS,
    GraspScene,
    SheetLayout,
    export_grasp_glb,
    grasp_pieces,
    load_glb_nodes,
    render_grasp_png,
    view_angles,
)

N_DRAWN_LINKS = 21  # 23 links less thbase and thhub, which carry only 1 mm placeholder boxes
N_COLLISION_LINKS = 17  # ... and less the four knuckles, which have no collision geoms


@pytest.fixture(scope="module")
def hand() -> ShadowHand:
    return ShadowHand(dtype=torch.float64)


def _rot_z(deg: float, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    pose = trimesh.transformations.rotation_matrix(np.radians(deg), [0, 0, 1])
    pose[:3, 3] = t
    return pose


def _bounds(meshes) -> np.ndarray:
    v = np.concatenate([m.vertices for _, m in meshes])
    return np.stack([v.min(0), v.max(0)])


@pytest.mark.parametrize("source", ["visual", "collision"])
def test_local_meshes_cover_the_links(hand, source):
    local = link_local_meshes(source)
    assert link_local_meshes(source) is local  # cached
    drawn = [n for n in hand.link_names if n in local]
    assert len(drawn) == {"visual": N_DRAWN_LINKS, "collision": N_COLLISION_LINKS}[source]
    assert "robot0:palm" in drawn and WRIST_LINK in local
    assert {"robot0:thbase", "robot0:thhub"}.isdisjoint(local)


@pytest.mark.parametrize("source", ["visual", "collision"])
def test_zero_pose_is_hand_sized_with_fingers_up(hand, source):
    meshes = hand_meshes(hand, torch.zeros(22), source=source)
    assert [n for n, _ in meshes] == [n for n in hand.link_names if n in link_local_meshes(source)]
    lo, hi = _bounds(meshes)
    size = hi - lo
    assert 0.18 < size.max() < 0.3 and np.argmax(size) == 2  # fingers along +z
    assert 0.12 < size[0] < 0.2 and size[1] < 0.06  # thumb out along +x, flat hand
    assert hi[2] == pytest.approx(0.2, abs=0.02)  # middle fingertip ~0.195 m from the palm origin


def test_meshes_sit_on_their_links(hand):
    """Each fingertip site is nearest to its own distal mesh, within 8 mm (visual and collision)."""
    q = pregrasp_q(hand, "hammer")
    tips = hand.fingertips(q[None])[0].numpy()
    for source in ("visual", "collision"):
        meshes = hand_meshes(hand, q, source=source)
        surfaces = {n: trimesh.sample.sample_surface(m, 3000, seed=0)[0] for n, m in meshes}  # no rtree here
        for tip, finger in zip(tips, ("thumb", "index", "middle", "ring", "little")):
            dist = {n: float(np.linalg.norm(pts - tip, axis=1).min()) for n, pts in surfaces.items()}
            nearest = min(dist, key=dist.get)
            assert nearest == FINGER_LINKS[finger][-1] and dist[nearest] < 0.008, (source, finger, nearest)


def test_palm_pose_moves_every_vertex(hand):
    q = pregrasp_q(hand, "pen")
    pose = _rot_z(90.0, (0.1, -0.2, 0.3))
    base, moved = hand_meshes(hand, q), hand_meshes(hand, q, pose)
    for (n0, m0), (n1, m1) in zip(base, moved):
        assert n0 == n1
        assert np.allclose(trimesh.transform_points(m0.vertices, pose), m1.vertices)
    with pytest.raises(ValueError):
        hand_meshes(hand, q, np.diag([1.0, 1.0, -1.0, 1.0]))  # a reflection is no pose


def test_wrist_is_optional_and_below_the_palm(hand):
    meshes = hand_meshes(hand, torch.zeros(22), wrist=True)
    assert meshes[0][0] == WRIST_LINK and len(meshes) == N_DRAWN_LINKS + 1
    assert meshes[0][1].vertices[:, 2].min() < -0.04  # it hangs below the palm frame's origin


def test_hand_pieces_render_with_highlights(hand):
    red = (1.0, 0.0, 0.0, 1.0)
    pieces = hand_pieces(hand, pregrasp_q(hand, "mouse"), style=HandStyle(highlight={"robot0:ffdistal": red}))
    assert len(pieces) == N_DRAWN_LINKS and pieces[0].name == "hand/robot0:palm"
    assert np.allclose(pieces[0].rgba, HAND_GREY)
    assert np.allclose([p.rgba for p in pieces if p.name == "hand/robot0:ffdistal"][0], red)
    img = render(pieces, 96, 96, Camera(azimuth=-60.0, elevation=15.0)).astype(int)
    assert (img.sum(-1) < 600).mean() > 0.05  # something drawn
    reddish = (img[..., 0] > 150) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert reddish.sum() > 5
    with pytest.raises(ValueError):
        hand_pieces(hand, torch.zeros(22), style=HandStyle(highlight={"robot0:ffdistl": red}))


def test_touch_and_finger_highlights():
    trigger, grip = from_parts(["index.distal"]), from_parts(["thumb.distal", "middle", "palm"])
    colours = touch_highlight([0, grip, trigger])
    assert colours["robot0:ffdistal"] == touch_code_color(trigger)
    assert colours["robot0:thdistal"] == colours["robot0:palm"] == colours["robot0:mfproximal"]
    assert set(colours) == {"robot0:ffdistal", "robot0:thdistal", "robot0:palm"} | {
        f"robot0:mf{s}" for s in ("distal", "middle", "proximal")
    }
    groups = finger_highlight([["thumb"], ["index", "middle"]])
    assert set(groups) == set(FINGER_LINKS["thumb"] + FINGER_LINKS["index"] + FINGER_LINKS["middle"])
    with pytest.raises(ValueError):
        finger_highlight([["pinky"]])


def _two_part_object() -> tuple[LabelledMesh, list[int]]:
    """A 12 cm handle (box along y, centred on the origin) with a small switch on its top."""
    handle = trimesh.creation.box(extents=(0.03, 0.12, 0.03))
    switch = trimesh.creation.box(extents=(0.012, 0.02, 0.006))
    switch.apply_translation((0.0, 0.0, 0.018))
    mesh = trimesh.util.concatenate([handle, switch])
    parts = np.r_[np.zeros(len(handle.faces), int), np.ones(len(switch.faces), int)]
    codes = [from_parts(["index", "middle", "ring", "little", "palm"]), from_parts(["thumb.distal"])]
    return LabelledMesh(mesh, parts, ["handle", "switch"]), codes


def _palm_pose() -> np.ndarray:
    """Palm behind the handle (on -x), fingers up (+z), palm normal toward the handle (+x)."""
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([(0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)])  # x->+y, y->-x, z->z
    pose[:3, 3] = (-0.05, 0.0, -0.09)
    return pose


def test_grasp_pieces_and_views(hand):
    lm, codes = _two_part_object()
    pose = _palm_pose()
    pieces = grasp_pieces(GraspScene(hand, pregrasp_q(hand, "electric_shaver"), pose, lm, codes))
    names = [p.name for p in pieces]
    assert names[:2] == ["object/handle", "object/switch"] and len(pieces) == 2 + N_DRAWN_LINKS
    by_name = {p.name: p for p in pieces}
    assert np.allclose(by_name["hand/robot0:thdistal"].rgba, touch_code_color(codes[1]))
    assert np.allclose(by_name["hand/robot0:thmiddle"].rgba, HAND_GREY)
    # the automatic palm view looks at the palm: the camera sits on the palm normal's side (+x here)
    az, el = view_angles("palm", pose)
    cam = np.array([np.cos(np.radians(el)) * np.cos(np.radians(az)), np.cos(np.radians(el)) * np.sin(np.radians(az))])
    assert cam[0] > 0.8 and set(HAND_VIEWS) >= {"palm", "thumb", "back"}
    assert view_angles("iso") == (-45.0, 30.0)
    with pytest.raises(ValueError):
        view_angles("nowhere")


def test_render_grasp_png_and_glb_round_trip(hand, tmp_path):
    from PIL import Image

    lm, codes = _two_part_object()
    q, pose = pregrasp_q(hand, "electric_shaver"), _palm_pose()
    scene = GraspScene(hand, q, pose, lm, codes)
    png = render_grasp_png(scene, tmp_path / "g.png", SheetLayout(views=("palm", "iso"), tile=64, title="shaver"),
                           license_copy=True)
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[1] == 2 * 64 and (img[:64] < 200).any()
    assert (tmp_path / "g.LICENSE.md").exists()
    glb = export_grasp_glb(scene, tmp_path / "g.glb")
    nodes = load_glb_nodes(glb)
    assert len(nodes) == 2 + N_DRAWN_LINKS
    assert "object/switch" in nodes and "hand/robot0:thdistal" in nodes
    loaded = trimesh.load(str(glb), force="scene")
    lo, hi = loaded.bounds
    assert 0.15 < float((hi - lo).max()) < 0.4
