"""The wrench (force-closure) and pinch terms: a tetrahedral grasp of a sphere against a one-sided one,
the precision pinch, the fused energy's analytic gradient against autograd of the reference terms, and
the normal tips the optimiser differentiates the hand normals through."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccfg.kg import touch_code as tc
from ccfg.synthesis import losses as L
from ccfg.synthesis.object_model import ObjectModel
from ccfg.synthesis.optimizer import pinch_rows, pinch_weights

RADIUS = 0.03
#: Four contacts of four fingers (one unit push each): thumb, index, middle and ring pads.
LINKS = [tc.HAND_PARTS.index(p) for p in ("thumb.distal", "index.distal", "middle.distal", "ring.distal")]
ONLY_WRENCH = L.EnergyWeights(attraction=0.0, repulsion=0.0, penetration=0.0, self_collision=0.0,
                              support_plane=0.0, wrench=1.0, pinch=1.0)


def _sphere(codes_bits: list[int]) -> ObjectModel:
    """A 3 cm sphere at the origin (outward normals) whose every sample carries ``codes_bits``."""
    i = np.arange(800) + 0.5
    phi, theta = np.arccos(1 - 2 * i / 800), np.pi * (1 + 5**0.5) * i
    d = np.stack((np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)), 1)
    code = sum(1 << b for b in codes_bits)
    return ObjectModel.from_points(d * RADIUS, d, np.full(len(d), code), n_points=None)


def _layout(p: int) -> L.HandLayout:
    """A bare layout of ``p`` points per link and one small sphere (the scene gives world points directly)."""
    radius = torch.cat((torch.zeros(16 * p), torch.tensor([0.001])))
    return L.HandLayout(torch.zeros(16 * p + 1, 3), torch.zeros(16 * p + 1, dtype=torch.long), radius, p,
                        torch.zeros(0, 2, dtype=torch.long), torch.zeros(16 * p, 3))


def _world(pts: torch.Tensor) -> torch.Tensor:
    """``[B, 16 P + 1, 3]``: link points ``[B, 16, P, 3]`` and the layout's sphere, far away."""
    return torch.cat((pts.reshape(pts.shape[0], -1, 3), torch.tensor([[[0.0, 0.0, 1.0]]]).expand(pts.shape[0], 1, 3)),
                     1)


def _scene(directions: np.ndarray, links: list[int] = LINKS) -> tuple[torch.Tensor, torch.Tensor]:
    """``(points [1, 16, 1, 3], normals [1, 16, 1, 3])``: a contact on the sphere along each of
    ``directions`` pushing inward (the hand's outward normal points at the centre); other links far."""
    pts = torch.tensor([0.0, 0.0, 0.5]).repeat(1, 16, 1, 1)
    nrm = torch.tensor([0.0, 0.0, 1.0]).repeat(1, 16, 1, 1)
    for link, d in zip(links, directions, strict=True):
        u = torch.tensor(d / np.linalg.norm(d), dtype=torch.float32)
        pts[0, link, 0], nrm[0, link, 0] = u * RADIUS, -u
    return pts, nrm


TETRAHEDRON = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
ONE_SIDED = np.array([[1.0, 0.2, 0.2], [1, -0.2, 0.2], [1, 0.2, -0.2], [1, -0.2, -0.2]])


def _fused(obj: ObjectModel, pts: torch.Tensor, nrm: torch.Tensor, pinch: torch.Tensor | None = None,
           weights: L.EnergyWeights = ONLY_WRENCH):
    p = pts.shape[2]
    energy = L.GraspEnergy(obj.field(cell=0.002), _layout(p), weights)
    rows = energy.with_pinch(energy.rows(None), pinch)
    return energy.evaluate(_world(pts), rows=rows, normals=nrm.reshape(nrm.shape[0], -1, 3))


def test_a_tetrahedral_grasp_is_force_closure_and_a_one_sided_one_is_not():
    obj = _sphere(LINKS)
    tet, one = _scene(TETRAHEDRON), _scene(ONE_SIDED)
    e_tet, _ = _fused(obj, *tet)
    e_one, _ = _fused(obj, *one)
    assert e_tet["wrench"].item() == pytest.approx(0.0, abs=1e-6)
    # four unit pushes almost one way: |F| ~ 3.9 of 4, less the friction slack 0.3 * 4, over 4^2
    assert e_one["wrench"].item() > 0.4
    # the reference function agrees
    active = torch.zeros(1, 16)
    active[0, LINKS] = 1.0
    w = L.contact_weights(active)
    com, rho = obj.points.mean(0)[None], (obj.points - obj.points.mean(0)).norm(dim=-1).amax()[None]
    for (pts, nrm), fused in ((tet, e_tet), (one, e_one)):
        ref = L.wrench(pts, nrm, torch.zeros(1, 16, dtype=torch.long), w, com, rho)
        torch.testing.assert_close(ref, fused["wrench"], rtol=1e-4, atol=1e-6)


def test_contact_weights_share_one_push_per_finger():
    active = torch.zeros(1, 16)
    active[0, [0, 1, 2, 3, 15]] = 1.0  # the whole thumb, the index distal, the palm
    w = L.contact_weights(active)[0]
    torch.testing.assert_close(w[[0, 1, 2]], torch.full((3,), 1 / 3))
    assert w[3].item() == 1.0 and w[15].item() == 1.0 and w[4:15].sum().item() == 0.0


def test_pinch_is_zero_for_opposed_pads_positive_for_a_one_sided_pinch_and_needs_the_thumb():
    thumb, index_mid = tc.HAND_PARTS.index("thumb.distal"), tc.HAND_PARTS.index("index.middle")
    obj = _sphere([thumb, index_mid])
    key = pinch_rows(["key"])
    assert key is not None and key[0, thumb] == 1.0 and key[0, index_mid] == 1.0
    opposed = _scene(np.array([[1.0, 0, 0], [-1.0, 0, 0]]), [thumb, index_mid])
    same_side = _scene(np.array([[1.0, 0.3, 0], [1.0, -0.3, 0]]), [thumb, index_mid])
    assert _fused(obj, *opposed, pinch=key)[0]["pinch"].item() == pytest.approx(0.0, abs=1e-6)
    assert _fused(obj, *same_side, pinch=key)[0]["pinch"].item() > 0.3
    # no pinch rows, or a thumb the codes do not require: no pinch term
    assert _fused(obj, *same_side, pinch=None)[0]["pinch"].item() == 0.0
    no_thumb = _sphere([index_mid, tc.HAND_PARTS.index("middle.middle")])
    assert _fused(no_thumb, *same_side, pinch=key)[0]["pinch"].item() == 0.0
    assert pinch_rows(["hammer", "mug"]) is None and pinch_weights("hammer").sum() == 0
    # the tripod: three equal pushes balance 120 deg apart, not as a flat pinch
    pads = [tc.HAND_PARTS.index(p) for p in ("thumb.distal", "index.distal", "middle.distal")]
    tri = _sphere(pads)
    ang = np.radians([0.0, 120.0, 240.0])
    spread = _scene(np.stack((np.cos(ang), np.sin(ang), np.zeros(3)), 1), pads)
    flat = _scene(np.array([[1.0, 0, 0], [-1.0, 0.15, 0], [-1.0, -0.15, 0]]), pads)
    pen = pinch_rows(["pen"])
    assert _fused(tri, *spread, pinch=pen)[0]["pinch"].item() == pytest.approx(0.0, abs=1e-6)
    assert _fused(tri, *flat, pinch=pen)[0]["pinch"].item() > 0.03


def test_fused_wrench_gradient_matches_autograd_of_the_reference():
    pads = [tc.HAND_PARTS.index(p) for p in ("thumb.distal", "index.distal", "index.middle", "middle.distal", "palm")]
    obj = _sphere(pads)
    gen = torch.Generator().manual_seed(3)
    b, p = 3, 4
    pts = (torch.randn(b, 16, p, 3, generator=gen) * 0.02).double()
    nrm = torch.nn.functional.normalize(torch.randn(b, 16, p, 3, generator=gen), dim=-1).double()
    pinch = torch.stack([pinch_weights("key"), pinch_weights("pen"), torch.zeros(16)]).double()
    weights = L.EnergyWeights(attraction=0.0, repulsion=0.0, penetration=0.0, self_collision=0.0,
                              support_plane=0.0, wrench=0.7, pinch=1.3)
    energy = L.GraspEnergy(obj.field(cell=0.002), _layout(p), weights)
    rows = energy.with_pinch(energy.rows(None), pinch.float())
    terms, grad = energy.evaluate(_world(pts.float()), rows=rows, normals=nrm.float().reshape(b, -1, 3))
    assert grad is not None and grad.shape == (b, 2 * 16 * p + 1, 3)
    # reference, in float64 with autograd
    x, n = pts.clone().requires_grad_(True), nrm.clone().requires_grad_(True)
    field = obj.field(cell=0.002)
    pick = L.contact_pick(field, x.float())
    active = (field.attract_channel >= 0).double()[None].expand(b, -1)
    com = obj.points.mean(0).double()[None].expand(b, -1)
    rho = (obj.points - obj.points.mean(0)).norm(dim=-1).amax().double()[None].expand(b)
    e_w = L.wrench(x, n, pick, L.contact_weights(active), com, rho)
    e_p = L.pinch(n, pick, L.pinch_mask(pinch, active))
    torch.testing.assert_close(terms["wrench"].double(), e_w.detach(), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(terms["pinch"].double(), e_p.detach(), rtol=1e-4, atol=1e-6)
    assert e_w.min() > 0 and e_p[:2].min() > 0 and e_p[2] == 0  # the terms are exercised
    g_x, g_n = torch.autograd.grad((0.7 * e_w + 1.3 * e_p).sum(), (x, n))
    torch.testing.assert_close(grad[:, : 16 * p].double(), g_x.reshape(b, -1, 3), rtol=1e-3, atol=1e-5)
    torch.testing.assert_close(grad[:, 16 * p + 1 :].double(), g_n.reshape(b, -1, 3), rtol=1e-3, atol=1e-5)


def test_staged_offset_keeps_points_that_far_off_the_surface():
    obj = _sphere(LINKS)
    pts, nrm = _scene(TETRAHEDRON)
    pts = pts * (1 + 0.001 / RADIUS)  # 1 mm outside the sphere
    w = L.EnergyWeights()
    on = _fused(obj, pts, nrm, weights=w)[0]
    off = L.GraspEnergy(obj.field(cell=0.002), _layout(1), w)
    staged, _ = off.evaluate(_world(pts), normals=nrm.reshape(1, -1, 3), offset=0.003)
    assert on["penetration"].item() == 0.0 and staged["penetration"].item() > 0.0  # within 3 mm: pushed out
    assert staged["attraction"].item() <= on["attraction"].item()  # and the attraction forgives it


def test_normal_tips_give_the_hands_normals_and_their_gradient():
    from ccfg.synthesis.hand.shadow_hand import ShadowHand

    hand = ShadowHand()
    layout = L.HandLayout.from_hand(hand)
    gen = torch.Generator().manual_seed(0)
    q = hand.random_q(2, generator=gen)
    pts_n, link_n = layout.with_normal_tips()
    world, nrm = layout.normals_from(hand.points(q, pts_n, link_n))
    _, ref_n = hand.surface_points(q, with_normals=True)
    p = layout.n_per_link
    torch.testing.assert_close(nrm.reshape(2, 16, p, 3)[:, :15], ref_n[:, :15, :p], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(nrm.norm(dim=-1), torch.ones(2, 16 * p), atol=1e-5, rtol=1e-5)
    # a linear function of (points, normals): the chain through the tips equals autograd through the normals
    a = torch.randn(2, world.shape[1], 3, generator=gen)
    c = torch.randn(2, 16 * p, 3, generator=gen)
    q_ = q.clone().requires_grad_(True)
    w_all = hand.points(q_, pts_n, link_n)
    w_, n_ = layout.normals_from(w_all)
    (g_ref,) = torch.autograd.grad((a * w_).sum() + (c * n_).sum(), q_)
    q2 = q.clone().requires_grad_(True)
    w_all2 = hand.points(q2, pts_n, link_n)
    (g_tip,) = torch.autograd.grad(w_all2, q2, layout.tip_grad(torch.cat((a, c), 1)))
    torch.testing.assert_close(g_tip, g_ref, atol=1e-4, rtol=1e-4)


def test_normal_tips_on_some_links_only():
    from ccfg.synthesis.hand.shadow_hand import ShadowHand

    hand = ShadowHand()
    layout = L.HandLayout.from_hand(hand)
    p = layout.n_per_link
    links = torch.zeros(16, dtype=torch.bool)
    links[[0, 4, 15]] = True
    q = hand.random_q(2, generator=torch.Generator().manual_seed(1))
    all_pts, all_link = layout.with_normal_tips()
    _, ref = layout.normals_from(hand.points(q, all_pts, all_link))
    pts, link = layout.with_normal_tips(links)
    assert pts.shape[0] == layout.points_local.shape[0] + 3 * p
    _, nrm = layout.normals_from(hand.points(q, pts, link), links)
    mask = links.repeat_interleave(p)
    torch.testing.assert_close(nrm[:, mask], ref[:, mask], atol=1e-6, rtol=1e-6)
    assert nrm[:, ~mask].abs().sum() == 0
    gen = torch.Generator().manual_seed(2)
    a = torch.randn(2, layout.points_local.shape[0], 3, generator=gen)
    c = torch.randn(2, 16 * p, 3, generator=gen) * mask[None, :, None]
    q_ = q.clone().requires_grad_(True)
    w_, n_ = layout.normals_from(hand.points(q_, pts, link), links)
    (g_ref,) = torch.autograd.grad((a * w_).sum() + (c * n_).sum(), q_)
    q2 = q.clone().requires_grad_(True)
    (g_tip,) = torch.autograd.grad(hand.points(q2, pts, link), q2, layout.tip_grad(torch.cat((a, c), 1), links))
    torch.testing.assert_close(g_tip, g_ref, atol=1e-4, rtol=1e-4)
