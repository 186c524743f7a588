"""What a process killed mid-request leaves under ``$CCFG_HOME``, removed when the service starts.

Three kinds of file are written before the row that names them is committed: an admin object's mesh
and samples (``catalog/``), a grasp answer's labelled mesh (``answers/``) and upload arrays for a
worker (``uploads/``). The code that writes them removes them when the commit fails; a ``kill -9``
between the two leaves them, and this sweep takes them: files older than ``min_age_s`` (so an insert
another process is committing now keeps its files) that no object, answer or queued or running job
names.

The answers of ``POST /v1/grasps`` are bounded too (:func:`sweep_answers`, at start-up and every
``answer_sweep_s`` in the API process): an answer older than ``answer_ttl_s`` expires, and beyond
``answer_max_mb`` of answers in all the oldest expire first. An expired answer's row stays as a
tombstone (payload emptied, ``expired_at`` set) so that its id answers 410, and its mesh under
``answers/`` and its cached scenes and pictures (``cache/api/answers/<id>/``) are removed; tombstones
are forgotten after ``answer_tombstone_s`` or beyond ``answer_tombstones_max`` (then the id is 404).
Every step works in batches of :data:`BATCH` rows, one short transaction each, so that no writer waits
long on a SQLite file.
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import cast

import sqlalchemy as sa
from sqlalchemy.engine import Connection, Engine

from ccfg.kg import store
from ccfg.kg.store.edits import sweep_orphan_files
from ccfg.kg.store.files import older_than
from ccfg.service.settings import Settings
from ccfg.service.workers.subjects import answer_mesh, answer_renders

log = logging.getLogger(__name__)

#: Rows per transaction of the answer sweep.
BATCH = 200
#: The table of grasp answers (Core: the sweep reads and writes columns, never whole rows).
ANSWERS = cast(sa.Table, store.GraspAnswer.__table__)
#: What an expired answer's row keeps of its payload.
TOMBSTONE = {"subject": {}, "grasps": [], "timings": {}, "size_bytes": 0}


def sweep(engine: Engine, home: Path, min_age_s: float = 600.0, stale_s: float | None = None) -> dict[str, int]:
    """Remove orphaned files under ``home``; returns how many of each kind went.

    ``stale_s``: a writer's temporary object file older than this is taken even if its process id is alive
    again (reused): the request time-out, past which no writer still works on it.
    """
    home, now = Path(home), time.time()
    out = {"objects": len(sweep_orphan_files(engine, home, min_age_s, stale_s=stale_s))}
    answers = [p for p in (home / "answers").glob("*.ply") if older_than(p, min_age_s, now)]
    uploads = [p for p in (home / "uploads").glob("*.npz") if older_than(p, min_age_s, now)]
    with engine.connect() as conn:
        ids = [p.stem for p in answers]
        known = _live(conn, ids)
        needed: set[str] = set()
        if uploads:
            for request in conn.execute(sa.select(store.Job.request)
                                        .where(store.Job.state.in_(("queued", "running")))).scalars():
                needed |= {item.get("arrays") for item in (request or {}).get("items", []) if item.get("arrays")}
    gone_answers = [p for p in answers if p.stem not in known]
    gone_uploads = [p for p in uploads if f"uploads/{p.name}" not in needed]
    for p in gone_answers + gone_uploads:
        p.unlink(missing_ok=True)
    out |= {"answers": len(gone_answers), "uploads": len(gone_uploads), "renders": _orphan_renders(engine, home,
                                                                                                     now, min_age_s)}
    if any(out.values()):
        log.info("removed files left by a stopped process: %s", out)
    return out


def _live(conn: Connection, ids: Sequence[str]) -> set[str]:
    """Those of ``ids`` that are stored answers not expired."""
    if not ids:
        return set()
    c = ANSWERS.c
    return set(conn.execute(sa.select(c.id).where(c.id.in_(ids), c.expired_at.is_(None))).scalars())


def _orphan_renders(engine: Engine, home: Path, now: float, min_age_s: float) -> int:
    """Remove cached pictures of answers that are gone or expired (older than ``min_age_s``); how many folders."""
    folders = [p for p in answer_renders(home).glob("*") if p.is_dir() and older_than(p, min_age_s, now)]
    if not folders:
        return 0
    with engine.connect() as conn:
        known = _live(conn, [p.name for p in folders])
    gone = [p for p in folders if p.name not in known]
    for p in gone:
        shutil.rmtree(p, ignore_errors=True)
    return len(gone)


# ------------------------------------------------------------------------------------ bounded answers


@dataclass(frozen=True)
class AnswerLimits:
    """How long and how much of the grasp answers are kept (the ``answer_*`` settings)."""

    ttl_s: float
    max_bytes: int
    tombstone_s: float
    tombstones_max: int

    @classmethod
    def of(cls, settings: Settings) -> AnswerLimits:
        """The limits the settings give."""
        return cls(settings.answer_ttl_s, int(settings.answer_max_mb * 1e6), settings.answer_tombstone_s,
                   settings.answer_tombstones_max)


def _batches(ids: Sequence[str]) -> Iterator[Sequence[str]]:
    for i in range(0, len(ids), BATCH):
        yield ids[i:i + BATCH]


def _json_bytes(dialect: str) -> sa.ColumnElement[int]:
    """SQL of an answer row's JSON size in bytes (its text, UTF-8), on SQLite and PostgreSQL alike."""
    cols = (ANSWERS.c.subject, ANSWERS.c.grasps, ANSWERS.c.timings)
    if dialect == "sqlite":
        parts = [sa.func.length(sa.cast(col, sa.LargeBinary)) for col in cols]
    else:
        parts = [sa.func.octet_length(sa.cast(col, sa.Text)) for col in cols]
    return sa.func.coalesce(parts[0] + parts[1] + parts[2], 0)


def _file_bytes(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


def measure_answers(engine: Engine, home: Path) -> int:
    """Fill ``size_bytes`` of the answers not measured yet (JSON text and mesh file); how many were measured."""
    c, size = ANSWERS.c, _json_bytes(engine.dialect.name)
    done = 0
    while True:
        with engine.begin() as conn:
            rows = conn.execute(sa.select(c.id, size).where(c.expired_at.is_(None), c.size_bytes.is_(None))
                                .limit(BATCH)).all()
            if not rows:
                return done
            conn.execute(ANSWERS.update().where(c.id == sa.bindparam("answer_id"))
                         .values(size_bytes=sa.bindparam("n")),
                         [{"answer_id": i, "n": int(n) + _file_bytes(home / answer_mesh(i))} for i, n in rows])
        done += len(rows)


def expire_answers(engine: Engine, home: Path, ids: Sequence[str], now: datetime) -> int:
    """Make tombstones of the answers ``ids`` (those not expired yet) and remove their files; how many.

    A tombstone is a new row (the answer's row deleted, then its id, version and creation time inserted with
    the payload emptied), not the row updated in place: on SQLite a shrunk row keeps the B-tree leaf page its
    large row had (about 4 kB a tombstone, measured), a new one packs with the other tombstones (about
    100 bytes), and the freed pages are reused by the next answers.
    """
    c, n = ANSWERS.c, 0
    for chunk in _batches(ids):
        with engine.begin() as conn:
            gone = conn.execute(sa.delete(ANSWERS).where(c.id.in_(chunk), c.expired_at.is_(None))
                                .returning(c.id, c.kg_version, c.created_at)).all()
            if gone:
                conn.execute(sa.insert(ANSWERS), [{"id": i, "kg_version": v, "created_at": t, **TOMBSTONE,
                                                   "expired_at": now} for i, v, t in gone])
        n += len(gone)
        for answer_id in chunk:
            (home / answer_mesh(answer_id)).unlink(missing_ok=True)
            shutil.rmtree(answer_renders(home, answer_id), ignore_errors=True)
    return n


def _expire_while(engine: Engine, home: Path, query: sa.Select, now: datetime) -> int:
    """Expire the answers ``query`` selects (ids of answers not expired), a batch at a time, until none is left."""
    n = 0
    while True:
        with engine.connect() as conn:
            ids = list(conn.execute(query.limit(BATCH)).scalars())
        if not ids:
            return n
        gone = expire_answers(engine, home, ids, now)
        if not gone:  # another sweep took them meanwhile
            return n
        n += gone


def _over_cap(max_bytes: int) -> sa.Select:
    """Ids of the answers past the newest ``max_bytes`` (oldest first out): the running total, newest first."""
    c = ANSWERS.c
    running = sa.func.sum(sa.func.coalesce(c.size_bytes, 0)).over(order_by=(c.created_at.desc(), c.id.desc()))
    live = sa.select(c.id, running.label("total")).where(c.expired_at.is_(None)).subquery()
    return sa.select(live.c.id).where(live.c.total > max_bytes)


def _forget_tombstones(engine: Engine, limits: AnswerLimits, now: datetime) -> int:
    """Delete tombstones older than ``tombstone_s`` or beyond the ``tombstones_max`` newest; how many."""
    c = ANSWERS.c
    old = sa.select(c.id).where(c.expired_at < now - timedelta(seconds=limits.tombstone_s))
    extra = (sa.select(c.id).where(c.expired_at.is_not(None)).order_by(c.expired_at.desc(), c.created_at.desc())
             .offset(limits.tombstones_max))
    n = 0
    for query in (old, extra):
        while True:
            with engine.begin() as conn:
                ids = list(conn.execute(query.limit(BATCH)).scalars())
                if ids:
                    conn.execute(ANSWERS.delete().where(c.id.in_(ids), c.expired_at.is_not(None)))
            if not ids:
                break
            n += len(ids)
    return n


def sweep_answers(engine: Engine, home: Path, limits: AnswerLimits, now: datetime | None = None) -> dict[str, int]:
    """Bound the stored grasp answers: measure new ones, expire those past their time to live, then the oldest
    beyond the size cap, and forget old tombstones; returns how many of each."""
    now = now or store.utcnow()
    c = ANSWERS.c
    live = sa.select(c.id).where(c.expired_at.is_(None))
    out = {"measured": measure_answers(engine, Path(home)),
           "expired": _expire_while(engine, home, live.where(c.created_at < now - timedelta(seconds=limits.ttl_s))
                                    .order_by(c.created_at), now),
           "evicted": _expire_while(engine, home, _over_cap(limits.max_bytes), now),
           "forgotten": _forget_tombstones(engine, limits, now)}
    if out["expired"] or out["evicted"] or out["forgotten"]:
        log.info("grasp answers swept: %s", out)
    return out


def stored_answers(engine: Engine) -> tuple[int, int]:
    """``(answers kept, their total size in bytes)`` as the sweep counts them (unmeasured answers count 0)."""
    c = ANSWERS.c
    with engine.connect() as conn:
        n, total = conn.execute(sa.select(sa.func.count(), sa.func.coalesce(sa.func.sum(c.size_bytes), 0))
                                .where(c.expired_at.is_(None))).one()
    return int(n), int(total)
