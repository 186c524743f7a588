"""Parallel writers of one key, one link, one delete (real threads, SQLite and PostgreSQL): exactly one wins,
the others get a conflict or not-found, no row lacks its files, one change-log entry per effective write."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from threading import Barrier
from typing import Any

import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.catalog.build import samples_path
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store import db, edits
from ccfg.kg.store.integrity import check_store

N = 8


def mug(seed: int) -> edits.LabelledUpload:
    return edits.LabelledUpload(f"mug{seed}.ply", default_ontology().categories["mug"], generate("mug", seed).mesh,
                                "m")


def in_parallel(fn: Callable[[int], Any], n: int = N) -> list[Any]:
    """``fn(i)`` in ``n`` threads started together; each result or the exception it raised."""
    start = Barrier(n)

    def one(i: int) -> Any:
        start.wait()
        try:
            return fn(i)
        except Exception as exc:  # noqa: BLE001 - collected and asserted on by type
            return exc

    with ThreadPoolExecutor(n) as pool:
        return list(pool.map(one, range(n)))


def kinds(results: list[Any]) -> list[str]:
    return sorted("ok" if not isinstance(r, Exception) else type(r).__name__ for r in results)


def changes(engine: sa.Engine, like: str) -> int:
    with engine.connect() as conn:
        return conn.execute(sa.select(sa.func.count()).select_from(store.KgChange)
                            .where(store.KgChange.reason.like(like))).scalar_one()


def version(engine: sa.Engine) -> int:
    with db.session_scope(engine) as s:
        return store.current_version(s)


@pytest.fixture
def engine(db_engine_ontology: sa.Engine) -> sa.Engine:
    return db_engine_ontology


def test_parallel_identical_uploads_store_one_with_its_files(engine, ccfg_home: Path):
    item = mug(1)
    results = in_parallel(lambda _: edits.store_object(engine, ccfg_home, item))
    assert kinds(results) == ["ConflictError"] * (N - 1) + ["ok"]
    key = next(r for r in results if isinstance(r, tuple))[0]
    assert (ccfg_home / "catalog" / "meshes" / f"{key}.ply").is_file() and samples_path(ccfg_home, key).is_file()
    report = check_store(engine, ccfg_home)
    assert report.ok and report.objects == 1 and report.writing == 0, report
    assert changes(engine, f"add object {key}%") == 1


def test_parallel_identical_links_and_reversed_pairs_store_one(engine, ccfg_home: Path):
    a, b = (edits.store_object(engine, ccfg_home, mug(s))[0] for s in (1, 2))

    def link(i: int, ends: edits.LinkEnds) -> int:
        with db.session_scope(engine) as s:
            return edits.add_link(s, "shape", ends).id

    objects = in_parallel(lambda i: link(i, edits.LinkEnds(objects=(a, b) if i % 2 else (b, a))))
    categories = in_parallel(lambda i: link(i, edits.LinkEnds(categories=("mug", "cup") if i % 2 else ("cup", "mug"))))
    for results in (objects, categories):
        assert kinds(results) == ["ConflictError"] * (N - 1) + ["ok"]
    with db.session_scope(engine) as s:
        rows = s.scalars(sa.select(store.SimilarityLink)).all()
        assert len(rows) == 2
        assert all((r.object_a_id or r.category_a_id) < (r.object_b_id or r.category_b_id) for r in rows)
    assert changes(engine, "add shape link%") == 2


def test_parallel_deletes_of_one_object_bump_once(engine, ccfg_home: Path):
    key = edits.store_object(engine, ccfg_home, mug(1))[0]
    before = version(engine)
    results = in_parallel(lambda _: edits.remove_object(engine, ccfg_home, key))
    assert kinds(results) == ["NotFoundError"] * (N - 1) + ["ok"]
    assert version(engine) == before + 1 and changes(engine, f"delete object {key}") == 1
    assert check_store(engine, ccfg_home).ok and not (ccfg_home / "catalog" / "meshes" / f"{key}.ply").exists()


def test_parallel_row_deletes_without_the_file_lock_bump_once(engine, ccfg_home: Path):
    """The database alone decides (one DELETE, its row count): two stores on other homes cannot both win."""
    key = edits.store_object(engine, ccfg_home, mug(1))[0]
    with db.session_scope(engine) as s:
        link_id = edits.add_link(s, "shape", edits.LinkEnds(categories=("mug", "cup"))).id
    before = version(engine)

    def delete(fn: Callable[[Any], int]) -> int:
        with db.session_scope(engine) as s:
            return fn(s)

    objects = in_parallel(lambda _: delete(lambda s: edits.delete_object(s, key)))
    links = in_parallel(lambda _: delete(lambda s: edits.delete_link(s, link_id)))
    for results in (objects, links):
        assert kinds(results) == ["NotFoundError"] * (N - 1) + ["ok"]
    assert version(engine) == before + 2
    assert changes(engine, f"delete object {key}") == 1 and changes(engine, f"delete shape link {link_id}") == 1


def test_links_are_listed_with_their_ends_in_one_read_while_objects_go(engine, ccfg_home: Path):
    """The listing reads each link with its ends' names in one statement: deletes of linked objects running beside
    it never give a link without names (they took it with them), and the page is newest first."""
    keys = [edits.store_object(engine, ccfg_home, mug(s))[0] for s in range(1, 5)]
    with db.session_scope(engine) as s:
        for a, b in zip(keys, keys[1:]):
            edits.add_link(s, "shape", edits.LinkEnds(objects=(b, a)))
        edits.add_link(s, "layout", edits.LinkEnds(categories=("mug", "cup")))
    link = store.SimilarityLink

    def work(i: int) -> list[dict] | int:
        if i >= len(keys):  # half of the workers delete the linked objects, the others list the links
            return edits.remove_object(engine, ccfg_home, keys[i - len(keys)])
        with db.session_scope(engine) as s:
            return edits.link_records(s, sa.select(link).order_by(link.id.desc()).limit(10))

    results = in_parallel(work, 2 * len(keys))
    pages = [r for r in results if isinstance(r, list)]
    assert len(pages) == len(keys) and all(isinstance(r, int) for r in results if not isinstance(r, list))
    for page in pages:
        assert [r["id"] for r in page] == sorted((r["id"] for r in page), reverse=True)
        for r in page:
            pair = r["objects"] or r["categories"]
            assert (r["objects"] is None) != (r["categories"] is None) and None not in pair and len(set(pair)) == 2
    with db.session_scope(engine) as s:
        (last,) = edits.link_records(s, sa.select(link))
    assert last["kind"] == "layout" and set(last["categories"]) == {"mug", "cup"} and last["objects"] is None
