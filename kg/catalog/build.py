"""The procedural object catalog: build it into the store, fingerprint it, report its counts.

``build_catalog`` generates every object of :func:`ccfg.kg.catalog.plan.catalog_plan`, writes its
mesh as binary PLY (face property ``part``) under ``$CCFG_HOME/catalog/meshes/``, its sample cache
under ``$CCFG_HOME/catalog/samples/<key>.npz`` and its rows into the store, one transaction per
object: an interrupted build leaves no half object and a rerun continues where it stopped. Each
object row carries the SHA-256 of its PLY bytes (``mesh_sha256``) and its content digest
(``content_sha256``, :mod:`ccfg.kg.catalog.fingerprint`); the catalog fingerprint in ``meta`` is
built from the content digests, so it is the same on every machine that builds the same catalog.
"""

from __future__ import annotations

import hashlib
import zlib
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import sqlalchemy as sa
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.catalog.fingerprint import catalog_fingerprint, object_digest
from ccfg.kg.catalog.plan import catalog_plan
from ccfg.kg.catalog.shapes import GENERATOR_VERSION, generate
from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.labelled import LabelledMesh, read_ply
from ccfg.kg.mesh.sampling import sample_surface
from ccfg.kg.ontology import Category, Ontology, default_ontology
from ccfg.kg.store import files
from ccfg.kg.store.db import session_scope

BUILD_META = "catalog_build"
FINGERPRINT_META = "catalog_fingerprint"


class CatalogError(CcfgError):
    """A catalog operation that cannot go ahead (one-line message)."""


@dataclass(frozen=True)
class Task:
    """One object to generate."""

    key: str
    category: str
    split: str
    seed: int


@dataclass(frozen=True)
class Made:
    """What a worker made for a task: files on disk plus what the store needs."""

    task: Task
    mesh_path: str  # relative to CCFG_HOME
    sha256: str
    params: dict[str, Any]
    parts: list[tuple[str, int, int, float]]  # (part name, touch code, face count, area fraction)
    content_sha256: str | None = None  # fingerprint.object_digest(key, mesh); None: not known (yet)


def catalog_dir(home: Path) -> Path:
    return Path(home) / "catalog"


def samples_path(home: Path, key: str) -> Path:
    """The sample cache of object ``key`` (``hammer/0007`` -> ``.../samples/hammer/0007.npz``)."""
    return catalog_dir(home) / "samples" / f"{key}.npz"


def object_seed(seed: int, category: str, index: int) -> int:
    """The generator seed of object ``index`` of ``category`` in a catalog built with ``seed``."""
    return zlib.crc32(f"{seed}:{category}:{index}".encode())


def plan_tasks(onto: Ontology, seed: int = 0, scale: float = 1.0) -> list[Task]:
    """All objects of the catalog, keyed ``<category>/<index>`` (train first, then test)."""
    tasks: list[Task] = []
    index: dict[str, int] = {}
    for entry in catalog_plan(onto, scale):
        for _ in range(entry.count):
            i = index.get(entry.category, 0)
            index[entry.category] = i + 1
            tasks.append(Task(f"{entry.category}/{i:04d}", entry.category, entry.split,
                              object_seed(seed, entry.category, i)))
    return tasks


def part_rows(lm: LabelledMesh, category: Category) -> list[tuple[str, int, int, float]]:
    """(name, touch code, face count, area fraction) of every part present in ``lm``."""
    counts = np.bincount(lm.face_part, minlength=len(lm.part_names))
    frac = lm.part_area_fractions()
    return [(p.name, p.touch_code, int(counts[i]), frac[p.name])
            for i, p in enumerate(category.parts) if counts[i] > 0]


def write_object_files(home: Path, key: str, lm: LabelledMesh, category: Category, seed: int) -> tuple[str, str]:
    """Write the PLY and the sample cache of ``key``; returns (mesh path relative to home, sha256).

    Both are written to temporary names of this writer (:func:`ccfg.kg.store.files.temp_path`) and then
    published by ``os.replace``, the samples first, so a concurrent writer of the same key never meets a
    half-written file or one another writer moved; on failure this writer's temporary files are removed.
    A caller that stores a row naming the files holds the key's lock (:func:`ccfg.kg.store.files.key_lock`).
    """
    rel = Path("catalog") / "meshes" / f"{key}.ply"
    path, samples = Path(home) / rel, samples_path(home, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    samples.parent.mkdir(parents=True, exist_ok=True)
    tmp_mesh, tmp_samples = files.temp_path(path), files.temp_path(samples)
    try:
        sha = lm.write_ply(tmp_mesh)
        write_samples(tmp_samples, sample_surface(lm, [p.touch_code for p in category.parts], seed=seed))
        files.publish(tmp_samples, samples)
        files.publish(tmp_mesh, path)
    finally:
        tmp_mesh.unlink(missing_ok=True)
        tmp_samples.unlink(missing_ok=True)
    return rel.as_posix(), sha


def write_samples(path: Path, samples: dict[str, np.ndarray]) -> None:
    """Write a sample cache to exactly ``path`` (no temporary name of its own: the caller's is one)."""
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **samples)  # type: ignore[arg-type]


def make(task: Task, home: Path) -> Made:
    """Generate one object and write its files (runs in a worker process)."""
    g = generate(task.category, task.seed)
    category = default_ontology().categories[task.category]
    rel, sha = write_object_files(home, task.key, g.mesh, category, task.seed)
    params = dict(g.params) | {"seed": task.seed, "generator_version": g.version}
    return Made(task, rel, sha, params, part_rows(g.mesh, category), object_digest(task.key, g.mesh))


def _make_star(args: tuple[Task, Path]) -> Made:
    return make(*args)


def insert_object(session: Session, made: Made, source: str = "catalog", units: str = "m") -> store.Object:
    """Insert the object of ``made`` and its parts, and bump the knowledge-graph version."""
    cat = session.scalar(sa.select(store.Category).where(store.Category.name == made.task.category))
    if cat is None:
        raise CatalogError(f"category {made.task.category!r} is not in the store: run `ccfg ontology load` first")
    templates = {t.name: t for t in cat.part_templates}
    obj = store.Object(
        key=made.task.key, category_id=cat.id, source=source, split=made.task.split,
        mesh_path=made.mesh_path, mesh_sha256=made.sha256, content_sha256=made.content_sha256, units=units,
        generator_params=made.params,
    )
    obj.parts = [
        store.ObjectPart(part_template_id=templates[name].id, touch_code=code, face_count=n, area_fraction=frac)
        for name, code, n, frac in made.parts
    ]
    session.add(obj)
    session.flush()
    store.bump_version(session, f"add object {made.task.key} ({source})")
    return obj


def existing_keys(session: Session) -> set[str]:
    return set(session.scalars(sa.select(store.Object.key)))


def _check_build_params(session: Session, params: dict[str, Any]) -> None:
    before = store.get_meta(session, BUILD_META)
    if before and before != params:
        raise CatalogError(
            f"the store holds a catalog built with {before}, not {params}: use another CCFG_HOME/database "
            "or remove the old one first"
        )
    store.set_meta(session, BUILD_META, params)


def build_catalog(engine: Engine, home: Path, seed: int = 0, scale: float = 1.0, workers: int = 2,
                  progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Build (or continue building) the catalog; returns the fingerprint.

    Args:
        engine: the store (migrated, ontology loaded).
        home: ``CCFG_HOME``.
        seed: catalog seed.
        scale: see :func:`ccfg.kg.catalog.plan.catalog_plan`.
        workers: generator processes (1: in this process).
        progress: called as ``progress(done, total, key)`` after each object.
    """
    onto = default_ontology()
    params = {"seed": int(seed), "scale": float(scale), "generator_version": GENERATOR_VERSION}
    with session_scope(engine) as s:
        _check_build_params(s, params)
        done = existing_keys(s)
    tasks = plan_tasks(onto, seed, scale)
    todo = [t for t in tasks if t.key not in done]
    n_done = len(tasks) - len(todo)
    if progress:
        progress(n_done, len(tasks), "")
    for made in _run(todo, Path(home), workers):
        with session_scope(engine) as s:
            insert_object(s, made)
        n_done += 1
        if progress:
            progress(n_done, len(tasks), made.task.key)
    with session_scope(engine) as s:
        return update_fingerprint(s, params, home)


def _run(tasks: list[Task], home: Path, workers: int) -> Iterable[Made]:
    if workers <= 1 or len(tasks) < 2:
        yield from (make(t, home) for t in tasks)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield from pool.map(_make_star, [(t, home) for t in tasks], chunksize=2)


def update_fingerprint(session: Session, params: dict[str, Any], home: Path | None = None) -> dict[str, Any]:
    """Recompute the catalog fingerprint from the content digests of the catalog objects (see
    :mod:`ccfg.kg.catalog.fingerprint`) and store it in meta.

    A catalog row without a digest (written before migration 0002) gets one from its mesh file under
    ``home``; without ``home`` such a row is an error."""
    rows = session.execute(
        sa.select(store.Object.id, store.Object.key, store.Object.content_sha256, store.Object.mesh_path)
        .where(store.Object.source == "catalog").order_by(store.Object.key)
    ).all()
    digests = []
    for oid, key, digest, mesh_path in rows:
        if digest is None:
            if home is None:
                raise CatalogError(f"catalog object {key} has no content digest: rebuild the fingerprint with "
                                   "`ccfg catalog build` (it reads the meshes)")
            digest = object_digest(key, read_ply(Path(home) / mesh_path))
            session.execute(sa.update(store.Object).where(store.Object.id == oid).values(content_sha256=digest))
        digests.append(digest)
    fp = catalog_fingerprint(digests, params)
    if store.get_meta(session, FINGERPRINT_META) != fp:
        store.set_meta(session, FINGERPRINT_META, fp)
    return fp


def catalog_stats(session: Session) -> dict[str, Any]:
    """Counts of the stored catalog: objects, categories, splits, per category; the fingerprint, ``modified``
    and ``digest_now`` (:func:`present_digest`)."""
    rows = session.execute(
        sa.select(store.Category.name, store.Category.split, store.Object.split, sa.func.count(store.Object.id))
        .join(store.Object, store.Object.category_id == store.Category.id)
        .group_by(store.Category.name, store.Category.split, store.Object.split)
    ).all()
    per: dict[str, dict[str, int]] = {}
    cat_split: dict[str, str] = {}
    for name, cat_split_, obj_split, n in rows:
        per.setdefault(name, {"train": 0, "test": 0})[obj_split] = n
        cat_split[name] = cat_split_
    known = default_ontology().categories
    order = [c for c in known if c in per] + sorted(set(per) - set(known))
    return {
        "objects": sum(sum(v.values()) for v in per.values()),
        "categories": len(per),
        "train_objects": sum(v["train"] for v in per.values()),
        "test_objects": sum(v["test"] for v in per.values()),
        "seen_categories": sum(1 for c in per if cat_split[c] == "seen"),
        "unseen_categories": sum(1 for c in per if cat_split[c] == "unseen"),
        "test_categories": sum(1 for v in per.values() if v["test"]),
        "categories_without_test_objects": [c for c in order if per[c]["test"] == 0],
        **present_digest(session),
        "per_category": {c: per[c] for c in order},
    }


def _row_digest(key: str, content_sha256: str | None, mesh_sha256: str) -> str:
    """An object's content digest; a row without one (written before it was stored) stands by its PLY hash."""
    if content_sha256:
        return content_sha256
    return hashlib.sha256(f"mesh {key}\n{mesh_sha256}".encode()).hexdigest()


def present_digest(session: Session) -> dict[str, Any]:
    """The generated catalog's fingerprint beside what the store holds now.

    ``fingerprint`` is left as the build wrote it (checkpoints cite it; admin edits never rewrite it).
    ``digest_now`` hashes the content digests of every object present now (any source; the stored
    ``content_sha256`` column, no file read) the way :func:`~ccfg.kg.catalog.fingerprint.catalog_fingerprint`
    does, with the fingerprint's build parameters, so it equals ``fingerprint["sha256"]`` exactly when the
    store holds the objects the fingerprint describes. ``modified`` says it does not: a catalog object was
    deleted, or objects of other sources were added (``True`` too when objects exist and no fingerprint does).
    """
    fp = store.get_meta(session, FINGERPRINT_META)
    rows = session.execute(sa.select(store.Object.key, store.Object.content_sha256, store.Object.mesh_sha256)
                           .order_by(store.Object.key)).all()
    params = {k: fp[k] for k in ("seed", "scale", "generator_version") if k in fp} if fp else {}
    now = catalog_fingerprint([_row_digest(*r) for r in rows], params)["sha256"] if rows else None
    modified = (fp.get("sha256") != now) if fp else bool(rows)
    return {"fingerprint": fp, "modified": modified, "digest_now": now}


def first_objects(split: str, per_category: int, categories: list[str] | None = None,
                  engine: Engine | None = None) -> list[tuple[str, str, str]]:
    """``(key, category, category split)`` of the first ``per_category`` catalog objects of ``split``
    in every category (or those of ``categories``), in ontology then key order."""
    from ccfg.kg.store.db import make_engine

    own = engine is None
    if engine is None:
        engine = make_engine()
    try:
        with session_scope(engine) as s:
            rows = s.execute(
                sa.select(store.Object.key, store.Category.name, store.Category.split)
                .join(store.Category).where(store.Object.split == split, store.Object.source == "catalog")
                .order_by(store.Category.position, store.Object.key)
            ).all()
    finally:
        if own:
            engine.dispose()
    taken: dict[str, int] = {}
    out = []
    for key, cat, cat_split in rows:
        if (categories is None or cat in categories) and taken.get(cat, 0) < per_category:
            taken[cat] = taken.get(cat, 0) + 1
            out.append((key, cat, cat_split))
    if not out:
        raise CatalogError(f"no {split} objects in the store: run `ccfg catalog build` first")
    return out
