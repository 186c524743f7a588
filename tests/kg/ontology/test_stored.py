"""The ontology read back from the store, and categories made through the API surviving the YAML sync."""

from __future__ import annotations

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.ontology import default_ontology
from ccfg.kg.ontology.stored import OntologyCache, api_categories, stored_ontology
from ccfg.kg.ontology.sync import load_into, prepare_store
from ccfg.kg.store import db
from ccfg.kg.store.edits import CategorySpec, ConflictError, EditError, PartSpec, add_category

SPEC = CategorySpec(name="glue_stick", parent="stationery", grasp_type="pen", shape_group="slender_rod",
                    layout_group="stick_with_cap", layout_description="a stick with a cap on one end",
                    size_m=(0.06, 0.14), parts=(PartSpec("cap", 0), PartSpec("body", "100,100,100,000,000,0")))


def test_stored_ontology_is_the_packaged_one(db_session):
    load_into(db_session, default_ontology())
    onto, packaged = stored_ontology(db_session), default_ontology()
    assert onto.categories == packaged.categories and onto.grasp_types == packaged.grasp_types
    assert onto.groups == packaged.groups and onto.parents == packaged.parents and onto.version == packaged.version


def test_api_category_survives_the_sync(db_url):
    engine = prepare_store(db_url)
    try:
        with db.session_scope(engine) as s:
            v0 = store.current_version(s)
            add_category(s, SPEC, stored_ontology(s))
        with db.session_scope(engine) as s:
            onto = stored_ontology(s)
            assert store.current_version(s) == v0 + 1
            assert onto.categories["glue_stick"].part("body").touch_code == 73
            assert onto.members("layout", "stick_with_cap") == ["glue_stick"]
            assert "glue_stick" in onto.members("grasp_type", "pen")
        engine.dispose()
        engine = prepare_store(db_url)  # what `ccfg up` does at every start
        with db.session_scope(engine) as s:
            assert api_categories(s) == ["glue_stick"]
            onto = stored_ontology(s)
            assert onto.categories["glue_stick"].layout == "stick_with_cap"
            assert list(onto.categories)[:51] == list(default_ontology().categories)
            assert store.current_version(s) == v0 + 1  # the second load changed nothing
            origin = s.scalar(sa.select(store.Category.origin).where(store.Category.name == "hammer"))
            assert origin == "ontology"
    finally:
        engine.dispose()


def test_category_rules(db_session):
    load_into(db_session, default_ontology())
    onto = stored_ontology(db_session)
    with pytest.raises(ConflictError):
        add_category(db_session, CategorySpec(**{**SPEC.__dict__, "name": "hammer"}), onto)
    with pytest.raises(EditError, match="leaves some part free"):
        add_category(db_session, CategorySpec(**{**SPEC.__dict__, "parts": (PartSpec("a", 1), PartSpec("b", 2))}),
                     onto)
    with pytest.raises(EditError, match="unknown layout group"):
        add_category(db_session, CategorySpec(**{**SPEC.__dict__, "layout_description": None}), onto)
    with pytest.raises(EditError, match="unknown grasp type"):
        add_category(db_session, CategorySpec(**{**SPEC.__dict__, "grasp_type": "lasso"}), onto)
    with pytest.raises(EditError, match="touch code"):
        add_category(db_session, CategorySpec(**{**SPEC.__dict__, "parts": (PartSpec("a", 0),
                                                                            PartSpec("b", 1 << 16))}), onto)


def test_cache_follows_the_version(sqlite_url):
    engine = prepare_store(sqlite_url)
    try:
        cache = OntologyCache(engine)
        first = cache.get()
        assert cache.get() is first  # same version: the cached one
        with db.session_scope(engine) as s:
            add_category(s, SPEC, stored_ontology(s))
        assert "glue_stick" in cache.get().categories
    finally:
        engine.dispose()
