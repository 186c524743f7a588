"""The API's grasp options mirror the library's (ccfg.synthesis.options.GraspOptions): the same names,
defaults and limits; a new library option must be added to the API or named server-only."""

from __future__ import annotations

import dataclasses

import jsonschema_rs
import pytest
from pydantic import BaseModel, ValidationError

from ccfg.service.api.schemas import (
    MAX_SUPPORT_PLANE_Z,
    MIN_CLOUD_POINTS,
    SERVER_OPTIONS,
    CategoryRequest,
    GraspOptionsIn,
    GraspRequest,
    JobItem,
    JobOut,
    JobRequest,
    LinkRequest,
    PointCloud,
    TouchCodesGiven,
)
from ccfg.synthesis.options import GraspOptions, OptionsError

LIBRARY = {f.name: f.default for f in dataclasses.fields(GraspOptions)}


def test_every_option_is_the_clients_or_the_servers():
    api = GraspOptionsIn.model_fields
    assert set(api) | set(SERVER_OPTIONS) == set(LIBRARY), "a GraspOptions field is in neither list"
    assert not set(api) & set(SERVER_OPTIONS)
    for name, field in api.items():
        assert field.default == LIBRARY[name], name
    for model in (GraspRequest, JobRequest):  # the bodies that carry options carry all of them
        assert set(api) <= set(model.model_fields)


@pytest.mark.parametrize("bad", [{"k": 0}, {"seed": -1}, {"seed": 2**32}, {"mass_kg": 0}, {"mass_kg": 51},
                                 {"rotation_prior": "always"}, {"penetration": "exact"}])
def test_the_api_refuses_what_the_library_refuses(bad):
    with pytest.raises(ValidationError):
        GraspOptionsIn.model_validate(bad)
    with pytest.raises(OptionsError):
        GraspOptions(**bad)


def test_grasp_options_carry_the_servers_steps():
    o = GraspOptionsIn.model_validate({"k": 3, "seed": 2, "rotation_prior": "prior", "mass_kg": 0.5})
    assert o.grasp_options((4, 8)) == GraspOptions(k=3, seed=2, rotation_prior="prior", mass_kg=0.5, steps=(4, 8))
    assert GraspOptionsIn().grasp_options() == GraspOptions()


# ------------------------------------------------------------------ the document states what the models check

def _document_accepts(model: type[BaseModel], data: dict) -> bool:
    return jsonschema_rs.validator_for(model.model_json_schema()).is_valid(data)


def _model_accepts(model: type[BaseModel], data: dict) -> bool:
    try:
        model.model_validate(data)
    except ValidationError:
        return False
    return True


CLOUD = [[0.001 * i, 0.0002 * i * i, 0.01] for i in range(MIN_CLOUD_POINTS)]
GIVEN = {"points": CLOUD[:16], "normals": [[0, 0, 1]] * 16, "codes": [0] * 15 + [3], "grasp_type": "mug"}


@pytest.mark.parametrize("model, data", [
    (LinkRequest, {"kind": "shape", "objects": ["a/0", "b/0"]}),
    (LinkRequest, {"kind": "shape", "categories": ["mug", "cup"], "objects": None}),
    (LinkRequest, {"kind": "shape"}),
    (LinkRequest, {"kind": "shape", "objects": None, "categories": None}),
    (LinkRequest, {"kind": "shape", "objects": ["a/0", "b/0"], "categories": ["mug", "cup"]}),
    (JobItem, {"object": "drill/0000"}),
    (JobItem, {"point_cloud": {"points": CLOUD}}),
    (JobItem, {"object": None, "touch_codes": GIVEN}),
    (JobItem, {}),
    (JobItem, {"object": "drill/0000", "point_cloud": {"points": CLOUD}}),
    (JobItem, {"object": None, "touch_codes": None, "point_cloud": None}),
    (PointCloud, {"points": CLOUD}),
    (PointCloud, {"points": CLOUD[:-1]}),
    (PointCloud, {"points": CLOUD, "normals": [[0, 0, 1]] * 16}),
    (TouchCodesGiven, GIVEN),
    (TouchCodesGiven, {**GIVEN, "codes": [0] * 16}),
    (GraspOptionsIn, {"support_plane_z": MAX_SUPPORT_PLANE_Z}),
    (GraspOptionsIn, {"support_plane_z": -MAX_SUPPORT_PLANE_Z - 0.01}),
    (GraspOptionsIn, {"support_plane_z": 1e308}),
])
def test_the_schema_and_the_model_agree(model, data):
    """What the JSON schema (the OpenAPI document's) accepts is what the model accepts: exactly one of, the
    fewest points, a code to grasp by, bounds."""
    assert _document_accepts(model, data) == _model_accepts(model, data)


def test_link_ends_are_two_different_names():
    assert not _document_accepts(LinkRequest, {"kind": "shape", "objects": ["a/0", "a/0"]})
    assert _document_accepts(LinkRequest, {"kind": "layout", "categories": ["mug", "cup"]})


def test_a_point_cloud_needs_the_predictors_minimum():
    from ccfg.models.transfer.predictor import MIN_POINTS

    assert MIN_CLOUD_POINTS == MIN_POINTS
    assert PointCloud.model_json_schema()["properties"]["points"]["minItems"] == MIN_POINTS


@pytest.mark.parametrize("z, ok", [(0.0, True), (-10.0, True), (10.0, True), (10.001, False), (1e308, False)])
def test_support_plane_is_within_ten_metres(z, ok):
    assert _model_accepts(GraspOptionsIn, {"support_plane_z": z}) is ok


def test_new_category_fields_are_what_the_ontology_takes():
    part = {"name": "body", "touch_code": "000,000,000,000,000,1"}
    base = {"name": "cup2", "grasp_type": "mug", "shape_group": "s", "layout_group": "l", "size_m": [0.05, 0.2],
            "parts": [part, {"name": "handle", "touch_code": 0}]}
    assert _document_accepts(CategoryRequest, base) and _model_accepts(CategoryRequest, base)
    for bad in ({"grasp_type": ""}, {"size_m": [0.0, 0.2]}, {"size_m": [0.05, 2.0]},
                {"parts": [{**part, "touch_code": ""}, part]}, {"parts": [{**part, "name": "a b"}, part]}):
        data = {**base, **bad}
        assert not _document_accepts(CategoryRequest, data) and not _model_accepts(CategoryRequest, data), bad


def test_a_job_states_each_items_end():
    now = "2024-01-01T00:00:00Z"
    job = {"id": "j", "kind": "grasps", "state": "done", "attempts": 1, "created_at": now, "started_at": now,
           "finished_at": now, "items": 2, "result": {"items": [{"id": "a"}, None]},
           "item_states": [{"state": "done", "problem": None},
                           {"state": "failed", "problem": {"title": "Unprocessable Entity", "status": 422,
                                                           "detail": "no surface"}}]}
    out = JobOut.model_validate(job)
    assert [s.state for s in out.item_states or []] == ["done", "failed"]
    assert JobOut.model_validate({**job, "item_states": None}).item_states is None
    with pytest.raises(ValidationError):
        JobOut.model_validate({**job, "item_states": [{"state": "lost"}]})
