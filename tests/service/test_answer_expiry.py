"""Expired grasp answers through the API: 410 with when and why (the answer, its scene and its picture), 404 for
an id never stored, and the app's lifespan sweeping them at start-up and periodically."""

from __future__ import annotations

import time
import uuid
from datetime import timedelta
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from ccfg.kg import store
from ccfg.kg.store.db import session_scope
from ccfg.service.api.app import create_app
from ccfg.service.settings import Settings
from ccfg.service.workers.sweep import AnswerLimits, expire_answers, sweep_answers

TTL = 3600.0


def settings_for(home: Path, url: str, **kw: object) -> Settings:
    return Settings(home=home, database_url=url, warm_up=False, answer_ttl_s=TTL, answer_max_mb=1.0, **kw)


def add_answer(engine, age_s: float, pad: int = 100) -> str:
    answer_id = uuid.uuid4().hex
    with session_scope(engine) as s:
        s.add(store.GraspAnswer(id=answer_id, kg_version=0, subject={"name": "mug", "grasp_type": "power"},
                                grasps=[{"pad": "x" * pad}], timings={},
                                created_at=store.utcnow() - timedelta(seconds=age_s)))
    return answer_id


@pytest.fixture
def app_on(db_engine, tmp_path):
    """``(engine, settings, client)``: an app on the migrated store (no lifespan: no worker is needed for these)."""
    settings = settings_for(tmp_path, db_engine.url.render_as_string(hide_password=False))
    app = create_app(settings)
    yield db_engine, settings, TestClient(app)
    app.state.engine.dispose()


def test_expired_answer_is_gone_with_when_and_why(app_on):
    engine, settings, client = app_on
    old, new = add_answer(engine, 2 * TTL), add_answer(engine, 10)
    assert sweep_answers(engine, settings.home, AnswerLimits.of(settings))["expired"] == 1
    assert client.get(f"/v1/grasps/{new}").status_code == 200
    for path in ("", "/scene.glb", "/render.png?rank=0"):
        r = client.get(f"/v1/grasps/{old}{path}")
        assert r.status_code == 410, (path, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
        body = r.json()
        assert body["type"] == "/problems/expired" and body["reason"] == "ttl" and body["ttl_s"] == TTL
        assert "expired at" in body["detail"] and f"kept {TTL:g} s" in body["detail"]
        assert body["expired_at"] > body["created_at"]
        assert str(settings.home) not in r.text


def test_answer_evicted_by_the_cap_says_so(app_on):
    engine, settings, client = app_on
    old = add_answer(engine, 20, pad=600_000)
    new = add_answer(engine, 10, pad=600_000)  # two of 0.6 MB: over the 1 MB cap, the older goes
    assert sweep_answers(engine, settings.home, AnswerLimits.of(settings))["evicted"] == 1
    assert client.get(f"/v1/grasps/{new}").status_code == 200
    body = client.get(f"/v1/grasps/{old}").json()
    assert body["status"] == 410 and body["reason"] == "cap" and "beyond 1 MB" in body["detail"]


def test_unknown_and_forgotten_ids_are_404(app_on):
    engine, settings, client = app_on
    for path in ("", "/scene.glb", "/render.png"):
        assert client.get(f"/v1/grasps/{uuid.uuid4().hex}{path}").status_code == 404
    old = add_answer(engine, 10)
    expire_answers(engine, settings.home, [old], store.utcnow() - timedelta(days=30))
    assert client.get(f"/v1/grasps/{old}").status_code == 410
    assert sweep_answers(engine, settings.home, AnswerLimits.of(settings))["forgotten"] == 1  # 7 days on
    assert client.get(f"/v1/grasps/{old}").status_code == 404


def test_the_app_sweeps_at_start_and_periodically(db_engine, tmp_path):
    settings = settings_for(tmp_path, db_engine.url.render_as_string(hide_password=False), answer_sweep_s=0.2)
    before = add_answer(db_engine, 2 * TTL)
    with TestClient(create_app(settings)) as client:
        assert _gone_within(client, before, 10)
        after = add_answer(db_engine, 2 * TTL)  # stored while the app runs: the next pass takes it
        assert _gone_within(client, after, 10)


def _gone_within(client: TestClient, answer_id: str, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if client.get(f"/v1/grasps/{answer_id}").status_code == 410:
            return True
        time.sleep(0.05)
    return False


def test_sweep_interval_defaults_to_a_tenth_of_the_ttl_at_most_a_minute(tmp_path):
    assert Settings(home=tmp_path, answer_ttl_s=200).answer_sweep_every_s == 20
    assert Settings(home=tmp_path).answer_sweep_every_s == 60
    assert Settings(home=tmp_path, answer_sweep_s=7).answer_sweep_every_s == 7
