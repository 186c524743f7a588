"""Contact sheets of stored objects, faces coloured by touch code (``ccfg catalog render``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import sqlalchemy as sa
from PIL import Image
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.catalog.build import CatalogError
from ccfg.kg.mesh.labelled import LabelledMesh, read_ply
from ccfg.kg.ontology import default_ontology
from ccfg.kg.render.raster import contact_sheet, legend_for_codes, pieces_from_labelled, render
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



def render_labelled_sheet(
    items: Sequence[tuple[LabelledMesh, Sequence[int], str]],
    out_path: str | os.PathLike[str],
    ncols: int,
    tile: int = 256,
    view: str = "iso",
) -> Image.Image:
    """Render labelled meshes coloured by touch code into a labelled PNG grid with a code legend.

    Args:
        items: ``(labelled mesh, one touch code per part, label)`` per tile.
        out_path: PNG to write; parent folders are created.
        ncols: tiles per row.
        tile: tile size in pixels (square).
        view: the camera view for every tile.

    Returns:
        The sheet that was written.
    """
    images, labels, codes = [], [], set()
    for lm, part_codes, label in items:
        pcs = pieces_from_labelled(lm, part_codes)
        images.append(render(pcs, tile, tile, view))
        labels.append(label)
        present = {int(part_codes[k]) for k in np.unique(lm.face_part)}
        codes |= present
    sheet = contact_sheet(images, labels, ncols, legend_for_codes(sorted(codes)))
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    return sheet
