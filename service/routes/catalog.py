"""``/v1/catalog`` and ``/v1/objects``: the stored objects and their labelled parts."""

from __future__ import annotations

from typing import Annotated

import sqlalchemy as sa
from fastapi import APIRouter, Query
from sqlalchemy.orm import selectinload

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.kg.catalog.build import catalog_stats
from ccfg.service.deps import SessionDep
from ccfg.service.problems import Problem

router = APIRouter(tags=["catalog"])
FRAME = ("object frame: origin at the bounding-box centre, +z up as the object stands or is held in use; "
         "metres")


def _object(o: store.Object, parts: bool) -> dict:
    out = {
        "key": o.key, "category": o.category.name, "source": o.source, "split": o.split,
        "mesh_sha256": o.mesh_sha256, "units": "m", "source_units": o.units, "frame": FRAME,
        "created_at": o.created_at.isoformat(),
    }
    if parts:
        out["generator_params"] = o.generator_params
        out["parts"] = [
            {"name": p.part_template.name, "touch_code": p.touch_code, "touch_code_text": tc.to_text(p.touch_code),
             "hand_parts": tc.to_parts(p.touch_code), "face_count": p.face_count, "area_fraction": p.area_fraction}
            for p in sorted(o.parts, key=lambda p: p.part_template.position)
        ]
    return out


@router.get("/catalog/stats")
def stats(session: SessionDep) -> dict:
    """Object counts by split and category, and the catalog fingerprint."""
    return catalog_stats(session)


@router.get("/objects")
def objects(
    session: SessionDep,
    category: str | None = None,
    split: Annotated[str | None, Query(pattern="^(train|test)$")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> dict:
    """A page of objects, filtered by category and split."""
    q = sa.select(store.Object).join(store.Category).options(selectinload(store.Object.category))
    if category:
        q = q.where(store.Category.name == category)
    if split:
        q = q.where(store.Object.split == split)
    total = session.scalar(sa.select(sa.func.count()).select_from(q.subquery()))
    rows = session.scalars(q.order_by(store.Object.key).limit(limit).offset(offset)).all()
    return {"total": total, "limit": limit, "offset": offset, "items": [_object(o, False) for o in rows]}


@router.get("/objects/{key:path}")
def object_(key: str, session: SessionDep) -> dict:
    """One object with its parts and touch codes."""
    o = session.scalar(sa.select(store.Object).where(store.Object.key == key)
                       .options(selectinload(store.Object.parts).selectinload(store.ObjectPart.part_template)))
    if o is None:
        raise Problem(404, f"no object {key!r}", "/problems/not-found")
    return _object(o, True)
