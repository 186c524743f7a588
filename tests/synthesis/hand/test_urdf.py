"""URDF written from MuJoCo's compiled model: files, structure, pybullet kinematics and collisions."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pybullet as p
import pytest
import torch

from ccfg.synthesis.hand.shadow_hand import ROOT_BODY, ShadowHand, license_path, load_mjmodel
from ccfg.synthesis.hand.urdf import (
    apply_self_collision_filter,
    base_inertial_frame,
    pybullet_indices,
    self_collision_link_pairs,
    write_urdf,
)

N_CONFIGS = 5


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_mjmodel()


@pytest.fixture(scope="module")
def urdf(tmp_path_factory, model) -> Path:
    return write_urdf(tmp_path_factory.mktemp("urdf"), model=model)


@pytest.fixture()
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def _load(urdf: Path, client: int, flags: int = 0, fixed: bool = True) -> int:
    flags |= p.URDF_USE_INERTIA_FROM_FILE
    return p.loadURDF(str(urdf), useFixedBase=fixed, flags=flags, physicsClientId=client)


def test_files_and_structure(urdf, model):
    out = urdf.parent
    assert (out / "LICENSE.md").read_bytes() == license_path().read_bytes()
    robot = ET.parse(urdf).getroot()
    links = [link.get("name") for link in robot.iter("link")]
    joints = list(robot.iter("joint"))
    assert links[0] == ROOT_BODY and len(links) == 23
    assert len(joints) == 22 and {j.get("type") for j in joints} == {"revolute"}
    for j in joints:
        lo, hi = (float(j.find("limit").get(k)) for k in ("lower", "upper"))
        np.testing.assert_allclose([lo, hi], model.joint(j.get("name")).range, atol=1e-12)
    meshes = {m.get("filename") for m in robot.iter("mesh")}
    assert len(meshes) == 9 and all((out / m).stat().st_size > 84 for m in meshes)
    capsules = [c for c in robot.iter("capsule")]
    assert len(capsules) == 15  # one per finger link
    ff = robot.find("link[@name='robot0:ffdistal']/collision/geometry/capsule")
    assert float(ff.get("radius")) == pytest.approx(0.00705) and float(ff.get("length")) == pytest.approx(0.024)


def test_pybullet_kinematics_match_mujoco(urdf, model, client):
    body = _load(urdf, client)
    joints, links = pybullet_indices(body, client)
    hand = ShadowHand(n_surface_points=4, dtype=torch.float64, model=model)
    assert set(joints) == set(hand.joint_names) and set(links) == set(hand.link_names)
    q = hand.random_q(N_CONFIGS, torch.Generator().manual_seed(0), coupled=False)
    qpos = hand.to_qpos(q)
    data = mujoco.MjData(model)
    palm = model.body(ROOT_BODY).id
    pos_err = rot_err = 0.0
    for b in range(N_CONFIGS):
        for k, name in enumerate(hand.joint_names):
            p.resetJointState(body, joints[name], float(q[b, k]), physicsClientId=client)
        data.qpos[:] = qpos[b]
        mujoco.mj_kinematics(model, data)
        rp, xp = data.xmat[palm].reshape(3, 3), data.xpos[palm]
        for name, i in links.items():
            if i < 0:
                continue
            state = p.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=client)
            bid = model.body(name).id
            pos_err = max(pos_err, np.abs(np.array(state[4]) - rp.T @ (data.xpos[bid] - xp)).max())
            rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)  # pybullet quaternion: xyzw
            rot_err = max(rot_err, np.abs(rot - rp.T @ data.xmat[bid].reshape(3, 3)).max())
    assert pos_err <= 1e-6 and rot_err <= 1e-6


def test_inertia_and_base_frame(urdf, model, client):
    body = _load(urdf, client, fixed=False)  # a fixed base reports mass 0
    _, links = pybullet_indices(body, client)
    for name, i in links.items():
        info = p.getDynamicsInfo(body, i, physicsClientId=client)
        assert info[0] == pytest.approx(model.body(name).mass[0])
        np.testing.assert_allclose(info[2], model.body(name).inertia, rtol=1e-9)
    pos, quat_wxyz = base_inertial_frame(model)
    np.testing.assert_allclose(pos, [0.006, 0.0, 0.036])
    base_pos, base_xyzw = p.getBasePositionAndOrientation(body, physicsClientId=client)
    np.testing.assert_allclose(base_pos, pos, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.dot(base_xyzw, np.roll(quat_wxyz, -1))), 1.0, atol=1e-9)


def test_self_collision_filter(urdf, model, client):
    pairs = self_collision_link_pairs(model)
    assert ("robot0:ffdistal", "robot0:thdistal") in pairs  # an explicit <pair>
    assert ("robot0:thmiddle", "robot0:thproximal") not in pairs
    assert ("robot0:ffproximal", "robot0:palm") not in pairs
    assert len(pairs) == 49
    body = _load(urdf, client, p.URDF_USE_SELF_COLLISION)
    _, links = pybullet_indices(body, client)
    names = {i: n for n, i in links.items()}

    def contacts() -> set[tuple[str, str]]:
        p.performCollisionDetection(physicsClientId=client)
        points = p.getContactPoints(body, body, physicsClientId=client)
        return {tuple(sorted((names[c[3]], names[c[4]]))) for c in points}

    assert ("robot0:thmiddle", "robot0:thproximal") in contacts()  # touching at the zero pose
    assert apply_self_collision_filter(body, client, model) == 49
    assert contacts() == set()
