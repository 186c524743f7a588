"""The two-stage optimiser: its hand-written gradients, candidate scoring, and that it lowers the
energy and meets the contact criterion on a generated hammer."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.object_model import ObjectModel
from ccfg.synthesis.optimizer import GraspOptimizer, OptimizerConfig, OptimRows
from ccfg.synthesis.rotation import so3_exp


def pregrasp(hand: ShadowHand, grasp_type: str) -> torch.Tensor:
    """The grasp type's pre-grasp, or (before ``ccfg.synthesis.pregrasp`` exists) a slightly flexed
    open hand with the thumb turned toward the fingers."""
    try:
        from ccfg.synthesis.pregrasp import pregrasp_q
    except ImportError:
        q = torch.zeros(1, hand.n_joints)
        for name, v in {"J2": 0.5, "J1": 0.6}.items():
            for f in ("FF", "MF", "RF", "LF"):
                q[0, hand.joint_names.index(f"robot0:{f}{name}")] = v
        for name, v in {"THJ4": 0.6, "THJ3": 1.0, "THJ1": 0.2}.items():
            q[0, hand.joint_names.index(f"robot0:{name}")] = v
        return hand.tie_coupled(q)[0]
    return pregrasp_q(hand, grasp_type)


@pytest.fixture(scope="module")
def hand() -> ShadowHand:
    return ShadowHand()


@pytest.fixture(scope="module")
def hammer():
    lm = generate("hammer", 0).mesh
    cat = default_ontology().categories["hammer"]
    return ObjectModel.from_mesh(lm, [cat.part(n).touch_code for n in lm.part_names])


def test_so3_exp_matches_scipy():
    w = torch.tensor([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [0.0, 2.5, 0.0], [1e-7, 0.0, 0.0]])
    expected = Rotation.from_rotvec(w.double().numpy()).as_matrix()
    np.testing.assert_allclose(so3_exp(w).numpy(), expected, atol=1e-6)


def test_hand_written_pose_and_joint_gradients_match_autograd(hand, hammer):
    opt = GraspOptimizer(hand, hammer)
    gen = torch.Generator().manual_seed(1)
    rot = torch.as_tensor(Rotation.random(3, random_state=0).as_matrix(), dtype=torch.float32)
    a = torch.randn(3, 3, 3, generator=gen)
    w = torch.zeros(3, 3, requires_grad=True)
    e = (a * torch.bmm(rot, so3_exp(w))).sum()  # E(R exp(w)) with dE/dR = a
    (g_w,) = torch.autograd.grad(e, w)
    torch.testing.assert_close(opt._rotation_grad(rot, a), g_w, atol=1e-5, rtol=1e-5)

    u = torch.rand(3, 18, generator=gen).requires_grad_(True)
    u.data[0, :] = 0.999  # followers clamped at their limits there
    c = torch.randn(3, 22, generator=gen)
    q = opt._q(u)
    (g_u,) = torch.autograd.grad((c * q).sum(), u)
    torch.testing.assert_close(opt._free_grad(c, q.detach()), g_u, atol=1e-5, rtol=1e-5)


def test_candidate_scores_are_finite_and_penalise_reaching_through_the_head(hand, hammer):
    opt = GraspOptimizer(hand, hammer)
    scores = opt.score_candidates(pregrasp(hand, "hammer"))
    assert scores.shape == (24,) and torch.isfinite(scores).all()
    torch.testing.assert_close(opt.score_candidates(pregrasp(hand, "hammer")), scores)
    # the head (touched by nothing) is at +z: every approach from +z reaches the handle through it
    from_top = [k for k in range(24) if k // 4 == 2]
    assert scores[from_top].min() > 1.5 * scores.min()


def test_optimizer_lowers_energy_and_meets_the_contact_criterion(hand, hammer):
    opt = GraspOptimizer(hand, hammer, OptimizerConfig(steps1=50, steps2=100))
    order = torch.argsort(opt.score_candidates(pregrasp(hand, "hammer")))[:3].tolist()
    q0 = pregrasp(hand, "hammer")[None].expand(3, -1)
    res = opt.run(OptimRows(q0, order), seed=0, record=True)
    first, last = res.history[0], res.history[-1]
    assert (last < 0.5 * first).all()
    ev = opt.evaluate(res.q, res.rotation, res.translation)
    assert ev.contact_ok.any() and ev.success.any()
    best = int(np.argmin(np.where(ev.success, res.energy.numpy(), np.inf)))
    required = hammer.required.numpy()
    assert (ev.link_distance[best][required] <= 0.01).all()
    assert ev.penetration[best] <= 0.005
    # joints exactly inside the limits and the tendon bands
    assert (res.q >= hand.lower).all() and (res.q <= hand.upper).all()
    assert hand.coupling_violation(res.q).max() <= 1e-6
    # same seed, same result
    again = opt.run(OptimRows(q0, order), seed=0)
    torch.testing.assert_close(again.q, res.q)
    torch.testing.assert_close(again.translation, res.translation)
