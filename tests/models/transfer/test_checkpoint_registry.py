"""The checkpoint registry (models/transfer/checkpoint.py ``register``) when two processes register at once."""

from __future__ import annotations

from pathlib import Path

import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.models.transfer.checkpoint import Checkpoint, register


def _ckpt(sha: str) -> Checkpoint:
    return Checkpoint(kind="autoencoder", config={}, state_dict={}, sha256=sha, path=Path(f"/w/{sha}.pt"))


def _race(session, other_engine, name: str, sha: str) -> None:
    """Before the session's first flush, another connection records (name, version 1, sha) and commits."""
    done = []

    @sa.event.listens_for(session, "before_flush")
    def _other(*_a):
        if not done:
            done.append(True)
            with db.session_scope(other_engine) as s2:
                s2.add(store.ModelCheckpoint(name=name, version=1, sha256=sha, metrics={}, path="/w/other.pt"))


def test_register_losing_a_race_reads_the_winners_row_or_takes_the_next_version(tmp_path, make_store):
    engine = make_store(tmp_path)
    other = db.make_engine(str(engine.url.render_as_string(hide_password=False)))
    with db.session_scope(engine) as s:  # the same checkpoint registered by the other process first
        _race(s, other, "touch_code.autoencoder", "aa")
        row = register(s, "touch_code.autoencoder", _ckpt("aa"))
        assert (row.version, row.path) == (1, "/w/other.pt")
    with db.session_scope(engine) as s:  # another checkpoint took version 1 of its name: this one is 2
        _race_v = store.ModelCheckpoint
        _race(s, other, "touch_code.gat", "bb")
        row = register(s, "touch_code.gat", _ckpt("cc"))
        assert row.version == 2 and row.sha256 == "cc"
    with db.session_scope(engine) as s:
        rows = s.scalars(sa.select(_race_v).order_by(_race_v.name, _race_v.version)).all()
        assert [(r.name, r.version, r.sha256) for r in rows] == [
            ("touch_code.autoencoder", 1, "aa"), ("touch_code.gat", 1, "bb"), ("touch_code.gat", 2, "cc")]
    other.dispose()
