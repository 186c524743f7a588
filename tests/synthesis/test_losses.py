"""Grasp energy terms: directions of every gradient on a tiny scene, the repulsion band, the
nearest-sample field, and the fused energy against the reference terms."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from ccfg.kg import touch_code as tc
from ccfg.synthesis import losses as L
from ccfg.synthesis.object_model import ObjectModel

INDEX_DISTAL, MIDDLE_DISTAL = tc.HAND_PARTS.index("index.distal"), tc.HAND_PARTS.index("middle.distal")


@pytest.fixture(scope="module")
def patch() -> ObjectModel:
    """An open 10 cm square patch in z = 0, normals +z: part A (x < 0) is for the index distal,
    part B (x >= 0) is touched by nothing. Open on purpose: the inside test needs no closed surface."""
    g = np.linspace(-0.05, 0.05, 41)
    x, y = np.meshgrid(g, g, indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    normals = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    codes = np.where(pts[:, 0] < 0, 1 << INDEX_DISTAL, 0)
    return ObjectModel.from_points(pts, normals, codes, n_points=None)


@pytest.fixture(scope="module")
def field(patch):
    """A fine (2 mm) field, so that the look-ups of the tiny scene are nearly exact."""
    return patch.field(cell=0.002)


def _links(point, link=INDEX_DISTAL, far=(0.0, 0.0, 0.5)) -> torch.Tensor:
    """``[1, 16, 1, 3]`` link points: ``link`` at ``point``, every other link far away."""
    out = torch.tensor(far, dtype=torch.float32).repeat(1, 16, 1, 1)
    out[0, link, 0] = torch.tensor(point, dtype=torch.float32)
    return out.requires_grad_(True)


def _grad(value: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    (g,) = torch.autograd.grad(value.sum(), x)
    return g


def test_attraction_pulls_the_link_to_its_part(field):
    near, far_ = _links((-0.03, 0.0, 0.01)), _links((-0.03, 0.0, 0.03))
    e_near, d_near = L.attraction(field, near)
    e_far, _ = L.attraction(field, far_)
    assert e_near.item() < e_far.item()
    assert d_near[0, INDEX_DISTAL].item() == pytest.approx(0.01 - field.spacing, abs=1e-3)
    assert d_near[0, MIDDLE_DISTAL].item() == 0.0  # not required: no distance, no energy
    g = _grad(e_near, near)[0, INDEX_DISTAL, 0]
    assert g[2] > 0 and abs(g[2]) > 5 * abs(g[:2]).max()  # descent moves it down onto part A
    # above the forbidden part B the pull is sideways, toward part A (-x)
    side = _links((0.03, 0.0, 0.002))
    assert _grad(L.attraction(field, side)[0], side)[0, INDEX_DISTAL, 0, 0] > 0


def test_repulsion_pushes_away_from_forbidden_points_but_not_at_the_seam(patch, field):
    above_b = _links((0.03, 0.0, 0.004))
    r = L.repulsion(field, above_b)
    assert r.item() == pytest.approx(0.006, abs=1e-3)  # margin 1 cm - 4 mm (other links far)
    assert L.repulsion(field, _links((0.03, 0.0, 0.008))).item() < r.item()
    assert _grad(r, above_b)[0, INDEX_DISTAL, 0, 2] < 0  # descent lifts it
    # at the seam: part B points within 1 cm of part A are not in the index's repulsion set ...
    # (part A's last samples are at x = -2.5 mm, so B's samples up to x = 7.5 mm are exempt)
    seam = _links((-0.001, 0.0, 0.004))
    assert L.repulsion(field, seam).item() == 0.0
    # ... but they are in the middle finger's (required nowhere: the whole object repels it)
    assert L.repulsion(field, _links((-0.001, 0.0, 0.004), link=MIDDLE_DISTAL)).item() > 0
    _, repel = patch.masks()
    x = patch.points[:, 0]
    assert not repel[INDEX_DISTAL][x < 0.007].any()
    assert repel[INDEX_DISTAL][x > 0.0085].all()
    assert repel[MIDDLE_DISTAL].all()


def test_penetration_grows_with_depth_and_pushes_out(field):
    shallow = torch.tensor([[[0.01, 0.01, -0.003]]], requires_grad=True)
    deep = torch.tensor([[[0.01, 0.01, -0.006]]], requires_grad=True)
    e_s, depth_s = L.penetration(field, shallow)
    e_d, _ = L.penetration(field, deep)
    assert depth_s.item() == pytest.approx(0.003, abs=1e-5)
    assert e_d.item() > e_s.item() > 0
    assert _grad(e_s, shallow)[0, 0, 2] < 0  # descent moves it out along the normal
    outside = torch.tensor([[[0.01, 0.01, 0.002]]])
    assert L.penetration(field, outside)[0].item() == 0.0
    # a sphere of radius 1 cm whose centre is 4 mm above the surface is 6 mm in
    centre = torch.tensor([[[0.01, 0.01, 0.004]]], requires_grad=True)
    e_c, depth_c = L.penetration(field, centre, torch.tensor([0.01]))
    assert depth_c.item() == pytest.approx(0.006, abs=1e-4)
    assert _grad(e_c, centre)[0, 0, 2] < 0


def test_self_collision_joint_limits_and_support_plane_directions():
    centres = torch.tensor([[[0.0, 0.0, 0.0], [0.015, 0.0, 0.0]]], requires_grad=True)
    radii, pairs = torch.tensor([0.01, 0.01]), torch.tensor([[0, 1]])
    e = L.self_collision(centres, radii, pairs)
    assert e.item() == pytest.approx(0.005, abs=1e-6)
    g = _grad(e, centres)[0]
    assert g[0, 0] > 0 and g[1, 0] < 0  # descent moves them apart
    assert L.self_collision(torch.tensor([[[0.0, 0, 0], [0.03, 0, 0]]]), radii, pairs).item() == 0.0

    lower, upper = torch.zeros(3), torch.ones(3)
    q = torch.tensor([[1.1, 0.5, -0.2]], requires_grad=True)
    e = L.joint_limits(q, lower, upper)
    assert e.item() == pytest.approx(0.3, abs=1e-6)
    assert _grad(e, q).tolist() == [[1.0, 0.0, -1.0]]  # descent brings both back inside

    pts = torch.tensor([[[0.0, 0.0, -0.01], [0.0, 0.0, 0.02]]], requires_grad=True)
    normal = torch.tensor([0.0, 0.0, 1.0])
    e = L.support_plane(pts, normal, 0.0)
    assert e.item() == pytest.approx(0.01, abs=1e-6)
    g = _grad(e, pts)[0]
    assert g[0, 2] < 0 and g[1, 2] == 0  # only the point below the table is pushed up
    assert L.support_plane(pts, normal, 0.0, torch.tensor([0.0, 0.025])).item() == pytest.approx(0.015, abs=1e-6)


def test_nearest_field_is_close_to_the_exact_nearest_sample(patch):
    field = patch.field()  # the default (6 mm here) grid
    rng = np.random.default_rng(0)
    queries = rng.uniform([-0.06, -0.06, -0.02], [0.06, 0.06, 0.04], (500, 3)).astype(np.float32)
    idx = field.nearest(torch.from_numpy(queries)).numpy()
    found = np.linalg.norm(queries - patch.points.numpy()[idx], axis=1)
    exact, _ = cKDTree(patch.points.numpy()).query(queries)
    assert np.all(found >= exact - 1e-6)
    assert np.all(found - exact <= np.sqrt(3) * field.cell)


def test_fused_energy_matches_the_reference_terms():
    from ccfg.kg.catalog.shapes import generate
    from ccfg.kg.ontology import default_ontology
    from ccfg.synthesis.hand.shadow_hand import ShadowHand

    hand = ShadowHand()
    lm = generate("drill", 0).mesh
    cat = default_ontology().categories["drill"]
    obj = ObjectModel.from_mesh(lm, [cat.part(n).touch_code for n in lm.part_names], n_points=1024)
    field = obj.field()
    layout = L.HandLayout.from_hand(hand)
    plane = (torch.tensor([0.0, 0.0, 1.0]), 0.0)
    energy = L.GraspEnergy(field, layout, plane=plane)
    gen = torch.Generator().manual_seed(0)
    q = hand.random_q(4, generator=gen)
    rot = torch.linalg.qr(torch.randn(4, 3, 3, generator=gen))[0]
    rot = rot * torch.det(rot)[:, None, None]  # proper rotations
    trans = torch.randn(4, 3, generator=gen) * 0.05
    with torch.no_grad():
        world = hand.points(q, layout.points_local, layout.link, trans, rot)
    terms, grad = energy.evaluate(world)

    x = world.clone().requires_grad_(True)
    surf, spheres = layout.split(x)
    w = energy.weights
    ref = {
        "attraction": L.attraction(field, surf, scale=w.attraction_scale)[0],
        "repulsion": L.repulsion(field, surf),
        "penetration": L.penetration(field, x, layout.radius, scale=w.penetration_scale)[0],
        "self_collision": L.self_collision(spheres, layout.radius[layout.n_surface:], layout.pairs),
        "support_plane": L.support_plane(x, *plane, layout.radius),
    }
    for name, value in ref.items():
        torch.testing.assert_close(terms[name], value.detach(), rtol=1e-4, atol=1e-6, msg=name)
    for n in ("attraction", "repulsion", "penetration", "self_collision", "support_plane"):
        assert terms[n].sum() > 0, n  # the test exercises every term
    total = sum(getattr(w, n) * v for n, v in ref.items())
    torch.testing.assert_close(grad, _grad(total, x), rtol=1e-3, atol=1e-4)
    # the autograd wrapper hands the same gradient back
    y = world.clone().requires_grad_(True)
    torch.testing.assert_close(_grad(energy(y), y), grad)
