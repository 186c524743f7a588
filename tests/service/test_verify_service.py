"""``"verify": true`` over HTTP: a stored object's candidates simulated (held first, `verified` set), a labelled
mesh upload too, a touch-code answer (points only) said to need a mesh, and a bad budget refused with a 422."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from ccfg.kg.catalog.shapes import generate
from tests.service.conftest import live_server, make_home, settings_for

PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_home(store_template, tmp_path_factory.mktemp("verify") / "home")


@pytest.fixture(scope="module")
def client(home: Path):
    with live_server(settings_for(home)) as c:
        yield c


def _check_verified(grasps: list[dict]) -> None:
    assert [g["rank"] for g in grasps] == list(range(len(grasps)))
    tried = [g["verified"] for g in grasps if g["verified"] is not None]
    assert tried, "the first candidate is always simulated"
    for v in tried:
        assert v["simulator"] == "mujoco" and set(v["axes_held"]) <= set(v["axes_tried"]) and v["seconds"] >= 0
    if any(v["held"] for v in tried):
        assert grasps[0]["verified"]["held"]
    else:
        assert "verify: none of the" in grasps[0]["reason"]


def test_a_stored_object_verified(client):
    r = client.post("/v1/grasps", json={"object": "mug/0000", "k": 2, "verify": True, "verify_budget_s": 1.0})
    assert r.status_code == 201, r.text
    _check_verified(r.json()["grasps"])
    plain = client.post("/v1/grasps", json={"object": "mug/0000", "k": 2}).json()
    assert all(g["verified"] is None for g in plain["grasps"])  # off by default


def test_a_labelled_upload_verified(client, tmp_path):
    buf = io.BytesIO(generate("hammer", 0).mesh.to_ply_bytes())
    r = client.post("/v1/grasps", files={"mesh": ("hammer.ply", buf, "application/octet-stream")},
                    data={"category": "hammer", "k": "1", "verify": "true", "verify_budget_s": "1.0"})
    assert r.status_code == 201, r.text
    _check_verified(r.json()["grasps"])


def test_points_only_need_a_mesh(client, home):
    samples = np.load(home / "catalog" / "samples" / "drill" / "0001.npz")
    body = {"touch_codes": {"points": samples["xyz"][:512].tolist(), "normals": samples["normal"][:512].tolist(),
                            "codes": samples["touch_code"][:512].astype(int).tolist(), "grasp_type": "drill"},
            "k": 1, "verify": True}
    r = client.post("/v1/grasps", json=body)
    assert r.status_code == 201, r.text
    best = r.json()["grasps"][0]
    assert best["verified"] is None and "verify needs a mesh" in best["reason"]


@pytest.mark.parametrize("bad", [{"verify_budget_s": 0}, {"verify_budget_s": 61}, {"verify_budget_s": "soon"},
                                 {"verify": [True]}])
def test_bad_verify_options_are_422(client, bad):
    r = client.post("/v1/grasps", json={"object": "mug/0000", **bad})
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
