"""A store that stays readable: stored objects whose files are gone are skipped, never a 500 for anyone else.

One server on a copy of the test store. Before it starts, a training-graph object loses its sample file (the
predictor loads without it); while it runs, a neighbour drawn from the store loses its mesh and sample files
(the next prediction draws others). Anonymous touch codes and jobs keep working, the broken object's own
routes answer 409 ``/problems/object-files-missing`` naming its key, ``/readyz`` names what was skipped, and
no answer names the server's home.
"""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from ccfg.kg.catalog.build import samples_path
from tests.service.conftest import live_server, make_home, settings_for, wait_for_job

PROBLEM = "application/problem+json"
#: A training-graph object of the served GAT (graph 0) that is in the test store.
GRAPH_NODE = "mug/0000"
QUERY = "drill/0000"  # unseen category: its neighbours are glue guns (layout), drawn partly from the store


@pytest.fixture(scope="module")
def home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    home = make_home(store_template, tmp_path_factory.mktemp("missing_files") / "home")
    samples_path(home, GRAPH_NODE).unlink()  # a row whose samples another writer never left
    return home


@pytest.fixture(scope="module")
def client(home: Path):
    with live_server(settings_for(home, synthesis_steps=(4, 8))) as c:
        yield c


@pytest.fixture(scope="module")
def bodies() -> list[str]:
    """Every answer body the module's requests got (scanned for the home path at the end)."""
    return []


def _keep(bodies: list[str], r: httpx.Response) -> httpx.Response:
    bodies.append(r.text)
    return r


def _touch_codes(client: httpx.Client, home: Path, bodies: list[str]) -> dict:
    mesh = (home / "catalog" / "meshes" / f"{QUERY}.ply").read_bytes()
    r = _keep(bodies, client.post("/v1/touch-codes", files={"mesh": ("query.ply", mesh)}))
    assert r.status_code == 200, r.text
    return r.json()


def _store_files(client: httpx.Client, bodies: list[str]) -> dict:
    r = _keep(bodies, client.get("/readyz"))
    assert r.status_code == 200, r.text  # skipped objects do not make the service unready
    return r.json()["checks"]["store_files"]


def _is_files_missing(r: httpx.Response, key: str) -> dict:
    assert r.status_code == 409, r.text
    assert r.headers["content-type"] == PROBLEM
    body = r.json()
    assert body["type"] == "/problems/object-files-missing" and body["object"] == key and key in body["detail"]
    return body


def test_a_graph_object_without_files_is_skipped_at_load(client, bodies):
    check = _store_files(client, bodies)
    assert check["ok"] is False and list(check["skipped"]) == [GRAPH_NODE]
    assert f"catalog/samples/{GRAPH_NODE}.npz is missing" in check["skipped"][GRAPH_NODE]


def test_a_drawn_neighbour_whose_files_go_is_skipped_and_others_drawn(client, home, bodies):
    before = _touch_codes(client, home, bodies)
    drawn = [c["key"] for c in before["explanation"] if not c["in_training_graph"]]
    assert drawn, before["explanation"]
    gone = drawn[0]
    (home / "catalog" / "meshes" / f"{gone}.ply").unlink()
    samples_path(home, gone).unlink()
    after = _touch_codes(client, home, bodies)
    assert gone not in [c["key"] for c in after["explanation"]]
    assert after["graph"]["neighbours"] >= before["graph"]["neighbours"] - 1
    check = _store_files(client, bodies)
    assert set(check["skipped"]) == {GRAPH_NODE, gone}
    assert f"catalog/meshes/{gone}.ply is missing" in check["skipped"][gone]
    # its own routes say what is wrong; the grasp of another stored object is answered
    _is_files_missing(_keep(bodies, client.post("/v1/grasps", json={"object": gone, "k": 1})), gone)
    _is_files_missing(_keep(bodies, client.get(f"/v1/objects/{gone}/mesh", params={"format": "glb"})), gone)
    _is_files_missing(_keep(bodies, client.get(f"/v1/objects/{gone}/mesh", params={"format": "ply"})), gone)
    ok = _keep(bodies, client.post("/v1/grasps", json={"object": "hammer/0000", "k": 1}))
    assert ok.status_code == 201, ok.text


def test_a_job_keeps_its_good_item_when_one_objects_files_go(client, home, bodies):
    """The second object's mesh is cut short: the API accepts its key, the worker cannot read it."""
    victim = "glue_gun/0001" if "glue_gun/0001" not in _store_files(client, bodies)["skipped"] else "glue_gun/0002"
    (home / "catalog" / "meshes" / f"{victim}.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\n")  # cut
    r = _keep(bodies, client.post("/v1/jobs", json={"items": [{"object": "hammer/0001"}, {"object": victim}],
                                                    "k": 1}))
    assert r.status_code == 202, r.text
    job = wait_for_job(client, r.headers["location"])
    bodies.append(json.dumps(job))
    assert job["state"] == "done" and job["problem"] is None, job
    good, bad = job["result"]["items"]
    assert good["object"]["name"] == "hammer/0001" and len(good["grasps"]) == 1 and bad is None
    assert [s["state"] for s in job["item_states"]] == ["done", "failed"]
    assert job["item_states"][0]["problem"] is None
    problem = job["item_states"][1]["problem"]
    assert problem["status"] == 409 and problem["type"] == "/problems/object-files-missing"
    assert problem["object"] == victim and "cannot be read" in problem["detail"]
    # predicted-code grasps and touch-code jobs still run, drawing other neighbours
    assert victim in _store_files(client, bodies)["skipped"]
    mesh = (home / "catalog" / "meshes" / f"{QUERY}.ply").read_bytes()
    g = _keep(bodies, client.post("/v1/grasps", files={"mesh": ("query.ply", mesh)}, data={"k": "1"}))
    assert g.status_code == 201, g.text


def test_no_answer_names_the_home(client, home, bodies):
    assert len(bodies) >= 10
    for text in bodies:
        assert str(home) not in text and str(home.resolve()) not in text
