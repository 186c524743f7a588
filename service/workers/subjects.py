"""A grasp task's subject resolved to what synthesis needs: a :class:`~ccfg.synthesis.synthesize.GraspTarget`
and the record its answer keeps (:class:`~ccfg.service.subjects.SubjectRecord`).

One function per kind of :data:`~ccfg.service.subjects.GraspSubject`: a stored object (its object model and
mass from the worker's cache), a labelled upload (its labels checked against the stored ontology), an
unlabelled mesh or point cloud (touch codes from the predictor), touch codes given back. A mesh an answer
draws later is written to ``answers/<answer id>.ply`` (metres); the caller removes it if the task fails.

A stored object whose mesh file is missing or unreadable is refused with :func:`object_files_missing` (409,
naming the key, never a server path) and recorded in the home's skipped objects (``/readyz`` names them).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.service.problems import quoted, scrub
from ccfg.service.subjects import (
    GivenCodes,
    GraspSubject,
    LabelledUpload,
    MeshUpload,
    PointsUpload,
    StoredObject,
    SubjectRecord,
)
from ccfg.service.types import JsonObject
from ccfg.service.uploads import load_arrays
from ccfg.service.workers.errors import TaskError
from ccfg.synthesis.options import GraspOptions

if TYPE_CHECKING:
    from ccfg.kg.mesh.labelled import LabelledMesh
    from ccfg.service.workers.tasks import WorkerContext
    from ccfg.synthesis.object_model import ObjectModel
    from ccfg.synthesis.synthesize import GraspTarget


@dataclass(frozen=True)
class Resolved:
    """A subject made ready to grasp: the synthesis target and what the answer records of it."""

    target: GraspTarget
    record: SubjectRecord


@dataclass(frozen=True)
class StoredModel:
    """A stored object's object model and its category's mass by its size (kept together in the cache)."""

    model: ObjectModel
    mass_kg: float | None


class ObjectModels:
    """The object models of stored objects a worker built, most recently used kept (``size`` of them).

    A model is what :func:`~ccfg.synthesis.synthesize.synthesize` builds from the mesh before it optimises
    (surface samples, normals, per-point codes, frame); it depends on the mesh, the codes, the frame and the
    seed alone, so a request for the same object and seed reuses it instead of reading and sampling the mesh
    again (measured with ``ccfg bench grasp``: the model is about a third of a stored object's grasp time).
    Keyed by the mesh's sha256, so a changed mesh or relabelled category is a new entry.
    """

    def __init__(self, size: int = 64) -> None:
        self.size = size
        self._models: OrderedDict[tuple, StoredModel] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def stats(self) -> dict[str, int]:
        """Models held, and the hits and misses so far."""
        with self._lock:
            return {"cached": len(self._models), "hits": self.hits, "misses": self.misses}

    def get(self, key: tuple, build: Callable[[], StoredModel]) -> StoredModel:
        """The model under ``key``, built by ``build()`` (and kept) when it is not held."""
        with self._lock:
            if key in self._models:
                self._models.move_to_end(key)
                self.hits += 1
                return self._models[key]
        model = build()
        with self._lock:
            self.misses += 1
            self._models[key] = model
            while len(self._models) > self.size:
                self._models.popitem(last=False)
        return model


def resolve(ctx: WorkerContext, session: sa.orm.Session, subject: GraspSubject, answer_id: str,
            options: GraspOptions) -> Resolved:
    """``subject`` as a grasp target (a 404 / 422 / 503 :class:`TaskError` when it cannot be one)."""
    if isinstance(subject, StoredObject):
        return _stored(ctx, session, subject, options)
    if isinstance(subject, LabelledUpload):
        return _labelled(ctx, session, subject, answer_id)
    if isinstance(subject, GivenCodes):
        return _given(ctx, session, subject)
    return _predicted(ctx, subject, answer_id)


#: The problem type of a stored object whose files are missing or unreadable.
FILES_MISSING = "/problems/object-files-missing"


def object_files_missing(key: str, reason: str) -> TaskError:
    """409: stored object ``key`` is in the store but ``reason`` (its files are missing or unreadable).

    409 rather than 503: the service is up and answers every other object; this object's stored state
    conflicts with the request, and retrying does not mend it (an admin's repair or re-upload does).
    """
    return TaskError(409, f"object {quoted(key)} is in the store but {reason}; it cannot be used until an admin "
                          "repairs the store (ccfg db repair) or deletes it and uploads it again", FILES_MISSING,
                     object=key)


def read_stored_mesh(ctx: WorkerContext, key: str, mesh_path: str, part_names: list[str]) -> LabelledMesh:
    """A stored object's labelled mesh (``mesh_path`` relative to ``$CCFG_HOME``); when it is missing or cannot
    be read, the object is recorded as skipped and :func:`object_files_missing` raised."""
    from ccfg.kg.mesh.labelled import PlyError, read_ply
    from ccfg.models.transfer.files import files_problem, relative, skipped_objects

    reason = files_problem(ctx.home, key, mesh_path)
    if reason is None:
        try:
            return read_ply(ctx.home / mesh_path, part_names)
        except PlyError as exc:  # its text may name the server path: only its reason is kept
            cause = exc.__cause__
            why = cause.strerror if isinstance(cause, OSError) and cause.strerror else scrub(str(exc))
            reason = f"its mesh file {relative(ctx.home, ctx.home / mesh_path)} cannot be read ({why})"
    skipped_objects(ctx.home).add(key, reason)
    raise object_files_missing(key, reason)


def _stored(ctx: WorkerContext, session: sa.orm.Session, subject: StoredObject, options: GraspOptions) -> Resolved:
    """A stored object: its object model and mass from the worker's cache; its mesh read only for the mesh judge."""
    from ccfg.synthesis.physics.mass import category_mass
    from ccfg.synthesis.synthesize import GraspTarget, object_model

    key = subject.object
    row = session.execute(sa.select(store.Object.mesh_path, store.Category.name, store.Object.source,
                                    store.Object.mesh_sha256)
                          .join(store.Category).where(store.Object.key == key)).first()
    if row is None:
        raise TaskError(404, f"no object {quoted(key)}", "/problems/not-found")
    mesh_path, category, source, sha = row
    cat = ctx.onto(session).categories[category]
    codes = [int(p.touch_code) for p in cat.parts]
    frame: Literal["canonical", "pca"] = "canonical" if source == "catalog" else "pca"

    def read() -> LabelledMesh:
        return read_stored_mesh(ctx, key, mesh_path, list(cat.part_names))

    def build() -> StoredModel:
        model = object_model(read(), codes, frame=frame, units="m", seed=options.seed)
        return StoredModel(model, category_mass(model.points.numpy(), category))

    held = ctx.models.get((key, sha, tuple(cat.part_names), tuple(codes), frame, options.seed), build)
    mesh = read() if options.penetration == "mesh" or options.verify else None
    target = GraspTarget(obj=held.model, grasp_type=cat.grasp_type, mass_kg=held.mass_kg, mesh=mesh)
    record = SubjectRecord(name=key, object=key, category=category, mesh_path=mesh_path, grasp_type=cat.grasp_type,
                           units_in="m", part_names=list(cat.part_names), touch_codes=codes)
    return Resolved(target, record)


def api_cache(home: Path) -> Path:
    """The folder of the service's cached renders: ``$CCFG_HOME/cache/api``."""
    return Path(home, "cache", "api")


def answer_renders(home: Path, answer_id: str | None = None) -> Path:
    """The folder of an answer's cached scenes and pictures (the render task draws them there, the sweep removes
    them with the answer), or with no ``answer_id`` the folder of them all."""
    folder = api_cache(home) / "answers"
    return folder / answer_id if answer_id else folder


def answer_mesh(answer_id: str) -> str:
    """Where an answer's mesh lives, relative to ``$CCFG_HOME`` (written here, removed by the task if it fails)."""
    return f"answers/{answer_id}.ply"


def _answer_mesh(ctx: WorkerContext, answer_id: str) -> tuple[Path, str]:
    """Where an answer's mesh goes: ``(absolute path, path relative to $CCFG_HOME)``, its folder made."""
    rel = answer_mesh(answer_id)
    (ctx.home / rel).parent.mkdir(parents=True, exist_ok=True)
    return ctx.home / rel, rel


def _labelled(ctx: WorkerContext, session: sa.orm.Session, subject: LabelledUpload, answer_id: str) -> Resolved:
    """An uploaded mesh with part labels and its category."""
    from ccfg.kg.store.edits import EditError, check_labelled
    from ccfg.synthesis.inputs import GraspInput

    arrays = load_arrays(ctx.home, subject.arrays)
    onto = ctx.onto(session)
    if subject.category not in onto.categories:
        raise TaskError(422, f"unknown category {subject.category!r}", "/problems/invalid-input")
    cat = onto.categories[subject.category]
    labels = subject.labels or {}
    if not labels and "face_part" in arrays:
        names = [str(n) for n in arrays["part_names"]]
        if names != cat.part_names:
            raise TaskError(422, f"{subject.name}: the PLY's parts {names} are not those of {cat.name} "
                                 f"({cat.part_names})", "/problems/invalid-labels")
        labels = {"face_labels": [names[i] for i in arrays["face_part"]]}
    if not labels:
        raise TaskError(422, f"{subject.name}: a mesh with a category needs part labels (a PLY face property "
                             "'part', or the field 'labels')", "/problems/invalid-labels")
    try:
        item = check_labelled(subject.name, arrays["vertices"], arrays["faces"], labels, cat, subject.units)
    except EditError as exc:
        raise TaskError(422, str(exc), "/problems/invalid-labels") from exc
    path, rel = _answer_mesh(ctx, answer_id)
    item.mesh.write_ply(path)
    gi = GraspInput(subject.name, cat.name, item.mesh, [int(p.touch_code) for p in cat.parts], cat.grasp_type, "m",
                    "pca")
    record = SubjectRecord(name=subject.name, category=cat.name, mesh_path=rel, grasp_type=gi.grasp_type,
                           units_in=gi.units, part_names=list(gi.mesh.part_names), touch_codes=gi.touch_codes)
    return Resolved(gi.target(), record)


def _given(ctx: WorkerContext, session: sa.orm.Session, subject: GivenCodes) -> Resolved:
    """Touch codes given back: points, normals and a code each, with the grasp type they are for."""
    from ccfg.synthesis.synthesize import GraspTarget, PointSet

    if subject.grasp_type not in ctx.onto(session).grasp_types:
        raise TaskError(422, f"unknown grasp type {quoted(subject.grasp_type)}", "/problems/invalid-input")
    arr = load_arrays(ctx.home, subject.arrays)
    points = PointSet(arr["points"], arr["normals"], arr["codes"].astype(np.int64))
    target = GraspTarget(obj=points, grasp_type=subject.grasp_type, frame="pca", units=subject.units)
    record = SubjectRecord(name=subject.name, category=None, grasp_type=subject.grasp_type, units_in=subject.units)
    return Resolved(target, record)


def _predicted(ctx: WorkerContext, subject: MeshUpload | PointsUpload, answer_id: str) -> Resolved:
    """An unlabelled mesh or point cloud: touch codes from the predictor, then a point set to grasp."""
    import trimesh

    from ccfg.kg.mesh.labelled import UNIT_SCALE, coded_mesh
    from ccfg.synthesis.synthesize import GraspTarget, PointSet

    pred = ctx.predict(subject)
    mesh, drawn = None, JsonObject()
    if isinstance(subject, MeshUpload):
        arrays = load_arrays(ctx.home, subject.arrays)
        scale = UNIT_SCALE[subject.units]
        tm = trimesh.Trimesh(arrays["vertices"] * scale, arrays["faces"], process=False)
        mesh, distinct = coded_mesh(tm, pred.points * scale, pred.codes)
        path, rel = _answer_mesh(ctx, answer_id)
        mesh.write_ply(path)
        drawn = {"mesh_path": rel, "part_names": mesh.part_names, "touch_codes": distinct}
    record = SubjectRecord(name=subject.name, category=None, prediction=pred.answer, grasp_type=pred.grasp_type,
                           units_in=subject.units, **drawn)
    target = GraspTarget(obj=PointSet(pred.points, pred.normals, pred.codes, pred.part), grasp_type=pred.grasp_type,
                         frame=pred.frame, units=subject.units, mesh=mesh)
    return Resolved(target, record)
