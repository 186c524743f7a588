"""Batched FK against MuJoCo and pytorch-kinematics; analytic gradients against autograd."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from ccfg.synthesis.hand.kinematics import ForwardKinematics, pose_matrix, tree_from_mjmodel
from ccfg.synthesis.hand.shadow_hand import ROOT_BODY, ShadowHand, load_mjmodel, mjcf_xml
from ccfg.synthesis.rotation import matrix_to_rotation_6d, rotation_6d_to_matrix
from ccfg.synthesis.tools.bench import build_pk_chain

N_CONFIGS = 20


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_mjmodel()


@pytest.fixture(scope="module")
def hand(model) -> ShadowHand:
    return ShadowHand(dtype=torch.float64, model=model)


def mujoco_relative_to_palm(model, qpos: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
    """Body positions ``[N, 3]`` and rotations ``[N, 3, 3]`` in the palm frame after ``mj_kinematics``."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    palm = model.body(ROOT_BODY).id
    rp, xp = data.xmat[palm].reshape(3, 3), data.xpos[palm]
    ids = [model.body(n).id for n in names]
    pos = (data.xpos[ids] - xp) @ rp
    rot = np.einsum("ji,njk->nik", rp, data.xmat[ids].reshape(-1, 3, 3))
    return pos, rot


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-12), (torch.float32, 1e-6)])
def test_fk_matches_mujoco(model, dtype, tol):
    hand = ShadowHand(n_surface_points=4, dtype=dtype, model=model)
    q = hand.random_q(N_CONFIGS, torch.Generator().manual_seed(0), coupled=False)
    tf = hand(q).double().numpy()
    qpos = hand.to_qpos(q, wrist=torch.rand(N_CONFIGS, 2, generator=torch.Generator().manual_seed(1)) - 0.3)
    pos_err = rot_err = 0.0
    for b in range(N_CONFIGS):
        pos, rot = mujoco_relative_to_palm(model, qpos[b], hand.link_names)
        pos_err = max(pos_err, np.abs(tf[b, :, :3, 3] - pos).max())
        rot_err = max(rot_err, np.abs(tf[b, :, :3, :3] - rot).max())
    assert pos_err <= tol and rot_err <= 10 * tol  # requirement: 1e-5 m
    np.testing.assert_allclose(tf[:, :, 3], np.broadcast_to([0, 0, 0, 1], tf[:, :, 3].shape))


def test_world_pose(hand):
    gen = torch.Generator().manual_seed(2)
    q = hand.random_q(4, gen)
    t = torch.randn(4, 3, dtype=torch.float64, generator=gen)
    r6 = torch.randn(4, 6, dtype=torch.float64, generator=gen)
    rot = rotation_6d_to_matrix(r6)
    base = pose_matrix(t, rot)
    expected = base[:, None] @ hand(q)
    np.testing.assert_allclose(hand(q, t, r6), expected, atol=1e-14)
    np.testing.assert_allclose(hand(q, t, rot), expected, atol=1e-14)
    pts = hand.surface_points(q, t, r6)
    local = hand.surface_points_local
    tf = expected[:, hand.touch_link_index]
    np.testing.assert_allclose(pts, local @ tf[..., :3, :3].transpose(-1, -2) + tf[..., None, :3, 3], atol=1e-14)
    pts2, nrm = hand.surface_points(q, t, r6, with_normals=True)
    np.testing.assert_allclose(pts2, pts, atol=1e-14)
    np.testing.assert_allclose(nrm.norm(dim=-1), 1.0, atol=1e-12)
    tips = hand.fingertips(q, t, r6)
    ff_distal = expected[:, hand.tip_link_index[1]]
    # the index tip site sits at z = 0.026 of ffdistal
    np.testing.assert_allclose(tips[:, 1], ff_distal[:, :3, 3] + 0.026 * ff_distal[:, :3, 2], atol=1e-14)


def test_matches_pytorch_kinematics(hand):
    chain = build_pk_chain(mjcf_xml(), ROOT_BODY, dtype=torch.float64)
    assert tuple(chain.get_joint_parameter_names()) == hand.joint_names
    q = hand.random_q(N_CONFIGS, torch.Generator().manual_seed(3), coupled=False)
    all_tf = chain.forward_kinematics_tensor(q)  # [frames, B, 4, 4]
    palm = all_tf[chain.frame_to_idx[ROOT_BODY]]
    ref = torch.stack([torch.linalg.solve(palm, all_tf[chain.frame_to_idx[n]]) for n in hand.link_names], 1)
    # pytorch-kinematics builds its offsets in float32 (~2e-8 m here); ours match MuJoCo to 1e-15
    assert (hand(q) - ref).abs().max() < 1e-7


def test_analytic_gradients_match_autograd(hand):
    gen = torch.Generator().manual_seed(4)
    q = hand.random_q(3, gen).requires_grad_(True)
    t = torch.randn(3, 3, dtype=torch.float64, generator=gen).requires_grad_(True)
    r6 = torch.randn(3, 6, dtype=torch.float64, generator=gen).requires_grad_(True)
    rot = rotation_6d_to_matrix(r6.detach()).requires_grad_(True)
    w_pts = torch.randn(3, 16, 64, 3, dtype=torch.float64, generator=gen)
    w_tf = torch.randn(3, 23, 4, 4, dtype=torch.float64, generator=gen)
    cases = {
        "points/6d": (
            lambda a: hand.fk.points(q, hand.surface_points_local, hand.touch_link_index, t, r6, analytic_grad=a),
            w_pts,
            (q, t, r6),
        ),
        "transforms/matrix": (lambda a: hand.fk(q, t, rot, analytic_grad=a), w_tf, (q, t, rot)),
        "transforms/q only": (lambda a: hand.fk(q, analytic_grad=a), w_tf, (q,)),
    }
    for name, (fn, weight, inputs) in cases.items():
        fast = torch.autograd.grad((fn(True) * weight).sum(), inputs)
        slow = torch.autograd.grad((fn(False) * weight).sum(), inputs)
        for a, b in zip(fast, slow):
            assert (a - b).abs().max() < 1e-10, name
            assert b.abs().max() > 1e-3, name  # a real gradient
    assert torch.autograd.gradcheck(lambda x: hand.fingertips(x, t.detach(), r6.detach()), (q,))


def test_rotation_6d():
    import pytorch_kinematics as pk

    d6 = torch.randn(10, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(5)).requires_grad_(True)
    rot = rotation_6d_to_matrix(d6)
    np.testing.assert_allclose(rot.detach(), pk.rotation_6d_to_matrix(d6.detach()), atol=1e-14)
    eye = np.broadcast_to(np.eye(3), (10, 3, 3))
    np.testing.assert_allclose(rot.detach() @ rot.detach().transpose(-1, -2), eye, atol=1e-14)
    np.testing.assert_allclose(torch.linalg.det(rot.detach()), 1.0, atol=1e-14)
    np.testing.assert_allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(rot.detach())), rot.detach(), atol=1e-14)
    assert torch.autograd.gradcheck(rotation_6d_to_matrix, (d6,))


def test_fixed_links_and_anchors():
    """A tree with a fixed body and an off-origin hinge anchor, against MuJoCo."""
    xml = """<mujoco><worldbody><body name="a">
      <body name="b" pos="0.1 0 0" quat="0.9238795 0 0.3826834 0"><joint name="j1" axis="0 0 1" pos="0.02 0.01 0"/>
        <body name="c" pos="0 0.2 0"><body name="d" pos="0 0 0.05" euler="0.3 0.2 0.1">
          <joint name="j2" axis="1 1 0" pos="0 0 0.01"/><geom size="0.01"/></body></body>
        <geom size="0.01"/></body></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    fk = ForwardKinematics(tree_from_mjmodel(m, "a"), dtype=torch.float64)
    assert fk.link_names == ("a", "b", "c", "d") and fk.tree.link_joint == (-1, 0, -1, 1)
    q = torch.tensor([[0.7, -1.1], [-0.3, 0.4]], dtype=torch.float64, requires_grad=True)
    tf = fk(q)
    d = mujoco.MjData(m)
    for b in range(2):
        d.qpos[:] = q[b].detach().numpy()
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(tf[b, :, :3, 3].detach(), d.xpos[1:], atol=1e-14)
        np.testing.assert_allclose(tf[b, :, :3, :3].detach(), d.xmat[1:].reshape(-1, 3, 3), atol=1e-14)
    fast = torch.autograd.grad(tf.square().sum(), q)[0]
    slow = torch.autograd.grad(fk(q, analytic_grad=False).square().sum(), q)[0]
    np.testing.assert_allclose(fast, slow, atol=1e-12)


def test_forward_pass_records_no_autograd_graph():
    """What keeps a step cheap, checked structurally (speed itself is `ccfg bench fk`'s job): the surface
    points come out of ONE analytic autograd node whose inputs are the leaves (joints, translation) and
    the 6-D rotation's own analytic node, not a graph of per-link matmuls."""
    hand = ShadowHand(n_surface_points=64)
    q = hand.random_q(8).requires_grad_(True)
    t = torch.zeros(8, 3, requires_grad=True)
    r6 = matrix_to_rotation_6d(torch.eye(3).expand(8, 3, 3)).clone().requires_grad_(True)
    out = hand.surface_points(q, t, r6)
    assert type(out.grad_fn).__name__ == "_AnalyticFKBackward"
    inputs = [type(f).__name__ for f, _ in out.grad_fn.next_functions if f is not None]
    assert sorted(inputs) == ["AccumulateGrad", "AccumulateGrad", "_Rotation6dBackward"]
