"""The answer sweep: stored grasp answers expire after their time to live, stay under the size cap (oldest
first), leave tombstones that are forgotten later, and take their files along; on SQLite and PostgreSQL."""

from __future__ import annotations

import json
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
import sqlalchemy as sa
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.store.db import session_scope
from ccfg.service.workers import sweep as sweep_mod
from ccfg.service.workers.subjects import answer_renders
from ccfg.service.workers.sweep import AnswerLimits, stored_answers, sweep, sweep_answers

T0 = datetime(2030, 1, 1, tzinfo=UTC)
DAY = 86_400.0


def limits(ttl_s: float = DAY, max_mb: float = 512.0, tombstone_s: float = 7 * DAY, tombstones_max: int = 1000):
    return AnswerLimits(ttl_s, int(max_mb * 1e6), tombstone_s, tombstones_max)


def add_answer(engine: Engine, home: Path, created_at: datetime, pad: int = 1000, mesh: int = 0,
               picture: bool = False) -> str:
    """Store an answer of about ``pad`` bytes of JSON, with a mesh file of ``mesh`` bytes and a cached picture."""
    answer_id = uuid.uuid4().hex
    with session_scope(engine) as s:
        subject = {"name": "mug", "mesh_path": f"answers/{answer_id}.ply"}
        s.add(store.GraspAnswer(id=answer_id, kg_version=0, subject=subject,
                                grasps=[{"pad": "x" * pad}], timings={"synthesis": 0.5}, created_at=created_at))
    if mesh:
        (home / "answers").mkdir(parents=True, exist_ok=True)
        (home / "answers" / f"{answer_id}.ply").write_bytes(b"\0" * mesh)
    if picture:
        answer_renders(home, answer_id).mkdir(parents=True)
        (answer_renders(home, answer_id) / "0.png").write_bytes(b"png")
    return answer_id


def rows(engine: Engine) -> dict[str, tuple]:
    """id -> (expired_at, grasps, size_bytes) of every stored row."""
    c = sweep_mod.ANSWERS.c
    with engine.connect() as conn:
        return {r.id: (r.expired_at, r.grasps, r.size_bytes)
                for r in conn.execute(sa.select(c.id, c.expired_at, c.grasps, c.size_bytes))}


def live_ids(engine: Engine) -> set[str]:
    c = sweep_mod.ANSWERS.c
    with engine.connect() as conn:
        return set(conn.execute(sa.select(c.id).where(c.expired_at.is_(None))).scalars())


def real_bytes(engine: Engine, home: Path) -> int:
    """The live answers' size measured here, independently of the sweep: JSON text in Python, mesh files."""
    c = sweep_mod.ANSWERS.c
    with engine.connect() as conn:
        live = conn.execute(sa.select(c.id, c.subject, c.grasps, c.timings).where(c.expired_at.is_(None))).all()
    mesh = sum((home / "answers" / f"{r.id}.ply").stat().st_size for r in live
               if (home / "answers" / f"{r.id}.ply").exists())
    return mesh + sum(len(json.dumps(x).encode()) for r in live for x in (r.subject, r.grasps, r.timings))


@pytest.fixture
def home(tmp_path: Path) -> Path:
    return tmp_path


def test_store_stays_under_the_cap_in_a_write_loop(db_engine, home, monkeypatch):
    """0.5 MB cap, 20 rounds of 4 answers (20-60 kB JSON, some with a mesh file): after every sweep the kept
    answers fit the cap, by the sweep's count and by an independent one, and they are the newest ones."""
    monkeypatch.setattr(sweep_mod, "BATCH", 7)  # several batches per step
    cap = limits(max_mb=0.5)
    order: list[str] = []
    for r in range(20):
        for j in range(4):
            i = 4 * r + j
            order.append(add_answer(db_engine, home, T0 + timedelta(seconds=i), pad=20_000 + (i * 7919) % 40_000,
                                    mesh=30_000 if i % 3 == 0 else 0, picture=i % 2 == 0))
        out = sweep_answers(db_engine, home, cap, now=T0 + timedelta(seconds=4 * r + 4))
        assert out["measured"] == 4 and out["expired"] == 0
        n, total = stored_answers(db_engine)
        assert total <= cap.max_bytes
        assert real_bytes(db_engine, home) <= cap.max_bytes * 1.01  # JSON spacing may differ by a few bytes
        assert live_ids(db_engine) == set(order[-n:])  # the oldest are the ones gone
    assert total > cap.max_bytes - 90_000  # full, not emptied: within one answer of the cap
    gone = order[:-n]
    assert len(gone) > 50
    for a in gone:
        assert not (home / "answers" / f"{a}.ply").exists() and not answer_renders(home, a).exists()
    for a in order[-n:]:
        assert answer_renders(home, a).exists() == (order.index(a) % 2 == 0)
    expired_at, grasps, size = rows(db_engine)[gone[0]]
    assert expired_at is not None and grasps == [] and size == 0  # a tombstone


def test_answers_expire_after_their_ttl(db_engine, home):
    old = add_answer(db_engine, home, T0 - timedelta(hours=2), mesh=100, picture=True)
    new = add_answer(db_engine, home, T0 - timedelta(minutes=30), mesh=100, picture=True)
    out = sweep_answers(db_engine, home, limits(ttl_s=3600), now=T0)
    assert out == {"measured": 2, "expired": 1, "evicted": 0, "forgotten": 0}
    got = rows(db_engine)
    assert got[old][0] == T0 and got[old][1] == [] and got[new][0] is None and got[new][2] > 1000
    assert not (home / "answers" / f"{old}.ply").exists() and not answer_renders(home, old).exists()
    assert (home / "answers" / f"{new}.ply").exists() and answer_renders(home, new).exists()
    assert sweep_answers(db_engine, home, limits(ttl_s=3600), now=T0) == dict.fromkeys(out, 0)  # nothing more


def test_size_counts_json_and_mesh(db_engine, home):
    a = add_answer(db_engine, home, T0, pad=5000, mesh=12_345)
    sweep_answers(db_engine, home, limits(), now=T0)
    size = rows(db_engine)[a][2]
    assert size == real_bytes(db_engine, home) or abs(size - real_bytes(db_engine, home)) < 20
    assert 5000 + 12_345 < size < 5000 + 12_345 + 200


def test_tombstones_are_forgotten_after_their_horizon_and_beyond_their_number(db_engine, home):
    ids = [add_answer(db_engine, home, T0 + timedelta(seconds=i)) for i in range(6)]
    for i, a in enumerate(ids):  # expire one by one, a second apart
        sweep_mod.expire_answers(db_engine, home, [a], T0 + timedelta(hours=1, seconds=i))
    out = sweep_answers(db_engine, home, limits(tombstone_s=3600, tombstones_max=3),
                        now=T0 + timedelta(hours=2, seconds=1.5))
    assert out["forgotten"] == 3
    assert set(rows(db_engine)) == set(ids[3:])  # past the horizon: ids 0, 1 (and beyond 3 tombstones: 2)
    out = sweep_answers(db_engine, home, limits(tombstone_s=3600, tombstones_max=3), now=T0 + timedelta(hours=3))
    assert out["forgotten"] == 3 and rows(db_engine) == {}


def test_start_up_sweep_takes_files_of_expired_answers(db_engine, home):
    """A process killed between the tombstone and the file removal leaves files: the start-up sweep takes them."""
    live = add_answer(db_engine, home, T0, mesh=10, picture=True)
    dead = add_answer(db_engine, home, T0, mesh=10, picture=True)
    with db_engine.begin() as conn:
        conn.execute(sweep_mod.ANSWERS.update().where(sweep_mod.ANSWERS.c.id == dead)
                     .values(**sweep_mod.TOMBSTONE, expired_at=T0))
    (home / "cache" / "api" / "answers" / uuid.uuid4().hex).mkdir()  # pictures of an answer never stored
    out = sweep(db_engine, home, min_age_s=0)
    assert out["answers"] == 1 and out["renders"] == 2
    assert (home / "answers" / f"{live}.ply").exists() and answer_renders(home, live).exists()
    assert not (home / "answers" / f"{dead}.ply").exists() and not answer_renders(home, dead).exists()
