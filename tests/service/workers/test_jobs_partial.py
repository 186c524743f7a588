"""Jobs keep what succeeded: ``run_job`` on a real store with stand-in item tasks (no models, no synthesis).

A job some of whose items fail ends ``done`` with each item's answer or ``null`` at its index and ``item_states``
saying which (with the item's problem); one whose every item fails, or whose request cannot be read, ends
``failed``; a store outage leaves it running; rows written before item states still read.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.store.db import session_scope
from ccfg.service.api.routes.jobs import job_out
from ccfg.service.problems import hide_path
from ccfg.service.subjects import JobSpec, StoredObject
from ccfg.service.workers import tasks
from ccfg.service.workers.errors import TaskError


@pytest.fixture
def ctx(make_store, tmp_path: Path):
    """What ``run_job`` reads of a worker: the store and the home (hidden in problem texts, as a
    :class:`~ccfg.service.workers.tasks.WorkerContext` hides its own)."""
    hide_path(tmp_path, "$CCFG_HOME")
    engine = make_store(tmp_path)
    yield SimpleNamespace(engine=engine, home=tmp_path)
    engine.dispose()


@pytest.fixture
def fake_grasps(monkeypatch, ctx):
    """``grasps`` answers ``{"for": key}``; key ``bad`` is refused (422), ``bug`` raises naming a home path."""
    def grasps(_ctx, payload):
        key = payload["subject"]["object"]
        if key == "bad":
            raise TaskError(422, "bad: cannot be grasped", "/problems/synthesis-input")
        if key == "bug":
            raise ValueError(f"cannot read {ctx.home}/catalog/meshes/bug.ply")
        if key == "store-gone":
            raise sa.exc.OperationalError("SELECT 1", {}, Exception("database is locked"))
        return {"id": key, "for": key, "object": {"name": key}}

    monkeypatch.setitem(tasks.TASKS, "grasps", grasps)


def _job(ctx, keys: list[str], request: dict | None = None) -> str:
    spec = JobSpec(items=[StoredObject(name=k, object=k) for k in keys])
    with session_scope(ctx.engine) as s:
        s.add(store.Job(id=f"job-{'-'.join(keys)}", kind="grasps", state="running", attempts=1,
                        request=request if request is not None else spec.model_dump(mode="json")))
    return f"job-{'-'.join(keys)}"


def _row(ctx, job_id: str) -> dict:
    with session_scope(ctx.engine) as s:
        job = s.get(store.Job, job_id)
        assert job is not None
        return job_out(job)


def test_a_job_whose_items_partly_fail_is_done_and_keeps_the_good_answers(ctx, fake_grasps):
    job_id = _job(ctx, ["a", "bad", "c", "bug"])
    assert tasks.run_job(ctx, job_id) == "done"
    doc = _row(ctx, job_id)
    assert doc["state"] == "done" and doc["problem"] is None
    items = doc["result"]["items"]
    assert [i and i["for"] for i in items] == ["a", None, "c", None]
    assert [s["state"] for s in doc["item_states"]] == ["done", "failed", "done", "failed"]
    assert doc["item_states"][0]["problem"] is None and doc["item_states"][2]["problem"] is None
    bad = doc["item_states"][1]["problem"]
    assert bad["status"] == 422 and bad["type"] == "/problems/synthesis-input"
    assert bad["detail"] == "bad: cannot be grasped"
    bug = doc["item_states"][3]["problem"]
    assert bug["status"] == 500 and bug["type"] == "/problems/internal"
    assert str(ctx.home) not in bug["detail"] and "catalog/meshes/bug.ply" in bug["detail"]
    assert "item_states" not in doc["result"]  # beside result, not inside it


def test_a_job_whose_every_item_fails_is_failed_with_a_summary_and_the_item_states(ctx, fake_grasps):
    job_id = _job(ctx, ["bad", "bug"])
    assert tasks.run_job(ctx, job_id) == "failed"
    doc = _row(ctx, job_id)
    assert doc["state"] == "failed" and doc["result"] is None
    p = doc["problem"]
    assert p["status"] == 422 and p["item"] == 0
    assert p["detail"].startswith("every item failed (2 of 2); item 0: bad: cannot be grasped, item 1: ValueError")
    assert str(ctx.home) not in p["detail"]
    assert [s["state"] for s in doc["item_states"]] == ["failed", "failed"]
    assert doc["item_states"][1]["problem"]["status"] == 500
    # one item alone: the old wording
    one = _job(ctx, ["bad"])
    assert tasks.run_job(ctx, one) == "failed"
    assert _row(ctx, one)["problem"]["detail"] == "item 0: bad: cannot be grasped"


def test_a_job_that_cannot_run_at_all_is_failed_without_item_states(ctx, fake_grasps):
    job_id = _job(ctx, ["x"], request={"items": "not a list"})
    assert tasks.run_job(ctx, job_id) == "failed"
    doc = _row(ctx, job_id)
    assert doc["problem"]["status"] == 400 and doc["result"] is None and doc["item_states"] is None


def test_a_store_outage_leaves_the_job_running_to_be_requeued(ctx, fake_grasps):
    job_id = _job(ctx, ["a", "store-gone"])
    with pytest.raises(sa.exc.OperationalError):
        tasks.run_job(ctx, job_id)
    doc = _row(ctx, job_id)
    assert doc["state"] == "running" and doc["result"] is None and doc["attempts"] == 1


def test_rows_written_before_item_states_still_read():
    def old(state: str, result, problem=None) -> store.Job:
        return store.Job(id="old", kind="touch_codes", state=state, attempts=1, request={"items": [{}, {}]},
                         result=result, problem=problem)

    done = job_out(old("done", {"items": [{"codes": [1]}, {"codes": [2]}]}))
    assert done["result"] == {"items": [{"codes": [1]}, {"codes": [2]}]}
    assert done["item_states"] == [{"state": "done", "problem": None}] * 2
    failed = job_out(old("failed", None, {"type": "/problems/invalid-input", "status": 422, "detail": "item 1: x"}))
    assert failed["result"] is None and failed["item_states"] is None and failed["problem"]["status"] == 422
    queued = job_out(old("queued", None))
    assert queued["result"] is None and queued["item_states"] is None
