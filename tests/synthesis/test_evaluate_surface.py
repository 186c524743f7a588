"""``GraspOptimizer.evaluate`` hands back the surface points and normals of one FK pass: bit for bit what
``hand.surface_points(..., with_normals=True)`` gives on any subset of rows (what ``_assess`` computed
before), while its measured figures stay those of the plain surface points."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.object_model import ObjectModel
from ccfg.synthesis.optimizer import GraspOptimizer

FIGURES = ("link_distance", "clear_distance", "penetration", "contact_ok", "success", "touch_satisfaction")


@pytest.fixture(scope="module")
def hand() -> ShadowHand:
    return ShadowHand()


def _model(category: str) -> ObjectModel:
    lm = generate(category, 0).mesh
    cat = default_ontology().categories[category]
    return ObjectModel.from_mesh(lm, [cat.part(n).touch_code for n in lm.part_names])


@pytest.fixture(scope="module")
def models() -> list[ObjectModel]:
    return [_model("hammer"), _model("mug")]


def _poses(hand: ShadowHand, b: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(3)
    q = hand.random_q(b, gen)
    rot = torch.as_tensor(Rotation.random(b, random_state=1).as_matrix(), dtype=torch.float32)
    trans = 0.08 * torch.randn(b, 3, generator=gen)
    return q, rot, trans


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))


def test_points_and_normals_are_those_of_the_normals_pass_on_any_rows(hand, models):
    q, rot, trans = _poses(hand, 6)
    ev = GraspOptimizer(hand, models[0]).evaluate(q, rot, trans)
    assert ev.surface_points is not None and ev.surface_normals is not None
    assert ev.surface_points.shape == ev.surface_normals.shape == (6, 16, hand.surface_points_local.shape[1], 3)
    idx = torch.tensor([1, 4, 5])
    with torch.no_grad():
        pts, nrm = hand.surface_points(q[idx], trans[idx], rot[idx], with_normals=True)
    assert np.array_equal(ev.surface_points[idx.numpy()], pts.double().numpy())
    assert np.array_equal(ev.surface_normals[idx.numpy()], nrm.double().numpy())
    np.testing.assert_allclose(np.linalg.norm(ev.surface_normals, axis=-1), 1.0, atol=1e-5)


def test_measured_figures_are_those_of_the_plain_surface_points(hand, models):
    q, rot, trans = _poses(hand, 6)
    opt = GraspOptimizer(hand, models[0])
    ev = opt.evaluate(q, rot, trans)
    with torch.no_grad():
        surf = hand.surface_points(q, trans, rot).numpy().astype(np.float64)
        spheres = hand.sphere_points(q, trans, rot).numpy().astype(np.float64)
    ref = opt._measure(models[0], surf, spheres)
    assert ref.surface_points is None
    for name in FIGURES:
        assert _same(getattr(ev, name), getattr(ref, name)), name


def test_several_objects_keep_every_rows_points_and_figures(hand, models):
    q, rot, trans = _poses(hand, 6)
    obj = torch.tensor([0, 1, 0, 1, 1, 0])
    opt = GraspOptimizer(hand, models)
    ev = opt.evaluate(q, rot, trans, obj)
    with torch.no_grad():
        pts, nrm = hand.surface_points(q, trans, rot, with_normals=True)
        surf = hand.surface_points(q, trans, rot).numpy().astype(np.float64)  # the plain GEMM's batch size matters
        spheres = hand.sphere_points(q, trans, rot).numpy().astype(np.float64)
    assert np.array_equal(ev.surface_points, pts.double().numpy())
    assert np.array_equal(ev.surface_normals, nrm.double().numpy())
    for o, model in enumerate(models):
        rows = (obj == o).nonzero()[:, 0].numpy()
        ref = opt._measure(model, surf[rows], spheres[rows])
        for name in FIGURES:
            assert _same(getattr(ev, name)[rows], getattr(ref, name)), (o, name)
