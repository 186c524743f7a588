"""The start-up sweep of what gone writers left, ``check_store``/``repair_store``, and the stats' fingerprint truth."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.catalog.build import FINGERPRINT_META, catalog_stats, samples_path
from ccfg.kg.catalog.fingerprint import catalog_fingerprint
from ccfg.kg.store import db, edits, files
from ccfg.kg.store.integrity import check_store, repair_store
from tests.kg.store.test_concurrency import mug

pytestmark = pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)  # the files are the point here


@pytest.fixture
def engine(db_engine_ontology: sa.Engine) -> sa.Engine:
    return db_engine_ontology


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def mesh_of(home: Path, key: str) -> Path:
    return home / "catalog" / "meshes" / f"{key}.ply"


def test_sweep_takes_files_of_gone_writers_at_once_and_keeps_live_ones(engine, ccfg_home: Path):
    kept_key = edits.store_object(engine, ccfg_home, mug(1))[0]
    folder = mesh_of(ccfg_home, kept_key).parent
    now = int(time.time())
    dead = folder / f"upload-aaaaaaaaaaaa.{dead_pid()}-{now}-ab12.tmp.ply"
    stale = folder / f"upload-bbbbbbbbbbbb.{os.getpid()}-{now - 3600}-cd34.tmp.ply"
    live = files.temp_path(folder / "upload-cccccccccccc.ply")
    orphan, held = folder / "upload-dddddddddddd.ply", folder / "upload-eeeeeeeeeeee.ply"
    catalog_file = folder / "0099.ply"  # not an upload: left to the catalog build
    for p in (dead, stale, live, orphan, held, catalog_file):
        p.write_bytes(b"x")
    with files.key_lock(ccfg_home, "mug/upload-eeeeeeeeeeee"):  # a writer between publish and commit
        gone = edits.sweep_orphan_files(engine, ccfg_home, min_age_s=600.0, stale_s=120.0)
    assert gone == ["mug/upload-aaaaaaaaaaaa", "mug/upload-bbbbbbbbbbbb", "mug/upload-dddddddddddd"]
    assert {p.name for p in folder.iterdir()} == {f"{kept_key.split('/')[1]}.ply", live.name, held.name, "0099.ply"}
    assert edits.sweep_orphan_files(engine, ccfg_home, 600.0) == ["mug/upload-eeeeeeeeeeee"]  # lock free now


def test_check_and_repair(engine, ccfg_home: Path):
    a, b, c = (edits.store_object(engine, ccfg_home, mug(s))[0] for s in (1, 2, 3))
    samples_path(ccfg_home, a).unlink()
    mesh_of(ccfg_home, b).write_bytes(b"ply\nbroken")
    (mesh_of(ccfg_home, c).parent / "upload-ffffffffffff.ply").write_bytes(b"x")
    (mesh_of(ccfg_home, c).parent / f"upload-ffffffffffff.{dead_pid()}-1-ab.tmp.ply").write_bytes(b"x")
    found = check_store(engine, ccfg_home)
    assert not found.ok and found.objects == 3
    assert {(f.key, f.file, f.state) for f in found.faults} == {(a, "samples", "missing"), (b, "mesh", "unreadable")}
    assert [o.path for o in found.orphans] == ["catalog/meshes/mug/upload-ffffffffffff.ply"]
    assert len(found.temps) == 1
    with db.session_scope(engine) as s:
        v0 = store.current_version(s)
    done = repair_store(engine, ccfg_home)
    assert done.regenerated == (a,) and done.deleted == (b,) and done.busy == () and len(done.removed) == 2
    assert done.after.ok and done.after.objects == 2, done.after
    assert samples_path(ccfg_home, a).is_file() and not samples_path(ccfg_home, b).exists()
    with db.session_scope(engine) as s:
        assert store.current_version(s) == v0 + 1
        assert s.scalar(sa.select(store.KgChange.reason).where(store.KgChange.version == v0 + 1)) == \
            f"repair: delete object {b} (mesh unreadable)"


def test_stats_keep_the_fingerprint_and_say_modified(engine, ccfg_home: Path):
    from ccfg.kg.catalog.build import Made, Task, insert_object, write_object_files
    from ccfg.kg.catalog.fingerprint import object_digest

    params = {"seed": 0, "scale": 0.0, "generator_version": 2}
    m = mug(5)
    with db.session_scope(engine) as s:
        rel, sha = write_object_files(ccfg_home, "mug/0000", m.mesh, m.category, 0)
        insert_object(s, Made(Task("mug/0000", "mug", "train", 0), rel, sha, {}, [], object_digest("mug/0000", m.mesh)))
        fp = catalog_fingerprint([object_digest("mug/0000", m.mesh)], params)
        store.set_meta(s, FINGERPRINT_META, fp)
    with db.session_scope(engine) as s:
        st = catalog_stats(s)
    assert st["fingerprint"] == fp and st["digest_now"] == fp["sha256"] and st["modified"] is False
    key = edits.store_object(engine, ccfg_home, mug(1))[0]
    with db.session_scope(engine) as s:
        added = catalog_stats(s)
    assert added["fingerprint"] == fp and added["modified"] is True and added["digest_now"] != fp["sha256"]
    edits.remove_object(engine, ccfg_home, key)
    edits.remove_object(engine, ccfg_home, "mug/0000")
    with db.session_scope(engine) as s:
        gone = catalog_stats(s)
    assert gone["fingerprint"] == fp and gone["modified"] is True and gone["objects"] == 0
