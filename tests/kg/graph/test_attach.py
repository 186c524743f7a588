"""Store draws: bounded per kind, admin links and objects added after training first, graph nodes excluded;
on SQLite and PostgreSQL."""

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.graph.attach import StoreDraw, store_neighbours
from ccfg.kg.graph.nodes import load_links, load_nodes
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store import db


def _add(s, key, category, split="train", source="catalog"):
    cat = s.scalar(sa.select(store.Category).where(store.Category.name == category))
    obj = store.Object(key=key, category_id=cat.id, source=source, split=split, mesh_path=f"{key}.ply",
                       mesh_sha256="0" * 64)
    s.add(obj)
    s.flush()
    return obj.id


@pytest.fixture
def engine(db_engine):
    """The store on SQLite and on PostgreSQL (the draw order's hash once overflowed PostgreSQL's int4)."""
    from ccfg.kg.ontology.sync import load_into

    engine = db_engine
    with db.session_scope(engine) as s:
        load_into(s, default_ontology())
    with db.session_scope(engine) as s:
        for i in range(6):
            _add(s, f"hammer/{i:04d}", "hammer")
            _add(s, f"electric_shaver/{i:04d}", "electric_shaver")
        _add(s, "hammer/0100", "hammer", split="test")
        _add(s, "pen/0000", "pen")
    return engine


def groups(category):
    c = default_ontology().categories[category]
    return {k: c.group(k) for k in KINDS}


def test_at_most_m_per_kind_known_objects_only(engine):
    with db.session_scope(engine) as s:
        nbs = store_neighbours(s, groups("mallet"), StoreDraw(KINDS, m=3))
    assert 1 <= len(nbs) <= 3 * len(KINDS)
    assert all(nb.node.split == "train" and not nb.in_graph for nb in nbs)
    assert {nb.node.category for nb in nbs} == {"hammer"}  # mallet shares every group with hammer
    assert all(nb.kinds == KINDS for nb in nbs)
    with db.session_scope(engine) as s:
        assert store_neighbours(s, groups("mallet"), StoreDraw((), m=3)) == []
        assert store_neighbours(s, groups("mallet"), StoreDraw(KINDS, m=0)) == []


def test_graph_nodes_are_excluded(engine):
    with db.session_scope(engine) as s:
        hammers = [n.object_id for n in load_nodes(s, categories=["hammer"])]
        nbs = store_neighbours(s, groups("mallet"), StoreDraw(("shape",), m=10, exclude=hammers[:4]))
    assert {nb.node.object_id for nb in nbs} == set(hammers[4:])


def test_objects_added_after_training_and_links_come_first(engine):
    with db.session_scope(engine) as s:
        new = _add(s, "hammer/import-abc", "hammer", source="import")
        pen = s.scalar(sa.select(store.Object.id).where(store.Object.key == "pen/0000"))
        shaver_cat = s.scalar(sa.select(store.Category.id).where(store.Category.name == "electric_shaver"))
        pen_cat = s.scalar(sa.select(store.Category.id).where(store.Category.name == "pen"))
        s.add(store.SimilarityLink(kind="shape", category_a_id=shaver_cat, category_b_id=pen_cat))
    with db.session_scope(engine) as s:
        nbs = store_neighbours(s, groups("mallet"), StoreDraw(("shape",), m=1))
        assert [nb.node.object_id for nb in nbs] == [new]
        links = load_links(s)
        nbs = store_neighbours(s, groups("flashlight"), StoreDraw(("shape",), m=2), links=links,
                               query_category="electric_shaver")
    assert nbs[0].node.object_id == pen and nbs[0].link and nbs[0].kinds == ("shape",)


def test_newest_added_objects_first_past_excluded_ones(engine):
    """Added-after-training objects come newest first across the group's categories, an excluded one is
    skipped without shortening the draw, and catalog objects fill the rest."""
    with db.session_scope(engine) as s:
        added = [_add(s, f"{cat}/import-{i}", cat, source="import")
                 for i, cat in enumerate(["hammer", "electric_shaver", "hammer", "hammer"])]
    with db.session_scope(engine) as s:
        ids = [nb.node.object_id for nb in store_neighbours(s, groups("mallet"), StoreDraw(("shape",), m=3))]
        assert ids == [added[3], added[2], added[0]]  # mallet's shape group: hammer's, not the shaver's
        draw = StoreDraw(("shape",), m=3, exclude=[added[3], added[2]])
        ids = [nb.node.object_id for nb in store_neighbours(s, groups("mallet"), draw)]
        assert ids[0] == added[0] and len(ids) == 3
        catalog = [nb.node for nb in store_neighbours(s, groups("mallet"), StoreDraw(("shape",), m=6))][3:]
    assert len(catalog) == 3 and all(n.source == "catalog" and n.category == "hammer" for n in catalog)
