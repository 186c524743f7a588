"""The grasp fallback: a grasp type's default code on the largest graspable region when the touch codes
touch nothing (synthesis/fallback.py), through prepare() and synthesize()."""

from __future__ import annotations

import numpy as np
import pytest

from ccfg.kg import touch_code as tc
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.fallback import (
    FALLBACK_METHOD,
    REGION_PART,
    TYPE_REGIONS,
    apply_fallback,
    default_code,
    graspable_region,
    measure_type_regions,
)
from ccfg.synthesis.object_model import ObjectModel, ObjectModelError
from ccfg.synthesis.options import GraspOptions
from ccfg.synthesis.synthesize import GraspTarget, PointSet, SynthesisRequest, prepare, synthesize


def _cylinder(radius: float, z0: float, z1: float, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on the side of a z-axis cylinder."""
    a = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(z0, z1, n)
    nrm = np.stack([np.cos(a), np.sin(a), np.zeros(n)], 1)
    return np.stack([radius * np.cos(a), radius * np.sin(a), z], 1), nrm


def _mallet(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A 1.5 cm radius, 24 cm handle (z -0.12..0.12) with a 14 cm wide, 5 cm long drum at its +z end."""
    hp, hn = _cylinder(0.015, -0.12, 0.12, 1200, rng)
    dp, dn = _cylinder(0.07, 0.12, 0.17, 800, rng)
    return np.concatenate([hp, dp]), np.concatenate([hn, dn])


def test_default_code_is_the_bitwise_majority_of_the_seen_categories():
    assert default_code("hammer") == (tc.from_text("110,111,111,111,111,1"), 13)
    assert tc.to_text(default_code("drill")[0]) == "110,100,111,111,111,1"
    assert tc.to_text(default_code("pen")[0]) == "100,100,100,000,000,0"
    # two seen categories that disagree (pliers vs scissors): a bit of either is in half of them
    assert tc.to_text(default_code("scissors")[0]) == "110,110,110,000,000,1"
    with pytest.raises(KeyError, match="unknown grasp type"):
        default_code("spoon")


def test_region_is_a_window_of_the_handle_not_the_wide_drum():
    pts, _ = _mallet(np.random.default_rng(0))
    region = graspable_region(pts, "hammer")
    assert region.fits and not region.whole
    inside = pts[region.mask]
    handle = np.linalg.norm(inside[:, :2], axis=1) < 0.016
    assert handle.mean() > 0.9  # the handle (the drum, radius 7 cm, at most its edge)
    assert np.ptp(inside[:, 2]) == pytest.approx(TYPE_REGIONS["hammer"].length_m, abs=0.01)
    # of the windows that fit, the one nearest the centroid (z = 5.8 cm, drawn up by the drum): the highest
    # whose cross-section still fits, reaching at most 1 cm into the drum (z >= 12 cm)
    assert 0.11 < inside[:, 2].max() < 0.13
    assert graspable_region(pts, "pen").mask.sum() < region.mask.sum()  # a shorter window for a pen grasp


def test_a_small_object_is_one_window_and_a_too_wide_one_says_so():
    rng = np.random.default_rng(1)
    small, _ = _cylinder(0.02, -0.04, 0.04, 600, rng)  # 8 cm long, shorter than the hammer window
    r = graspable_region(small, "hammer")
    assert r.whole and r.fits and r.mask.all()
    wide, _ = _cylinder(0.2, -0.01, 0.01, 600, rng)  # a 40 cm disc: nothing fits a pen grasp
    r = graspable_region(wide, "pen")
    assert not r.fits and r.mask.sum() >= 16


def test_apply_fallback_codes_the_region_and_records_why():
    pts, nrm = _mallet(np.random.default_rng(0))
    model = ObjectModel.from_points(pts, nrm, np.zeros(len(pts), dtype=np.int64))
    assert model.touches_nothing and not bool(model.required.any())
    fb = apply_fallback(model, "drill")
    code = tc.from_text("110,100,111,111,111,1")
    codes = fb.codes.numpy()
    assert set(np.unique(codes)) == {0, code}
    assert fb.part_names[-1] == REGION_PART and fb.part_codes[-1] == code
    assert (fb.part.numpy()[codes == code] == len(fb.part_names) - 1).all()
    assert fb.fallback is not None and fb.fallback["level"] == "grasp" and fb.fallback["method"] == FALLBACK_METHOD
    assert "110,100,111,111,111,1" in fb.fallback["detail"] and "drill" in fb.fallback["detail"]
    assert bool(fb.required.any()) and bool((fb.points == model.points).all())
    with pytest.raises(ObjectModelError, match="unknown grasp type"):
        apply_fallback(model, "spoon")


def test_measure_type_regions_gives_length_width_depth():
    rng = np.random.default_rng(2)
    rows = []
    for r, h in ((0.01, 0.1), (0.02, 0.14), (0.015, 0.12)):
        p, _ = _cylinder(r, -h / 2, h / 2, 800, rng)
        rows.append(("pen", p, np.ones(len(p), dtype=np.int64)))
    shape = measure_type_regions(rows)["pen"]
    assert shape.length_m == pytest.approx(0.12 * 0.96, abs=0.01)  # median, 2nd-98th percentile
    assert shape.width_m == pytest.approx(0.04, abs=0.004) and shape.depth_m >= shape.width_m


@pytest.fixture(scope="module")
def hammer_zero():
    """A catalog hammer with every touch code 0 (the codes a predictor gives when it finds no part)."""
    lm = generate("hammer", 0).mesh
    return lm, [0] * len(default_ontology().categories["hammer"].parts)


def test_synthesize_with_codes_that_touch_nothing_grasps_by_the_fallback(hammer_zero):
    lm, zeros = hammer_zero
    target = GraspTarget(obj=lm, grasp_type="hammer", touch_codes=zeros, frame="canonical")
    opts = GraspOptions(k=2, steps=(10, 20), rotation_prior="none")
    prepared = prepare(SynthesisRequest(target, opts))
    assert prepared.model.fallback is not None and prepared.model.fallback["level"] == "grasp"
    grasps = synthesize(target, opts)
    assert len(grasps) == 2
    for g in grasps:
        assert g.fallback is not None and g.fallback.level == "grasp" and g.fallback.method == FALLBACK_METHOD
        assert any(link.required for link in g.link_distances)
        assert any(REGION_PART in link.parts for link in g.link_distances)
    # points with explicit zero codes, in another frame: the same fallback
    pts = prepared.model.points.numpy()
    nrm = prepared.model.normals.numpy()
    again = synthesize(GraspTarget(obj=PointSet(pts, nrm, np.zeros(len(pts), dtype=np.int64)), grasp_type="hammer"),
                       opts)
    assert again[0].fallback is not None


def test_codes_that_touch_something_take_no_fallback():
    lm = generate("hammer", 0).mesh
    codes = [p.touch_code for p in default_ontology().categories["hammer"].parts]
    target = GraspTarget(obj=lm, grasp_type="hammer", touch_codes=codes, frame="canonical")
    prepared = prepare(SynthesisRequest(target, GraspOptions(k=1, steps=(5, 5), rotation_prior="none")))
    assert prepared.model.fallback is None and REGION_PART not in prepared.model.part_names
