"""The OpenAPI pieces routes share: a multipart form's schema says what the server reads from it."""

from __future__ import annotations

import jsonschema_rs

from ccfg.service.api.openapi import body, form_body

FORM = {
    "mesh": {"type": "string", "format": "binary"},
    "category": {"type": "string"},
    "units": {"type": "string", "enum": ["m", "mm"]},
    "objects": {"type": "array", "items": {"type": "string"}},
    "meshes": {"type": "array", "items": {"type": "string", "format": "binary"}},
}


def _valid(schema: dict, data: dict) -> bool:
    return jsonschema_rs.validator_for(schema).is_valid(data)


def test_required_form_fields_are_non_empty_and_no_other_field_is_taken():
    schema = form_body(FORM, ("mesh", "category"))
    assert schema["required"] == ["mesh", "category"] and schema["additionalProperties"] is False
    assert _valid(schema, {"mesh": "x", "category": "mug"})
    assert not _valid(schema, {"mesh": "x", "category": ""})  # the server reads "" as left out
    assert not _valid(schema, {"mesh": "x"})
    assert not _valid(schema, {"mesh": "x", "category": "mug", "kk": "5"})  # unknown fields are refused
    assert _valid(schema, {"mesh": "", "category": "mug"})  # a file may be empty: its content is the server's
    assert "minLength" not in schema["properties"]["units"]  # an enum says it already


def test_one_of_a_set_of_fields_must_be_given_non_empty():
    schema = form_body(FORM, one_of=("objects", "meshes"))
    assert schema["required"] == []
    assert _valid(schema, {"objects": ["drill/0000"]}) and _valid(schema, {"meshes": ["x"]})
    assert _valid(schema, {"objects": ["drill/0000"], "meshes": ["x"]})
    for bad in ({}, {"objects": []}, {"objects": [""]}, {"units": "m"}):
        assert not _valid(schema, bad), bad


def test_a_route_body_names_its_json_model_and_its_form():
    extra = body(None, FORM, ("mesh",))["requestBody"]
    assert extra["required"] is True and list(extra["content"]) == ["multipart/form-data"]
    assert extra["content"]["multipart/form-data"]["schema"] == form_body(FORM, ("mesh",))
