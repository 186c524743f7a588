"""Edits of the knowledge graph that act live: objects, similarity links and categories.

Each function works inside the caller's session (one transaction: the caller commits, or rolls back on
any exception) and records itself in the change log through :func:`~ccfg.kg.store.bump_version`, so
every reader that caches by knowledge-graph version (the API's ontology, a worker's graph) sees it at
its next request. Uploaded meshes are checked like ``ccfg catalog import``
(:func:`check_labelled`): finite coordinates, a plausible size after units, a label naming one of the
category's parts on every face (or vertex), every required part present.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import sqlalchemy as sa
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, aliased

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.kg.errors import CcfgError
from ccfg.kg.ontology import SIMILARITY_KINDS, Category, Ontology
from ccfg.kg.ontology.model import PartTemplate as OntologyPart
from ccfg.kg.ontology.model import _check_category
from ccfg.kg.store import files

__all__ = [
    "EditError",
    "NotFoundError",
    "ConflictError",
    "LabelledUpload",
    "check_labelled",
    "add_object",
    "store_object",
    "object_key",
    "remove_object_files",
    "sweep_orphan_files",
    "delete_object",
    "remove_object",
    "remove_unstored_files",
    "file_key",
    "object_files",
    "LinkEnds",
    "add_link",
    "delete_link",
    "link_record",
    "link_records",
    "CategorySpec",
    "PartSpec",
    "add_category",
]


class EditError(CcfgError, ValueError):
    """An edit that cannot be made as asked (the caller's input is at fault)."""


class NotFoundError(EditError):
    """An edit names an object, link, category or group that does not exist."""


class ConflictError(EditError):
    """An edit would duplicate what exists (an object of the same mesh, a link, a category name)."""


# ------------------------------------------------------------------------------------ objects


@dataclass
class LabelledUpload:
    """A checked labelled mesh, in metres, ready to store."""

    name: str
    category: Category
    mesh: Any  # LabelledMesh (imported lazily: trimesh)
    units: str


def check_labelled(name: str, vertices: np.ndarray, faces: np.ndarray, labels: Mapping[str, Any],
                   category: Category, units: str = "m") -> LabelledUpload:
    """Check one labelled mesh as ``ccfg catalog import`` does and give it in metres.

    Args:
        name: the upload's name (for messages).
        vertices: ``(V, 3)`` in ``units``.
        faces: ``(F, 3)`` vertex indices.
        labels: ``{"face_labels": [part per face]}`` or ``{"vertex_labels": [part per vertex]}``.
        category: the category (from the stored ontology) whose parts the labels name.
        units: ``"m"`` or ``"mm"``.
    """
    from ccfg.kg.catalog.build import CatalogError
    from ccfg.kg.catalog.io import check_labelled as check

    try:
        lm = check(name, vertices, faces, labels, category, units)
    except CatalogError as exc:
        raise EditError(str(exc)) from exc
    return LabelledUpload(name, category, lm, units)


def add_object(session: Session, home: Path, item: LabelledUpload, split: str = "train",
               source: str = "upload", params: Mapping[str, Any] | None = None) -> store.Object:
    """Store a checked object (files under ``home``, rows, a version bump); key ``<category>/<source>-<sha12>``.

    Raises :class:`ConflictError` when an object of the same mesh is stored already. The files are
    published before the rows are inserted; the caller holds the key's lock (:func:`ccfg.kg.store.files.key_lock`)
    until its commit and removes the files if it rolls back (:func:`store_object` does both). ``params``
    (default ``{"uploaded_as": name}``) are kept as the object's ``generator_params``.
    """
    from ccfg.kg.catalog.build import Made, Task, insert_object, part_rows, write_object_files
    from ccfg.kg.catalog.fingerprint import object_digest

    if split not in store.OBJECT_SPLITS:
        raise EditError(f"split must be one of {store.OBJECT_SPLITS}, got {str(split)[:40]!r}")
    key = object_key(item, source)
    if session.scalar(sa.select(store.Object.id).where(store.Object.key == key)) is not None:
        raise ConflictError(f"object {key} holds this mesh already")
    rel, sha = write_object_files(home, key, item.mesh, item.category, seed=0)
    made = Made(Task(key, item.category.name, split, 0), rel, sha, dict(params or {"uploaded_as": item.name}),
                part_rows(item.mesh, item.category), object_digest(key, item.mesh))
    return insert_object(session, made, source=source, units=item.units)


def object_key(item: LabelledUpload, source: str = "upload") -> str:
    """The key an object of this mesh is stored under: ``<category>/<source>-<sha12>``."""
    return f"{item.category.name}/{source}-{item.mesh.sha256()[:12]}"


def store_object(engine: Engine, home: Path, item: LabelledUpload, split: str = "train",
                 source: str = "upload", params: Mapping[str, Any] | None = None) -> tuple[str, int, int]:
    """:func:`add_object` in a transaction of its own, under the key's lock: ``(key, object id, new version)``.

    Writers of one key take turns (:func:`ccfg.kg.store.files.key_lock`): the first stores the object, each
    later one finds its row and gets :class:`ConflictError` without writing a file. The files are final before
    the row is committed, so a reader never sees a row without its files. All or nothing: when anything fails
    before the commit is done (a store error, the commit itself, an interruption), the files written for it
    are removed again. A process killed between publishing and committing leaves files whose lock is free:
    :func:`sweep_orphan_files` takes them.
    """
    from ccfg.kg.store.db import session_scope

    key = object_key(item, source)
    with files.key_lock(home, key):
        try:
            with session_scope(engine) as s:
                obj = add_object(s, home, item, split=split, source=source, params=params)
                out = (obj.key, obj.id, store.current_version(s))
            return out
        except sa.exc.IntegrityError as exc:  # another store (not sharing this home's locks) won the race
            _remove_unless_stored(engine, home, key)
            raise ConflictError(f"object {key} was stored at the same time") from exc
        except BaseException:
            _remove_unless_stored(engine, home, key)
            raise


def _stored(engine: Engine, key: str) -> bool:
    with engine.connect() as conn:
        return conn.execute(sa.select(store.Object.id).where(store.Object.key == key)).first() is not None


def _remove_unless_stored(engine: Engine, home: Path, key: str) -> None:
    """After a failed insert (the key's lock held): remove ``key``'s files unless a committed row names them
    (a commit that succeeded but answered an error). When the store cannot tell, the files go."""
    try:
        stored = _stored(engine, key)
    except sa.exc.SQLAlchemyError:
        stored = False
    if not stored:
        remove_object_files(home, key)


def object_files(home: Path) -> list[Path]:
    """Every file under ``catalog/meshes/*/`` and ``catalog/samples/*/`` (final and temporary)."""
    from ccfg.kg.catalog.build import catalog_dir

    root = catalog_dir(home)
    return [p for sub in ("meshes", "samples") for p in (root / sub).glob("*/*") if p.is_file()]


def file_key(path: Path) -> str:
    """The object key a file under ``catalog/meshes`` or ``catalog/samples`` belongs to (final or temporary)."""
    return f"{path.parent.name}/{path.name.split('.', 1)[0]}"


def _legacy_temp(path: Path) -> bool:
    """A temporary file of the old shared name (``<key>.tmp``, ``<key>.tmp.npz``): no writer information."""
    return path.name.endswith((".tmp", ".tmp.npz")) and files.parse_temp(path) is None


def sweep_orphan_files(engine: Engine, home: Path, min_age_s: float = 600.0,
                       sources: tuple[str, ...] = ("upload", "import"), stale_s: float | None = None) -> list[str]:
    """Remove the object files that a writer which is gone left without a row; returns their keys.

    * a temporary file (:func:`ccfg.kg.store.files.temp_path`) whose writer is gone: its process is not alive,
      or it started ``stale_s`` (default ``min_age_s``) ago;
    * a final mesh or samples file of ``sources`` that no row names, when the key's lock is free (its writer
      died between publishing and committing; a live writer holds the lock until its commit);
    * a temporary file of the old shared name (no writer information) of ``sources``, older than ``min_age_s``.

    Nothing waits: run at start-up, it takes what a killed process left at once.
    """
    stale_s = min_age_s if stale_s is None else stale_s
    now, removed, finals = time.time(), set(), set()
    for path in object_files(home):
        key, temp = file_key(path), files.parse_temp(path)
        in_sources = key.split("/", 1)[1].split("-", 1)[0] in sources
        if temp is not None or _legacy_temp(path):
            gone = (files.writer_gone(temp, stale_s, now) if temp
                    else in_sources and files.older_than(path, min_age_s, now))
            if gone:
                path.unlink(missing_ok=True)
                removed.add(key)
        elif in_sources:
            finals.add(key)
    if finals:
        with engine.connect() as conn:
            known = set(conn.execute(sa.select(store.Object.key).where(store.Object.key.in_(list(finals)))).scalars())
        removed |= {key for key in sorted(finals - known) if remove_unstored_files(engine, home, key)}
    return sorted(removed)


def remove_unstored_files(engine: Engine, home: Path, key: str) -> bool:
    """Remove ``key``'s files if its lock is free and no row names it; returns whether they went."""
    with files.try_key_lock(home, key) as free:
        if not free or _stored(engine, key):
            return False
        remove_object_files(home, key)
        return True


def remove_object_files(home: Path, key: str) -> None:
    """Delete the mesh and sample files of ``key`` (missing ones are fine)."""
    from ccfg.kg.catalog.build import catalog_dir, samples_path

    mesh, samples = catalog_dir(home) / "meshes" / f"{key}.ply", samples_path(home, key)
    for path in (mesh, mesh.with_suffix(".tmp"), samples, samples.with_name(samples.stem + ".tmp.npz")):
        Path(path).unlink(missing_ok=True)


def delete_object(session: Session, key: str, reason: str | None = None) -> int:
    """Delete the object ``key`` (its parts, links and cached embeddings cascade); returns the new version.

    One ``DELETE ... WHERE key = ... RETURNING`` decides: of parallel deletes of one key, the one that removed the row
    bumps the version, every other sees no row and gets :class:`NotFoundError`. The caller removes the
    files after the commit (:func:`remove_object` does both, under the key's lock).
    """
    gone = session.execute(sa.delete(store.Object).where(store.Object.key == key).returning(store.Object.id)
                           .execution_options(synchronize_session=False)).first()
    if gone is None:
        raise NotFoundError(f"no object {key!r}")
    return store.bump_version(session, reason or f"delete object {key}")


def remove_object(engine: Engine, home: Path, key: str, reason: str | None = None) -> int:
    """:func:`delete_object` in a transaction of its own, then its files removed, all under the key's lock
    (so a writer storing the key again cannot lose its new files to this removal); returns the new version."""
    from ccfg.kg.store.db import session_scope

    with files.key_lock(home, key):
        with session_scope(engine) as s:
            version = delete_object(s, key, reason)
        remove_object_files(home, key)
    return version


# ------------------------------------------------------------------------------ similarity links


@dataclass(frozen=True)
class LinkEnds:
    """The two ends of a link: object keys or category names (exactly one of the two pairs)."""

    objects: tuple[str, str] | None = None
    categories: tuple[str, str] | None = None


def _ids(session: Session, column: Any, id_column: Any, names: Sequence[str], what: str) -> list[int]:
    rows: dict[str, int] = {n: i for n, i in session.execute(sa.select(column, id_column)
                                                               .where(column.in_(list(names)))).all()}
    missing = [n for n in names if n not in rows]
    if missing:
        raise NotFoundError(f"no {what} {missing[0]!r}")
    return [rows[n] for n in names]


def add_link(session: Session, kind: str, ends: LinkEnds, note: str = "") -> store.SimilarityLink:
    """Add an explicit similarity of ``kind`` (shape, layout or grasp_type) between two objects or categories.

    A link is symmetric: its ends are stored ordered (lower id first, migration 0007), so (a, b) after (b, a),
    or a duplicate added in parallel (the unique key refuses it at the insert), is :class:`ConflictError`.
    """
    if kind not in store.SIMILARITY_KINDS:
        raise EditError(f"kind must be one of {', '.join(store.SIMILARITY_KINDS)}, got {kind!r}")
    if (ends.objects is None) == (ends.categories is None):
        raise EditError("a link joins two objects or two categories (give exactly one pair)")
    link = store.SimilarityLink
    if ends.objects is not None:
        a, b = _ids(session, store.Object.key, store.Object.id, ends.objects, "object")
        cols, label = (link.object_a_id, link.object_b_id), f"objects {ends.objects[0]} and {ends.objects[1]}"
    else:
        assert ends.categories is not None
        a, b = _ids(session, store.Category.name, store.Category.id, ends.categories, "category")
        cols, label = (link.category_a_id, link.category_b_id), \
            f"categories {ends.categories[0]} and {ends.categories[1]}"
    if a == b:
        raise EditError("a link joins two different ends")
    a, b = min(a, b), max(a, b)
    same = session.scalar(sa.select(link.id).where(link.kind == kind, cols[0] == a, cols[1] == b))
    if same is not None:
        raise ConflictError(f"a {kind} link between {label} exists already (id {same})")
    row = link(kind=kind, note=note, **{cols[0].key: a, cols[1].key: b})
    session.add(row)
    try:
        session.flush()
    except sa.exc.IntegrityError as exc:  # the unique key: the same link added at the same time; or an end gone
        raise ConflictError(f"a {kind} link between {label} was added or changed at the same time") from exc
    store.bump_version(session, f"add {kind} link {row.id} between {label}")
    return row


def delete_link(session: Session, link_id: int) -> int:
    """Delete the similarity link ``link_id``; returns the new version.

    One ``DELETE ... WHERE id = ... RETURNING`` decides, so of parallel deletes only one bumps the version.
    """
    link = store.SimilarityLink
    kind = session.execute(sa.delete(link).where(link.id == link_id).returning(link.kind)
                           .execution_options(synchronize_session=False)).scalar_one_or_none()
    if kind is None:
        raise NotFoundError(f"no similarity link {link_id}")
    return store.bump_version(session, f"delete {kind} link {link_id}")


def link_records(session: Session, links: sa.Select[Any]) -> list[dict[str, Any]]:
    """The links ``links`` selects (a ``select(SimilarityLink)``, filtered, limited) as plain data, newest first:
    id, kind, its two ends (object keys or category names), note, time.

    One statement reads each link with its ends' names (outer joins), so a link is never listed without them
    (an object deleted between two reads of the listing took its links with it, cascading, in one snapshot).
    """
    link = links.subquery()
    oa, ob, ca, cb = aliased(store.Object), aliased(store.Object), aliased(store.Category), aliased(store.Category)
    q = (sa.select(link.c.id, link.c.kind, link.c.note, link.c.created_at, oa.key, ob.key, ca.name, cb.name)
         .select_from(link).outerjoin(oa, oa.id == link.c.object_a_id).outerjoin(ob, ob.id == link.c.object_b_id)
         .outerjoin(ca, ca.id == link.c.category_a_id).outerjoin(cb, cb.id == link.c.category_b_id))
    out = []
    for lid, kind, note, created, a, b, c, d in session.execute(q.order_by(link.c.id.desc())):
        objects = [a, b] if a is not None and b is not None else None
        categories = [c, d] if c is not None and d is not None else None
        if objects or categories:
            out.append({"id": lid, "kind": kind, "objects": objects, "categories": categories, "note": note,
                        "created_at": created.isoformat()})
    return out


def link_record(session: Session, row: store.SimilarityLink) -> dict[str, Any]:
    """One link as :func:`link_records` gives it."""
    return link_records(session, sa.select(store.SimilarityLink).where(store.SimilarityLink.id == row.id))[0]


# ------------------------------------------------------------------------------------ categories


@dataclass(frozen=True)
class PartSpec:
    """A part of a new category: name, touch code (an integer or ``ttt,iii,mmm,rrr,lll,p``), required."""

    name: str
    touch_code: int | str
    required: bool = True


@dataclass(frozen=True)
class CategorySpec:
    """A new category. A group names an existing one, or a new one when ``*_description`` is given."""

    name: str
    parent: str
    grasp_type: str
    shape_group: str
    layout_group: str
    size_m: tuple[float, float]
    parts: tuple[PartSpec, ...]
    split: str = "unseen"
    shape_description: str | None = None
    layout_description: str | None = None


def _code(value: int | str, where: str) -> int:
    try:
        code = tc.from_text(value) if isinstance(value, str) else int(value)
    except (ValueError, TypeError) as exc:
        raise EditError(f"{where}: {exc}") from exc
    if not 0 <= code <= tc.MAX_CODE:
        raise EditError(f"{where}: a touch code is 0..{tc.MAX_CODE}, got {code}")
    return code


def _category_rules(spec: CategorySpec, codes: list[int], onto: Ontology) -> list[str]:
    """The ontology's rules for one category (``ccfg ontology check``), on the spec."""
    groups = {kind: dict(g) for kind, g in onto.groups.items()}
    for kind, desc in (("shape", spec.shape_description), ("layout", spec.layout_description)):
        if desc is not None:
            groups[kind][spec.shape_group if kind == "shape" else spec.layout_group] = desc
    parents = dict(onto.parents) | ({spec.parent: spec.parent} if spec.parent not in onto.parents else {})
    probe = Ontology(onto.version, {}, onto.grasp_types, groups, parents)
    cat = Category(spec.name, spec.parent, spec.split, spec.grasp_type, spec.shape_group, spec.layout_group,
                   (float(spec.size_m[0]), float(spec.size_m[1])),
                   tuple(OntologyPart(p.name, c, p.required) for p, c in zip(spec.parts, codes)))
    return _check_category(probe, cat)


def add_category(session: Session, spec: CategorySpec, onto: Ontology) -> store.Category:
    """Add a category made through the API (``origin = 'api'``), its parts, memberships and new groups.

    ``onto`` is the stored ontology (:func:`~ccfg.kg.ontology.stored.stored_ontology`). The category
    must follow the ontology's rules for one category (a required touched part, an untouched part,
    unique part names, a size within 0.01-1 m); its grasp type must exist (synthesis has a pre-grasp
    for each of the nine); a group that does not exist is made when its description is given.
    """
    if spec.name in onto.categories:
        raise ConflictError(f"category {spec.name!r} exists already")
    if not spec.name or any(c.isspace() or c == "/" for c in spec.name):
        raise EditError(f"category name {spec.name!r} must be non-empty without whitespace or '/'")
    if spec.grasp_type not in onto.grasp_types:
        raise EditError(f"unknown grasp type {spec.grasp_type!r} (one of {', '.join(onto.grasp_types)})")
    for kind, group, desc in (("shape", spec.shape_group, spec.shape_description),
                              ("layout", spec.layout_group, spec.layout_description)):
        if group in onto.groups[kind] and desc is not None:
            raise ConflictError(f"{kind} group {group!r} exists already: leave out its description to join it")
        if group not in onto.groups[kind] and desc is None:
            raise EditError(f"unknown {kind} group {group!r}: give a description to make a new one")
    for p in spec.parts:
        if not p.name or any(c.isspace() for c in p.name):
            raise EditError(f"part name {p.name!r} must be non-empty without whitespace")
    codes = [_code(p.touch_code, f"part {p.name!r}") for p in spec.parts]
    problems = _category_rules(spec, codes, onto)
    problems = [p for p in problems if "unknown parent" not in p]  # a new parent is allowed
    if problems:
        raise EditError("; ".join(problems))

    groups = {(g.kind, g.name): g for g in session.scalars(sa.select(store.SimilarityGroup))}
    for kind, group, desc in (("shape", spec.shape_group, spec.shape_description),
                              ("layout", spec.layout_group, spec.layout_description)):
        if (kind, group) not in groups:
            groups[kind, group] = store.SimilarityGroup(kind=kind, name=group, description=desc or "")
            session.add(groups[kind, group])
    session.flush()
    gt = session.scalar(sa.select(store.GraspType).where(store.GraspType.name == spec.grasp_type))
    assert gt is not None
    position = (session.scalar(sa.select(sa.func.max(store.Category.position))) or 0) + 1
    row = store.Category(
        name=spec.name, parent=spec.parent, split=spec.split, grasp_type_id=gt.id,
        shape_group_id=groups["shape", spec.shape_group].id, layout_group_id=groups["layout", spec.layout_group].id,
        size_min_m=float(spec.size_m[0]), size_max_m=float(spec.size_m[1]), position=position, origin="api",
    )
    row.part_templates = [store.PartTemplate(name=p.name, position=i, touch_code=c, required=p.required)
                          for i, (p, c) in enumerate(zip(spec.parts, codes))]
    group_ids = {"shape": row.shape_group_id, "layout": row.layout_group_id,
                 "grasp_type": groups["grasp_type", spec.grasp_type].id}
    row.memberships = [store.Membership(kind=kind, group_id=group_ids[kind]) for kind in SIMILARITY_KINDS]
    session.add(row)
    session.flush()
    store.bump_version(session, f"add category {spec.name} (api: {len(spec.parts)} parts, {spec.grasp_type} grasp, "
                                f"shape {spec.shape_group}, layout {spec.layout_group})")
    return row
