"""The ontology as the store holds it: the packaged file's categories plus those an admin added.

:func:`stored_ontology` reads grasp types, similarity groups, categories (ontology order, then API
categories in the order they were made) and part templates into the same frozen
:class:`~ccfg.kg.ontology.Ontology` the YAML loader gives, so every consumer (the API, validation of
uploads) works on either. :class:`OntologyCache` keeps one per knowledge-graph version.
"""

from __future__ import annotations

import threading

import sqlalchemy as sa
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, selectinload

from ccfg.kg import store
from ccfg.kg.ontology.model import Category, FingerGroup, GraspType, Ontology, PartTemplate
from ccfg.kg.ontology.sync import META_KEY
from ccfg.kg.store.db import session_scope


def stored_ontology(session: Session) -> Ontology:
    """The ontology in the store (file version and parents from the ``ontology`` meta row)."""
    meta = store.get_meta(session, META_KEY) or {}
    grasp_types = {
        g.name: GraspType(g.name, g.opposition, g.summary,
                          tuple(FingerGroup(tuple(fg["fingers"]), fg["action"]) for fg in g.finger_groups))
        for g in session.scalars(sa.select(store.GraspType).order_by(store.GraspType.id))
    }
    groups: dict[str, dict[str, str]] = {"shape": {}, "layout": {}, "grasp_type": {}}
    for g in session.scalars(sa.select(store.SimilarityGroup).order_by(store.SimilarityGroup.id)):
        groups[g.kind][g.name] = g.description
    rows = session.scalars(
        sa.select(store.Category)
        .options(selectinload(store.Category.part_templates), selectinload(store.Category.grasp_type),
                 selectinload(store.Category.shape_group), selectinload(store.Category.layout_group))
        .order_by(store.Category.origin != "ontology", store.Category.position, store.Category.id)
    )
    swaps = meta.get("interchangeable", {})
    categories = {
        c.name: Category(
            name=c.name, parent=c.parent, split=c.split, grasp_type=c.grasp_type.name, shape=c.shape_group.name,
            layout=c.layout_group.name, size_m=(c.size_min_m, c.size_max_m),
            parts=tuple(PartTemplate(p.name, p.touch_code, p.required) for p in c.part_templates),
            interchangeable=tuple((str(x), str(y)) for x, y in swaps.get(c.name, ())),
        )
        for c in rows
    }
    return Ontology(int(meta.get("version", 0)), categories, grasp_types, groups, dict(meta.get("parents", {})))


def api_categories(session: Session) -> list[str]:
    """Names of the categories an admin made through the API."""
    return list(session.scalars(sa.select(store.Category.name).where(store.Category.origin == "api")
                                .order_by(store.Category.id)))


class OntologyCache:
    """The stored ontology of ``engine``, re-read when the knowledge-graph version changes (thread-safe)."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._lock = threading.Lock()
        self._version: int | None = None
        self._onto: Ontology | None = None

    def get(self, session: Session | None = None) -> Ontology:
        """The ontology at the store's current version (one cheap version query when unchanged)."""
        if session is None:
            with session_scope(self.engine) as s:
                return self.get(s)
        version = store.current_version(session)
        with self._lock:
            if self._onto is None or version != self._version:
                self._onto, self._version = stored_ontology(session), version
            return self._onto
