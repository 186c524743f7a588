"""What a worker does: every task that needs the models, the hand or the renderer, in one place.

A worker (the in-process thread or a Celery process, :mod:`ccfg.service.workers.backends`) holds one
:class:`WorkerContext`: the store, the stored ontology, the hand model and the touch-code model
(:mod:`ccfg.service.workers.inference`). Before each task it compares the knowledge-graph version with the
one it last saw and makes the touch-code model follow (objects, links and categories an admin added act at
the next task, without a restart). Tasks take and give JSON data (:mod:`ccfg.service.subjects` types
inside), so both backends run the same code; a task that cannot be done raises
:class:`~ccfg.service.workers.errors.TaskError`, which both backends hand back as a problem document.

Tasks: ``touch_codes``, ``grasps`` (stores a :class:`~ccfg.kg.store.GraspAnswer`; in two halves,
:func:`begin_grasps` and :func:`finish_grasps`, so that a backend can run the syntheses of several requests
between them as one optimiser batch), ``encode_object``, ``render`` (a grasp answer's GLB scene or PNG, an
object's GLB, a grasp type's pre-grasp picture; written once under ``$CCFG_HOME/cache``), ``job``
(:func:`run_job`).
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import sqlalchemy as sa
from pydantic import TypeAdapter, ValidationError

from ccfg.kg import store
from ccfg.kg.ontology import Ontology
from ccfg.kg.ontology.stored import OntologyCache
from ccfg.kg.store.db import session_scope
from ccfg.service.engine import service_engine
from ccfg.service.problems import STORE_ERRORS, STORE_RETRY_AFTER_S, hide_path, quoted, scrub
from ccfg.service.settings import Settings
from ccfg.service.subjects import (
    AnswerPicture,
    CodeTask,
    EncodeTask,
    GraspTask,
    JobSpec,
    JobTask,
    MeshUpload,
    ObjectScene,
    PointsUpload,
    RenderTask,
    SubjectRecord,
)
from ccfg.service.types import JsonObject
from ccfg.service.uploads import load_arrays
from ccfg.service.workers.errors import TaskError, not_ready
from ccfg.service.workers.inference import ModelNotReady, Prediction, PredictionError, TouchCodeModel
from ccfg.service.workers.subjects import (
    ObjectModels,
    answer_mesh,
    answer_renders,
    api_cache,
    read_stored_mesh,
    resolve,
)

if TYPE_CHECKING:
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.synthesize import PreparedRequest

__all__ = ["TASKS", "GraspWork", "TaskError", "WorkerContext", "begin_grasps", "execute", "finish_grasps", "guarded"]

#: A job whose worker was lost this many times (killed, out of memory) is marked failed instead of run again.
MAX_JOB_ATTEMPTS = 3

log = logging.getLogger(__name__)

FRAME_TEXT = "the input's own frame; every length in metres, quaternions (w, x, y, z)"
RENDER_TASK: TypeAdapter[RenderTask] = TypeAdapter(RenderTask)


class WorkerContext:
    """What a worker holds: store, stored ontology, hand model, touch-code model (see the module docstring)."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.home = Path(settings.home)
        hide_path(self.home, "$CCFG_HOME")  # in this process's problem texts too (a Celery worker has no app)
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

    def status(self) -> JsonObject:
        """Readiness: the hand model, the touch-code model (or why not), the graph version seen and the stored
        objects skipped so far because their files are missing or unreadable (``{key: reason}``)."""
        from ccfg.models.transfer.files import skipped_objects

        return {"synthesis": self.synthesis_ready, "synthesis_error": self.synthesis_error,
                "touch_code_model": self.touch.ready, "touch_code_model_reason": self.touch.reason,
                "graph_version": self.version, "object_models": self.models.stats(),
                "skipped_objects": skipped_objects(self.home).snapshot()}

    def onto(self, session: sa.orm.Session) -> Ontology:
        return self.ontology.get(session)

    def predict(self, subject: MeshUpload | PointsUpload, method: str | None = None) -> Prediction:
        """The touch-code model on an uploaded mesh or point cloud (503 not ready, 422 refused); ``method``: how
        codes are made (``None``: the served one)."""
        arrays = load_arrays(self.home, subject.arrays)
        mesh = None
        if "faces" in arrays:
            import trimesh

            mesh = trimesh.Trimesh(arrays["vertices"], arrays["faces"], process=False)
            points, normals = np.asarray(arrays["vertices"]), None
        else:
            points, normals = arrays["points"], arrays.get("normals")
        try:
            return self.touch.predict(points, normals, subject.units, mesh=mesh, method=method)
        except ModelNotReady as exc:
            raise not_ready(str(exc)) from exc
        except PredictionError as exc:
            raise TaskError(422, f"{subject.name}: {exc}", "/problems/invalid-input") from exc

    def dispose(self) -> None:
        self.engine.dispose()


def _task(model: Any, payload: JsonObject) -> Any:
    """A task's payload as its record (``model``: a pydantic model or a TypeAdapter of a union of them; a 400
    problem when it is not one)."""
    try:
        return model.validate_python(payload) if isinstance(model, TypeAdapter) else model.model_validate(payload)
    except ValidationError as exc:
        raise TaskError(400, f"the task's request cannot be read: {exc.error_count()} error(s) in it",
                        "/problems/bad-task") from None


# ------------------------------------------------------------------------------- touch codes


def touch_codes(ctx: WorkerContext, payload: JsonObject) -> JsonObject:
    """``POST /v1/touch-codes``: the predictor's answer, with the graph version the worker used."""
    task: CodeTask = _task(CodeTask, payload)
    t0 = time.perf_counter()
    with session_scope(ctx.engine) as s:
        version = ctx.sync(s)
    if not ctx.touch.ready and not ctx.touch.load():
        raise not_ready(ctx.touch.reason or "not loaded")
    pred = ctx.predict(task.subject, task.method)
    answer = dict(pred.answer)
    answer["graph"] = dict(answer.get("graph") or {}) | {"worker_kg_version": version}
    timings = dict(answer.get("timings") or {})
    timings["worker_total"] = time.perf_counter() - t0
    answer["timings"] = timings
    sub = task.subject
    answer["input"] = {"name": sub.name, "units": sub.units, "units_how": sub.units_how, "format": sub.format}
    return answer


# ------------------------------------------------------------------------------------ grasps


@dataclass(eq=False)
class GraspWork:
    """A grasp task between :func:`begin_grasps` and :func:`finish_grasps`: the prepared synthesis request
    and what the answer will record."""

    answer_id: str
    task: GraspTask
    record: SubjectRecord
    version: int
    prepared: PreparedRequest
    started: float

    def discard(self, home: Path) -> None:
        """Remove what the task wrote before its answer (the answer's mesh): it will have none."""
        _discard(home, self.answer_id)


def begin_grasps(ctx: WorkerContext, payload: JsonObject) -> GraspWork:
    """The first half of ``grasps``: the subject resolved and the synthesis request prepared (object model,
    ranked candidates); every input error of the request raises here, as a :class:`TaskError`."""
    from ccfg.synthesis.options import OptionsError
    from ccfg.synthesis.synthesize import SynthesisRequest, prepare

    t0 = time.perf_counter()
    task: GraspTask = _task(GraspTask, payload)
    answer_id = uuid.uuid4().hex
    name = task.subject.name
    try:
        options = task.grasp_options()
        with session_scope(ctx.engine) as s:
            version = ctx.sync(s)
            resolved = resolve(ctx, s, task.subject, answer_id, options)
        prepared = prepare(SynthesisRequest(resolved.target, options))
    except OptionsError as exc:
        _discard(ctx.home, answer_id)
        raise TaskError(422, f"{name}: {exc}", "/problems/validation") from exc
    except ValueError as exc:  # SynthesisError, ObjectFrameError and friends: the object cannot be framed or sized
        _discard(ctx.home, answer_id)
        raise TaskError(422, f"{name}: {exc}", "/problems/synthesis-input") from exc
    except BaseException:
        _discard(ctx.home, answer_id)
        raise
    return GraspWork(answer_id, task, resolved.record, version, prepared, t0)


def finish_grasps(ctx: WorkerContext, work: GraspWork, grasps: list[Grasp]) -> JsonObject:
    """The second half of ``grasps``: the answer stored with its candidates, and returned."""
    try:
        ctx.synthesis_ready = True
        record = work.record.document() | {"frame": FRAME_TEXT}
        timings = {"queue": work.task.queued_s, "synthesis": float(grasps[0].timings.get("total", 0.0)),
                   "worker_total": time.perf_counter() - work.started}
        doc = {"id": work.answer_id, "kg_version": work.version, "object": record,
               "grasps": [g.to_dict() for g in grasps], "timings": timings}
        with session_scope(ctx.engine) as s:
            s.add(store.GraspAnswer(id=work.answer_id, kg_version=work.version, subject=record, grasps=doc["grasps"],
                                    timings=timings))
    except BaseException:
        work.discard(ctx.home)
        raise
    return doc


def grasps(ctx: WorkerContext, payload: JsonObject) -> JsonObject:
    """``POST /v1/grasps``: synthesise ``k`` candidates, store them as one answer, return it."""
    from ccfg.synthesis.synthesize import synthesize_prepared

    work = begin_grasps(ctx, payload)
    try:
        out = synthesize_prepared([work.prepared])[0]
    except BaseException:
        work.discard(ctx.home)
        raise
    return finish_grasps(ctx, work, out)


def _discard(home: Path, answer_id: str) -> None:
    """Remove an answer's mesh (written by a labelled or predicted subject) when the answer is not stored."""
    (home / answer_mesh(answer_id)).unlink(missing_ok=True)


def answer_document(row: store.GraspAnswer) -> JsonObject:
    """A stored grasp answer as the API gives it."""
    return {"id": row.id, "kg_version": row.kg_version, "object": row.subject, "grasps": row.grasps,
            "timings": row.timings}


# ------------------------------------------------------------------------------------ objects


def encode_object(ctx: WorkerContext, payload: JsonObject) -> JsonObject:
    """Encode an object an admin added so that the next prediction can attach to it."""
    with session_scope(ctx.engine) as s:
        ctx.sync(s)
    task: EncodeTask = _task(EncodeTask, payload)
    return {"encoded": ctx.touch.add_object(task.object_id), "reason": ctx.touch.reason}


# ------------------------------------------------------------------------------------ pictures


def cache_path(home: Path, *parts: str) -> Path:
    """A file under ``$CCFG_HOME/cache/api`` (parents made)."""
    path = api_cache(home).joinpath(*parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _answer_pictures(ctx: WorkerContext, answer_id: str, rank: int, fmt: str) -> Path:
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.synthesis.grasp import Grasp, GraspSchemaError
    from ccfg.synthesis.scene import GraspScene, SheetLayout, export_grasp_glb, render_grasp_png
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
    out = answer_renders(ctx.home, answer_id) / f"{rank}.{fmt}"
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.exists():
        return out
    try:
        g = Grasp.from_dict(candidates[rank])
    except GraspSchemaError as exc:  # an answer stored by an older version (grasp schema 1): ask again
        raise TaskError(410, f"answer {answer_id} was made by an older version of the service ({exc}); "
                             "ask for the grasp again", "/problems/answer-outdated") from None
    lm = read_ply(ctx.home / subject["mesh_path"], subject["part_names"])
    scene = GraspScene.of_grasp(default_hand(), g, lm, subject["touch_codes"])
    tmp = out.with_name(f".{uuid.uuid4().hex}.{fmt}")
    if fmt == "png":
        title = f"{subject['name']} ({subject.get('category') or 'predicted'}, {subject['grasp_type']} grasp): " + (
            "success" if g.success else f"FAILED: {g.reason}")
        render_grasp_png(scene, tmp, SheetLayout(title=title))
    else:
        export_grasp_glb(scene, tmp)
    tmp.replace(out)
    return out


def _object_mesh(ctx: WorkerContext, key: str, fmt: str) -> Path:
    from ccfg.kg.render.raster import export_glb, pieces_from_labelled

    with session_scope(ctx.engine) as s:
        row = s.execute(sa.select(store.Object.mesh_path, store.Object.mesh_sha256, store.Category.name)
                        .join(store.Category).where(store.Object.key == key)).first()
        if row is None:
            raise TaskError(404, f"no object {quoted(key)}", "/problems/not-found")
        cat = ctx.onto(s).categories[row[2]]
    out = cache_path(ctx.home, "objects", f"{row[1][:16]}.glb")
    if not out.exists():
        lm = read_stored_mesh(ctx, key, row[0], list(cat.part_names))  # a 409 when its mesh is gone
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


def render_file(ctx: WorkerContext, payload: JsonObject) -> JsonObject:
    """Write (once) a picture or scene and return its path relative to ``$CCFG_HOME``."""
    task: RenderTask = _task(RENDER_TASK, payload)
    if isinstance(task, AnswerPicture):
        path = _answer_pictures(ctx, task.id, task.rank, task.format)
    elif isinstance(task, ObjectScene):
        path = _object_mesh(ctx, task.key, "glb")
    else:
        path = _pregrasp_picture(ctx, task.grasp_type)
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


def worker_lost_problem() -> JsonObject:
    """The problem of a job given up on: each of its :data:`MAX_JOB_ATTEMPTS` runs lost its worker."""
    return {"type": "/problems/worker-lost", "title": "Internal Server Error", "status": 500,
            "detail": f"the job was started {MAX_JOB_ATTEMPTS} times and each time its worker stopped before it "
                      "finished (killed or out of memory); it is not tried again"}


def internal_problem(exc: BaseException) -> JsonObject:
    """The 500 problem of a bug (its text scrubbed of server paths: :func:`ccfg.service.problems.scrub`; the
    traceback goes to the log)."""
    return {"type": "/problems/internal", "title": "Internal Server Error", "status": 500,
            "detail": scrub(f"{type(exc).__name__}: {exc}")}


@dataclass
class JobItems:
    """What a job's items gave, index by index: the answer (``None`` when the item failed) and the item's
    problem document (``None`` when it was done)."""

    answers: list[JsonObject | None]
    problems: list[JsonObject | None]

    def states(self) -> list[JsonObject]:
        """``item_states``: ``{"state": "done" | "failed", "problem": problem document or null}`` per item."""
        return [{"state": "failed" if p else "done", "problem": p} for p in self.problems]

    def result(self) -> JsonObject:
        """The job row's ``result``: ``{"items": [answer or null], "item_states": [...]}`` (same indices)."""
        return {"items": self.answers, "item_states": self.states()}

    def problem(self) -> JsonObject | None:
        """The job's problem when every item failed (the first item's, its detail naming each failure), else
        ``None``: a job some of whose items were done is done."""
        if not self.problems or any(p is None for p in self.problems):
            return None
        docs = cast(list[JsonObject], self.problems)
        head = ", ".join(f"item {i}: {p['detail']}" for i, p in enumerate(docs[:3])) + (", …" if len(docs) > 3 else "")
        detail = head if len(docs) == 1 else f"every item failed ({len(docs)} of {len(docs)}); {head}"
        return docs[0] | {"detail": detail, "item": 0}


def _run_item(ctx: WorkerContext, kind: str, spec: JobSpec, i: int) -> tuple[JsonObject | None, JsonObject | None]:
    """Item ``i`` of a job: ``(answer, None)`` or ``(None, its problem)``; a store outage is raised."""
    try:
        return TASKS[kind](ctx, spec.task(kind, i)), None
    except TaskError as exc:
        return None, exc.problem()
    except STORE_ERRORS:
        raise
    except Exception as exc:  # noqa: BLE001 - a bug in one item: its problem, the others still run
        log.exception("job item %d (%s) failed", i, kind)
        return None, internal_problem(exc)


def run_job(ctx: WorkerContext, job_id: str) -> str:
    """Run a claimed job's items one after another, keeping what succeeded.

    The job ends ``done`` when at least one item was done: ``result.items[i]`` is item i's answer or ``null``,
    and ``result.item_states[i]`` says ``done`` or ``failed`` with the item's problem. It ends ``failed`` with a
    problem when it could not run at all (its request cannot be read, a bug) or every item failed (then the
    first item's problem, naming each failure, and ``item_states`` still given). A store outage leaves it
    running, to be requeued (attempts and lost workers as before).
    """
    with session_scope(ctx.engine) as s:
        job = s.get(store.Job, job_id)
        if job is None or job.state != "running":
            return "skipped"
        kind, request = job.kind, dict(job.request)
    done: JobItems | None = None
    problem = None
    spec: JobSpec | None = None
    try:
        spec = _task(JobSpec, request)
        done = JobItems([], [])
        for i in range(len(spec.items)):
            answer, item_problem = _run_item(ctx, kind, spec, i)
            done.answers.append(answer)
            done.problems.append(item_problem)
        problem = done.problem()
    except TaskError as exc:
        problem = exc.problem()
    except STORE_ERRORS:
        raise  # the store went away: the job stays running, to be requeued once it answers (the worker's loop)
    except Exception as exc:  # noqa: BLE001 - recorded as the job's problem
        log.exception("job %s failed", job_id)
        problem = internal_problem(exc)
    for item in spec.items if spec is not None else ():  # the uploads are done with
        if hasattr(item, "arrays"):
            (ctx.home / item.arrays).unlink(missing_ok=True)
    with session_scope(ctx.engine) as s:
        job = s.get(store.Job, job_id)
        assert job is not None
        job.state = "failed" if problem else "done"
        job.result = done.result() if done is not None else None
        job.problem = problem
        job.finished_at = store.utcnow()
    return job.state


def job_task(ctx: WorkerContext, payload: JsonObject) -> JsonObject:
    """Claim and run the job the payload names (the Celery backend's entry)."""
    job_id = claim_job(ctx, _task(JobTask, payload).job_id)
    return {"state": run_job(ctx, job_id) if job_id else "skipped"}


TASKS: dict[str, Callable[[WorkerContext, JsonObject], JsonObject]] = {
    "touch_codes": touch_codes,
    "grasps": grasps,
    "encode_object": encode_object,
    "render": render_file,
    "job": job_task,
}


def guarded(name: str, run: Callable[[], Any]) -> JsonObject:
    """``{"ok": run()}`` or ``{"problem": problem document}`` for task ``name`` (never raises; a bug's text
    names no server path)."""
    try:
        return {"ok": run()}
    except TaskError as exc:
        return {"problem": exc.problem()}
    except STORE_ERRORS as exc:
        log.warning("task %s: the store is not reachable: %s", name, str(exc).splitlines()[0] if str(exc) else "")
        return {"problem": {"type": "/problems/store-unavailable", "title": "Service Unavailable", "status": 503,
                            "detail": "the store is not reachable just now; retry shortly",
                            "retry_after_s": STORE_RETRY_AFTER_S}}
    except Exception as exc:  # noqa: BLE001 - a bug: a 500 problem, the traceback in the worker's log
        log.error("task %s failed:\n%s", name, traceback.format_exc())
        return {"problem": internal_problem(exc)}


def execute(ctx: WorkerContext, name: str, payload: JsonObject) -> JsonObject:
    """Run task ``name``: ``{"ok": result}`` or ``{"problem": problem document}`` (never raises)."""
    return guarded(name, lambda: TASKS[name](ctx, payload))
