"""``/v1/graph/neighbours/{key}``, ``/v1/similarity-links`` and ``/v1/changes``: the knowledge graph read."""

from __future__ import annotations

from typing import Annotated

import sqlalchemy as sa
from fastapi import APIRouter, Query

from ccfg.kg import store
from ccfg.kg.store.edits import link_records
from ccfg.kg.store.neighbours import neighbours as find_neighbours
from ccfg.service.api.deps import SessionDep
from ccfg.service.api.openapi import problems
from ccfg.service.api.schemas import ChangePage, LinkPage, NeighboursOut
from ccfg.service.problems import Problem, quoted

router = APIRouter(tags=["graph"])
KindQuery = Annotated[str | None, Query(pattern="^(shape|layout|grasp_type)$",
                                        description="one relation kind (default: all three)")]
Limit = Annotated[int, Query(ge=1, le=1000)]
#: Offsets past this are refused (422) rather than overflowing the store's 64-bit integers.
MAX_OFFSET = 1_000_000_000
Offset = Annotated[int, Query(ge=0, le=MAX_OFFSET)]


@router.get("/graph/neighbours/{key:path}", response_model=NeighboursOut, responses=problems(404, 422))
def neighbours(key: str, session: SessionDep, kind: KindQuery = None, limit: Limit = 100, offset: Offset = 0) -> dict:
    """Known objects joined to the object ``key``: a shared group of the kind, or an admin link (listed first)."""
    kinds = [kind] if kind else list(store.SIMILARITY_KINDS)
    # the category first: an object deleted between two reads is a 404 either way, never a half answer
    category = session.scalar(sa.select(store.Category.name).join(store.Object).where(store.Object.key == key))
    found = find_neighbours(session, key, kinds) if category is not None else None
    if found is None:
        raise Problem(404, f"no object {quoted(key)}", "/problems/not-found")
    page = found[offset:offset + limit]
    return {"key": key, "category": category, "kinds": kinds, "kg_version": store.current_version(session),
            "total": len(found),
            "neighbours": [{"key": n.key, "category": n.category, "kinds": sorted(n.kinds), "link": n.link,
                            "source": n.source} for n in page]}


@router.get("/similarity-links", response_model=LinkPage, responses=problems(422))
def similarity_links(session: SessionDep, kind: KindQuery = None,
                     object: Annotated[str | None, Query(description="links touching this object key")] = None,
                     category: Annotated[str | None, Query(description="links touching this category")] = None,
                     limit: Limit = 100, offset: Offset = 0) -> dict:
    """The explicit similarity links admins added, newest first."""
    link = store.SimilarityLink
    q = sa.select(link)
    if kind:
        q = q.where(link.kind == kind)
    if object:
        oid = sa.select(store.Object.id).where(store.Object.key == object).scalar_subquery()
        q = q.where(sa.or_(link.object_a_id == oid, link.object_b_id == oid))
    if category:
        cid = sa.select(store.Category.id).where(store.Category.name == category).scalar_subquery()
        q = q.where(sa.or_(link.category_a_id == cid, link.category_b_id == cid))
    total = session.scalar(sa.select(sa.func.count()).select_from(q.subquery())) or 0
    items = link_records(session, q.order_by(link.id.desc()).limit(limit).offset(offset))
    return {"total": total, "limit": limit, "offset": offset, "items": items}


@router.get("/changes", response_model=ChangePage, responses=problems(422))
def changes(session: SessionDep, limit: Limit = 100, offset: Offset = 0) -> dict:
    """The knowledge-graph change log, newest first: every version and what made it."""
    total = session.scalar(sa.select(sa.func.count()).select_from(store.KgChange)) or 0
    rows = session.scalars(sa.select(store.KgChange).order_by(store.KgChange.version.desc())
                           .limit(limit).offset(offset)).all()
    return {"total": total, "limit": limit, "offset": offset, "kg_version": store.current_version(session),
            "items": [{"version": r.version, "reason": r.reason, "created_at": r.created_at.isoformat()} for r in rows]}
