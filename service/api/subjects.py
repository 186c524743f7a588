"""What a request asks about, made into a worker task's subject (:data:`ccfg.service.subjects.GraspSubject`):
a stored object, an uploaded mesh (labelled, with its category, or not), a point cloud, or a touch-code
answer given back.

Uploads are parsed and checked here (limits, format, units) so that bad input gets its 4xx at once;
the arrays go to the worker through ``$CCFG_HOME/uploads`` (:func:`~ccfg.service.uploads.save_arrays`)
and are removed when the work is done (:func:`discard`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import sqlalchemy as sa
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from ccfg.kg import store
from ccfg.service.api.schemas import JobItem, PointCloud, TouchCodesGiven
from ccfg.service.problems import Problem, quoted
from ccfg.service.settings import Settings
from ccfg.service.subjects import GivenCodes, LabelledUpload, MeshUpload, PointsUpload, StoredObject, Upload
from ccfg.service.types import JsonObject
from ccfg.service.uploads import (
    check_size,
    labels_for,
    mesh_format,
    parse_mesh,
    parse_points,
    resolve_units,
    save_arrays,
    upload_name,
)


@dataclass(frozen=True)
class Labelling:
    """How an uploaded mesh is labelled: its ``category`` (checked against ``categories``, the stored
    ontology's) and the part ``labels`` (``None``: a PLY face property)."""

    category: str
    categories: Mapping[str, Any]
    labels: JsonObject | None = None


async def mesh_subject(upload: UploadFile, settings: Settings, units: str | None = None, fmt: str | None = None,
                       labelling: Labelling | None = None) -> MeshUpload | LabelledUpload:
    """An uploaded mesh file (415 / 413 / 422 when it cannot be used).

    With a ``labelling``, the part labels are checked to fit its category here, before any work is queued:
    a PLY labelled with another category's parts is refused with a 422 naming them.
    """
    name = upload_name(upload.filename)
    fmt = mesh_format(name, upload.content_type, fmt)
    if labelling is not None and labelling.category not in labelling.categories:
        raise Problem(422, f"unknown category {quoted(labelling.category)}", "/problems/invalid-input")
    data = await upload.read(settings.max_upload_bytes + 1)
    check_size(len(data), settings.max_upload_bytes, "bytes")
    parsed = await run_in_threadpool(parse_mesh, data, name, fmt, settings)
    if labelling is not None:
        labels_for(parsed, labelling.categories[labelling.category], labelling.labels, labelling.categories)
    units_, how = resolve_units(parsed.vertices, units)
    arrays: dict[str, np.ndarray] = {"vertices": parsed.vertices, "faces": parsed.faces}
    if parsed.face_part is not None and parsed.part_names is not None:
        arrays |= {"face_part": parsed.face_part, "part_names": np.array(parsed.part_names)}
    rel = await run_in_threadpool(save_arrays, settings.home, **arrays)
    faces = int(len(parsed.faces))
    if labelling is not None:
        return LabelledUpload(arrays=rel, name=name, format=fmt, units=units_, units_how=how,  # type: ignore[arg-type]
                              faces=faces, category=labelling.category, labels=labelling.labels)
    return MeshUpload(arrays=rel, name=name, format=fmt, units=units_, units_how=how,  # type: ignore[arg-type]
                      faces=faces)


def points_subject(pc: PointCloud, settings: Settings) -> PointsUpload:
    """An unlabelled point cloud (its touch codes come from the predictor)."""
    points, normals = parse_points(pc.model_dump(), settings)
    units, how = resolve_units(points, pc.units)
    return PointsUpload(arrays=save_arrays(settings.home, points=points, normals=normals), name="point cloud",
                        units=units, units_how=how, format="points")  # type: ignore[arg-type]


def given_subject(given: TouchCodesGiven, settings: Settings) -> GivenCodes:
    """A touch-code answer given back: points, normals and a code per point, and the grasp type."""
    points, normals = parse_points(given.model_dump(), settings)
    codes = np.asarray(given.codes, dtype=np.int64)
    if ((codes < 0) | (codes > 0xFFFF)).any():
        raise Problem(422, "touch codes are 16-bit: 0..65535", "/problems/invalid-input")
    if not codes.any():
        raise Problem(422, "no point has a touch code: nothing to grasp by", "/problems/invalid-input")
    rel = save_arrays(settings.home, points=points, normals=normals, codes=codes)
    return GivenCodes(arrays=rel, name="touch codes", units=given.units, grasp_type=given.grasp_type, format="points")


def object_subject(session: Session, key: str) -> StoredObject:
    """A stored object (404 when there is none)."""
    if session.scalar(sa.select(store.Object.id).where(store.Object.key == key)) is None:
        raise Problem(404, f"no object {quoted(key)}", "/problems/not-found")
    return StoredObject(object=key, name=key)


def item_subject(session: Session, item: JobItem, settings: Settings) -> StoredObject | GivenCodes | PointsUpload:
    """A JSON item (grasp request or job item) as a subject."""
    if item.object is not None:
        return object_subject(session, item.object)
    if item.touch_codes is not None:
        return given_subject(item.touch_codes, settings)
    assert item.point_cloud is not None
    check_size(len(item.point_cloud.points), settings.max_points, "points")
    return points_subject(item.point_cloud, settings)


def discard(home: Path, subjects: Iterable[object]) -> None:
    """Remove the upload arrays of finished work."""
    for s in subjects:
        if isinstance(s, Upload):
            (Path(home) / s.arrays).unlink(missing_ok=True)
