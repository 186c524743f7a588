"""The bad-input corpus (:mod:`tests.service.corpus`) against the real app over HTTP and the CLI.

Each input gets a 4xx problem document (small: nothing huge echoed) or a correct answer, never a 5xx
or a hang, and leaves no object, job, upload array or catalog file behind; the CLI answers each refused
one with exactly one ``error:`` line and a non-zero exit.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.store import db
from tests.service.conftest import ADMIN_KEY, live_server, make_home, one_error_line, settings_for
from tests.service.corpus import Bad, corpus, import_cases, json_bodies, label_cases, mug

ADMIN = {"X-API-Key": ADMIN_KEY}
PROBLEM = "application/problem+json"
CORPUS = corpus()


@pytest.fixture(scope="module")
def home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_home(store_template, tmp_path_factory.mktemp("bad_input") / "home")


@pytest.fixture(scope="module")
def client(home: Path):
    with live_server(settings_for(home, max_candidates=2)) as c:
        yield c


def snapshot(home: Path) -> dict:
    """What must not grow with a refused input: rows of objects and jobs, upload arrays, catalog files."""
    engine = db.make_engine(f"sqlite:///{home / 'ccfg.sqlite'}")
    try:
        with db.session_scope(engine) as s:
            rows = {"objects": s.scalar(sa.select(sa.func.count()).select_from(store.Object)),
                    "jobs": s.scalar(sa.select(sa.func.count()).select_from(store.Job)),
                    "answer_ids": set(s.scalars(sa.select(store.GraspAnswer.id)))}
    finally:
        engine.dispose()
    # the key locks (kg.store.files: at most 256 lock files, kept) are not data
    files = {str(p.relative_to(home)) for p in (home / "catalog").rglob("*")
             if p.is_file() and p.parent.name != "locks"}
    return rows | {"catalog": files, "uploads": sorted((home / "uploads").glob("*")),
                   "answers": {p.stem for p in (home / "answers").glob("*.ply")}}


def assert_nothing_left(before: dict, after: dict) -> None:
    assert after["objects"] == before["objects"] and after["jobs"] == before["jobs"]
    assert after["catalog"] == before["catalog"], after["catalog"] ^ before["catalog"]
    assert after["uploads"] == []
    assert after["answers"] <= after["answer_ids"]  # an answer's mesh only with its stored answer


def answered(r, allowed: tuple[int, ...]) -> dict | None:
    """``r`` has one of the ``allowed`` statuses; an error is a small problem document."""
    assert r.status_code in allowed, (r.status_code, r.text[:500])
    if r.status_code >= 400:
        assert r.headers["content-type"] == PROBLEM, r.headers["content-type"]
        assert len(r.content) < 4096, f"{len(r.content)} bytes: an input echoed?"
        body = r.json()
        assert body["status"] == r.status_code and body["detail"]
        return body
    return None


# ------------------------------------------------------------------------------------ the API


@pytest.mark.parametrize("bad", CORPUS, ids=[b.what for b in CORPUS])
def test_api_meshes(client, home: Path, bad: Bad) -> None:
    before = snapshot(home)
    form = {k: v for k, v in bad.form.items() if k != "category"}
    answered(client.post("/v1/touch-codes", files={"mesh": (bad.name, bad.data)}, data=form), bad.api)
    labelled = {"category": "mug", "k": "1", "units": "m"} | bad.form
    g = client.post("/v1/grasps", files={"mesh": (bad.name, bad.data)}, data=labelled)
    problem = answered(g, bad.labelled_api)
    if problem and "hammer" in labelled.values():
        assert "those of mug" in problem["detail"]  # the known wrong-category case names the parts' category
    if g.status_code == 201:
        assert "/" not in g.json()["object"]["name"] and len(g.json()["object"]["name"]) <= 100
    a = client.post("/v1/admin/objects", headers=ADMIN, files={"mesh": (bad.name, bad.data)},
                    data={k: v for k, v in labelled.items() if k in ("category", "units")})
    answered(a, bad.labelled_api)
    if a.status_code == 201:  # a usable object with an odd name: stored under its content key, then removed
        key = a.json()["key"]
        shown = client.get(f"/v1/objects/{key}").json()["generator_params"]["uploaded_as"]
        assert "/" not in shown and "\u202e" not in shown
        assert client.delete(f"/v1/admin/objects/{key}", headers=ADMIN).status_code == 200
    assert_nothing_left(before, snapshot(home))


@pytest.mark.parametrize("what, labels", label_cases(), ids=[w for w, _ in label_cases()])
def test_api_labels(client, home: Path, what: str, labels: object) -> None:
    before = snapshot(home)
    data = mug().to_ply_bytes()
    for path, headers in (("/v1/grasps", {}), ("/v1/admin/objects", ADMIN)):
        r = client.post(path, headers=headers, files={"mesh": ("mug.ply", data)},
                        data={"category": "mug", "labels": json.dumps(labels)})
        answered(r, (422,))
    assert_nothing_left(before, snapshot(home))


@pytest.mark.parametrize("what, body, status", json_bodies(), ids=[w for w, _, _ in json_bodies()])
def test_api_json_bodies(client, home: Path, what: str, body: bytes, status: int) -> None:
    before = snapshot(home)
    for path in ("/v1/touch-codes", "/v1/grasps", "/v1/jobs"):
        wrapped = body
        if path != "/v1/touch-codes" and status != 400:
            cloud = json.loads(body)
            wrapped = json.dumps({"point_cloud": cloud} if path == "/v1/grasps" else
                                 {"items": [{"point_cloud": cloud}]}).encode()
        r = client.post(path, content=wrapped, headers={"content-type": "application/json"})
        answered(r, (status,))
    assert_nothing_left(before, snapshot(home))


def test_api_edge(client) -> None:
    """URLs, hosts, headers and numbers a hostile client sends."""
    answered(client.get("/v1/objects", params={"offset": 9223372036854775808}), (422,))
    answered(client.delete("/v1/admin/similarity-links/99999999999999999999999", headers=ADMIN), (422,))
    answered(client.get("/v1/objects/" + "x" * 7000), (404,))
    answered(client.get("/v1/objects/" + "x" * 9000), (414,))
    answered(client.get("/health", headers={"Host": "evil.example"}), (400,))
    answered(client.get("/health", headers={"X-Padding": "p" * 40_000}), (431,))
    answered(client.post("/v1/grasps", json={"object": "mug/0000", "seed": 2**70}), (422,))
    answered(client.post("/v1/grasps", files={"mesh": ("m.ply", mug().to_ply_bytes())},
                         data={"category": "mug", "support_plane_z": "nan"}), (422,))
    answered(client.post("/v1/grasps", files={"mesh": ("m.ply", mug().to_ply_bytes())},
                         data={"category": "mug", "k": "9" * 5000}), (422,))
    answered(client.post("/v1/admin/objects", headers=ADMIN, files={"mesh": ("m.ply", mug().to_ply_bytes())},
                         data={"category": "mug", "split": "x" * 10_000}), (422,))
    r = client.get("/health")
    assert r.headers["x-content-type-options"] == "nosniff" and r.headers["x-frame-options"] == "DENY"
    assert r.headers["content-security-policy"].startswith("default-src 'none'")


def test_docs_render_from_local_assets(client) -> None:
    """/docs and /redoc load nothing from another host: every asset they name is served here."""
    import re

    for page in ("/docs", "/redoc"):
        html = client.get(page)
        assert html.status_code == 200 and "script-src 'self'" in html.headers["content-security-policy"]
        urls = re.findall(r'(?:src|href)="([^"]+)"', html.text)
        assert urls and all(u.startswith("/") for u in urls), urls
        for url in urls:
            asset = client.get(url)
            assert asset.status_code == 200 and len(asset.content) > 100, url
    assert client.get("/docs-assets/swagger-ui-bundle.js").content.startswith(b"/*! For license")


# ------------------------------------------------------------------------------------ the CLI


@pytest.mark.parametrize("bad", [b for b in CORPUS if b.cli], ids=[b.what for b in CORPUS if b.cli])
def test_cli_grasp_refuses(tmp_path: Path, run_cli, bad: Bad) -> None:
    path = tmp_path / Path(bad.name).name
    path.write_bytes(bad.data)
    args = ["grasp", str(path), "--category", bad.form.get("category", "mug"), "--units", bad.form.get("units", "m")]
    one_error_line(*run_cli(*args)[::2], bad.cli)


@pytest.mark.parametrize("bad", [b for b in CORPUS if not b.cli], ids=[b.what for b in CORPUS if not b.cli])
def test_cli_grasp_accepts(tmp_path: Path, bad: Bad) -> None:
    """Odd but usable meshes pass the CLI's input checks (the grasp itself is tested in test_grasp.py)."""
    from ccfg.synthesis.inputs import from_mesh_file

    path = tmp_path / Path(bad.name).name
    path.write_bytes(bad.data)
    gi = from_mesh_file(path, "mug")
    assert gi.category == "mug" and gi.mesh.present_parts() == ["body", "handle"]


def test_cli_grasp_ten_million_faces(tmp_path: Path, run_cli) -> None:
    """A real 10 M-face PLY (140 MB) is refused from its header, before its body is parsed."""
    import numpy as np

    n = 10_000_000
    header = (f"ply\nformat binary_little_endian 1.0\ncomment parts body handle\nelement vertex 3\n"
              f"property double x\nproperty double y\nproperty double z\nelement face {n}\n"
              "property list uchar int vertex_indices\nproperty uchar part\nend_header\n").encode()
    rec = np.zeros(n, dtype=[("n", "u1"), ("v", "<i4", (3,)), ("part", "u1")])
    rec["n"], rec["v"] = 3, (0, 1, 2)
    path = tmp_path / "ten_million.ply"
    with open(path, "wb") as f:
        f.write(header + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "<f8").tobytes())
        rec.tofile(f)
    one_error_line(*run_cli("grasp", str(path), "--category", "mug")[::2], "10000000 faces")


@pytest.fixture(scope="module")
def import_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ccfg.kg.ontology.sync import prepare_store

    home = tmp_path_factory.mktemp("import_home")
    engine = prepare_store(f"sqlite:///{home / 'ccfg.sqlite'}")
    engine.dispose()
    return home


@pytest.mark.parametrize("what, text, word", import_cases(), ids=[w for w, _, _ in import_cases()])
def test_cli_import_refuses(tmp_path: Path, import_home: Path, monkeypatch, run_cli, what: str, text, word: str):
    from ccfg.kg.settings import get_settings

    monkeypatch.setenv("CCFG_HOME", str(import_home))
    monkeypatch.setenv("CCFG_DATABASE_URL", f"sqlite:///{import_home / 'ccfg.sqlite'}")
    get_settings.cache_clear()
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "thing.ply").write_bytes(mug().to_ply_bytes())
    (folder / "thing.json").write_bytes(text if isinstance(text, bytes) else text.encode())
    one_error_line(*run_cli("catalog", "import", str(folder))[::2], word)
    assert not (import_home / "catalog").exists()  # nothing stored, no file written
    get_settings.cache_clear()
