"""The embedding cache: migration 0003 up and down on SQLite and PostgreSQL, rows reused until a label
or the checkpoint changes."""

import pytest
import sqlalchemy as sa
import torch

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.kg.graph.nodes import load_nodes
from ccfg.kg.store import db
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.embeddings import ensure_embeddings
from ccfg.models.transfer.train.pipeline import SERVED


def test_migration_0003_round_trip_keeps_objects(db_url):
    assert db.upgrade(db_url, "0003") == "0003"
    engine = db.make_engine(db_url)
    rows = [  # plain SQL: the ORM follows the newest schema, this test stays at 0003
        "INSERT INTO grasp_types (id, name, opposition, summary, finger_groups) VALUES (1, 'g', 'palm', '', '[]')",
        "INSERT INTO similarity_groups (id, kind, name, description)"
        " VALUES (1, 'shape', 's', ''), (2, 'layout', 'l', '')",
        "INSERT INTO categories (id, name, parent, split, grasp_type_id, shape_group_id, layout_group_id, size_min_m,"
        " size_max_m, position) VALUES (1, 'c', 'p', 'seen', 1, 1, 2, 0.1, 0.2, 0)",
        "INSERT INTO objects (id, key, category_id, source, split, mesh_path, mesh_sha256, units)"
        " VALUES (1, 'c/0', 1, 'catalog', 'train', 'x', 'h', 'm')",
    ]
    try:
        with engine.begin() as conn:
            for sql in rows:
                conn.execute(sa.text(sql))
            conn.execute(sa.text("INSERT INTO object_embeddings (object_id, checkpoint_sha256, label_sha256, dim, z,"
                                 " z_prime) VALUES (1, 'a', 'b', 2, :z, :zp)"), {"z": b"\0" * 8, "zp": b"\1" * 8})
            dup = sa.text("INSERT INTO object_embeddings (object_id, checkpoint_sha256, label_sha256, dim, z, z_prime)"
                          " VALUES (1, 'a', 'c', 2, :z, :z)")
        with engine.connect() as conn:
            assert conn.execute(sa.text("SELECT z_prime FROM object_embeddings")).scalar() == b"\1" * 8
            with pytest.raises(sa.exc.IntegrityError):  # one row per (checkpoint, object)
                conn.execute(dup, {"z": b"\0" * 8})
            conn.rollback()
        assert db.downgrade(db_url, "0002") == "0002"
        with engine.connect() as conn:
            assert "object_embeddings" not in sa.inspect(conn).get_table_names()
            assert conn.execute(sa.text("SELECT count(*) FROM objects")).scalar() == 1
        assert db.upgrade(db_url, "0003") == "0003"
        with engine.begin() as conn:  # the cascade: deleting an object deletes its embeddings
            conn.execute(sa.text("INSERT INTO object_embeddings (object_id, checkpoint_sha256, label_sha256, dim, z,"
                                 " z_prime) VALUES (1, 'a', 'b', 2, :z, :z)"), {"z": b"\0" * 8})
            conn.execute(sa.text("DELETE FROM objects"))
            assert conn.execute(sa.text("SELECT count(*) FROM object_embeddings")).scalar() == 0
    finally:
        engine.dispose()


def test_embeddings_are_cached_and_refreshed_on_relabel(tiny, tiny_weights):
    engine, home = tiny
    c = ck.load(tiny_weights[0] / SERVED["autoencoder"])
    ae = ck.build(c)
    with db.session_scope(engine) as s:
        nodes = load_nodes(s, split="train", categories=["mug"])
        first = ensure_embeddings(s, home, ae, c.sha256, nodes)
        stamps = dict(s.execute(sa.select(store.ObjectEmbedding.object_id, store.ObjectEmbedding.created_at)
                                .where(store.ObjectEmbedding.checkpoint_sha256 == c.sha256)).all())
    with db.session_scope(engine) as s:
        again = ensure_embeddings(s, home, ae, c.sha256, nodes)
        same = dict(s.execute(sa.select(store.ObjectEmbedding.object_id, store.ObjectEmbedding.created_at)
                              .where(store.ObjectEmbedding.checkpoint_sha256 == c.sha256)).all())
    assert stamps == same and all((first[i][1] == again[i][1]).all() for i in first)
    mug = nodes[0].object_id
    with db.session_scope(engine) as s:
        part = s.scalar(sa.select(store.ObjectPart).where(store.ObjectPart.object_id == mug))
        old = part.touch_code
        part.touch_code = tc.from_parts(["palm"])
    try:
        with db.session_scope(engine) as s:
            relabelled = ensure_embeddings(s, home, ae, c.sha256, nodes)
        assert not torch.allclose(relabelled[mug][1], first[mug][1], atol=1e-3)  # z' re-encoded from the new labels
        assert torch.allclose(relabelled[mug][0], first[mug][0], atol=1e-5)  # z (geometry) unchanged
        assert all((relabelled[i][1] == first[i][1]).all() for i in first if i != mug)
    finally:
        with db.session_scope(engine) as s:
            s.get(store.ObjectPart, part.id).touch_code = old
