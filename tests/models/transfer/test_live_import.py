"""The live-import measurement on the tiny store: a scratch copy takes the import (the store itself is not
touched) and the served prediction of the category's other object improves once a labelled one is known."""

import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.models.transfer.evaluate.live_import import live_import


def test_importing_a_labelled_flashlight_raises_the_other_flashlights_miou(own_tiny, tiny_weights):
    """On a tiny store of its own: other tests import flashlights into the shared one (an import of a mesh
    already known imports nothing)."""
    engine, home = own_tiny
    with db.session_scope(engine) as s:
        before_rows = s.scalar(sa.select(sa.func.count()).select_from(store.Object))
    r = live_import(engine, home, tiny_weights[0], "flashlight", n_import=1)
    assert r["category"] == "flashlight" and r["evaluated"] == 1 and len(r["imported"]) == 1
    assert r["method"] == "retrieval" and r["after"] > r["before"]
    assert {"gat_before", "gat_after"} <= set(r)
    with db.session_scope(engine) as s:  # the measurement ran on a copy
        assert s.scalar(sa.select(sa.func.count()).select_from(store.Object)) == before_rows
    assert not list((home / "catalog" / "meshes" / "flashlight").glob("import-*"))
