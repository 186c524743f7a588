"""What the OpenAPI document states, the server refuses: too few points, a support plane 10 m away, two of one
of, an unknown form field; each a 422 problem document naming the field, never a validator's dump."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from ccfg.service.api.schemas import MAX_SUPPORT_PLANE_Z, MIN_CLOUD_POINTS
from tests.service.conftest import ADMIN_KEY, live_server, settings_for

CLOUD = [[0.001 * i, 0.0003 * (i % 7), 0.0005 * (i % 11)] for i in range(MIN_CLOUD_POINTS)]


@pytest.fixture(scope="module")
def served(migrated_sqlite_ontology: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    home = tmp_path_factory.mktemp("strict_home")
    shutil.copyfile(migrated_sqlite_ontology, home / "ccfg.sqlite")
    with live_server(settings_for(home, warm_up=False), wait_ready=False) as client:
        yield client


def _refused(r: httpx.Response) -> dict:
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == "application/problem+json"
    assert "pydantic" not in r.text and "validation errors for" not in r.text
    return r.json()


def test_a_point_cloud_under_the_predictors_minimum_is_refused_at_once(served):
    bad = _refused(served.post("/v1/touch-codes", json={"points": CLOUD[:-1]}))
    assert bad["errors"][0]["loc"][:2] == ["body", "points"]
    items = [{"point_cloud": {"points": CLOUD}}, {"point_cloud": {"points": CLOUD[:-1]}}]
    job = _refused(served.post("/v1/jobs", json={"kind": "touch_codes", "items": items}))
    assert job["errors"][0]["loc"][:5] == ["body", "items", 1, "point_cloud", "points"]


@pytest.mark.parametrize("z", [MAX_SUPPORT_PLANE_Z + 0.5, -1e308])
def test_a_support_plane_over_ten_metres_away_is_refused(served, z):
    bad = _refused(served.post("/v1/grasps", json={"object": "mug/0000", "support_plane_z": z}))
    assert bad["errors"][0]["loc"] == ["body", "support_plane_z"]
    _refused(served.post("/v1/grasps", files={"mesh": ("m.ply", b"ply")}, data={"support_plane_z": str(z)}))


def test_a_link_names_exactly_one_pair(served):
    for body in ({"kind": "shape"}, {"kind": "shape", "objects": ["a/0", "b/0"], "categories": ["mug", "cup"]}):
        bad = _refused(served.post("/v1/admin/similarity-links", json=body, headers={"X-API-Key": ADMIN_KEY}))
        assert "exactly one of objects, categories" in bad["errors"][0]["msg"]


def test_an_unknown_form_field_is_refused_like_an_unknown_json_member(served):
    bad = _refused(served.post("/v1/touch-codes", files={"mesh": ("m.ply", b"ply")}, data={"kk": "5"}))
    assert bad["detail"] == "unknown form field(s): 'kk'"
    admin = served.post("/v1/admin/objects", files={"mesh": ("m.ply", b"ply")},
                        data={"category": "mug", "spilt": "test"}, headers={"X-API-Key": ADMIN_KEY})
    assert _refused(admin)["detail"] == "unknown form field(s): 'spilt'"


def test_touch_code_colours_state_their_bounds(served):
    bad = _refused(served.get("/ui/touch-code-colours", params={"code": [3, -18]}))
    assert bad["errors"][0]["loc"] == ["query", "code", 1]
    assert _refused(served.get("/ui/touch-code-colours", params={"code": list(range(257))}))["errors"]
    assert served.get("/ui/touch-code-colours", params={"code": [0, 65535]}).status_code == 200


def test_the_apis_code_methods_are_the_predictors():
    from typing import get_args

    from ccfg.models.transfer.predictor import METHODS
    from ccfg.service.api.schemas import CodeMethod

    assert get_args(CodeMethod) == METHODS
