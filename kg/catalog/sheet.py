"""Contact sheets of stored objects, faces coloured by touch code (``ccfg catalog render``)."""

from __future__ import annotations

from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.catalog.build import CatalogError
from ccfg.kg.mesh.labelled import read_ply
from ccfg.kg.ontology import default_ontology
from ccfg.kg.render.raster import render_labelled_sheet
from ccfg.kg.store.db import session_scope


def _pick(engine: Engine, category: str | None, limit: int) -> list[tuple[str, str, str, str]]:
    """(key, category, split, mesh path) of the objects to show."""
    with session_scope(engine) as s:
        q = (sa.select(store.Object.key, store.Category.name, store.Category.split, store.Object.mesh_path)
             .join(store.Category).order_by(store.Category.position, store.Object.key))
        if category:
            rows = s.execute(q.where(store.Category.name == category).limit(limit)).all()
        else:
            rows, seen = [], set()
            for row in s.execute(q):
                if row[1] not in seen:
                    seen.add(row[1])
                    rows.append(row)
    return [(key, cat, split, mesh) for key, cat, split, mesh in rows]


def render_sheet(engine: Engine, home: Path, out: Path, category: str | None = None, limit: int = 24,
                 tile: int = 256) -> int:
    """Write the contact sheet PNG; returns how many objects it shows."""
    onto = default_ontology()
    if category and category not in onto.categories:
        raise CatalogError(f"unknown category {category!r}")
    rows = _pick(engine, category, limit)
    if not rows:
        raise CatalogError("no objects in the store" + (f" for {category}" if category else "") +
                           ": run `ccfg catalog build` first")
    items = []
    for key, cat, split, mesh_path in rows:
        c = onto.categories[cat]
        lm = read_ply(Path(home) / mesh_path, c.part_names)
        label = key if category else f"{cat}{' (unseen)' if split == 'unseen' else ''}"
        items.append((lm, [p.touch_code for p in c.parts], label))
    ncols = min(len(items), 6 if category else 9)
    render_labelled_sheet(items, out, ncols=ncols, tile=tile)
    return len(items)
