"""The service over HTTP (uvicorn on a free port, in-process worker, SQLite): reads, grasps, touch codes,
uploads and their limits, admin edits acting live, jobs, the OpenAPI document.

Real meshes: catalog objects of the test store and the YCB scans (``CCFG_YCB_DIR``).
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path

import numpy as np
import pytest

from ccfg.kg.mesh.labelled import read_ply_bytes
from tests.service.conftest import ADMIN_KEY, live_server, make_home, settings_for, wait_for_job

ADMIN = {"X-API-Key": ADMIN_KEY}
PROBLEM = "application/problem+json"
DRILL = "035_power_drill"


@pytest.fixture(scope="module")
def home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_home(store_template, tmp_path_factory.mktemp("service") / "home")


@pytest.fixture(scope="module")
def client(home: Path):
    with live_server(settings_for(home)) as c:
        yield c


def is_problem(r, status: int) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == PROBLEM
    body = r.json()
    assert body["status"] == status and body["title"] and body["detail"]
    return body


def ycb_ply(ycb_dir: Path, name: str = DRILL) -> bytes:
    return (ycb_dir / f"{name}.ply").read_bytes()


def check_grasp_answer(doc: dict, k: int) -> None:
    """Well formed: k candidates best first, each the `ccfg grasp --json` record."""
    from ccfg.synthesis.grasp import Grasp

    assert len(doc["id"]) == 32 and len(doc["grasps"]) == k
    for rank, g in enumerate(doc["grasps"]):
        grasp = Grasp.from_dict(g)  # the one schema: validates strictly
        assert grasp.rank == rank and len(grasp.joint_names) == len(grasp.joint_positions) == 22
        m = np.asarray(grasp.palm_pose.matrix)
        assert m.shape == (4, 4) and np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-6)
        assert np.isclose(np.linalg.norm(grasp.palm_pose.quaternion_wxyz), 1.0)
        assert np.allclose(m[:3, 3], grasp.palm_pose.position)
        assert grasp.approach_pose.offset_m and 0.0 <= grasp.touch_satisfaction <= 1.0
        assert "total" in grasp.energy and isinstance(grasp.success, bool)
    assert {"queue", "synthesis", "worker_total", "request_total"} <= set(doc["timings"])
    assert doc["object"]["frame"].startswith("the input's own frame")
    assert "mesh_path" not in doc["object"]


# ------------------------------------------------------------------------------------ reads


def test_health_and_readyz(client):
    assert client.get("/health").json()["status"] == "ok"
    r = client.get("/readyz")
    checks = r.json()["checks"]
    assert checks["store"] == {"ok": True, "schema_revision": checks["store"]["schema_revision"],
                               "kg_version": checks["store"]["kg_version"]}
    worker = checks["worker"]["workers"][0]
    assert checks["worker"]["backend"] == "inprocess" and worker["synthesis"] is True
    assert worker["touch_code_model"] is True and worker["touch_code_model_reason"] is None
    assert r.status_code == 200 and r.json()["status"] == "ready"


def test_groups_grasp_types_and_pregrasp_picture(client):
    from ccfg.kg.ontology import default_ontology

    onto = default_ontology()
    assert [len(onto.groups[k]) for k in ("shape", "layout", "grasp_type")] == [12, 17, 9]
    # the ontology's groups and those of the categories an admin made on this module's server, if any
    made = [c for c in client.get("/v1/categories").json() if c["origin"] == "api"]
    names = {kind: set(onto.groups[kind]) | {c[field] for c in made}
             for kind, field in (("shape", "shape_group"), ("layout", "layout_group"), ("grasp_type", "grasp_type"))}
    layout = client.get("/v1/groups", params={"kind": "layout"}).json()
    assert sorted(g["name"] for g in layout) == sorted(names["layout"]) and all(g["kind"] == "layout" for g in layout)
    trig = next(g for g in layout if g["name"] == "trigger_below_barrel")
    assert "drill" in trig["categories"] and "glue_gun" in trig["categories"]
    assert len(client.get("/v1/groups").json()) == sum(len(v) for v in names.values())
    is_problem(client.get("/v1/groups", params={"kind": "colour"}), 422)
    drill = client.get("/v1/grasp-types/drill").json()
    assert drill["opposition"] == "palm" and "gun" in drill["categories"]
    png = client.get(drill["pregrasp_picture"])
    assert png.status_code == 200 and png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    is_problem(client.get("/v1/grasp-types/spaceship"), 404)
    is_problem(client.get("/v1/grasp-types/spaceship/pregrasp.png"), 404)


def test_objects_filtered_and_paginated(client):
    page = client.get("/v1/objects", params={"category": "drill", "split": "test", "limit": 1}).json()
    assert page["total"] >= 2 and page["limit"] == 1 and [o["key"] for o in page["items"]] == ["drill/0000"]
    nxt = client.get("/v1/objects", params={"category": "drill", "split": "test", "limit": 1, "offset": 1}).json()
    assert nxt["items"][0]["key"] == "drill/0001"
    assert client.get("/v1/objects", params={"category": "drill", "split": "train"}).json()["total"] == 0


def test_object_mesh_ply_and_glb(client):
    ply = client.get("/v1/objects/drill/0000/mesh")
    assert ply.status_code == 200 and ply.headers["content-type"] == "application/x-ply"
    lm = read_ply_bytes(ply.content)
    assert lm.part_names[:4] == ["chuck", "body", "handle", "trigger"] and len(lm.mesh.faces) > 100
    glb = client.get("/v1/objects/drill/0000/mesh", headers={"Accept": "model/gltf-binary"})
    assert glb.status_code == 200 and glb.headers["content-type"] == "model/gltf-binary" and glb.content[:4] == b"glTF"
    assert client.get("/v1/objects/drill/0000/mesh", params={"format": "glb"}).content == glb.content
    is_problem(client.get("/v1/objects/drill/0000/mesh", headers={"Accept": "text/html"}), 406)
    is_problem(client.get("/v1/objects/drill/9999/mesh"), 404)
    assert client.get("/v1/objects/drill/0000").json()["key"] == "drill/0000"  # the catch-all after /mesh


def test_neighbours(client):
    r = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout"}).json()
    assert r["category"] == "drill" and r["total"] > 0
    assert {n["category"] for n in r["neighbours"]} == {"glue_gun"}  # known (train) objects of its layout group
    assert all(n["kinds"] == ["layout"] and not n["link"] for n in r["neighbours"])
    is_problem(client.get("/v1/graph/neighbours/drill/9999"), 404)


# ------------------------------------------------------------------------------------ grasps


def test_grasp_of_a_stored_object_with_scene_and_picture(client):
    r = client.post("/v1/grasps", json={"object": "mug/0000", "k": 2, "seed": 1})
    assert r.status_code == 201, r.text
    doc = r.json()
    check_grasp_answer(doc, 2)
    assert doc["object"]["category"] == "mug" and doc["object"]["grasp_type"] == "mug"
    assert r.headers["location"] == f"/v1/grasps/{doc['id']}"
    stored = client.get(r.headers["location"]).json()
    assert stored["grasps"] == doc["grasps"]
    glb = client.get(f"/v1/grasps/{doc['id']}/scene.glb", params={"rank": 1})
    assert glb.status_code == 200 and glb.content[:4] == b"glTF"
    png = client.get(doc["links"]["render"])
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    is_problem(client.get(f"/v1/grasps/{doc['id']}/scene.glb", params={"rank": 5}), 404)
    is_problem(client.get("/v1/grasps/" + "0" * 32), 404)
    is_problem(client.post("/v1/grasps", json={"object": "mug/9999"}), 404)


def test_grasp_holding_measure_takes_the_objects_mass(client):
    """A stored object's holding measure uses its category's mass by its size (the ontology's masses);
    a given ``mass_kg`` wins; a mass out of range is a 422 problem."""
    from ccfg.kg.ontology import default_ontology

    lo, hi = default_ontology().masses["mug"].kg
    doc = client.post("/v1/grasps", json={"object": "mug/0000", "k": 2, "seed": 1}).json()
    held = [g["holding"] for g in doc["grasps"] if g.get("holding")]
    assert all(lo <= h["mass_kg"] <= hi for h in held)
    doc = client.post("/v1/grasps", json={"object": "mug/0000", "k": 2, "seed": 1, "mass_kg": 30.0}).json()
    for g in doc["grasps"]:
        if g.get("holding"):
            assert g["holding"]["mass_kg"] == 30.0 and not g["holding"]["holds"] and not g["success"]
    for bad in (0, -1, 51, "heavy"):
        is_problem(client.post("/v1/grasps", json={"object": "mug/0000", "mass_kg": bad}), 422)


def test_stored_object_models_are_reused_and_change_nothing(client, home, monkeypatch):
    """A second request for the same stored object and seed reuses the worker's object model: the same
    grasps as the first and as the library's own path (`from_store(key).synthesize`)."""
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import synthesize
    from tests.service.conftest import STEPS

    def models() -> dict:
        worker = client.get("/readyz").json()["checks"]["worker"]
        return worker["workers"][0]["object_models"]

    before = models()
    a = client.post("/v1/grasps", json={"object": "hammer/0001", "k": 2, "seed": 3}).json()
    b = client.post("/v1/grasps", json={"object": "hammer/0001", "k": 2, "seed": 3}).json()
    after = models()
    assert after["misses"] == before["misses"] + 1 and after["hits"] == before["hits"] + 1
    assert [g["joint_positions"] for g in a["grasps"]] == [g["joint_positions"] for g in b["grasps"]]
    from ccfg.kg.settings import get_settings

    monkeypatch.setenv("CCFG_DATABASE_URL", f"sqlite:///{home / 'ccfg.sqlite'}")
    get_settings.cache_clear()
    try:
        direct = synthesize(from_store("hammer/0001", home).target(),
                            GraspOptions(k=2, seed=3, rotation_prior="default", steps=STEPS))
    finally:
        get_settings.cache_clear()
    for g, d in zip(a["grasps"], direct, strict=True):
        assert np.allclose(g["joint_positions"], d.joint_positions, atol=1e-6)
        assert np.allclose(g["palm_pose"]["matrix"], d.palm_pose.matrix, atol=1e-6)


def test_grasp_with_the_mesh_judging_the_success_flag(client, ycb_dir):
    """penetration=mesh: the best candidate the estimate passes is measured on the stored mesh (its timing
    says so), a deep one fails with the depth as reason; a request with points only cannot have it."""
    r = client.post("/v1/grasps", json={"object": "mug/0001", "k": 2, "penetration": "mesh"})
    assert r.status_code == 201, r.text
    grasps = r.json()["grasps"]
    assert any("mesh_penetration_check" in g["timings"] for g in grasps) or not any(
        g["success"] or (g["reason"] or "").startswith("mesh penetration") for g in grasps)
    for g in grasps:
        if g["success"]:
            assert "mesh_penetration_check" in g["timings"]
            break
    pts = np.random.default_rng(0).normal(size=(300, 3)) * 0.03
    body = {"touch_codes": {"points": pts.tolist(), "normals": (pts / np.linalg.norm(pts, axis=1)[:, None]).tolist(),
                            "codes": [8] * 300, "grasp_type": "hammer"}, "penetration": "mesh"}
    problem = is_problem(client.post("/v1/grasps", json=body), 422)
    assert "needs a mesh" in problem["detail"], problem
    is_problem(client.post("/v1/grasps", json={"object": "mug/0001", "penetration": "exact"}), 422)
    up = client.post("/v1/grasps", files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir), "application/octet-stream")},
                     data={"k": "1", "penetration": "mesh"})  # predicted codes, judged on the answer's own mesh
    assert up.status_code == 201, up.text
    best = up.json()["grasps"][0]
    assert not best["success"] or "mesh_penetration_check" in best["timings"]


def test_grasp_of_a_labelled_ycb_scan(client, ycb_dir):
    """A real scan in its own frame, labelled (PLY face property 'part' from the scan labels) with its category."""
    from ccfg.kg.scans import labelled_scan

    scan = labelled_scan(DRILL, ycb_dir)
    buf = io.BytesIO(scan.mesh.to_ply_bytes())
    r = client.post("/v1/grasps", files={"mesh": (f"{DRILL}.ply", buf, "application/octet-stream")},
                    data={"category": "drill", "units": "m", "k": "1"})
    assert r.status_code == 201, r.text
    doc = r.json()
    check_grasp_answer(doc, 1)
    assert doc["object"]["name"] == f"{DRILL}.ply" and doc["object"]["touch_codes"][3] == 8  # trigger: index.distal
    centre = scan.mesh.mesh.bounds.mean(0)
    assert np.linalg.norm(np.asarray(doc["grasps"][0]["palm_pose"]["position"]) - centre) < 0.3  # in the scan's frame
    assert client.get(doc["links"]["scene"]).status_code == 200


def test_grasp_given_touch_codes(client, home):
    """A touch-code answer given back (points, normals, a code per point): grasped without the predictor."""
    samples = np.load(home / "catalog" / "samples" / "drill" / "0001.npz")
    body = {"touch_codes": {"points": samples["xyz"][:512].tolist(), "normals": samples["normal"][:512].tolist(),
                            "codes": samples["touch_code"][:512].astype(int).tolist(), "grasp_type": "drill"},
            "k": 1}
    r = client.post("/v1/grasps", json=body)
    assert r.status_code == 201, r.text
    check_grasp_answer(r.json(), 1)
    is_problem(client.get(r.json()["links"]["scene"]), 404)  # no mesh to draw a point-cloud answer on


# ------------------------------------------------------------------------------------ touch codes


def test_touch_codes_of_ycb_scans(client, ycb_dir):
    """Unlabelled real scans: well-formed touch codes from the predictor."""
    for name in (DRILL, "025_mug"):
        r = client.post("/v1/touch-codes", files={"mesh": (f"{name}.ply", ycb_ply(ycb_dir, name))})
        assert r.status_code == 200, r.text
        doc = r.json()
        assert doc["graph"]["kg_version"] >= 1 and "request_total" in doc["timings"] and doc["input"]["units"] == "m"
        assert len(doc["codes"]) == doc["n_points"] and doc["parts"] and doc["explanation"]
        assert set(doc["groups"]) == {"shape", "layout", "grasp_type"} and doc["model"]["gat"]
        assert doc["method"] == "retrieval" and doc["retrieved"]  # the served method names what voted
    pts = read_ply_bytes(ycb_ply(ycb_dir)).mesh.vertices[::40]
    r = client.post("/v1/touch-codes", json={"points": (pts * 1000).tolist(), "units": "auto"})
    assert r.status_code == 200 and r.json()["input"]["units"] == "mm"
    r = client.post("/v1/touch-codes", json={"points": (pts * 1000).tolist(), "units": "mm", "method": "gat"})
    assert r.status_code == 200 and r.json()["method"] == "gat" and r.json()["retrieved"] == []
    r = client.post("/v1/touch-codes", files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))}, data={"method": "fused"})
    assert r.status_code == 200 and r.json()["method"] == "fused"
    r = client.post("/v1/grasps", files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))}, data={"k": "1"})
    assert r.status_code == 201, r.text


def test_bad_uploads_get_problem_details(client, ycb_dir):
    is_problem(client.post("/v1/touch-codes", files={"mesh": ("drill.xyz", b"1 2 3")}), 415)
    is_problem(client.post("/v1/touch-codes", content=b"points", headers={"content-type": "text/csv"}), 415)
    is_problem(client.post("/v1/touch-codes", files={"mesh": ("broken.ply", b"ply\nformat nonsense\n")}), 422)
    is_problem(client.post("/v1/touch-codes", files={"mesh": ("broken.stl", b"solid x\nfacet nonsense")}), 422)
    is_problem(client.post("/v1/touch-codes", content=b"{not json", headers={"content-type": "application/json"}),
               400)
    bad = is_problem(client.post("/v1/touch-codes", json={"points": [[0, 0, 0]]}), 422)
    assert bad["errors"][0]["loc"][:2] == ["body", "points"]
    bad = is_problem(client.post("/v1/touch-codes", files={"mesh": ("drill.ply", ycb_ply(ycb_dir))},
                                 data={"method": "oracle"}), 422)
    assert "method must be one of gat, retrieval, fused" in bad["detail"]
    # a 50 m object is no size for a hand, in metres or millimetres
    far = [[50.0 * (i % 2), i * 0.01, 0] for i in range(128)]
    huge = is_problem(client.post("/v1/touch-codes", json={"points": far, "units": "m"}), 422)
    assert "declare units" in huge["detail"] or "grasps objects" in huge["detail"]
    # over the face limit (60000 in these tests): a 2x-subdivided scan
    import trimesh

    mesh = trimesh.load(io.BytesIO(ycb_ply(ycb_dir)), file_type="ply", process=False).subdivide().subdivide()
    big = is_problem(client.post("/v1/touch-codes", files={"mesh": ("big.ply", mesh.export(file_type="ply"))}), 413)
    assert big["limit"] == 60_000
    r = client.post("/v1/grasps", json={"object": "mug/0000", "k": 99})
    assert "at most" in is_problem(r, 422)["detail"]
    is_problem(client.post("/v1/grasps", json={"object": "mug/0000", "point_cloud": {"points": []}}), 422)
    # labelled mesh whose labels do not fit its category
    r = client.post("/v1/grasps", files={"mesh": ("d.ply", ycb_ply(ycb_dir))},
                    data={"category": "drill", "labels": json.dumps({"face_labels": ["lid"]})})
    is_problem(r, 422)


def test_body_limit_413_and_request_timeout_504(home):
    settings = settings_for(home, max_upload_bytes=4096, max_points=20, warm_up=False, request_timeout_s=0.001)
    with live_server(settings, wait_ready=False) as c:
        r = c.post("/v1/touch-codes", files={"mesh": ("m.ply", b"x" * 10_000)})
        assert is_problem(r, 413)["type"] == "/problems/too-large"
        r = c.post("/v1/touch-codes", json={"points": [[0.01 * i, 0.0, 0.0] for i in range(30)]})
        assert is_problem(r, 413)["limit"] == 20
        r = c.get("/v1/objects/mug/0000/mesh", params={"format": "glb"})  # a worker task: longer than 1 ms
        assert "submit long work as a job" in is_problem(r, 504)["detail"]
        deadline = time.monotonic() + 60  # the work went on, and the worker outlives the request that gave up
        while (worker := c.get("/readyz").json()["checks"]["worker"])["stats"]["tasks"] < 1:
            assert time.monotonic() < deadline
            time.sleep(0.2)
        assert worker["alive"]


# ------------------------------------------------------------------------------------ jobs


def test_job_reaches_done(client):
    r = client.post("/v1/jobs", json={"items": [{"object": "hammer/0000"}, {"object": "drill/0000"}], "k": 1})
    assert r.status_code == 202 and r.json()["state"] in ("queued", "running", "done")
    job = wait_for_job(client, r.headers["location"])
    assert job["state"] == "done" and job["problem"] is None and job["attempts"] == 1
    answers = job["result"]["items"]
    assert [a["object"]["name"] for a in answers] == ["hammer/0000", "drill/0000"]
    for a in answers:
        check_grasp_answer(a | {"timings": a["timings"] | {"request_total": 0.0}}, 1)
    is_problem(client.get("/v1/jobs/nope"), 404)
    is_problem(client.post("/v1/jobs", json={"items": []}), 422)
    is_problem(client.post("/v1/jobs", json={"items": [{"object": "drill/9999"}]}), 404)


# ------------------------------------------------------------------------------------ admin


ADMIN_CALLS = [
    ("POST", "/v1/admin/objects"), ("DELETE", "/v1/admin/objects/mug/0000"), ("POST", "/v1/admin/similarity-links"),
    ("DELETE", "/v1/admin/similarity-links/1"), ("POST", "/v1/admin/categories"),
]


def test_admin_calls_without_a_key_are_refused(client):
    for method, path in ADMIN_CALLS:
        r = client.request(method, path, json={})
        assert is_problem(r, 401)["type"] == "/problems/unauthorized"
        assert "Bearer" in r.headers["www-authenticate"]
        is_problem(client.request(method, path, json={}, headers={"X-API-Key": "wrong"}), 403)
        is_problem(client.request(method, path, json={}, headers={"Authorization": "Bearer wrong"}), 403)
    assert client.get("/v1/objects/mug/0000").status_code == 200  # nothing was deleted


def test_admin_object_and_link_change_the_next_neighbours(client, ycb_dir):
    """A labelled YCB drill added as a known object, then a link: the next neighbour query uses both, no restart."""
    from ccfg.kg.scans import labelled_scan

    scan = labelled_scan(DRILL, ycb_dir)
    labels = [scan.mesh.part_names[i] for i in scan.mesh.face_part]
    before = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout", "limit": 1000}).json()
    # the unlabelled scan's touch codes before an admin labels it
    tc_before = client.post("/v1/touch-codes", files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))}).json()
    r = client.post("/v1/admin/objects", headers=ADMIN,
                    files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))},
                    data={"category": "drill", "units": "m", "labels": json.dumps({"face_labels": labels})})
    assert r.status_code == 201, r.text
    added = r.json()
    key = added["key"]
    assert key.startswith("drill/upload-") and added["kg_version"] > before["kg_version"]
    assert added["parts"]["trigger"] > 0 and r.headers["location"] == f"/v1/objects/{key}"
    after = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout", "limit": 1000}).json()
    assert after["total"] == before["total"] + 1 and after["neighbours"][0]["key"] == key  # added objects first
    # the next prediction already receives from the labelled object (no restart, no retraining)
    tc_after = client.post("/v1/touch-codes", files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))}).json()
    assert tc_after["graph"]["kg_version"] == added["kg_version"] > tc_before["graph"]["kg_version"]
    assert tc_after["graph"]["neighbours"] == tc_before["graph"]["neighbours"] + 1, (tc_before["graph"],
                                                                                     tc_after["graph"])
    assert key in [c["key"] for c in tc_after["explanation"]]
    assert key not in [c["key"] for c in tc_before["explanation"]]
    # the same mesh again is a conflict; a bad label a 422
    again = client.post("/v1/admin/objects", headers=ADMIN, files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))},
                        data={"category": "drill", "labels": json.dumps({"face_labels": labels})})
    is_problem(again, 409)
    bad = client.post("/v1/admin/objects", headers=ADMIN, files={"mesh": (f"{DRILL}.ply", ycb_ply(ycb_dir))},
                      data={"category": "drill", "labels": json.dumps({"face_labels": ["lid"] * len(labels)})})
    assert "not parts of drill" in is_problem(bad, 422)["detail"]
    # the added object is graspable at once, by key
    g = client.post("/v1/grasps", json={"object": key, "k": 1})
    assert g.status_code == 201 and g.json()["kg_version"] == added["kg_version"]

    shape = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "shape"}).json()
    assert all(n["category"] != "mug" for n in shape["neighbours"])
    link = client.post("/v1/admin/similarity-links", headers={"Authorization": f"Bearer {ADMIN_KEY}"},
                       json={"kind": "shape", "objects": ["drill/0000", "mug/0000"], "note": "test"})
    assert link.status_code == 201, link.text
    assert link.json()["objects"] == ["drill/0000", "mug/0000"]
    shape = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "shape"}).json()
    assert shape["neighbours"][0] == {"key": "mug/0000", "category": "mug", "kinds": ["shape"], "link": True,
                                      "source": "catalog"}
    is_problem(client.post("/v1/admin/similarity-links", headers=ADMIN,
                           json={"kind": "shape", "objects": ["mug/0000", "drill/0000"]}), 409)
    listed = client.get("/v1/similarity-links", params={"object": "mug/0000"}).json()
    assert listed["total"] == 1 and listed["items"][0]["id"] == link.json()["id"]
    cat_link = client.post("/v1/admin/similarity-links", headers=ADMIN,
                           json={"kind": "grasp_type", "categories": ["drill", "hammer"]})
    assert cat_link.status_code == 201
    gt = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "grasp_type", "limit": 1000}).json()
    assert {n["category"] for n in gt["neighbours"] if n["link"]} == {"hammer"}

    # deletes act too, and every write is in the change log
    assert client.delete(f"/v1/admin/similarity-links/{link.json()['id']}", headers=ADMIN).status_code == 200
    assert client.delete(f"/v1/admin/similarity-links/{cat_link.json()['id']}", headers=ADMIN).status_code == 200
    is_problem(client.delete(f"/v1/admin/similarity-links/{link.json()['id']}", headers=ADMIN), 404)
    gone = client.delete(f"/v1/admin/objects/{key}", headers=ADMIN)
    assert gone.status_code == 200 and gone.json()["deleted"] == key
    final = client.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout", "limit": 1000}).json()
    assert final["total"] == before["total"] and client.get(f"/v1/objects/{key}").status_code == 404
    reasons = [c["reason"] for c in client.get("/v1/changes", params={"limit": 6}).json()["items"]]
    assert reasons[0] == f"delete object {key}" and reasons[1].startswith("delete grasp_type link")
    assert reasons[5].startswith(f"add object {key}")


def test_admin_category_is_served_from_the_store(client):
    body = {"name": "glue_stick", "parent": "stationery", "grasp_type": "pen", "shape_group": "slender_rod",
            "layout_group": "stick_with_cap", "layout_description": "a stick with a cap on one end",
            "size_m": [0.06, 0.14], "parts": [{"name": "cap", "touch_code": 0},
                                              {"name": "body", "touch_code": "100,100,100,000,000,0"}]}
    r = client.post("/v1/admin/categories", headers=ADMIN, json=body)
    assert r.status_code == 201, r.text
    assert r.json()["origin"] == "api" and r.json()["parts"][1]["touch_code"] == 73
    assert client.get("/v1/categories/glue_stick").json()["layout_group"] == "stick_with_cap"
    groups = client.get("/v1/groups", params={"kind": "layout"}).json()
    assert {"kind": "layout", "name": "stick_with_cap", "description": "a stick with a cap on one end",
            "categories": ["glue_stick"]} in groups
    assert "glue_stick" in client.get("/v1/grasp-types/pen").json()["categories"]
    is_problem(client.post("/v1/admin/categories", headers=ADMIN, json=body), 409)
    bad = dict(body, name="all_touched", parts=[{"name": "a", "touch_code": 1}, {"name": "b", "touch_code": 2}],
               layout_group="stick_with_cap", layout_description=None)
    assert "leaves some part free" in is_problem(client.post("/v1/admin/categories", headers=ADMIN, json=bad), 422)[
        "detail"]
    is_problem(client.post("/v1/admin/categories", headers=ADMIN, json=dict(body, name="x2", grasp_type="lasso")), 422)


# ------------------------------------------------------------------------------------ OpenAPI


def test_openapi_documents_every_answer(client):
    doc = client.get("/openapi.json").json()
    schemas = doc["components"]["schemas"]
    assert "HTTPValidationError" not in schemas and "ProblemDetail" in schemas
    assert {"joint_names", "joint_positions", "palm_pose", "approach_pose"} <= set(schemas["Grasp"]["properties"])
    assert schemas["GraspAnswerOut"]["properties"]["grasps"]["items"] == {"$ref": "#/components/schemas/Grasp"}
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            codes = set(op["responses"])
            assert any(c.startswith("2") for c in codes), (method, path)
            for code, resp in op["responses"].items():
                if code.startswith(("4", "5")):
                    assert list(resp["content"]) == [PROBLEM], (method, path, code)
            if path.startswith("/v1/admin"):
                assert {"401", "403"} <= codes, (method, path)
    grasps = doc["paths"]["/v1/grasps"]["post"]
    assert set(grasps["requestBody"]["content"]) == {"application/json", "multipart/form-data"}
    assert "GraspRequest" in schemas and "503" in grasps["responses"]
    assert "Retry-After" in grasps["responses"]["503"]["headers"]
