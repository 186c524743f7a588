import pytest
from fastapi.testclient import TestClient

from ccfg.kg.catalog.build import Made, Task, insert_object
from ccfg.kg.ontology import default_ontology
from ccfg.kg.ontology.sync import load_into
from ccfg.kg.store import db
from ccfg.service.api.app import create_app
from ccfg.service.settings import get_settings


@pytest.fixture
def client(sqlite_url):
    db.upgrade(sqlite_url)
    engine = db.make_engine(sqlite_url)
    with db.session_scope(engine) as s:
        load_into(s, default_ontology())
        insert_object(s, Made(Task("mug/0000", "mug", "test", 1), "catalog/meshes/mug/0000.ply", "ab" * 32,
                              {"seed": 1}, [("body", 0, 100, 0.8), ("handle", 0b101, 20, 0.2)]))
    engine.dispose()
    with TestClient(create_app(get_settings().model_copy(update={"warm_up": False}))) as c:
        yield c


def test_health(client):
    r = client.get("/health")
    assert r.status_code == 200
    body = r.json()
    assert body["database"] == "sqlite" and body["schema_is_head"] and body["kg_version"] == 2
    assert body["catalog_fingerprint"] is None and body["warnings"] == []


def test_health_warns_of_checkpoints_of_another_catalog(client, sqlite_url):
    from ccfg.kg import store
    from ccfg.kg.catalog.build import FINGERPRINT_META
    from ccfg.models.weights import sidecars

    engine = db.make_engine(sqlite_url)
    with db.session_scope(engine) as s:
        store.set_meta(s, FINGERPRINT_META, {"sha256": "0" * 64, "objects": 1})
    engine.dispose()
    body = client.get("/health").json()
    assert body["status"] == "ok" and body["catalog_fingerprint"] == "0" * 64
    cited = [n for n, side in sidecars().items() if side.get("catalog_fingerprint")]
    assert cited and len(body["warnings"]) == len(cited)
    assert all("trained on catalog" in w and "000000000000" in w for w in body["warnings"])


def test_categories(client):
    cats = client.get("/v1/categories").json()
    assert len(cats) == 51
    drill = client.get("/v1/categories/drill").json()
    trigger = next(p for p in drill["parts"] if p["name"] == "trigger")
    assert trigger["touch_code_text"] == "000,100,000,000,000,0" and trigger["hand_parts"] == ["index.distal"]
    assert client.get("/v1/ontology").json()["groups"] == {"shape": 12, "layout": 17, "grasp_type": 9}


def test_problem_details(client):
    r = client.get("/v1/categories/spaceship")
    assert r.status_code == 404 and r.headers["content-type"] == "application/problem+json"
    assert r.json() == {"type": "/problems/not-found", "title": "Not Found", "status": 404,
                        "detail": "no category 'spaceship'", "instance": "/v1/categories/spaceship"}
    r = client.get("/v1/objects", params={"split": "dev"})
    assert r.status_code == 422 and r.json()["errors"][0]["loc"] == ["query", "split"]
    assert client.get("/nowhere").headers["content-type"] == "application/problem+json"


def test_objects(client):
    page = client.get("/v1/objects", params={"category": "mug"}).json()
    assert page["total"] == 1 and page["items"][0]["key"] == "mug/0000"
    obj = client.get("/v1/objects/mug/0000").json()
    assert obj["units"] == "m" and "bounding-box centre" in obj["frame"]
    assert [p["name"] for p in obj["parts"]] == ["body", "handle"]
    assert obj["parts"][1]["touch_code_text"] == "101,000,000,000,000,0"
    assert client.get("/v1/objects/mug/9999").status_code == 404
    assert client.get("/v1/catalog/stats").json()["objects"] == 1
