"""The Shadow hand model: names, limits, coupling, actuators, surface samples, self-collision spheres."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from ccfg.kg.touch_code import HAND_PARTS
from ccfg.synthesis.hand.shadow_hand import (
    TOUCH_LINKS,
    ShadowHand,
    assets_dir,
    coupling_from_mjmodel,
    license_path,
    load_mjmodel,
    real_joint_name,
)

EXPECTED_TOUCH_LINKS = (
    "robot0:thdistal", "robot0:thmiddle", "robot0:thproximal",
    "robot0:ffdistal", "robot0:ffmiddle", "robot0:ffproximal",
    "robot0:mfdistal", "robot0:mfmiddle", "robot0:mfproximal",
    "robot0:rfdistal", "robot0:rfmiddle", "robot0:rfproximal",
    "robot0:lfdistal", "robot0:lfmiddle", "robot0:lfproximal",
    "robot0:palm",
)  # fmt: skip
TENDON_RATIO = 0.00805 / 0.00705


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_mjmodel()


@pytest.fixture(scope="module")
def hand(model) -> ShadowHand:
    return ShadowHand(dtype=torch.float64, model=model)


def test_assets_located_without_import():
    assert (assets_dir() / "hand" / "robot.xml").is_file()
    assert license_path().read_text().startswith("# Fetch Robotics")


def test_joints_and_limits(hand, model):
    assert len(hand.joint_names) == 22
    assert hand.joint_names[:4] == ("robot0:FFJ3", "robot0:FFJ2", "robot0:FFJ1", "robot0:FFJ0")
    assert hand.joint_names[12] == "robot0:LFJ4" and hand.joint_names[-1] == "robot0:THJ0"
    for k, name in enumerate(hand.joint_names):
        np.testing.assert_allclose([hand.lower[k], hand.upper[k]], model.joint(name).range)
    assert hand.lower[hand.joint_names.index("robot0:THJ4")] == pytest.approx(-1.047)
    assert hand.upper[hand.joint_names.index("robot0:LFJ4")] == pytest.approx(0.785)
    assert hand.wrist_joint_names == ("robot0:WRJ1", "robot0:WRJ0")


def test_real_joint_names(hand):
    assert hand.real_joint_names[:4] == ("FFJ4", "FFJ3", "FFJ2", "FFJ1")
    assert hand.real_joint_names[12] == "LFJ5" and hand.real_joint_names[-1] == "THJ1"
    assert real_joint_name("robot0:WRJ1") == "WRJ2"
    with pytest.raises(ValueError):
        real_joint_name("robot0:palm")


def test_link_order(hand):
    assert TOUCH_LINKS == EXPECTED_TOUCH_LINKS == hand.touch_links
    assert len(HAND_PARTS) == 16 and hand.touch_links[HAND_PARTS.index("index.distal")] == "robot0:ffdistal"
    assert [hand.link_names[i] for i in hand.touch_link_index] == list(EXPECTED_TOUCH_LINKS)
    assert hand.link_names[0] == "robot0:palm" and len(hand.link_names) == 23


def test_coupling_from_tendons(hand, model):
    c = hand.coupling
    assert c.names == ("robot0:T_FFJ1c", "robot0:T_MFJ1c", "robot0:T_RFJ1c", "robot0:T_LFJ1c")
    assert [hand.joint_names[j] for j in c.follower] == ["robot0:FFJ0", "robot0:MFJ0", "robot0:RFJ0", "robot0:LFJ0"]
    assert [hand.joint_names[j] for j in c.driver] == ["robot0:FFJ1", "robot0:MFJ1", "robot0:RFJ1", "robot0:LFJ1"]
    np.testing.assert_allclose(c.ratio, TENDON_RATIO)
    # J0 = J1 stays in the +-0.001 band up to 1 rad: 0.001 * J1 <= 0.001
    q = torch.zeros(2, 22, dtype=torch.float64)
    q[0, list(c.follower)] = q[0, list(c.driver)] = 0.9
    q[1, list(c.follower)] = q[1, list(c.driver)] = 1.2
    v = hand.coupling_violation(q)
    np.testing.assert_allclose(v[0], 0.0)
    np.testing.assert_allclose(v[1], (0.001 * 1.2 - 0.001) / 0.00705)
    # the same tendon length as MuJoCo's
    data = mujoco.MjData(model)
    data.qpos[:] = hand.to_qpos(q[1:])[0]
    mujoco.mj_fwdPosition(model, data)
    lengths = [data.ten_length[model.tendon(n).id] for n in c.names]
    np.testing.assert_allclose(lengths, [0.00705 * 1.2 - 0.00805 * 1.2] * 4, atol=1e-12)


def test_coupling_from_joint_equality():
    xml = """<mujoco><worldbody><body><joint name="a"/><geom size="0.1"/>
      <body><joint name="b"/><geom size="0.1"/></body></body></worldbody>
      <equality><joint joint1="b" joint2="a" polycoef="0.1 2 0 0 0"/></equality></mujoco>"""
    c = coupling_from_mjmodel(mujoco.MjModel.from_xml_string(xml), ("a", "b"))
    assert (c.follower, c.driver, c.lower, c.upper) == ((1,), (0,), (0.1,), (0.1,))
    np.testing.assert_allclose(c.ratio, [2.0])


def test_tie_project_expand(hand):
    c = hand.coupling
    q = hand.random_q(64, torch.Generator().manual_seed(0), coupled=False)
    tied = hand.tie_coupled(q)
    free = [j for j in range(22) if j not in c.follower]
    assert torch.equal(tied[:, free], q[:, free])
    driver = tied[:, list(c.driver)]
    np.testing.assert_allclose(tied[:, list(c.follower)], torch.clamp(TENDON_RATIO * driver, 0.0, 1.571))
    feasible = (driver <= 1.5).all(-1)
    assert feasible.sum() > 10 and torch.all(hand.coupling_violation(tied)[feasible] == 0)
    projected = hand.project_coupling(q)
    assert torch.equal(projected[:, free], q[:, free])
    assert torch.all(hand.coupling_violation(projected)[feasible] < 1e-12)
    # projection moves J0 the least: already-feasible J0 unchanged
    np.testing.assert_allclose(hand.project_coupling(tied), tied)
    assert hand.free_joint_index.tolist() == free
    assert torch.equal(hand.expand_free(q[:, free]), tied)
    # drivers are limited to where the band meets J0 <= 1.571: (0.001 + 0.00705 * 1.571) / 0.00805
    assert float(hand.free_upper[free.index(c.driver[0])]) == pytest.approx((0.001 + 0.00705 * 1.571) / 0.00805)
    r = hand.random_q(256, torch.Generator().manual_seed(1))
    assert torch.all(hand.coupling_violation(r) < 1e-12)
    assert torch.all((r >= hand.lower) & (r <= hand.upper))


def test_actuators(hand):
    assert len(hand.actuator_names) == 20
    assert hand.actuator_names[:5] == (
        "robot0:A_WRJ1", "robot0:A_WRJ0", "robot0:A_FFJ3", "robot0:A_FFJ2", "robot0:A_FFJ1",
    )  # fmt: skip
    assert hand.real_actuator_names == (
        "WRJ2", "WRJ1", "FFJ4", "FFJ3", "FFJ0", "MFJ4", "MFJ3", "MFJ0", "RFJ4", "RFJ3", "RFJ0",
        "LFJ5", "LFJ4", "LFJ3", "LFJ0", "THJ5", "THJ4", "THJ3", "THJ2", "THJ1",
    )  # fmt: skip
    q = hand.random_q(3, torch.Generator().manual_seed(2))
    sim = hand.actuator_targets(q)
    real = hand.actuator_targets(q, real=True)
    j = hand.joint_names.index
    a = hand.actuator_names.index
    np.testing.assert_allclose(sim[:, a("robot0:A_FFJ1")], q[:, j("robot0:FFJ1")])
    np.testing.assert_allclose(sim[:, a("robot0:A_THJ0")], q[:, j("robot0:THJ0")])
    np.testing.assert_allclose(real[:, a("robot0:A_FFJ1")], q[:, j("robot0:FFJ1")] + q[:, j("robot0:FFJ0")])
    np.testing.assert_allclose(sim[:, :2], 0.0)
    wrist = torch.tensor([[1.0, -1.0]], dtype=torch.float64)
    np.testing.assert_allclose(hand.actuator_targets(q[:1], wrist)[0, :2], [0.14, -0.698])  # clamped to ctrlrange


def test_to_qpos(hand, model):
    q = hand.random_q(1, torch.Generator().manual_seed(3))
    qpos = hand.to_qpos(q, wrist=torch.tensor([[0.1, -0.2]]))[0]
    assert qpos.shape == (model.nq,)
    assert qpos[model.joint("robot0:WRJ0").qposadr[0]] == pytest.approx(-0.2)
    assert qpos[model.joint("robot0:THJ0").qposadr[0]] == pytest.approx(float(q[0, -1]))


def _capsule_distance(points: np.ndarray, pos: np.ndarray, half: float) -> np.ndarray:
    axis = np.zeros_like(points)
    axis[:, 2] = np.clip(points[:, 2] - pos[2], -half, half) + pos[2]
    return np.linalg.norm(points - axis, axis=-1)


def test_surface_points_on_collision_geoms(hand, model):
    pts, nrm = hand.surface_points_local.numpy(), hand.surface_normals_local.numpy()
    assert pts.shape == nrm.shape == (16, 64, 3)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0, atol=1e-12)
    for k, link in enumerate(TOUCH_LINKS[:-1]):  # finger links: one capsule each, on the body's z axis
        geom = model.geom(f"robot0:C_{link.split(':')[1]}")
        radius, half = geom.size[:2]
        d = _capsule_distance(pts[k], geom.pos, half)
        np.testing.assert_allclose(d, radius, atol=1e-9)
        d_out = _capsule_distance(pts[k] + 1e-3 * nrm[k], geom.pos, half)
        np.testing.assert_allclose(d_out, radius + 1e-3, atol=1e-9)  # outward
        nn = np.linalg.norm(pts[k][:, None] - pts[k][None], axis=-1) + np.eye(64)
        assert nn.min() > 0.002  # spread: no two points closer than 2 mm
    palm = pts[-1]  # on the surface of the union of the two palm boxes
    boxes = [model.geom(n) for n in ("robot0:C_palm0", "robot0:C_palm1")]
    box_sdf = np.stack([np.max(np.abs(palm - b.pos) - b.size, -1) for b in boxes])  # exact on faces, inside
    assert np.all(box_sdf > -1e-9)  # inside neither box
    np.testing.assert_allclose(box_sdf.min(0), 0.0, atol=1e-9)  # on a face of one
    again = ShadowHand(n_surface_points=8, dtype=torch.float64, model=model).surface_points_local
    assert torch.equal(again, ShadowHand(n_surface_points=8, dtype=torch.float64, model=model).surface_points_local)


def test_zero_pose_facts(hand):
    q = torch.zeros(1, 22, dtype=torch.float64)
    tips = hand.fingertips(q)[0].numpy()  # thumb, index, middle, ring, little
    dist = np.linalg.norm(tips, axis=-1)
    np.testing.assert_allclose(dist[1:], [0.1938, 0.1953, 0.1913, 0.1871], atol=5e-5)  # ~0.19 m
    assert dist[0] == pytest.approx(0.1424, abs=5e-5)  # the thumb lies closer
    np.testing.assert_allclose(tips[1:, 2], [0.191, 0.195, 0.191, 0.184], atol=1e-9)  # fingers along +z
    np.testing.assert_allclose(tips[1:, 1], 0.0, atol=1e-12)
    assert list(np.argsort(-tips[:, 0])) == [0, 1, 2, 3, 4]  # thumb on +x, little on -x
    # flexion moves a fingertip to -y: the palm normal is -y
    flexed = q.clone()
    flexed[0, hand.joint_names.index("robot0:FFJ2")] = 1.0
    tip = hand.fingertips(flexed)[0, 1].numpy()
    assert tip[1] == pytest.approx(-0.096 * np.sin(1.0), abs=1e-9)
    points = hand.surface_points(q)[0].numpy()
    assert points[3:15, :, 2].min() > 0.075  # the four fingers start above the knuckles (z >= 0.088 - r)
    assert np.abs(points[-1, :, 1]).max() == pytest.approx(0.0111, abs=1e-9)  # palm boxes: half thickness


def test_self_collision_spheres(hand):
    assert hand.sphere_centres_local.shape == (83, 3) and hand.sphere_radii.shape == (83,)
    owners = {hand.link_names[i] for i in hand.sphere_link.tolist()}
    assert owners == set(TOUCH_LINKS) | {"robot0:lfmetacarpal"}
    pairs = hand.self_collision_pairs
    links = hand.sphere_link[pairs]
    assert pairs.shape == (2368, 2) and torch.all(links[:, 0] != links[:, 1])
    name = hand.link_names.index
    link_pairs = {tuple(sorted(p)) for p in links.tolist()}
    assert (name("robot0:palm"), name("robot0:ffproximal")) not in link_pairs  # neighbours via the knuckle
    assert tuple(sorted((name("robot0:thproximal"), name("robot0:thmiddle")))) not in link_pairs  # touch at zero
    assert (name("robot0:ffproximal"), name("robot0:mfproximal")) in link_pairs

    def penetration(q: torch.Tensor) -> torch.Tensor:
        c = hand.sphere_points(q)
        d = (c[:, pairs[:, 0]] - c[:, pairs[:, 1]]).norm(dim=-1)
        return torch.relu(hand.sphere_radii[pairs].sum(-1) - d).amax(-1)

    q = torch.zeros(2, 22, dtype=torch.float64)
    q[1, hand.joint_names.index("robot0:FFJ3")] = -0.349  # index abducted towards the middle finger
    q[1, hand.joint_names.index("robot0:MFJ3")] = 0.349  # and the middle finger towards the index
    pen = penetration(q)
    assert pen[0] == 0.0 and pen[1] > 0.005
