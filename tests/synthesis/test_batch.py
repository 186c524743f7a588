"""Several objects in one optimiser batch: synthesize_many() gives each request what it gets alone
(different objects, k, seeds, a support plane on one request only), prepare() + synthesize_prepared()
(the service's batching path) the same, the batched energy and its analytic gradient against the
reference terms, and synthesize() unchanged from before batching."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis import losses as L
from ccfg.synthesis.grasp import Grasp
from ccfg.synthesis.object_model import FieldStack, ObjectModel
from ccfg.synthesis.options import GraspOptions
from ccfg.synthesis.synthesize import (
    GraspTarget,
    SynthesisRequest,
    default_hand,
    object_model,
    prepare,
    synthesize,
    synthesize_many,
    synthesize_prepared,
)

STEPS = (5, 10)
#: A request's grasps alone and in a batch agree to this (rad, m); measured: exactly equal.
TOL = 1e-5
GOLDEN = Path(__file__).parent / "data" / "synthesize_golden.json"


@functools.cache
def _catalog(category: str, seed: int = 0) -> tuple[ObjectModel, str, float]:
    """``(object model in the canonical frame, grasp type, lowest z)`` of a generated catalog shape."""
    cat = default_ontology().categories[category]
    lm = generate(category, seed).mesh
    obj = object_model(lm, [cat.part(n).touch_code for n in lm.part_names], frame="canonical")
    return obj, cat.grasp_type, float(lm.mesh.vertices[:, 2].min())


@pytest.fixture(scope="module")
def objects() -> dict[str, tuple[ObjectModel, str, float]]:
    return {c: _catalog(c) for c in ("hammer", "mug", "drill")}


def _same(a: list[Grasp], b: list[Grasp], tol: float = TOL) -> None:
    assert len(a) == len(b)
    for ga, gb in zip(a, b, strict=True):
        assert ga.rank == gb.rank and ga.success == gb.success
        assert ga.rotation_candidate.index == gb.rotation_candidate.index
        np.testing.assert_allclose(ga.joint_positions, gb.joint_positions, atol=tol, rtol=0)
        np.testing.assert_allclose(ga.palm_matrix(), gb.palm_matrix(), atol=tol, rtol=0)
        assert ga.energy["total"] == pytest.approx(gb.energy["total"], rel=1e-4, abs=1e-6)
        assert ga.touch_satisfaction == pytest.approx(gb.touch_satisfaction)


@pytest.fixture(scope="module")
def requests(objects) -> list[SynthesisRequest]:
    """Different objects, k and seeds; a support plane on the mug only; the hammer twice (once
    resting on a plane), so that one object with and without a plane shares a batch."""
    (hammer, ht, _), (mug, mt, mz), (drill, dt, _) = objects["hammer"], objects["mug"], objects["drill"]

    def req(obj: ObjectModel, grasp_type: str, **options) -> SynthesisRequest:
        return SynthesisRequest(GraspTarget(obj=obj, grasp_type=grasp_type),
                                GraspOptions(steps=STEPS, rotation_prior="none", **options))

    return [
        req(hammer, ht, k=3, seed=0),
        req(mug, mt, k=1, seed=5, support_plane_z=mz),
        req(drill, dt, k=2, seed=1),
        req(hammer, ht, k=2, seed=4, support_plane_z=objects["hammer"][2]),
    ]


@pytest.fixture(scope="module")
def batched(requests) -> list[list[Grasp]]:
    return synthesize_many(requests)


def test_a_batch_gives_each_request_what_it_gets_alone(requests, batched):
    assert [len(g) for g in batched] == [3, 1, 2, 2]  # k per request
    for req, got in zip(requests, batched, strict=True):
        alone = synthesize(req.target, req.options)
        _same(alone, got)
        assert all(g.timings["batch_requests"] == 4 for g in got)
        assert "batch_requests" not in alone[0].timings
    # the plane acts on the requests that have one only
    assert all(g.energy_terms["support_plane"] == 0.0 for g in batched[0] + batched[2])


def test_batch_order_and_company_do_not_matter(requests, batched):
    """The same request with other company, in another place, gives the same grasps."""
    again = synthesize_many([requests[2], requests[0]])
    _same(again[0], batched[2])
    _same(again[1], batched[0])


def test_prepared_requests_run_together_as_each_alone(requests, batched):
    """The service's path: prepare() each request as it arrives, then one synthesize_prepared() call."""
    prepared = [prepare(r) for r in requests[1:3]]
    assert sorted(prepared[1].candidates) == sorted(g.rotation_candidate.index for g in batched[2])
    together = synthesize_prepared(prepared)
    _same(together[0], batched[1])
    _same(together[1], batched[2])
    with pytest.raises(ValueError, match="grasp_type"):  # input errors raise in prepare, before any optimisation
        prepare(SynthesisRequest(GraspTarget(obj=requests[0].target.obj, grasp_type="")))


#: Across CPUs the outcome, not the bits (the golden outputs were saved on an Intel AVX-512 machine; on
#: an AMD EPYC one five of six cases agree to 2e-6, the sixth's last-bit differences grow over 15
#: optimiser steps to 0.09 rad on one little-finger joint): same success and candidate, joints within
#: 0.15 rad, palm position within 1 mm and rotation entries within 1e-3, energy within 0.1 %.
CROSS_MACHINE_TOL = {"joint_rad": 0.15, "position_m": 1e-3, "rotation": 1e-3, "energy_rel": 1e-3}


def test_synthesize_unchanged_by_batching():
    """synthesize() against outputs saved from the code before synthesize_many: the same outcome on any
    machine (bit-identical on the machine that saved them; see :data:`CROSS_MACHINE_TOL`). The outputs
    predate the grasp-type criteria: ``success="contact"`` is that synthesiser, kept selectable."""
    golden = json.loads(GOLDEN.read_text())
    for case in golden["cases"]:
        obj, grasp_type, z = _catalog(case["category"], case["shape_seed"])
        got = synthesize(GraspTarget(obj=obj, grasp_type=grasp_type, frame="canonical"),
                         GraspOptions(k=case["k"], seed=case["seed"], support_plane_z=z if case["plane"] else None,
                                      steps=STEPS, success="contact", rotation_prior="none"))
        assert len(got) == len(case["grasps"])
        for g, ref in zip(got, case["grasps"], strict=True):
            assert g.success == ref["success"] and g.rotation_candidate.index == ref["candidate"]
            tol = CROSS_MACHINE_TOL
            np.testing.assert_allclose(g.joint_positions, ref["joint_positions"], atol=tol["joint_rad"], rtol=0)
            m, m_ref = np.asarray(g.palm_pose.matrix), np.asarray(ref["palm_matrix"])
            np.testing.assert_allclose(m[:3, 3], m_ref[:3, 3], atol=tol["position_m"], rtol=0)
            np.testing.assert_allclose(m[:3, :3], m_ref[:3, :3], atol=tol["rotation"], rtol=0)
            assert g.energy["total"] == pytest.approx(ref["energy_total"], rel=tol["energy_rel"])


def test_batched_energy_matches_the_reference_terms_per_row(objects):
    """A GraspEnergy over two objects (a plane on the first only), rows interleaved: every row's terms
    and analytic gradient equal the reference terms (autograd) of its own object, and the
    one-object energy's row."""
    hand = default_hand()
    layout = L.HandLayout.from_hand(hand)
    drill, hammer = objects["drill"][0], objects["hammer"][0]
    fields = [drill.field(), hammer.field()]
    plane = (torch.tensor([0.0, 0.0, 1.0]), -0.02)
    energy = L.GraspEnergy(fields, layout, plane=[plane, None])
    singles = [L.GraspEnergy(fields[0], layout, plane=plane), L.GraspEnergy(fields[1], layout)]
    obj = torch.tensor([0, 1, 1, 0, 1, 0])
    gen = torch.Generator().manual_seed(0)
    n = len(obj)
    q = hand.random_q(n, generator=gen)
    rot = torch.linalg.qr(torch.randn(n, 3, 3, generator=gen))[0]
    rot = rot * torch.det(rot)[:, None, None]
    trans = torch.randn(n, 3, generator=gen) * 0.05
    with torch.no_grad():
        world = hand.points(q, layout.points_local, layout.link, trans, rot)
    rows = energy.rows(obj)
    terms, grad = energy.evaluate(world, rows=rows)
    w = energy.weights
    for b in range(n):
        o = int(obj[b])
        f, pl = fields[o], (plane if o == 0 else None)
        x = world[b : b + 1].clone().requires_grad_(True)
        surf, spheres = layout.split(x)
        ref = {
            "attraction": L.attraction(f, surf, scale=w.attraction_scale)[0],
            "repulsion": L.repulsion(f, surf),
            "penetration": L.penetration(f, x, layout.radius, scale=w.penetration_scale)[0],
            "self_collision": L.self_collision(spheres, layout.radius[layout.n_surface:], layout.pairs),
            "support_plane": L.support_plane(x, *pl, layout.radius) if pl else x.new_zeros(1),
        }
        for name, value in ref.items():
            torch.testing.assert_close(terms[name][b : b + 1], value.detach(), rtol=1e-4, atol=1e-6, msg=name)
        total = sum(getattr(w, k) * v for k, v in ref.items())
        (g_ref,) = torch.autograd.grad(total.sum(), x)
        torch.testing.assert_close(grad[b : b + 1], g_ref, rtol=1e-3, atol=1e-4)
        one_terms, one_grad = singles[o].evaluate(world[b : b + 1])
        for name in L.TERMS:
            assert torch.equal(terms[name][b : b + 1], one_terms[name]), name
        assert torch.equal(grad[b : b + 1], one_grad)
    assert terms["support_plane"][obj == 1].eq(0).all() and terms["support_plane"][obj == 0].sum() > 0
    for name in ("attraction", "repulsion", "penetration", "self_collision"):
        assert terms[name].sum() > 0, name  # every term is exercised
    y = world.clone().requires_grad_(True)
    (g_auto,) = torch.autograd.grad(energy(y, rows=rows).sum(), y)  # the autograd wrapper, batched
    torch.testing.assert_close(g_auto, grad)
    with pytest.raises(ValueError, match="object index"):
        energy.evaluate(world)


def test_field_stack_looks_up_each_rows_own_object(objects):
    hammer, mug = objects["hammer"][0], objects["mug"][0]
    fields = [hammer.field(), mug.field(), hammer.field()]
    stack = FieldStack.of(fields)
    assert stack.points.shape[0] == hammer.n_points + mug.n_points  # the hammer's buffers once
    x = torch.randn(3, 50, 3, generator=torch.Generator().manual_seed(0)) * 0.05
    idx = stack.nearest(x, torch.tensor([0, 1, 2]))
    for b, f in enumerate(fields):
        assert torch.equal(stack.points[idx[b]], f.points[f.nearest(x[b])])


def test_a_multi_object_optimiser_needs_each_rows_object(objects):
    from ccfg.synthesis.optimizer import GraspOptimizer, OptimRows

    hammer, mug = objects["hammer"][0], objects["mug"][0]
    opt = GraspOptimizer(default_hand(), [hammer, mug])
    q = torch.zeros(2, 22)
    with pytest.raises(ValueError, match="object index"):
        opt.run(OptimRows(q, [0, 1]))
    with pytest.raises(ValueError, match="seeds"):
        opt.run(OptimRows(q, [0, 1], obj=[0, 1]), seed=[0, 1, 2])
    with pytest.raises(ValueError, match="support planes"):
        GraspOptimizer(default_hand(), [hammer, mug], plane=[None])
