"""Stored objects whose files are gone or cut short are skipped by the predictor, never its failure.

On a copy of the tiny store with no cached embeddings (so every known object's sample file is read): a
training-graph object without its sample file leaves the graph when the predictor loads; an imported object
(drawn from the store) whose sample file is truncated is left out of the query that meets it and not drawn
again. Each is recorded once in the home's skipped objects, by key, with no server path.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.catalog.build import samples_path
from ccfg.kg.catalog.io import export_dir, import_dir, read_labelled
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.store import db
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.files import ObjectFilesError, files_problem, skipped_objects
from ccfg.models.transfer.geometry.cache import object_geometry
from ccfg.models.transfer.predictor import PredictOptions, TouchCodePredictor


@pytest.fixture
def copy(tiny, tiny_weights, tmp_path: Path):
    """``(engine, home)`` of a copy of the tiny store without cached embeddings or geometry."""
    _, home = tiny
    dst = tmp_path / "home"
    shutil.copytree(home, dst, ignore=shutil.ignore_patterns("weights", "variants", "geometry"))
    engine = db.make_engine(f"sqlite:///{dst / 'ccfg.sqlite'}")
    with db.session_scope(engine) as s:
        s.execute(sa.delete(store.ObjectEmbedding))
    yield engine, dst
    engine.dispose()


def _graph_key(weights: Path, engine) -> str:
    c = ck.load(weights / "touch_gat.pt", "gat")
    keys = [c.extra["graph_keys"][i] for i in c.extra["graphs"].numpy()[0]]
    with db.session_scope(engine) as s:
        stored = set(s.scalars(sa.select(store.Object.key)))
    return next(k for k in keys if k in stored)


def test_sample_cache_errors_name_the_key_not_the_server_path(copy):
    _, home = copy
    samples_path(home, "mug/0000").unlink()
    with pytest.raises(ObjectFilesError) as exc:
        object_geometry(home, "mug/0000")
    assert exc.value.key == "mug/0000" and "catalog/samples/mug/0000.npz" in str(exc.value)
    assert str(home) not in str(exc.value)
    samples_path(home, "hammer/0000").write_bytes(b"PK\x03\x04 cut short")
    with pytest.raises(ObjectFilesError, match="cannot be read") as exc:
        object_geometry(home, "hammer/0000")
    assert str(home) not in str(exc.value)
    assert files_problem(home, "axe/0000", "catalog/meshes/nowhere.ply") == \
        "its mesh file catalog/meshes/nowhere.ply is missing"
    assert files_problem(home, "axe/0000") is None


def test_the_predictor_skips_a_graph_object_and_a_drawn_object_whose_files_cannot_be_read(copy, tiny_weights,
                                                                                             tmp_path, caplog):
    engine, home = copy
    weights = tiny_weights[0]
    lost = _graph_key(weights, engine)
    samples_path(home, lost).unlink()
    with caplog.at_level(logging.WARNING, logger="ccfg.models.transfer.files"):
        predictor = TouchCodePredictor(engine, home, weights)
    assert lost in predictor.skipped and "is missing" in predictor.skipped.snapshot()[lost]
    assert all(lost not in {n.key for n in row} for row in predictor.graph_nodes)
    # an imported flashlight (drawn from the store), its sample file then cut short
    # (the shared tiny store may hold this import already: a test of the predictor's imports made it)
    export_dir(engine, home, tmp_path / "export", keys=["flashlight/0000"])
    cut = f"flashlight/import-{read_labelled(tmp_path / 'export' / 'flashlight__0000.json').mesh.sha256()[:12]}"
    import_dir(engine, home, tmp_path / "export", split="train", source="import")
    assert samples_path(home, cut).is_file()
    src = samples_path(home, cut)
    src.write_bytes(src.read_bytes()[:200])
    s = load_samples(samples_path(home, "flashlight/0001"))
    query = {"points": s["xyz"], "normals": s["normal"], "options": PredictOptions(ordered=True, category="flashlight")}
    with caplog.at_level(logging.WARNING, logger="ccfg.models.transfer.files"):
        first = predictor.predict(**query)
        second = predictor.predict(**query)
    for r in (first, second):
        assert {c.key for c in r.explanation}.isdisjoint({lost, cut}) and r.explanation
    assert set(predictor.skipped.snapshot()) == {lost, cut}
    assert "cannot be read" in predictor.skipped.snapshot()[cut]
    assert skipped_objects(home) is predictor.skipped  # the worker's /readyz reads the same record
    warned = [r.getMessage() for r in caplog.records if "is skipped" in r.getMessage()]
    assert len(warned) == 2 and all(str(home) not in w for w in warned)  # once per object, not per request
    # the file comes back and the store changes: the object is drawn again
    shutil.copy(samples_path(home, "flashlight/0000"), src)
    with db.session_scope(engine) as sess:
        store.bump_version(sess, "repaired")
    again = predictor.predict(**query)
    assert cut not in predictor.skipped and cut in {c.key for c in again.explanation}
