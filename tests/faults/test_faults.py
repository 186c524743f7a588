"""Faults, for real: the store restarted under requests, an admin insert interrupted by ``kill -9``, the
service restarted, a Celery worker killed in the middle of a job.

Each proves the service's promise under that fault: answers stay problem documents (503 while a part is
down, never a 500 or a hang), it recovers without a restart, and nothing accepted is lost, nothing
half-made is left.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

from ccfg.kg.catalog.shapes import generate
from tests.faults.conftest import Cluster, kill, served
from tests.service.conftest import (
    ADMIN_KEY,
    celery_worker,
    copy_rows,
    live_server,
    make_home,
    settings_for,
    wait_for_job,
    wait_for_worker,
)

ADMIN = {"X-API-Key": ADMIN_KEY}
PROBLEM = "application/problem+json"


def mug_upload(seed: int) -> dict:
    return {"mesh": (f"mug{seed}.ply", generate("mug", seed).mesh.to_ply_bytes())}


def upload_files(home: Path) -> set[str]:
    return {p.name for p in (home / "catalog" / "meshes").glob("*/upload-*.ply")} | \
        {p.name for p in (home / "catalog" / "samples").glob("*/upload-*.npz")}


# ------------------------------------------------------------------------------------ PostgreSQL


def test_postgres_restart_under_requests(pg_cluster: Cluster, store_template: Path, tmp_path: Path) -> None:
    """The store stops while requests run: 503 problem documents (Retry-After) while it is down, none slower
    than the connect time-out, and answers again once it is back, the same process, nothing restarted."""
    home = make_home(store_template, tmp_path / "home")
    copy_rows(f"sqlite:///{store_template / 'ccfg.sqlite'}", pg_cluster.url)
    seen: list[tuple[float, int, str]] = []
    stop = threading.Event()

    def hammer(client: httpx.Client) -> None:
        paths = ["/health", "/v1/objects?limit=2", "/v1/categories/mug", "/v1/graph/neighbours/mug/0000"]
        i = 0
        while not stop.is_set():
            t0 = time.monotonic()
            r = client.get(paths[i % len(paths)])
            seen.append((time.monotonic() - t0, r.status_code, r.headers.get("content-type", "")))
            if r.status_code == 503:
                assert r.json()["type"] == "/problems/store-unavailable" and int(r.headers["retry-after"]) >= 1
            i += 1
            time.sleep(0.05)

    with live_server(settings_for(home, pg_cluster.url, warm_up=False)) as c:
        with ThreadPoolExecutor(2) as pool:
            runs = [pool.submit(hammer, c) for _ in range(2)]
            time.sleep(2)
            pg_cluster.stop("fast")
            down_from = len(seen)
            time.sleep(4)
            down = seen[down_from:]
            pg_cluster.start()
            deadline = time.monotonic() + 60
            while c.get("/health").status_code != 200:
                assert time.monotonic() < deadline, "no recovery within 60 s"
                time.sleep(0.3)
            stop.set()
            for run in runs:
                run.result()
        assert {s for _, s, _ in seen} <= {200, 503}, sorted({s for _, s, _ in seen})
        assert any(s == 503 for _, s, _ in down) and all(s == 503 for _, s, _ in down[3:])
        assert all(ct == PROBLEM for _, status, ct in seen if status == 503)
        assert max(t for t, _, _ in seen) < 15, "a request hung while the store was down"
        # the same process serves reads and writes again, and its worker lived through it
        assert c.get("/v1/objects", params={"category": "mug"}).json()["total"] >= 2
        link = c.post("/v1/admin/similarity-links", headers=ADMIN, json={"kind": "shape",
                                                                         "objects": ["mug/0000", "hammer/0000"]})
        assert link.status_code == 201, link.text
        assert c.get("/readyz").json()["checks"]["worker"]["alive"]


# ------------------------------------------------------------------------------------ kill -9 and restart


def test_interrupted_insert_and_restart_keep_what_was_accepted(store_template: Path, tmp_path: Path) -> None:
    """An admin insert killed between its files and its commit leaves no row and (after the restart's sweep)
    no file; everything accepted before the kill (an object, a finished job, a queued job) is there after."""
    home = make_home(store_template, tmp_path / "home")
    log = tmp_path / "serve.log"
    with served(home, log) as s:
        added = s.client.post("/v1/admin/objects", headers=ADMIN, files=mug_upload(1), data={"category": "mug"})
        assert added.status_code == 201, added.text
        key = added.json()["key"]
        done = wait_for_job(s.client, s.client.post("/v1/jobs", json={"items": [{"object": "mug/0000"}]})
                            .headers["location"])
        assert done["state"] == "done"
        files_before = upload_files(home)
        # a writer holds the store's write lock: the insert writes its files, then waits at its INSERT
        lock = sqlite3.connect(home / "ccfg.sqlite", isolation_level=None)
        lock.execute("BEGIN IMMEDIATE")
        queued = s.client.post("/v1/jobs", json={"items": [{"object": "hammer/0000"}, {"object": "mug/0001"}]})
        sent = threading.Thread(target=lambda: _post_quietly(s.client, mug_upload(2)), daemon=True)
        sent.start()
        deadline = time.monotonic() + 30
        while len(upload_files(home)) < len(files_before) + 2:  # its mesh and samples are on disk
            assert time.monotonic() < deadline, "the insert never wrote its files"
            time.sleep(0.02)
        kill(s.proc)  # kill -9 between the files and the commit
        lock.rollback()
        lock.close()
    assert queued.status_code in (202, 503), queued.text  # accepted, or refused while the lock was held
    orphan = upload_files(home) - files_before
    assert orphan, "the killed insert left no files: the test did not hit the window"
    with served(home, log) as s:  # the restart: its sweep removes what the kill left
        assert upload_files(home) == files_before
        objects = s.client.get("/v1/objects", params={"source": "upload"}).json()
        assert [o["key"] for o in objects["items"]] == [key]  # the accepted one, and no half of the other
        assert s.client.get(f"/v1/objects/{key}/mesh").status_code == 200
        assert s.client.get(f"/v1/jobs/{done['id']}").json() == done
        if queued.status_code == 202:
            redone = wait_for_job(s.client, queued.headers["location"])
            assert redone["state"] == "done", redone
        # the same fault without the kill: the insert fails at the store's busy time-out, and cleans up itself
        lock = sqlite3.connect(home / "ccfg.sqlite", isolation_level=None)
        lock.execute("BEGIN IMMEDIATE")
        try:
            r = s.client.post("/v1/admin/objects", headers=ADMIN, files=mug_upload(3), data={"category": "mug"})
        finally:
            lock.rollback()
            lock.close()
        assert r.status_code == 503 and r.headers["content-type"] == PROBLEM, r.text
        assert upload_files(home) == files_before
        assert s.client.get("/v1/objects", params={"source": "upload"}).json()["total"] == 1


def _post_quietly(client: httpx.Client, files: dict) -> None:
    try:
        client.post("/v1/admin/objects", headers=ADMIN, files=files, data={"category": "mug"}, timeout=60)
    except httpx.HTTPError:
        pass  # the server is killed under this request


# ------------------------------------------------------------------------------------ Celery


def test_killed_celery_worker_job_is_redone(store_template: Path, tmp_path: Path, redis_url: str) -> None:
    """``kill -9`` of the only worker in the middle of a job: the API stays up and says so (503 no worker), and
    the job's task comes back to the next worker (late ack, visibility time-out), which claims it again and
    finishes it: done, attempts 2 (a job whose worker is lost 3 times ends failed with a reason)."""
    import secrets

    home = make_home(store_template, tmp_path / "home")
    settings = settings_for(home, worker="celery", redis_url=redis_url, queue_name=f"ccfg-fault-{secrets.token_hex(4)}",
                            visibility_timeout_s=10, request_timeout_s=20)
    keys = ["mug/0000", "mug/0001", "hammer/0000", "hammer/0001", "glue_gun/0000", "glue_gun/0001"]
    with live_server(settings, wait_ready=False) as c:
        with celery_worker(settings, tmp_path / "w1.log") as w1:
            wait_for_worker(c, timeout=240)
            job = c.post("/v1/jobs", json={"items": [{"object": k} for k in keys], "k": 1})
            assert job.status_code == 202, job.text
            deadline = time.monotonic() + 120
            while c.get(job.headers["location"]).json()["state"] != "running":
                assert time.monotonic() < deadline, "the job never started"
                time.sleep(0.2)
            kill(w1)
        assert c.get("/health").status_code == 200
        assert c.get(job.headers["location"]).json()["state"] == "running"
        deadline = time.monotonic() + 40  # the dead worker's heartbeat expires (20 s after its last beat, 5 s apart)
        while c.get("/readyz").json()["checks"]["worker"].get("workers"):
            assert time.monotonic() < deadline, "the killed worker's heartbeat never expired"
            time.sleep(0.5)
        r = c.post("/v1/grasps", json={"object": "mug/0000"})
        assert r.status_code == 503 and r.json()["type"] == "/problems/no-worker", r.text
        with celery_worker(settings, tmp_path / "w2.log"):
            final = wait_for_job(c, job.headers["location"], timeout=300)
    assert final["state"] == "done" and final["attempts"] == 2, json.dumps(final)[:500]
    assert [a["object"]["name"] for a in final["result"]["items"]] == keys
