"""End-to-end catalog build at a small scale (the full build is the slow test at the bottom)."""

import json

import numpy as np
import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.catalog.build import build_catalog, catalog_stats, plan_tasks, samples_path
from ccfg.kg.catalog.fingerprint import catalog_fingerprint, object_digest
from ccfg.kg.catalog.plan import NO_TEST_CATEGORIES
from ccfg.kg.mesh.labelled import read_ply
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store import db

SCALE = 0.02  # 2 objects per (category, split): 170 objects


@pytest.fixture
def built(small_catalog):
    """The session's scale-0.02 catalog (``tests/conftest.py``; ``ccfg up`` is tested on a copy of it)."""
    return small_catalog


def test_counts_and_splits(built):
    engine, _, fp, calls = built
    with db.session_scope(engine) as s:
        st = catalog_stats(s)
    n = len(plan_tasks(default_ontology(), 0, SCALE))
    assert st["objects"] == fp["objects"] == n == 170
    assert st["categories"] == 51 and st["seen_categories"] == 36 and st["unseen_categories"] == 15
    assert st["test_categories"] == 49
    assert sorted(st["categories_without_test_objects"]) == sorted(NO_TEST_CATEGORIES)
    onto = default_ontology()
    for name, counts in st["per_category"].items():
        if not onto.categories[name].seen:
            assert counts["train"] == 0, name  # unseen categories have test objects only
    assert calls[-1] == (n, n)
    with db.session_scope(engine) as s:
        digests = s.scalars(sa.select(store.Object.content_sha256)).all()
    assert fp == catalog_fingerprint(digests, {"seed": 0, "scale": SCALE, "generator_version": 2})


def test_rows_files_and_touch_codes(built):
    engine, home, _, _ = built
    onto = default_ontology()
    with db.session_scope(engine) as s:
        objs = s.scalars(sa.select(store.Object)).all()
        for o in objs[::17]:
            cat = onto.categories[o.category.name]
            lm = read_ply(home / o.mesh_path, cat.part_names)
            assert lm.sha256() == o.mesh_sha256
            assert o.content_sha256 == object_digest(o.key, lm)
            assert lm.mesh.is_watertight
            codes = {p.part_template.name: p.touch_code for p in o.parts}
            assert codes == {p.name: p.touch_code for p in cat.parts if p.name in lm.present_parts()}
            assert {p.name for p in cat.parts if p.required} <= set(codes)
            assert o.generator_params["generator_version"] >= 1 and "seed" in o.generator_params


def test_sample_cache_format(built):
    engine, home, _, _ = built
    onto = default_ontology()
    with db.session_scope(engine) as s:
        o = s.scalars(sa.select(store.Object).where(store.Object.key == "drill/0000")).one()
        lm = read_ply(home / o.mesh_path, onto.categories["drill"].part_names)
    with np.load(samples_path(home, "drill/0000")) as z:
        assert z["xyz"].shape == (2048, 3) and z["xyz"].dtype == np.float32
        assert z["normal"].shape == (2048, 3) and z["part"].dtype == np.int16
        assert z["touch_code"].dtype == np.uint16
        codes = np.array([p.touch_code for p in onto.categories["drill"].parts])
        np.testing.assert_array_equal(z["touch_code"], codes[z["part"]])
        lo, hi = lm.mesh.bounds
        assert (z["xyz"] >= lo - 1e-6).all() and (z["xyz"] <= hi + 1e-6).all()
        trigger = onto.categories["drill"].part_names.index("trigger")
        assert (z["part"][:1024] == trigger).sum() > 0  # small parts survive the 1024 prefix


def test_rebuild_continues_and_changes_nothing(built):
    engine, home, fp, _ = built
    with db.session_scope(engine) as s:
        version = store.current_version(s)
        victim = s.scalars(sa.select(store.Object).where(store.Object.key == "mug/0001")).one()
        s.delete(victim)
    fp2 = build_catalog(engine, home, seed=0, scale=SCALE, workers=1)
    assert fp2 == fp  # regenerated object is byte-identical
    with db.session_scope(engine) as s:
        assert store.current_version(s) == version + 1  # only the re-added object is a change
        assert s.scalar(sa.select(sa.func.count()).select_from(store.Object)) == fp["objects"]


def test_interrupted_build_leaves_no_half_object(tmp_path, make_store):
    engine = make_store(tmp_path)

    def stop_after_three(done, total, key):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_catalog(engine, tmp_path, scale=SCALE, workers=1, progress=stop_after_three)
    with db.session_scope(engine) as s:
        objs = s.scalars(sa.select(store.Object)).all()
        assert len(objs) == 3 and all(o.parts for o in objs)
    fp = build_catalog(engine, tmp_path, scale=SCALE, workers=2)  # resumed, in parallel this time
    assert fp["objects"] == 170


def test_other_build_parameters_are_refused(built):
    from ccfg.kg.catalog.build import CatalogError
    engine, home, _, _ = built
    with pytest.raises(CatalogError, match="built with"):
        build_catalog(engine, home, seed=1, scale=SCALE)


@pytest.mark.slow
def test_full_catalog(tmp_path, make_store):
    from pathlib import Path
    engine = make_store(tmp_path)
    fp = build_catalog(engine, tmp_path, seed=0, scale=1.0, workers=2)
    # same seed and pinned versions -> the very meshes the committed rotation prior was trained on
    sidecar = Path(__file__).resolve().parents[3] / "models" / "weights" / "rotation_prior.json"
    assert fp["sha256"] == json.loads(sidecar.read_text())["catalog_fingerprint"]
    with db.session_scope(engine) as s:
        st = catalog_stats(s)
    assert {k: st[k] for k in ("objects", "categories", "train_objects", "test_objects",
                               "seen_categories", "unseen_categories")} == {
        "objects": 1768, "categories": 51, "train_objects": 1096, "test_objects": 672,
        "seen_categories": 36, "unseen_categories": 15}
    assert json.dumps(st)  # JSON-serialisable as the CLI prints it
