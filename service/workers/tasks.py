"""What a worker does: every task that needs the models, the hand or the renderer, in one place.

A worker (the in-process thread or a Celery process, :mod:`ccfg.service.workers.backends`) holds one
:class:`WorkerContext`: the store, the stored ontology, the hand model and the touch-code model
(:mod:`ccfg.service.workers.inference`). Before each task it compares the knowledge-graph version with the one
it last saw and makes the touch-code model follow (objects, links and categories an admin added act at
the next task, without a restart). Tasks take and give plain JSON data, so both backends run the same
code; a task that cannot be done raises :class:`TaskError`, which both backends hand back as a problem
document.

Tasks: ``touch_codes``, ``grasps`` (stores a :class:`~ccfg.kg.store.GraspAnswer`), ``encode_object``,
``render`` (a grasp answer's GLB scene or PNG, an object's PLY/GLB, a grasp type's pre-grasp picture;
written once under ``$CCFG_HOME/cache``), ``job`` (:func:`run_job`).

Over 500 lines because every task a worker runs (touch codes, grasps, jobs, admin writes, pictures) is
here, one function each, so both worker backends run the same code.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
import uuid
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.ontology import Ontology
from ccfg.kg.ontology.stored import OntologyCache
from ccfg.kg.settings import Settings
from ccfg.kg.store.db import session_scope
from ccfg.service.engine import service_engine
from ccfg.service.problems import STORE_ERRORS, STORE_RETRY_AFTER_S, quoted
from ccfg.service.workers.inference import ModelNotReady, PredictionError, TouchCodeModel

#: A job whose worker was lost this many times (killed, out of memory) is marked failed instead of run again.
MAX_JOB_ATTEMPTS = 3

log = logging.getLogger(__name__)

FRAME_TEXT = "the input's own frame; every length in metres, quaternions (w, x, y, z)"


class TaskError(Exception):
    """A task that cannot be done: an HTTP status and an RFC 9457 problem (type, detail, extensions)."""

    def __init__(self, status: int, detail: str, type_: str = "about:blank", **extra: Any) -> None:
        super().__init__(detail)
        self.status, self.detail, self.type, self.extra = status, detail, type_, extra

    def problem(self) -> dict[str, Any]:
        from http import HTTPStatus

        return {"type": self.type, "title": HTTPStatus(self.status).phrase, "status": self.status,
                "detail": self.detail, **self.extra}

    @classmethod
    def from_problem(cls, doc: dict[str, Any]) -> TaskError:
        extra = {k: v for k, v in doc.items() if k not in ("type", "title", "status", "detail", "instance")}
        return cls(int(doc.get("status", 500)), str(doc.get("detail", "")), str(doc.get("type", "about:blank")),
                   **extra)


def not_ready(reason: str) -> TaskError:
    return TaskError(503, f"model not ready: {reason}", "/problems/model-not-ready")


class WorkerContext:
    """What a worker holds: store, stored ontology, hand model, touch-code model (see the module docstring)."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.home = Path(settings.home)
        self.engine = service_engine(settings.database_url)
        self.ontology = OntologyCache(self.engine)
        self.touch = TouchCodeModel(self.engine, self.home)
        self.models = ObjectModels()
        self.version: int | None = None
        self.synthesis_ready = False
        self.synthesis_error: str | None = None
        self._lock = threading.Lock()

    def warm(self) -> None:
        """Load the hand model and the touch-code model (their failures are recorded, not raised)."""
        try:
            from ccfg.synthesis.synthesize import default_hand

            default_hand()
            self.synthesis_ready = True
        except Exception as exc:  # noqa: BLE001 - reported through /readyz
            self.synthesis_error = f"{type(exc).__name__}: {exc}"
            log.exception("cannot load the hand model")
        self.touch.load()
        with session_scope(self.engine) as s:
            self.sync(s)

    def sync(self, session: sa.orm.Session) -> int:
        """Follow the store's knowledge-graph version (the touch-code model reloads what changed)."""
        version = store.current_version(session)
        if version != self.version:
            self.touch.refresh(version)
            self.version = version
        return version

    def status(self) -> dict[str, Any]:
        """Readiness: the hand model, the touch-code model (or why not) and the graph version seen."""
        return {"synthesis": self.synthesis_ready, "synthesis_error": self.synthesis_error,
                "touch_code_model": self.touch.ready, "touch_code_model_reason": self.touch.reason,
                "graph_version": self.version, "object_models": self.models.stats()}

    def onto(self, session: sa.orm.Session) -> Ontology:
        return self.ontology.get(session)

    def dispose(self) -> None:
        self.engine.dispose()


# ------------------------------------------------------------------------------- touch codes


def _prediction(ctx: WorkerContext, subject: dict[str, Any]) -> Any:
    """Run the touch-code model on an uploaded mesh or point cloud (``subject`` as the API made it)."""
    from ccfg.service.uploads import load_arrays

    arrays = load_arrays(ctx.home, subject["arrays"])
    mesh = None
    if "faces" in arrays:
        import trimesh

        mesh = trimesh.Trimesh(arrays["vertices"], arrays["faces"], process=False)
        points, normals = np.asarray(arrays["vertices"]), None
    else:
        points, normals = arrays["points"], arrays.get("normals")
    try:
        return ctx.touch.predict(points, normals, subject["units"], mesh=mesh)
    except ModelNotReady as exc:
        raise not_ready(str(exc)) from exc
    except PredictionError as exc:
        raise TaskError(422, f"{subject.get('name')}: {exc}", "/problems/invalid-input") from exc


def touch_codes(ctx: WorkerContext, payload: dict[str, Any]) -> dict[str, Any]:
    """``POST /v1/touch-codes``: the predictor's answer, with the graph version the worker used."""
    t0 = time.perf_counter()
    with session_scope(ctx.engine) as s:
        version = ctx.sync(s)
    if not ctx.touch.ready and not ctx.touch.load():
        raise not_ready(ctx.touch.reason or "not loaded")
    pred = _prediction(ctx, payload["subject"])
    answer = dict(pred.answer)
    answer["graph"] = dict(answer.get("graph") or {}) | {"worker_kg_version": version}
    timings = dict(answer.get("timings") or {})
    timings["worker_total"] = time.perf_counter() - t0
    answer["timings"] = timings
    answer["input"] = {k: payload["subject"].get(k) for k in ("name", "units", "units_how", "format")}
    return answer


# ------------------------------------------------------------------------------------ grasps


@dataclass(frozen=True)
class StoredTarget:
    """A stored object made ready to grasp: its object model (cached) and what its answer records."""

    model: Any  # ObjectModel
    grasp_type: str
    part_names: list[str]
    touch_codes: list[int]
    mass_kg: float | None = None  # the category's mass by the object's size (the ontology's masses)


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
        self._models: OrderedDict[tuple, Any] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def stats(self) -> dict[str, int]:
        """Models held, and the hits and misses so far."""
        with self._lock:
            return {"cached": len(self._models), "hits": self.hits, "misses": self.misses}

    def get(self, key: tuple, build: Any) -> Any:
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


def _stored_subject(ctx: WorkerContext, session: sa.orm.Session, key: str, seed: int
                    ) -> tuple[StoredTarget, dict[str, Any]]:
    """A stored object as a grasp target (its object model from the worker's cache) and the subject record."""
    from ccfg.kg.mesh.labelled import PlyError, read_ply
    from ccfg.synthesis.physics.mass import category_mass
    from ccfg.synthesis.synthesize import object_model

    row = session.execute(sa.select(store.Object.mesh_path, store.Category.name, store.Object.source,
                                    store.Object.mesh_sha256)
                          .join(store.Category).where(store.Object.key == key)).first()
    if row is None:
        raise TaskError(404, f"no object {quoted(key)}", "/problems/not-found")
    mesh_path, category, source, sha = row
    cat = ctx.onto(session).categories[category]
    codes = [p.touch_code for p in cat.parts]
    frame: Literal["canonical", "pca"] = "canonical" if source == "catalog" else "pca"

    def build() -> Any:
        try:
            lm = read_ply(ctx.home / mesh_path, cat.part_names)
        except PlyError as exc:
            raise TaskError(500, f"object {key!r}: {exc}", "/problems/store-inconsistent") from exc
        return object_model(lm, codes, frame=frame, units="m", seed=seed)

    model = ctx.models.get((key, sha, tuple(cat.part_names), tuple(codes), frame, seed), build)
    target = StoredTarget(model, cat.grasp_type, list(cat.part_names), [int(c) for c in codes],
                          category_mass(model.points.numpy(), category))
    return target, {"name": key, "object": key, "category": category, "mesh_path": mesh_path}


def _labelled_subject(ctx: WorkerContext, session: sa.orm.Session, answer_id: str,
                      subject: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """An uploaded mesh with part labels and its category."""
    from ccfg.kg.store.edits import EditError, check_labelled
    from ccfg.service.uploads import load_arrays
    from ccfg.synthesis.inputs import GraspInput

    arrays = load_arrays(ctx.home, subject["arrays"])
    onto = ctx.onto(session)
    if subject["category"] not in onto.categories:
        raise TaskError(422, f"unknown category {subject['category']!r}", "/problems/invalid-input")
    cat = onto.categories[subject["category"]]
    labels = subject.get("labels") or {}
    if not labels and "face_part" in arrays:
        names = [str(n) for n in arrays["part_names"]]
        if names != cat.part_names:
            raise TaskError(422, f"{subject['name']}: the PLY's parts {names} are not those of {cat.name} "
                                 f"({cat.part_names})", "/problems/invalid-labels")
        labels = {"face_labels": [names[i] for i in arrays["face_part"]]}
    if not labels:
        raise TaskError(422, f"{subject['name']}: a mesh with a category needs part labels (a PLY face property "
                             "'part', or the field 'labels')", "/problems/invalid-labels")
    try:
        item = check_labelled(subject["name"], arrays["vertices"], arrays["faces"], labels, cat, subject["units"])
    except EditError as exc:
        raise TaskError(422, str(exc), "/problems/invalid-labels") from exc
    rel = f"answers/{answer_id}.ply"
    (ctx.home / "answers").mkdir(parents=True, exist_ok=True)
    item.mesh.write_ply(ctx.home / rel)
    gi = GraspInput(subject["name"], cat.name, item.mesh, [p.touch_code for p in cat.parts], cat.grasp_type, "m",
                    "pca")
    return gi, {"name": subject["name"], "category": cat.name, "mesh_path": rel}


def _predicted_subject(ctx: WorkerContext, answer_id: str, subject: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """An unlabelled mesh or point cloud: touch codes from the predictor, then a point set to grasp."""
    import trimesh

    from ccfg.kg.mesh.labelled import UNIT_SCALE, coded_mesh
    from ccfg.service.uploads import load_arrays
    from ccfg.synthesis.synthesize import PointSet

    pred = _prediction(ctx, subject)
    pts = PointSet(pred.points, pred.normals, pred.codes, pred.part)
    record: dict[str, Any] = {"name": subject["name"], "category": None, "prediction": pred.answer}
    arrays = load_arrays(ctx.home, subject["arrays"])
    if "faces" in arrays:
        scale = UNIT_SCALE[subject["units"]]
        mesh = trimesh.Trimesh(arrays["vertices"] * scale, arrays["faces"], process=False)
        lm, distinct = coded_mesh(mesh, pred.points * scale, pred.codes)
        rel = f"answers/{answer_id}.ply"
        (ctx.home / "answers").mkdir(parents=True, exist_ok=True)
        lm.write_ply(ctx.home / rel)
        record |= {"mesh_path": rel, "part_names": lm.part_names, "touch_codes": distinct}
    return (pts, pred.grasp_type, subject["units"], pred.frame), record


def grasps(ctx: WorkerContext, payload: dict[str, Any]) -> dict[str, Any]:
    """``POST /v1/grasps``: synthesise ``k`` candidates, store them as one answer, return it."""
    from ccfg.synthesis.synthesize import parse_rotation_prior

    t0 = time.perf_counter()
    answer_id = uuid.uuid4().hex
    subject = payload["subject"]
    k, seed = int(payload.get("k", 1)), int(payload.get("seed", 0))
    steps = ctx.settings.synthesis_steps
    plane = payload.get("support_plane_z")
    prior = parse_rotation_prior(str(payload.get("rotation_prior", "default")))
    record: dict[str, Any] = {"name": subject.get("name") or subject.get("object")}
    try:
        return _grasps(ctx, payload, answer_id, subject, record, k, seed, steps, plane, prior, t0)
    except BaseException:  # no answer row: the answer's mesh file goes too
        (ctx.home / "answers" / f"{answer_id}.ply").unlink(missing_ok=True)
        raise


def _grasps(ctx: WorkerContext, payload: dict[str, Any], answer_id: str, subject: dict[str, Any],
            record: dict[str, Any], k: int, seed: int, steps: Any, plane: Any, prior: Any, t0: float) -> dict[str, Any]:
    from ccfg.synthesis.physics.mass import category_mass
    from ccfg.synthesis.synthesize import PointSet, SynthesisError, synthesize

    mass = payload.get("mass_kg")
    with session_scope(ctx.engine) as s:
        version = ctx.sync(s)
        grasp_types = set(ctx.onto(s).grasp_types)
        gi, stored = None, None
        if "object" in subject:
            stored, record = _stored_subject(ctx, s, subject["object"], seed)
        elif subject.get("category"):
            gi, record = _labelled_subject(ctx, s, answer_id, subject)
    try:
        if stored is not None:
            out = synthesize(stored.model, None, stored.grasp_type, k, seed, rotation_prior=prior,
                             support_plane_z=plane, steps=steps, mass_kg=mass or stored.mass_kg)
            record |= {"grasp_type": stored.grasp_type, "units_in": "m", "part_names": stored.part_names,
                       "touch_codes": stored.touch_codes}
        elif gi is not None:
            out = gi.synthesize(k=k, seed=seed, rotation_prior=prior, support_plane_z=plane, steps=steps,
                                mass_kg=mass or category_mass(gi.mesh_in_metres().mesh, record.get("category")))
            record |= {"grasp_type": gi.grasp_type, "units_in": gi.units, "part_names": list(gi.mesh.part_names),
                       "touch_codes": [int(c) for c in gi.touch_codes]}
        else:
            if subject.get("given"):
                from ccfg.service.uploads import load_arrays

                arr = load_arrays(ctx.home, subject["arrays"])
                target: Any = PointSet(arr["points"], arr["normals"], arr["codes"].astype(np.int64))
                grasp_type, units = subject["grasp_type"], subject["units"]
                frame: Any = "pca"
                record = {"name": subject["name"], "category": None}
                if grasp_type not in grasp_types:
                    raise TaskError(422, f"unknown grasp type {quoted(grasp_type)}", "/problems/invalid-input")
            else:
                (target, grasp_type, units, frame), record = _predicted_subject(ctx, answer_id, subject)
            out = synthesize(target, None, grasp_type, k, seed, frame=frame, units=units, rotation_prior=prior,
                             support_plane_z=plane, steps=steps, mass_kg=mass)
            record |= {"grasp_type": grasp_type, "units_in": units}
    except SynthesisError as exc:
        raise TaskError(422, f"{record.get('name')}: {exc}", "/problems/synthesis-input") from exc
    except ValueError as exc:  # ObjectFrameError and friends: the object cannot be framed or sized
        raise TaskError(422, f"{record.get('name')}: {exc}", "/problems/synthesis-input") from exc
    if payload.get("penetration", "estimate") == "mesh":
        out = _judged_by_mesh(ctx, out, record, gi)
    ctx.synthesis_ready = True
    record["frame"] = FRAME_TEXT
    timings = {"queue": float(payload.get("_queued_s", 0.0)), "synthesis": float(out[0].timings.get("total", 0.0)),
               "worker_total": time.perf_counter() - t0}
    doc = {"id": answer_id, "kg_version": version, "object": record, "grasps": [g.to_dict() for g in out],
           "timings": timings}
    with session_scope(ctx.engine) as s:
        s.add(store.GraspAnswer(id=answer_id, kg_version=version, subject=record, grasps=doc["grasps"],
                                timings=timings))
    return doc


def _judged_by_mesh(ctx: WorkerContext, grasps: list[Any], record: dict[str, Any], gi: Any) -> list[Any]:
    """``penetration=mesh``: the candidates' success flags judged by the mesh measure too
    (:func:`~ccfg.synthesis.physics.penetration.judge_by_mesh`), on the request's mesh in metres."""
    from ccfg.kg.mesh.labelled import PlyError, read_ply
    from ccfg.synthesis.physics.penetration import judge_by_mesh

    if gi is not None:
        mesh = gi.mesh_in_metres()
    elif record.get("mesh_path"):  # stored objects and predicted answers' meshes are kept in metres
        try:
            mesh = read_ply(ctx.home / record["mesh_path"])
        except PlyError as exc:
            raise TaskError(500, f"{record.get('name')}: {exc}", "/problems/store-inconsistent") from exc
    else:
        raise TaskError(422, f"{record.get('name')}: penetration=mesh needs a mesh; this request gives points only",
                        "/problems/invalid-input")
    return judge_by_mesh(grasps, mesh)


def answer_document(row: store.GraspAnswer) -> dict[str, Any]:
    """A stored grasp answer as the API gives it."""
    return {"id": row.id, "kg_version": row.kg_version, "object": row.subject, "grasps": row.grasps,
            "timings": row.timings}


# ------------------------------------------------------------------------------------ objects


def encode_object(ctx: WorkerContext, payload: dict[str, Any]) -> dict[str, Any]:
    """Encode an object an admin added so that the next prediction can attach to it."""
    with session_scope(ctx.engine) as s:
        ctx.sync(s)
    return {"encoded": ctx.touch.add_object(int(payload["object_id"])), "reason": ctx.touch.reason}


# ------------------------------------------------------------------------------------ pictures


def cache_path(home: Path, *parts: str) -> Path:
    """A file under ``$CCFG_HOME/cache/api`` (parents made)."""
    path = Path(home, "cache", "api", *parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _answer_pictures(ctx: WorkerContext, answer_id: str, rank: int, fmt: str) -> Path:
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.scene import export_grasp_glb, render_grasp_png
    from ccfg.synthesis.synthesize import default_hand

    with session_scope(ctx.engine) as s:
        row = s.get(store.GraspAnswer, answer_id)
        if row is None:
            raise TaskError(404, f"no grasp answer {quoted(answer_id)}", "/problems/not-found")
        subject, candidates = dict(row.subject), list(row.grasps)
    if not 0 <= rank < len(candidates):
        raise TaskError(404, f"answer {answer_id} has ranks 0..{len(candidates) - 1}, not {rank}",
                        "/problems/not-found")
    if not subject.get("mesh_path"):
        raise TaskError(404, f"answer {answer_id} was made from a point cloud: there is no mesh to draw",
                        "/problems/no-mesh")
    out = cache_path(ctx.home, "answers", answer_id, f"{rank}.{fmt}")
    if out.exists():
        return out
    g = Grasp.from_dict(candidates[rank])
    lm = read_ply(ctx.home / subject["mesh_path"], subject["part_names"])
    args = (default_hand(), g.q(), g.palm_matrix(), lm, subject["touch_codes"])
    tmp = out.with_name(f".{uuid.uuid4().hex}.{fmt}")
    if fmt == "png":
        title = f"{subject['name']} ({subject.get('category') or 'predicted'}, {subject['grasp_type']} grasp): " + (
            "success" if g.success else f"FAILED: {g.reason}")
        render_grasp_png(*args, tmp, title=title)
    else:
        export_grasp_glb(*args, tmp)
    tmp.replace(out)
    return out


def _object_mesh(ctx: WorkerContext, key: str, fmt: str) -> Path:
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.kg.render.raster import export_glb, pieces_from_labelled

    with session_scope(ctx.engine) as s:
        row = s.execute(sa.select(store.Object.mesh_path, store.Object.mesh_sha256, store.Category.name)
                        .join(store.Category).where(store.Object.key == key)).first()
        if row is None:
            raise TaskError(404, f"no object {quoted(key)}", "/problems/not-found")
        cat = ctx.onto(s).categories[row[2]]
    out = cache_path(ctx.home, "objects", f"{row[1][:16]}.glb")
    if not out.exists():
        lm = read_ply(ctx.home / row[0], cat.part_names)
        tmp = out.with_name(f".{uuid.uuid4().hex}.glb")
        export_glb(pieces_from_labelled(lm, [p.touch_code for p in cat.parts]), tmp)
        tmp.replace(out)
    return out


def _pregrasp_picture(ctx: WorkerContext, grasp_type: str) -> Path:
    """Palm and side view of a grasp type's pre-grasp, fingers coloured by its finger groups."""
    import torch

    from ccfg.kg.render.raster import contact_sheet
    from ccfg.synthesis.hand.meshes import GROUP_COLORS
    from ccfg.synthesis.hand.shadow_hand import ShadowHand
    from ccfg.synthesis.pregrasp import SHEET_VIEWS, pregrasp_images

    with session_scope(ctx.engine) as s:
        onto = ctx.onto(s)
    if grasp_type not in onto.grasp_types:
        raise TaskError(404, f"no grasp type {quoted(grasp_type)}", "/problems/not-found")
    out = cache_path(ctx.home, "pregrasp", f"{grasp_type}.png")
    if out.exists():
        return out
    hand = ShadowHand(dtype=torch.float64)
    groups = [fg.fingers for fg in onto.grasp_types[grasp_type].finger_groups]
    images = pregrasp_images(hand, grasp_type, groups, 300)
    legend = [(GROUP_COLORS[i], "+".join(fs)) for i, fs in enumerate(groups)]
    sheet = contact_sheet(images, [f"{grasp_type} - {label}" for label, _, _ in SHEET_VIEWS], ncols=2, legend=legend)
    tmp = out.with_name(f".{uuid.uuid4().hex}.png")
    sheet.save(tmp, format="PNG")
    tmp.replace(out)
    return out


def render_file(ctx: WorkerContext, payload: dict[str, Any]) -> dict[str, Any]:
    """Write (once) a picture or scene and return its path relative to ``$CCFG_HOME``."""
    what = payload["what"]
    if what == "answer":
        path = _answer_pictures(ctx, payload["id"], int(payload["rank"]), payload["format"])
    elif what == "object":
        path = _object_mesh(ctx, payload["key"], "glb")
    elif what == "pregrasp":
        path = _pregrasp_picture(ctx, payload["grasp_type"])
    else:
        raise TaskError(400, f"unknown render target {what!r}")
    return {"path": path.relative_to(ctx.home).as_posix()}


# ------------------------------------------------------------------------------------ jobs


def claim_job(ctx: WorkerContext, job_id: str | None = None) -> str | None:
    """Mark a queued job (``job_id``, or the oldest) running; returns its id, or ``None`` when there is none.

    A job found ``running`` is claimed again only when named (a redelivered Celery task, or recovery).
    """
    with session_scope(ctx.engine) as s:
        q = sa.select(store.Job.id)
        if job_id is None:
            q = q.where(store.Job.state == "queued").order_by(store.Job.created_at, store.Job.id).limit(1)
            job_id = s.scalar(q)
            if job_id is None:
                return None
            states: tuple[str, ...] = ("queued",)
        else:
            states = ("queued", "running")
        lost = cast(sa.CursorResult, s.execute(
            sa.update(store.Job).where(store.Job.id == job_id, store.Job.state.in_(states),
                                       store.Job.attempts >= MAX_JOB_ATTEMPTS)
            .values(state="failed", finished_at=store.utcnow(), problem=worker_lost_problem())
            .execution_options(synchronize_session=False))).rowcount
        if lost:
            log.warning("job %s failed: its worker was lost %d times", job_id, MAX_JOB_ATTEMPTS)
            return claim_job(ctx) if states == ("queued",) else None
        n = cast(sa.CursorResult, s.execute(
            sa.update(store.Job).where(store.Job.id == job_id, store.Job.state.in_(states))
            .values(state="running", started_at=store.utcnow(), attempts=store.Job.attempts + 1)
            .execution_options(synchronize_session=False))).rowcount
    return job_id if n else None


def worker_lost_problem() -> dict[str, Any]:
    """The problem of a job given up on: each of its :data:`MAX_JOB_ATTEMPTS` runs lost its worker."""
    return {"type": "/problems/worker-lost", "title": "Internal Server Error", "status": 500,
            "detail": f"the job was started {MAX_JOB_ATTEMPTS} times and each time its worker stopped before it "
                      "finished (killed or out of memory); it is not tried again"}


def run_job(ctx: WorkerContext, job_id: str) -> str:
    """Run a claimed job's items one after another; it ends done (with every answer) or failed (a problem)."""
    with session_scope(ctx.engine) as s:
        job = s.get(store.Job, job_id)
        if job is None or job.state != "running":
            return "skipped"
        kind, request = job.kind, dict(job.request)
    task = TASKS[kind]
    items, problem = [], None
    try:
        for i, subject in enumerate(request["items"]):
            try:
                items.append(task(ctx, {**request.get("options", {}), "subject": subject}))
            except TaskError as exc:
                doc = exc.problem()
                doc["detail"] = f"item {i}: {doc['detail']}"
                doc["item"] = i
                raise TaskError.from_problem(doc) from exc
    except TaskError as exc:
        problem = exc.problem()
    except STORE_ERRORS:
        raise  # the store went away: the job stays running, to be requeued once it answers (the worker's loop)
    except Exception as exc:  # noqa: BLE001 - recorded as the job's problem
        log.exception("job %s failed", job_id)
        problem = {"type": "/problems/internal", "title": "Internal Server Error", "status": 500,
                   "detail": f"{type(exc).__name__}: {exc}"}
    for subject in request["items"]:  # the uploads are done with
        if subject.get("arrays"):
            (ctx.home / subject["arrays"]).unlink(missing_ok=True)
    with session_scope(ctx.engine) as s:
        job = s.get(store.Job, job_id)
        assert job is not None
        job.state = "failed" if problem else "done"
        job.result = None if problem else {"items": items}
        job.problem = problem
        job.finished_at = store.utcnow()
    return job.state


def job_task(ctx: WorkerContext, payload: dict[str, Any]) -> dict[str, Any]:
    """Claim and run the job ``payload['job_id']`` (the Celery backend's entry)."""
    job_id = claim_job(ctx, payload["job_id"])
    return {"state": run_job(ctx, job_id) if job_id else "skipped"}


TASKS: dict[str, Callable[[WorkerContext, dict[str, Any]], dict[str, Any]]] = {
    "touch_codes": touch_codes,
    "grasps": grasps,
    "encode_object": encode_object,
    "render": render_file,
    "job": job_task,
}


def execute(ctx: WorkerContext, name: str, payload: dict[str, Any]) -> dict[str, Any]:
    """Run task ``name``: ``{"ok": result}`` or ``{"problem": problem document}`` (never raises)."""
    try:
        return {"ok": TASKS[name](ctx, payload)}
    except TaskError as exc:
        return {"problem": exc.problem()}
    except STORE_ERRORS as exc:
        log.warning("task %s: the store is not reachable: %s", name, str(exc).splitlines()[0] if str(exc) else "")
        return {"problem": {"type": "/problems/store-unavailable", "title": "Service Unavailable", "status": 503,
                            "detail": "the store is not reachable just now; retry shortly",
                            "retry_after_s": STORE_RETRY_AFTER_S}}
    except Exception as exc:  # noqa: BLE001 - a bug: a 500 problem, the traceback in the worker's log
        log.error("task %s failed:\n%s", name, traceback.format_exc())
        return {"problem": {"type": "/problems/internal", "title": "Internal Server Error", "status": 500,
                            "detail": f"{type(exc).__name__}: {exc}"}}
