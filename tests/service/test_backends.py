"""Both databases and both worker backends for real: PostgreSQL with the in-process worker, the Celery
backend (Redis, ``ccfg worker`` in a subprocess) on PostgreSQL, jobs across restarts, the bounded queue
and micro-batching of concurrent grasp requests.
"""

from __future__ import annotations

import json
import secrets
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.subjects import JobSpec, StoredObject
from ccfg.synthesis.options import GraspOptions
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
DRILL = "035_power_drill"


@pytest.fixture(scope="module")
def pg_home(store_template: Path, postgres_database: str, tmp_path_factory: pytest.TempPathFactory):
    """A home with the template's files and its rows in the session's PostgreSQL database (emptied first)."""
    engine = sa.create_engine(postgres_database, poolclass=sa.pool.NullPool)
    with engine.begin() as conn:
        conn.execute(sa.text("DROP SCHEMA public CASCADE"))
        conn.execute(sa.text("CREATE SCHEMA public"))
    engine.dispose()
    home = make_home(store_template, tmp_path_factory.mktemp("pg") / "home")
    copy_rows(f"sqlite:///{store_template / 'ccfg.sqlite'}", postgres_database)
    return home, postgres_database


def add_labelled_scan(client, ycb_dir: Path, name: str = DRILL) -> dict:
    """A YCB scan with its ground-truth labels, added through the admin API as a known object."""
    from ccfg.kg.scans import labelled_scan

    scan = labelled_scan(name, ycb_dir)
    labels = [scan.mesh.part_names[i] for i in scan.mesh.face_part]
    r = client.post("/v1/admin/objects", headers=ADMIN, files={"mesh": (f"{name}.ply", scan.mesh.to_ply_bytes())},
                    data={"category": scan.category, "labels": json.dumps({"face_labels": labels})})
    assert r.status_code == 201, r.text
    return r.json()


def leave_running_job(url: str, keys: list[str]) -> str:
    """A job as a process killed mid-job leaves it: running, one attempt, no result."""
    job_id = uuid.uuid4().hex
    engine = db.make_engine(url)
    with db.session_scope(engine) as s:
        s.add(store.Job(id=job_id, kind="grasps", state="running", attempts=1, started_at=store.utcnow(),
                        request=JobSpec(items=[StoredObject(object=k, name=k) for k in keys],
                                        options=GraspOptions(k=1).to_json()).model_dump(mode="json")))
    engine.dispose()
    return job_id


# ------------------------------------------------------------------------------ PostgreSQL, in-process


def test_postgres_grasps_admin_and_jobs_across_restarts(pg_home, ycb_dir):
    home, url = pg_home
    settings = settings_for(home, url)
    with live_server(settings) as c:
        assert c.get("/health").json()["database"] == "postgresql"
        g = c.post("/v1/grasps", json={"object": "glue_gun/0000", "k": 1})
        assert g.status_code == 201 and g.json()["grasps"][0]["grasp_type"] == "drill"
        before = c.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout", "limit": 1000}).json()
        added = add_labelled_scan(c, ycb_dir)
        after = c.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout", "limit": 1000}).json()
        assert after["total"] == before["total"] + 1 and after["neighbours"][0]["key"] == added["key"]
        link = c.post("/v1/admin/similarity-links", headers=ADMIN,
                      json={"kind": "layout", "objects": ["drill/0000", "mug/0000"]})
        assert link.status_code == 201
        assert c.get("/v1/graph/neighbours/drill/0000", params={"kind": "layout"}).json()["neighbours"][0]["key"] \
            == "mug/0000"
        job = c.post("/v1/jobs", json={"items": [{"object": "mug/0001"}], "k": 1})
        done = wait_for_job(c, job.headers["location"])
        assert done["state"] == "done"
    stale = leave_running_job(url, ["hammer/0001"])
    with live_server(settings) as c:  # a restart: the store keeps the answers, the job left running is redone
        assert c.get(job.headers["location"]).json() == done
        assert c.get(f"/v1/grasps/{g.json()['id']}").json()["grasps"] == g.json()["grasps"]
        redone = wait_for_job(c, f"/v1/jobs/{stale}")
        assert redone["state"] == "done" and redone["attempts"] == 2
        assert redone["result"]["items"][0]["object"]["name"] == "hammer/0001"
        assert c.get(f"/v1/objects/{added['key']}").status_code == 200


# ------------------------------------------------------------------------------ Celery


@pytest.fixture(scope="module")
def celery_setup(pg_home, redis_url, tmp_path_factory):
    home, url = pg_home
    queue = f"ccfg-test-{secrets.token_hex(4)}"
    settings = settings_for(home, url, worker="celery", redis_url=redis_url, queue_name=queue,
                            visibility_timeout_s=120)
    log = tmp_path_factory.mktemp("celery") / "worker.log"
    with celery_worker(settings, log) as proc:
        yield settings, proc, log


def test_celery_worker_serves_and_follows_admin_edits(celery_setup, ycb_dir):
    settings, proc, log = celery_setup
    with live_server(settings, wait_ready=False) as c:
        try:
            ready = wait_for_worker(c, timeout=240)
        except TimeoutError:
            pytest.fail(f"no Celery worker came up; its log:\n{log.read_text()[-3000:]}")
        worker = ready["checks"]["worker"]
        assert worker["backend"] == "celery" and worker["workers"][0]["synthesis"] is True
        g = c.post("/v1/grasps", json={"object": "hammer/0000", "k": 1})
        assert g.status_code == 201, g.text
        assert g.json()["grasps"][0]["grasp_type"] == "hammer"
        added = add_labelled_scan(c, ycb_dir, "048_hammer")
        g2 = c.post("/v1/grasps", json={"object": added["key"], "k": 1})  # the running worker sees the new object
        assert g2.status_code == 201 and g2.json()["kg_version"] == added["kg_version"]
        deadline = time.monotonic() + 30  # and its heartbeat reports the graph version it now follows
        while c.get("/readyz").json()["checks"]["worker"]["workers"][0]["graph_version"] != added["kg_version"]:
            assert time.monotonic() < deadline, "the worker's graph version did not follow"
            time.sleep(0.5)
        tc = c.post("/v1/touch-codes", files={"mesh": (f"{DRILL}.ply", (ycb_dir / f"{DRILL}.ply").read_bytes())})
        assert tc.status_code in (200, 503), tc.text
        if tc.status_code == 503:
            assert tc.json()["type"] == "/problems/model-not-ready"
        job = c.post("/v1/jobs", json={"items": [{"object": "mug/0000"}, {"object": added["key"]}], "k": 1})
        assert job.status_code == 202
        done = wait_for_job(c, job.headers["location"])
        assert done["state"] == "done" and len(done["result"]["items"]) == 2
    with live_server(settings, wait_ready=False) as c:  # the API restarted: the job is still there
        assert c.get(job.headers["location"]).json() == done
    assert proc.poll() is None, log.read_text()[-2000:]


def test_celery_settings_redeliver_a_killed_workers_task(celery_setup):
    from ccfg.service.workers.celery_app import make_celery

    settings, _, _ = celery_setup
    conf = make_celery(settings).conf
    assert conf.task_acks_late and conf.task_reject_on_worker_lost and conf.worker_prefetch_multiplier == 1
    assert conf.broker_transport_options["visibility_timeout"] == 120 < 3600


# ------------------------------------------------------------------------------ queue and batching


def _concurrent_grasps(client, keys: list[str]) -> list:
    with ThreadPoolExecutor(len(keys)) as pool:
        return list(pool.map(lambda k: client.post("/v1/grasps", json={"object": k, "k": 1}), keys))


KEYS = ["mug/0000", "mug/0001", "hammer/0000", "hammer/0001", "glue_gun/0000", "glue_gun/0001"]


def test_batching_takes_waiting_requests_together(store_template, tmp_path):
    home = make_home(store_template, tmp_path / "home")
    with live_server(settings_for(home, batching=True, batch_max=8, batch_wait_ms=300)) as c:
        answers = _concurrent_grasps(c, KEYS)
        assert [r.status_code for r in answers] == [201] * len(KEYS)
        assert [r.json()["object"]["name"] for r in answers] == KEYS  # each request its own object's answer
        stats = c.get("/readyz").json()["checks"]["worker"]["stats"]
        assert stats["largest_batch"] >= 2 and stats["batched_requests"] >= 2
    with live_server(settings_for(home, batching=False, queue_size=2)) as c:
        answers = _concurrent_grasps(c, KEYS)
        codes = sorted(r.status_code for r in answers)
        assert 201 in codes and 503 in codes  # two wait, one runs: the rest find the queue full
        full = next(r for r in answers if r.status_code == 503)
        assert full.headers["content-type"] == "application/problem+json"
        assert int(full.headers["retry-after"]) >= 1 and full.json()["type"] == "/problems/queue-full"
        assert c.get("/readyz").json()["checks"]["worker"]["stats"]["largest_batch"] == 1
