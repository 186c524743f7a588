"""Parallel admin writes on a live server: 8 identical uploads, links and deletes answer 201/409 and 200/404
only (never a 500), one change-log entry each effective write, and the store checks clean afterwards."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from threading import Barrier
from typing import Any

import httpx

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.store import db
from ccfg.kg.store.integrity import check_store
from tests.service.conftest import ADMIN_KEY, live_server, make_home, settings_for

ADMIN = {"X-API-Key": ADMIN_KEY}
N = 8


def together(base: Any, send: Any) -> list[httpx.Response]:
    """``send(client, i)`` from ``N`` threads at once (a client on ``base`` each)."""
    start = Barrier(N)

    def one(i: int) -> httpx.Response:
        with httpx.Client(base_url=base, timeout=120) as client:
            start.wait()
            return send(client, i)

    with ThreadPoolExecutor(N) as pool:
        return list(pool.map(one, range(N)))


def statuses(responses: list[httpx.Response]) -> list[int]:
    return sorted(r.status_code for r in responses)


def test_parallel_admin_writes_one_wins(store_template: Path, tmp_path: Path) -> None:
    home = make_home(store_template, tmp_path / "home")
    mesh = generate("mug", 11).mesh.to_ply_bytes()
    with live_server(settings_for(home, warm_up=False), wait_ready=False) as c:
        def upload(client: httpx.Client, _: int) -> httpx.Response:
            return client.post("/v1/admin/objects", headers=ADMIN, files={"mesh": ("mug.ply", mesh)},
                               data={"category": "mug"})
        added = together(c.base_url, upload)
        assert statuses(added) == [201] + [409] * (N - 1), [r.text for r in added if r.status_code not in (201, 409)]
        key = next(r.json()["key"] for r in added if r.status_code == 201)

        def link(client: httpx.Client, i: int) -> httpx.Response:
            ends = [key, "mug/0000"] if i % 2 else ["mug/0000", key]
            return client.post("/v1/admin/similarity-links", headers=ADMIN, json={"kind": "shape", "objects": ends})
        assert statuses(together(c.base_url, link)) == [201] + [409] * (N - 1)
        assert len(c.get("/v1/similarity-links", params={"object": key}).json()["items"]) == 1

        def delete(client: httpx.Client, _: int) -> httpx.Response:
            return client.delete(f"/v1/admin/objects/{key}", headers=ADMIN)
        assert statuses(together(c.base_url, delete)) == [200] + [404] * (N - 1)
        reasons = [ch["reason"] for ch in c.get("/v1/changes", params={"limit": 100}).json()["items"]]
        assert sum(r.startswith(f"add object {key}") for r in reasons) == 1
        assert sum(r.startswith("add shape link") for r in reasons) == 1
        assert reasons.count(f"delete object {key}") == 1
    engine = db.make_engine(f"sqlite:///{home / 'ccfg.sqlite'}")
    try:
        report = check_store(engine, home)
    finally:
        engine.dispose()
    assert report.ok, report
