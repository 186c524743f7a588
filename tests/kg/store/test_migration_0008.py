"""Migration 0008 (answers that expire) up and down with rows, on SQLite and PostgreSQL."""

import sqlalchemy as sa

from ccfg.kg.store import db

ANSWER = ("INSERT INTO grasp_answers (id, kg_version, subject, grasps, timings)"
          " VALUES (:id, 0, '{}', '[{\"pad\": 1}]', '{}')")


def _run(url: str, sql: str, **kw: object) -> list[tuple]:
    """Run one statement; the rows of a ``SELECT``."""
    engine = db.make_engine(url)
    try:
        with engine.begin() as conn:
            result = conn.execute(sa.text(sql), kw)
            return [tuple(r) for r in result] if result.returns_rows else []
    finally:
        engine.dispose()


def _columns(url: str) -> tuple[set[str], set[str]]:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            insp = sa.inspect(conn)
            return ({c["name"] for c in insp.get_columns("grasp_answers")},
                    {i["name"] for i in insp.get_indexes("grasp_answers")})
    finally:
        engine.dispose()


def test_0008_up_and_down_keeps_answers_and_drops_tombstones(db_url):
    assert db.upgrade(db_url, "0007") == "0007"
    at_0007 = _columns(db_url)
    _run(db_url, ANSWER, id="a" * 32)
    assert db.upgrade(db_url, "0008") == "0008"
    cols, indexes = _columns(db_url)
    assert cols == at_0007[0] | {"size_bytes", "expired_at"} and indexes == at_0007[1] | {"ix_grasp_answers_expiry"}
    # an existing answer: live, measured at the first sweep
    assert _run(db_url, "SELECT id, size_bytes, expired_at FROM grasp_answers") == [("a" * 32, None, None)]
    _run(db_url, ANSWER, id="b" * 32)
    _run(db_url, "UPDATE grasp_answers SET expired_at = CURRENT_TIMESTAMP, grasps = '[]' WHERE id = :id", id="b" * 32)
    assert db.downgrade(db_url, "0007") == "0007"
    assert _columns(db_url) == at_0007
    assert _run(db_url, "SELECT id FROM grasp_answers") == [("a" * 32,)]  # the tombstone went, not the answer
    assert db.upgrade(db_url) == db.head_revision()
