"""Load the grasp ontology into the SQL store: an idempotent upsert.

Rows are matched by their natural keys (grasp type name, (kind, group name), category name,
(category, part name)), so a second load of the same ontology writes nothing and keeps every id;
any change bumps the knowledge-graph version exactly once. Removing a category or part that stored
objects use is refused before anything is written. Categories an admin made through the API
(``origin = 'api'``) are left alone, with the groups they name.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from sqlalchemy import func, or_, select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, selectinload

from ccfg.kg import store
from ccfg.kg.errors import CcfgError
from ccfg.kg.ontology import SIMILARITY_KINDS, Ontology

#: ``meta`` key holding the loaded ontology's file version and parent descriptions.
META_KEY = "ontology"

RowT = TypeVar("RowT", bound=store.Base)


class OntologyLoadError(CcfgError, ValueError):
    """The ontology cannot be loaded into the store."""


class OntologyConflictError(OntologyLoadError):
    """Loading would remove a category or part that stored data still uses."""


@dataclass
class LoadReport:
    """What a load changed, per table, and the knowledge-graph version afterwards."""

    inserted: Counter[str] = field(default_factory=Counter)
    updated: Counter[str] = field(default_factory=Counter)
    deleted: Counter[str] = field(default_factory=Counter)
    version: int = 0

    @property
    def changed(self) -> bool:
        return bool(+self.inserted or +self.updated or +self.deleted)

    def summary(self) -> str:
        """One line, e.g. ``inserted 51 categories, 9 grasp_types; updated nothing; deleted nothing``."""
        parts = []
        for verb, counts in (("inserted", self.inserted), ("updated", self.updated), ("deleted", self.deleted)):
            what = ", ".join(f"{n} {table}" for table, n in sorted(counts.items()) if n) or "nothing"
            parts.append(f"{verb} {what}")
        return "; ".join(parts)


def load_into(session: Session, ontology: Ontology) -> LoadReport:
    """Upsert ``ontology`` into the store through ``session`` and return what changed.

    Works inside the session's transaction and flushes; the caller commits (or rolls back on an
    exception). Raises :class:`OntologyConflictError` before writing anything when the load would
    remove a category or part template that objects (or similarity links) use.
    """
    return _Loader(session, ontology).run()


class _Loader:
    def __init__(self, session: Session, ontology: Ontology) -> None:
        self.session = session
        self.onto = ontology
        self.report = LoadReport()

    # ----------------------------------------------------------------------------- the steps

    def run(self) -> LoadReport:
        categories = {c.name: c for c in self.session.scalars(
            select(store.Category).options(
                selectinload(store.Category.part_templates), selectinload(store.Category.memberships)
            )
        )}
        # categories an admin made through the API are not the file's to remove
        gone_categories = [c for name, c in categories.items()
                           if name not in self.onto.categories and c.origin == "ontology"]
        gone_parts = [
            p for name, c in categories.items() if name in self.onto.categories
            for p in c.part_templates if p.name not in self.onto.categories[name].part_names
        ]
        self._check_references()
        self._refuse_orphans(gone_categories, gone_parts)  # before anything is written

        grasp_types = self._upsert_grasp_types()
        groups = self._upsert_groups()
        self.session.flush()  # their ids are the categories' foreign keys
        self._upsert_categories(categories, grasp_types, groups)
        self.session.flush()
        self._delete(gone_categories, gone_parts, grasp_types, groups)
        self._store_meta()
        if self.report.changed:
            reason = f"ontology v{self.onto.version} loaded: {self.report.summary()}"
            self.report.version = store.bump_version(self.session, reason)
        else:
            self.report.version = store.current_version(self.session)
        return self.report

    def _delete(
        self,
        categories: list[store.Category],
        parts: list[store.PartTemplate],
        grasp_types: dict[str, store.GraspType],
        groups: dict[tuple[str, str], store.SimilarityGroup],
    ) -> None:
        """Delete removed parts and categories, then the groups and grasp types nothing names now."""
        deleted = self.report.deleted
        for part in parts:
            part.category.part_templates.remove(part)  # delete-orphan
            deleted["part_templates"] += 1
        for category in categories:  # its parts and memberships cascade
            deleted["part_templates"] += len(category.part_templates)
            deleted["memberships"] += len(category.memberships)
            deleted["categories"] += 1
            self.session.delete(category)
        self.session.flush()
        live_groups = {(kind, name) for kind in SIMILARITY_KINDS for name in self.onto.groups[kind]}
        # groups and grasp types that categories made through the API still name stay
        used_groups = set(self.session.scalars(select(store.Membership.group_id)))
        used_types = set(self.session.scalars(select(store.Category.grasp_type_id)))
        for table, rows in (
            ("similarity_groups", [g for key, g in groups.items()
                                   if key not in live_groups and g.id not in used_groups]),
            ("grasp_types", [g for name, g in grasp_types.items()
                             if name not in self.onto.grasp_types and g.id not in used_types]),
        ):
            for row in rows:
                self.session.delete(row)
                deleted[table] += 1
        self.session.flush()

    def _store_meta(self) -> None:
        existed = self.session.get(store.Meta, META_KEY) is not None
        meta = {"version": self.onto.version, "parents": dict(self.onto.parents),
                "interchangeable": {c.name: [list(pair) for pair in c.interchangeable]
                                    for c in self.onto.categories.values() if c.interchangeable}}
        if store.set_meta(self.session, META_KEY, meta):
            (self.report.updated if existed else self.report.inserted)["meta"] += 1

    def _upsert_grasp_types(self) -> dict[str, store.GraspType]:
        rows = {g.name: g for g in self.session.scalars(select(store.GraspType))}
        for name, g in self.onto.grasp_types.items():
            finger_groups = [{"fingers": list(fg.fingers), "action": fg.action} for fg in g.finger_groups]
            rows[name] = self._sync(
                "grasp_types", rows.get(name), store.GraspType,
                name=name, opposition=g.opposition, summary=g.summary, finger_groups=finger_groups,
            )
        return rows

    def _upsert_groups(self) -> dict[tuple[str, str], store.SimilarityGroup]:
        rows = {(g.kind, g.name): g for g in self.session.scalars(select(store.SimilarityGroup))}
        for kind in SIMILARITY_KINDS:
            for name, description in self.onto.groups[kind].items():
                rows[kind, name] = self._sync(
                    "similarity_groups", rows.get((kind, name)), store.SimilarityGroup,
                    kind=kind, name=name, description=description,
                )
        return rows

    def _upsert_categories(
        self,
        rows: dict[str, store.Category],
        grasp_types: dict[str, store.GraspType],
        groups: dict[tuple[str, str], store.SimilarityGroup],
    ) -> None:
        for position, c in enumerate(self.onto.categories.values()):
            group_ids = {kind: groups[kind, c.group(kind)].id for kind in SIMILARITY_KINDS}
            row = self._sync(
                "categories", rows.get(c.name), store.Category,
                name=c.name, parent=c.parent, split=c.split, position=position,
                grasp_type_id=grasp_types[c.grasp_type].id,
                shape_group_id=group_ids["shape"], layout_group_id=group_ids["layout"],
                size_min_m=c.size_m[0], size_max_m=c.size_m[1],
            )
            parts = {p.name: p for p in row.part_templates}
            for index, p in enumerate(c.parts):
                self._sync(
                    "part_templates", parts.get(p.name), store.PartTemplate, into=row.part_templates,
                    name=p.name, position=index, touch_code=p.touch_code, required=p.required,
                )
            memberships = {m.kind: m for m in row.memberships}
            for kind in SIMILARITY_KINDS:
                self._sync(
                    "memberships", memberships.get(kind), store.Membership, into=row.memberships,
                    kind=kind, group_id=group_ids[kind],
                )

    # ----------------------------------------------------------------------------- helpers

    def _sync(
        self, table: str, row: RowT | None, model: type[RowT], into: list[RowT] | None = None, **values: Any
    ) -> RowT:
        """Insert a ``model`` row (into the parent collection ``into``, if given), or set the
        ``values`` that differ on ``row``; counts the change."""
        if row is None:
            row = model(**values)
            if into is None:
                self.session.add(row)
            else:
                into.append(row)
            self.report.inserted[table] += 1
            return row
        changed = {k: v for k, v in values.items() if getattr(row, k) != v}
        for k, v in changed.items():
            setattr(row, k, v)
        if changed:
            self.report.updated[table] += 1
        return row

    def _check_references(self) -> None:
        """Raise :class:`OntologyLoadError` if a category names a missing grasp type or group."""
        for c in self.onto.categories.values():
            if c.grasp_type not in self.onto.grasp_types:
                raise OntologyLoadError(f"category {c.name!r} names unknown grasp type {c.grasp_type!r}")
            for kind in SIMILARITY_KINDS:
                if c.group(kind) not in self.onto.groups[kind]:
                    raise OntologyLoadError(f"category {c.name!r} names unknown {kind} group {c.group(kind)!r}")

    def _refuse_orphans(self, categories: list[store.Category], parts: list[store.PartTemplate]) -> None:
        """Raise :class:`OntologyConflictError` if any of the rows to remove is still used."""
        problems = (self._category_uses(categories) if categories else []) + (self._part_uses(parts) if parts else [])
        if problems:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            raise OntologyConflictError(f"refusing to load the ontology: {problems[0]}{more}")

    def _category_uses(self, categories: list[store.Category]) -> list[str]:
        ids = [c.id for c in categories]
        objects = _counts(self.session.execute(
            select(store.Object.category_id, func.count()).where(store.Object.category_id.in_(ids))
            .group_by(store.Object.category_id)
        ))
        link = store.SimilarityLink
        links: Counter[int] = Counter()
        for a, b in self.session.execute(
            select(link.category_a_id, link.category_b_id)
            .where(or_(link.category_a_id.in_(ids), link.category_b_id.in_(ids)))
        ):
            links.update(set(ids) & {a, b})
        return [
            f"category {c.name!r} is used by {_uses(objects[c.id], links[c.id])}"
            for c in categories if objects[c.id] or links[c.id]
        ]

    def _part_uses(self, parts: list[store.PartTemplate]) -> list[str]:
        part = store.ObjectPart
        objects = _counts(self.session.execute(
            select(part.part_template_id, func.count(part.object_id.distinct()))
            .where(part.part_template_id.in_([p.id for p in parts])).group_by(part.part_template_id)
        ))
        return [
            f"part {p.name!r} of category {p.category.name!r} is used by {_uses(objects[p.id], 0)}"
            for p in parts if objects[p.id]
        ]


def _counts(rows: Iterable[Any]) -> Counter[int]:
    return Counter({key: n for key, n in rows})


def _uses(objects: int, links: int) -> str:
    words = [f"{objects} stored object{'s' * (objects != 1)}"] if objects else []
    words += [f"{links} similarity link{'s' * (links != 1)}"] if links else []
    return " and ".join(words)


def load_checked(path: str | Path | None = None, url: str | None = None) -> tuple[Ontology, LoadReport]:
    """Load the ontology file ``path`` (default: the packaged one) into the store at ``url``.

    Refuses, with a one-line :class:`OntologyLoadError` or ``DatabaseError``, an ontology that breaks a
    rule (see ``ccfg ontology check``) and a database whose schema is not at the newest revision.
    """
    from ccfg.kg.ontology import check, load_ontology
    from ccfg.kg.store import db

    onto = load_ontology(path)
    problems = check(onto)
    if problems:
        more = f" (and {len(problems) - 1} more; see `ccfg ontology check`)" if len(problems) > 1 else ""
        raise OntologyLoadError(f"ontology {path or 'data'} is invalid: {problems[0]}{more}")
    revision, head = db.current_revision(url), db.head_revision()
    if revision != head:
        at = f"revision {revision}" if revision else "base (empty schema)"
        raise db.DatabaseError(f"database schema is at {at}, not {head}: run `ccfg db upgrade`")
    engine = db.make_engine(url)
    try:
        with db.session_scope(engine) as session:
            report = load_into(session, onto)
    finally:
        engine.dispose()
    return onto, report


def prepare_store(url: str | None = None) -> Engine:
    """An engine on the store at ``url`` (default: the configured one), migrated to the newest schema
    with the packaged ontology loaded (idempotent)."""
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.store import db

    db.upgrade(url, "head")
    engine = db.make_engine(url)
    with db.session_scope(engine) as s:
        load_into(s, default_ontology())
    return engine
