"""The optimiser with the wrench and pinch terms on: the staged contact offset's schedule, and that the
terms lower what they measure on a generated key (lateral pinch) while the contact criterion holds."""

from __future__ import annotations

import pytest
import torch

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.losses import EnergyWeights
from ccfg.synthesis.object_model import ObjectModel
from ccfg.synthesis.optimizer import GraspOptimizer, OptimizerConfig, OptimRows, pinch_rows
from ccfg.synthesis.pregrasp import pregrasp_q


def test_staged_offset_falls_to_zero_before_the_end():
    cfg = OptimizerConfig(steps2=100, contact_offset_m=0.002, contact_offset_until=0.5)
    assert cfg.offset_at(0) == pytest.approx(0.002)
    assert cfg.offset_at(25) == pytest.approx(0.001)
    assert cfg.offset_at(50) == 0.0 and cfg.offset_at(99) == 0.0
    assert OptimizerConfig().offset_at(0) == 0.0


@pytest.fixture(scope="module")
def key_scene():
    hand = ShadowHand()
    lm = generate("key", 0).mesh
    cat = default_ontology().categories["key"]
    model = ObjectModel.from_mesh(lm, [cat.part(n).touch_code for n in lm.part_names])
    return hand, model


def _run(hand, model, weights: EnergyWeights, k: int = 4):
    cfg = OptimizerConfig(weights=weights, steps1=40, steps2=80)
    opt = GraspOptimizer(hand, model, cfg)
    q = pregrasp_q(hand, "key")[None].expand(k, -1)
    res = opt.run(OptimRows(q, [0, 1, 2, 3][:k], pinch=pinch_rows(["key"] * k)))
    return res, opt.evaluate(res.q, res.rotation, res.translation)


def test_wrench_and_pinch_terms_lower_what_they_measure(key_scene):
    hand, model = key_scene
    base, ev_base = _run(hand, model, EnergyWeights())
    on, ev_on = _run(hand, model, EnergyWeights(wrench=1.0, pinch=1.0))
    # both are reported either way (measured at the final pose with the hand's normals)
    assert torch.isfinite(base.terms["wrench"]).all() and torch.isfinite(base.terms["pinch"]).all()
    assert base.terms["pinch"].sum() > 0  # the key's thumb and index are required: the term is active
    assert on.terms["pinch"].mean() < base.terms["pinch"].mean()
    assert on.terms["wrench"].mean() <= base.terms["wrench"].mean() + 1e-3
    # the contact criterion is not given up for it
    assert ev_on.contact_ok.sum() >= ev_base.contact_ok.sum() - 1
