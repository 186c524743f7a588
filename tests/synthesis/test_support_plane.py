"""A support plane the object cannot rest on (more than 5 cm outside its extent along z, in its frame and
after units; or not finite) is refused where the plane is applied, in words naming the plane and the extent."""

from __future__ import annotations

import numpy as np
import pytest

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.options import GraspOptions
from ccfg.synthesis.synthesize import GraspTarget, SynthesisError, SynthesisRequest, check_support_plane, prepare

HEIGHTS = np.array([-0.1, 0.0, 0.2])  # metres, in the caller's frame


@pytest.mark.parametrize("z, scale", [(-0.1, 1.0), (-0.149, 1.0), (0.249, 1.0), (0.05, 1.0), (-149.0, 1e-3)])
def test_planes_near_the_object_are_taken(z, scale):
    check_support_plane(z, HEIGHTS, scale)


@pytest.mark.parametrize("z, scale, words", [
    (-0.151, 1.0, "support plane z=-0.151 m is more than 5 cm outside the object's extent along z (-0.1 to 0.2 m"),
    (1e308, 1.0, "support plane z=1e+308 m is more than 5 cm"),
    (float("inf"), 1.0, "support plane z=inf m"),
    (251.0, 1e-3, "support plane z=251 mm is more than 5 cm outside the object's extent along z (-100 to 200 mm"),
])
def test_planes_far_from_the_object_are_refused(z, scale, words):
    with pytest.raises(SynthesisError) as exc:
        check_support_plane(z, HEIGHTS, scale)
    assert str(exc.value).startswith(words), str(exc.value)
    assert str(exc.value).endswith("in the object's frame): the object cannot rest on it")


@pytest.fixture(scope="module")
def mug() -> GraspTarget:
    lm = generate("mug", 0).mesh
    cat = default_ontology().categories["mug"]
    lm.mesh.vertices = lm.mesh.vertices * 1000.0  # the caller's millimetres
    return GraspTarget(obj=lm, touch_codes=[cat.part(n).touch_code for n in lm.part_names], grasp_type="mug",
                       frame="canonical", units="mm")


def test_prepare_refuses_a_plane_far_below_the_object_in_its_units(mug):
    z_mm = mug.obj.mesh.vertices[:, 2]
    floor = float(z_mm.min())
    prepared = prepare(SynthesisRequest(mug, GraspOptions(k=1, support_plane_z=floor, rotation_prior="none")))
    assert prepared.plane is not None
    with pytest.raises(SynthesisError) as exc:
        prepare(SynthesisRequest(mug, GraspOptions(k=1, support_plane_z=floor - 60, rotation_prior="none")))
    extent = f"({float(z_mm.min()):.4g} to {float(z_mm.max()):.4g} mm, in the object's frame)"
    assert str(exc.value).startswith(f"support plane z={floor - 60:g} mm is more than 5 cm outside"), str(exc.value)
    assert extent in str(exc.value)
    with pytest.raises(SynthesisError, match="support plane z=1e\\+308 mm"):
        prepare(SynthesisRequest(mug, GraspOptions(k=1, support_plane_z=1e308, rotation_prior="none")))
