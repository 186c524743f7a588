"""Import and export of labelled objects: a mesh file beside a JSON label file.

A labelled object is ``NAME.<mesh>`` (PLY, OBJ, STL, OFF or GLB) with ``NAME.json``::

    {"category": "mug", "units": "m" | "mm", "face_labels": ["body", "handle", ...]}

``face_labels`` names the part of every face (or ``vertex_labels`` of every vertex; a face takes the
label most of its vertices carry). Imports are checked for what real scans can meet — finite
coordinates, a sane size after units, every face labelled with a part of the category, every required
part present — but not for watertightness, which scans rarely have.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import sqlalchemy as sa
import trimesh
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.catalog.build import CatalogError, existing_keys
from ccfg.kg.mesh.frame import ObjectFrameError, check_surface
from ccfg.kg.mesh.labelled import UNIT_SCALE, LabelledMesh, PlyError, read_ply
from ccfg.kg.ontology import Category, default_ontology
from ccfg.kg.store.db import session_scope

MESH_SUFFIXES = (".ply", ".obj", ".stl", ".off", ".glb")
#: An imported object's longest extent may lie this factor outside its category's size range.
SIZE_SLACK = 2.0


@dataclass
class Labelled:
    """A validated object ready to store: mesh in metres plus its provenance."""

    name: str
    category: Category
    mesh: LabelledMesh
    units: str


def _mesh_beside(label_file: Path) -> Path:
    for suffix in MESH_SUFFIXES:
        p = label_file.with_suffix(suffix)
        if p.exists():
            return p
    raise CatalogError(f"{label_file.name}: no mesh beside it (looked for {', '.join(MESH_SUFFIXES)})")


def _load_mesh(path: Path) -> trimesh.Trimesh:
    if path.suffix == ".ply":
        return read_ply(path).mesh  # keeps the file's face order, which the labels refer to
    try:
        # load() is annotated as returning any Geometry; force="mesh" gives a mesh
        mesh = cast(trimesh.Trimesh, trimesh.load(path, force="mesh", process=False))
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise CatalogError(f"{path.name}: cannot read mesh ({reason})") from exc
    if not isinstance(mesh, trimesh.Trimesh):  # an empty file gives an empty scene
        raise CatalogError(f"{path.name}: cannot read mesh (no triangles in the file)")
    return mesh


def face_labels_from_vertices(faces: np.ndarray, vertex_labels: np.ndarray) -> np.ndarray:
    """Per-face label by majority of its three vertices (ties: the first vertex's)."""
    a, b, c = (vertex_labels[faces[:, i]] for i in range(3))
    return np.where(b == c, b, a)


def read_labelled(label_file: Path) -> Labelled:
    """Read and check one labelled object (raises :class:`CatalogError` naming the file and problem)."""
    name = label_file.name
    try:
        meta: dict[str, Any] = json.loads(label_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise CatalogError(f"{name}: cannot read label JSON ({str(exc)[:200]})") from exc
    if not isinstance(meta, dict):
        raise CatalogError(f"{name}: the label JSON must be an object "
                           '{"category": ..., "units": ..., "face_labels": [...]}, not ' + type(meta).__name__)
    onto = default_ontology()
    cat_name = meta.get("category")
    if not isinstance(cat_name, str) or cat_name not in onto.categories:
        raise CatalogError(f"{name}: unknown category {str(cat_name)[:80]!r}")
    category = onto.categories[cat_name]
    units = meta.get("units", "m")
    if not isinstance(units, str) or units not in UNIT_SCALE:
        raise CatalogError(f"{name}: units must be 'm' or 'mm', got {str(units)[:40]!r}")
    try:
        mesh = _load_mesh(_mesh_beside(label_file))
    except PlyError as exc:
        raise CatalogError(f"{name}: {exc}") from exc
    lm = check_labelled(name, np.asarray(mesh.vertices), np.asarray(mesh.faces), meta, category, units)
    return Labelled(label_file.stem, category, lm, units)


def check_labelled(name: str, vertices: np.ndarray, faces: np.ndarray, meta: Mapping[str, Any],
                   category: Category, units: str = "m") -> LabelledMesh:
    """Check a labelled mesh as every import path does; returns it in metres (:class:`CatalogError` if bad).

    Checks: units m or mm, faces present, finite coordinates, a longest extent within
    :data:`SIZE_SLACK` of the category's size range, labels (``face_labels`` or ``vertex_labels`` in
    ``meta``) naming parts of the category, every required part present.
    """
    if not isinstance(units, str) or units not in UNIT_SCALE:
        raise CatalogError(f"{name}: units must be 'm' or 'mm', got {str(units)[:40]!r}")
    v = np.asarray(vertices, dtype=np.float64) * UNIT_SCALE[units]
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0 or len(v) == 0:
        raise CatalogError(f"{name}: the mesh has no faces")
    if not np.isfinite(v).all():
        raise CatalogError(f"{name}: the mesh has non-finite coordinates")
    try:
        check_surface(v, f)
    except ObjectFrameError as exc:
        raise CatalogError(f"{name}: {exc}") from exc
    extent = float((v.max(0) - v.min(0)).max())
    lo, hi = category.size_m
    if not lo / SIZE_SLACK <= extent <= hi * SIZE_SLACK:
        raise CatalogError(
            f"{name}: longest extent {extent:.4g} m is implausible for a {category.name} "
            f"({lo}-{hi} m); are the units ({units!r}) right?"
        )
    face_part = _face_parts(name, meta, category, f, len(v))
    lm = LabelledMesh(trimesh.Trimesh(v, f, process=False), face_part, category.part_names)
    missing = [p.name for p in category.parts if p.required and p.name not in lm.present_parts()]
    if missing:
        raise CatalogError(f"{name}: required part(s) {', '.join(missing)} of {category.name} have no faces")
    return lm


def _face_parts(name: str, meta: Mapping[str, Any], category: Category, faces: np.ndarray,
                n_vertices: int) -> np.ndarray:
    if "face_labels" in meta:
        labels, expected, what = meta["face_labels"], len(faces), "faces"
    elif "vertex_labels" in meta:
        labels, expected, what = meta["vertex_labels"], n_vertices, "vertices"
    else:
        raise CatalogError(f"{name}: needs 'face_labels' or 'vertex_labels'")
    if not isinstance(labels, list) or len(labels) != expected:
        got = len(labels) if isinstance(labels, list) else type(labels).__name__
        raise CatalogError(f"{name}: {what[:-1]} labels must list one part per {what[:-1]} ({expected}), got {got}")
    if not all(isinstance(label, str) for label in labels):
        odd = next(label for label in labels if not isinstance(label, str))
        raise CatalogError(f"{name}: {what[:-1]} labels must be part names (text), not {type(odd).__name__}")
    index = {p: i for i, p in enumerate(category.part_names)}
    unknown = Counter(label for label in labels if label not in index)
    if unknown:
        bad = ", ".join(f"{k[:40]!r}" for k, _ in unknown.most_common(3))
        raise CatalogError(f"{name}: labels {bad} are not parts of {category.name} ({', '.join(category.part_names)})")
    idx = np.array([index[label] for label in labels], dtype=np.int64)
    return idx if what == "faces" else face_labels_from_vertices(faces, idx)


def import_dir(engine: Engine, home: Path, folder: Path, split: str = "train", source: str = "import") -> list[str]:
    """Import every labelled object of ``folder``; all are checked before any is stored.

    Returns the keys stored (an object already in the store, by mesh hash, is skipped).
    """
    if split not in store.OBJECT_SPLITS:
        raise CatalogError(f"split must be one of {store.OBJECT_SPLITS}, got {split!r}")
    files = sorted(Path(folder).glob("*.json"))
    if not files:
        raise CatalogError(f"no labelled objects (*.json beside a mesh) in {folder}")
    items = [read_labelled(f) for f in files]
    with session_scope(engine) as s:
        have = existing_keys(s)
    keys = []
    for item in items:
        key = f"{item.category.name}/{source}-{item.mesh.sha256()[:12]}"
        if key not in have and _store_new(engine, home, item, split, source):
            keys.append(key)
    return keys


def _store_new(engine: Engine, home: Path, item: Labelled, split: str, source: str) -> bool:
    """Store one checked object the way an admin upload is (key lock, atomic publish, all or nothing);
    ``False`` when it is stored already (by a writer at the same time)."""
    from ccfg.kg.store.edits import ConflictError, LabelledUpload, store_object

    upload = LabelledUpload(item.name, item.category, item.mesh, item.units)
    try:
        store_object(engine, home, upload, split=split, source=source, params={"imported_from": item.name})
    except ConflictError:
        return False
    return True


def export_dir(engine: Engine, home: Path, folder: Path, keys: list[str] | None = None,
               category: str | None = None) -> list[str]:
    """Write objects as ``<category>__<name>.ply`` + ``.json`` (metres, face labels); returns the keys."""
    with session_scope(engine) as s:
        q = sa.select(store.Object.key, store.Object.mesh_path, store.Category.name).join(store.Category)
        if keys:
            q = q.where(store.Object.key.in_(keys))
        if category:
            q = q.where(store.Category.name == category)
        rows = s.execute(q.order_by(store.Object.key)).all()
    if keys and len(rows) != len(set(keys)):
        missing = sorted(set(keys) - {r[0] for r in rows})
        raise CatalogError(f"no such object(s): {', '.join(missing)}")
    if not rows:
        raise CatalogError("nothing to export")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    onto = default_ontology()
    for key, mesh_path, cat in rows:
        lm = read_ply(Path(home) / mesh_path, onto.categories[cat].part_names)
        stem = key.replace("/", "__")
        lm.write_ply(folder / f"{stem}.ply")
        labels = [lm.part_names[i] for i in lm.face_part]
        meta = {"key": key, "category": cat, "units": "m", "face_labels": labels}
        (folder / f"{stem}.json").write_text(json.dumps(meta))
    return [r[0] for r in rows]
