"""Uploaded meshes and point clouds: format, limits, units, and the hand-over to a worker.

A mesh arrives as a file part (OBJ, STL, PLY, GLB or OFF: told by ``format``, the file name's suffix or
the part's content type, else 415) and is read with trimesh (PLY with ccfg's reader, which keeps the
face order and an optional face ``part`` label). Limits give 413 (bytes, faces, points). Units are
``m`` or ``mm`` as declared, or, when not declared, guessed from the size and reported (a hand grasps
objects of 1 cm to 1 m, so the two readings never overlap: a 150-unit object is taken for millimetres).
The parsed arrays go to the worker as an ``.npz`` under ``$CCFG_HOME/uploads`` (the API and the
workers share ``CCFG_HOME``).
"""

from __future__ import annotations

import io
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccfg.service.problems import Problem, clip, quoted
from ccfg.service.settings import Settings
from ccfg.service.types import JsonObject

MESH_FORMATS = ("ply", "obj", "stl", "glb", "off")
#: Content types taken for each format (``application/octet-stream`` defers to the file name).
MEDIA_TYPES = {
    "model/ply": "ply", "application/ply": "ply", "application/x-ply": "ply", "text/x-ply": "ply",
    "model/obj": "obj", "text/x-obj": "obj", "application/x-tgif": "obj",
    "model/stl": "stl", "application/sla": "stl", "model/x.stl-binary": "stl", "model/x.stl-ascii": "stl",
    "application/vnd.ms-pki.stl": "stl",
    "model/gltf-binary": "glb",
    "model/off": "off", "application/off": "off",
}
GENERIC_TYPES = ("application/octet-stream", "", "text/plain", "binary/octet-stream")
UNITS_AUTO = "auto"
#: Longest upload name kept (characters): names are shown in answers and kept with stored objects, never used
#: as paths.
MAX_NAME = 100


def upload_name(filename: str | None) -> str:
    """The name an upload is known by: the last component of its file name (no folders, so ``../../x.ply`` is
    ``x.ply``), control characters replaced, at most :data:`MAX_NAME` characters; ``mesh`` when there is none."""
    base = (filename or "").replace("\\", "/").rsplit("/", 1)[-1].strip()
    base = "".join(c if c.isprintable() else "_" for c in base)
    if len(base) > MAX_NAME:
        suffix = Path(base).suffix[:8]
        base = base[: MAX_NAME - len(suffix) - 1] + "~" + suffix
    return base if base not in ("", ".", "..") else "mesh"


@dataclass
class MeshUpload:
    """A parsed mesh upload in the caller's frame and units."""

    name: str
    format: str
    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray | None = None
    part_names: list[str] | None = None


def mesh_format(filename: str | None, content_type: str | None, declared: str | None = None) -> str:
    """The mesh format of an upload, or a 415 problem."""
    if declared:
        fmt = declared.lower().lstrip(".")
        if fmt not in MESH_FORMATS:
            raise Problem(415, f"format {quoted(declared)} is not one of {', '.join(MESH_FORMATS)}",
                          "/problems/unsupported-media-type")
        return fmt
    suffix = Path(filename or "").suffix.lower().lstrip(".")
    if suffix in MESH_FORMATS:
        return suffix
    media = (content_type or "").split(";")[0].strip().lower()
    if media in MEDIA_TYPES:
        return MEDIA_TYPES[media]
    what = f"content type {quoted(media)}" if media not in GENERIC_TYPES else f"file name {quoted(filename)}"
    raise Problem(415, f"cannot tell the mesh format from the {what}: send OBJ, STL, PLY, GLB or OFF "
                       "(a file name with its suffix, a model/* content type, or the form field 'format')",
                  "/problems/unsupported-media-type")


def check_size(n: int, limit: int, what: str) -> None:
    """413 when an upload holds more than ``limit`` ``what``."""
    if n > limit:
        raise Problem(413, f"the upload has {n} {what}, more than the limit of {limit}", "/problems/too-large",
                      limit=limit)


def _declared_faces(data: bytes, fmt: str) -> int | None:
    """The face count a binary STL declares (bytes 80-84), read before trimesh allocates for it."""
    if fmt == "stl" and len(data) >= 84 and not data[:5].lower().startswith(b"solid"):
        return int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    return None


def _unreadable(name: str, fmt: str, exc: BaseException) -> Problem:
    reason = clip(str(exc).splitlines()[0] if str(exc) else type(exc).__name__, 200)
    return Problem(422, f"{clip(name)}: not a readable {fmt.upper()} mesh ({reason})", "/problems/unreadable-mesh")


def parse_mesh(data: bytes, name: str, fmt: str, settings: Settings) -> MeshUpload:
    """Read ``data`` as a ``fmt`` mesh (422 when it is not one; 413 over the byte or face limit).

    Face counts a PLY header or a binary STL declares are checked before the body is read, so a file
    that claims ten million faces is refused without allocating for them.
    """
    check_size(len(data), settings.max_upload_bytes, "bytes")
    if not data:
        raise Problem(422, f"{clip(name)}: the file is empty", "/problems/unreadable-mesh")
    if fmt == "ply":
        from ccfg.kg.mesh.labelled import PlyError, PlyTooLarge, read_ply_bytes

        try:
            lm = read_ply_bytes(data, max_faces=settings.max_faces)
        except PlyTooLarge as exc:
            check_size(exc.count, exc.limit, "faces")
            raise  # not reached: the count is over the limit
        except PlyError as exc:
            raise Problem(422, f"{clip(name)}: not a readable PLY mesh: {clip(exc, 300)}",
                          "/problems/unreadable-mesh") from exc
        v, f = np.asarray(lm.mesh.vertices, dtype=np.float64), np.asarray(lm.mesh.faces, dtype=np.int64)
        labelled = len(lm.part_names) > 1 or bool(lm.face_part.any())
        up = MeshUpload(name, fmt, v, f, lm.face_part if labelled else None, lm.part_names if labelled else None)
    else:
        import trimesh

        declared = _declared_faces(data, fmt)
        if declared is not None and 84 + 50 * declared == len(data):
            check_size(declared, settings.max_faces, "faces")
        try:
            mesh = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh", process=False)
            if not isinstance(mesh, trimesh.Trimesh):  # force="mesh" gives an empty Scene for a file of nothing
                raise ValueError("no triangles in the file")
            v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
        except MemoryError as exc:
            raise Problem(413, f"{clip(name)}: the mesh is too large to read", "/problems/too-large") from exc
        except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
            raise _unreadable(name, fmt, exc) from exc
        up = MeshUpload(name, fmt, v, f)
    if up.faces.ndim != 2 or up.faces.shape[1] != 3 or len(up.faces) == 0:
        raise Problem(422, f"{clip(name)}: the mesh has no triangles", "/problems/unreadable-mesh")
    check_size(len(up.faces), settings.max_faces, "faces")
    if len(up.vertices) == 0 or up.faces.min() < 0 or up.faces.max() >= len(up.vertices):
        raise Problem(422, f"{clip(name)}: a face refers to a vertex the mesh does not have",
                      "/problems/unreadable-mesh")
    if not np.isfinite(up.vertices).all():
        raise Problem(422, f"{clip(name)}: the mesh has non-finite coordinates (NaN or infinity)",
                      "/problems/invalid-input")
    from ccfg.kg.mesh.frame import ObjectFrameError, check_surface

    try:
        check_surface(up.vertices, up.faces)
    except ObjectFrameError as exc:
        raise Problem(422, f"{clip(name)}: {exc}", "/problems/invalid-input") from exc
    return up


def resolve_units(points: np.ndarray, declared: str | None) -> tuple[str, str]:
    """``(units, how)``: the declared units checked against the size, or units guessed from it (422 if neither fits)."""
    from ccfg.kg.mesh.frame import MAX_EXTENT_M, MIN_EXTENT_M, ObjectFrameError, check_extent

    pts = np.asarray(points, dtype=np.float64)
    if declared and declared != UNITS_AUTO:
        if declared not in ("m", "mm"):
            raise Problem(422, f"units must be 'm', 'mm' or 'auto', got {quoted(declared)}",
                          "/problems/invalid-input")
        try:
            check_extent(pts * (1.0 if declared == "m" else 1e-3), declared)
        except ObjectFrameError as exc:
            raise Problem(422, str(exc).replace("pass --units", "declare units"), "/problems/implausible-size") \
                from exc
        return declared, "declared"
    extent = float((pts.max(0) - pts.min(0)).max()) if len(pts) else 0.0
    for units, scale in (("m", 1.0), ("mm", 1e-3)):
        if MIN_EXTENT_M <= extent * scale <= MAX_EXTENT_M:
            return units, f"guessed from the size ({extent:.4g} units across)"
    raise Problem(422, f"the object is {extent:.4g} units across: neither metres nor millimetres give a size a hand "
                       f"grasps ({MIN_EXTENT_M}-{MAX_EXTENT_M} m)", "/problems/implausible-size")


def parse_points(body: JsonObject, settings: Settings) -> tuple[np.ndarray, np.ndarray | None]:
    """``points`` (N, 3) and optional ``normals`` of a JSON point cloud (422 when malformed, 413 over the limit)."""
    pts = body.get("points")
    if not isinstance(pts, list) or not pts:
        raise Problem(422, "a point cloud needs 'points': a list of [x, y, z]", "/problems/invalid-input")
    check_size(len(pts), settings.max_points, "points")
    try:
        points = np.asarray(pts, dtype=np.float64)
        normals = None if body.get("normals") is None else np.asarray(body["normals"], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise Problem(422, f"points and normals must be lists of three numbers: {exc}", "/problems/invalid-input") \
            from exc
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 16:
        raise Problem(422, f"points must be at least 16 rows of [x, y, z], got shape {list(points.shape)}",
                      "/problems/invalid-input")
    if normals is not None and normals.shape != points.shape:
        raise Problem(422, f"normals must match points ({list(points.shape)}), got {list(normals.shape)}",
                      "/problems/invalid-input")
    if not np.isfinite(points).all() or (normals is not None and not np.isfinite(normals).all()):
        raise Problem(422, "points and normals must be finite", "/problems/invalid-input")
    if normals is not None:
        check_normals(normals)
    return points, normals


#: Shortest normal taken (its direction is all a normal gives; a shorter one has none to give).
MIN_NORMAL_LENGTH = 1e-9


def check_normals(normals: np.ndarray) -> None:
    """422 when a normal has (nearly) zero length: a direction cannot be read from it."""
    short = np.flatnonzero(np.linalg.norm(normals, axis=1) < MIN_NORMAL_LENGTH)
    if len(short):
        raise Problem(422, f"normals must have a length: {len(short)} of {len(normals)} are zero (the first is row "
                           f"{int(short[0])})", "/problems/invalid-input")


def save_arrays(home: Path, **arrays: Any) -> str:
    """Keep arrays for a worker: ``uploads/<uuid>.npz`` under ``home``; returns the relative path."""
    rel = Path("uploads") / f"{uuid.uuid4().hex}.npz"
    path = Path(home) / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez(f, **{k: v for k, v in arrays.items() if v is not None})
    return rel.as_posix()


def load_arrays(home: Path, rel: str) -> dict[str, np.ndarray]:
    """The arrays :func:`save_arrays` kept."""
    with np.load(Path(home) / rel, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def precheck_points(data: Any, limit: int, depth: int = 0) -> None:
    """413 for a JSON body whose ``points``, ``normals`` or ``codes`` list is over ``limit`` long, found before
    the body is validated (so an oversized cloud costs a count, not a parse of every point)."""
    if depth > 4:
        return
    if isinstance(data, dict):
        for key, value in data.items():
            if key in ("points", "normals", "codes") and isinstance(value, list):
                check_size(len(value), limit, key)
            elif isinstance(value, (dict, list)):
                precheck_points(value, limit, depth + 1)
    elif isinstance(data, list) and len(data) <= 64:  # job items, not a list of points
        for value in data:
            precheck_points(value, limit, depth + 1)


def labels_for(up: MeshUpload, category: Any, labels: Any, categories: Mapping[str, Any]) -> JsonObject:
    """The part labels of a mesh given with its ``category``: the form's ``labels`` JSON, or the PLY's own face
    property ``part`` when its parts (named in its header) are the category's. 422 otherwise, naming the
    category the PLY's parts belong to when they are another's (a mug's labels sent as a hammer)."""
    name = clip(up.name)
    if labels is not None:
        if not isinstance(labels, dict) or not ({"face_labels", "vertex_labels"} & set(labels)):
            raise Problem(422, f"{name}: 'labels' must be JSON {{\"face_labels\": [...]}} or "
                               "{\"vertex_labels\": [...]}", "/problems/invalid-labels")
        return labels
    parts = ", ".join(category.part_names)
    if up.face_part is None or up.part_names is None:
        raise Problem(422, f"{name}: part labels are needed: 'labels' as JSON {{\"face_labels\": [...]}} or a PLY "
                           f"face property 'part' over the parts of {category.name} ({parts})",
                      "/problems/invalid-labels")
    if up.part_names != category.part_names:
        owners = [c.name for c in categories.values() if c.part_names == up.part_names and c.name != category.name]
        whose = f", those of {' or '.join(owners[:3])}" if owners else ""
        raise Problem(422, f"{name}: the PLY's parts ({clip(', '.join(up.part_names))}{whose}) are not the parts of "
                           f"{category.name} ({parts}): is the category right?", "/problems/invalid-labels")
    return {"face_labels": [up.part_names[i] for i in up.face_part]}
