"""``/v1/grasps``: ranked functional Shadow-hand grasps of a mesh, a stored object or a touch-code answer.

Each answer is stored with its candidates under an ``id`` (``GET /v1/grasps/{id}``), with a GLB scene
and a PNG picture per candidate (drawn once, on first request, by a worker).
"""

from __future__ import annotations

import time
from datetime import timedelta
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import FileResponse, JSONResponse
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from ccfg.kg import store
from ccfg.kg.ontology.stored import OntologyCache
from ccfg.kg.store.db import session_scope
from ccfg.service.api.deps import EngineDep, OntologyCacheDep, SessionDep, SettingsDep, WorkerDep
from ccfg.service.api.dispatch import call_worker, form_files, form_json, form_model, form_schema, form_text, read_body
from ccfg.service.api.openapi import binary, body, json_answer, merge, problems
from ccfg.service.api.schemas import GraspOptionsIn, GraspRequest, parse
from ccfg.service.api.subjects import Labelling, discard, item_subject, mesh_subject
from ccfg.service.problems import Problem, quoted
from ccfg.service.settings import Settings
from ccfg.service.subjects import AnswerPicture, GraspSubject, GraspTask
from ccfg.service.types import JsonObject
from ccfg.service.uploads import precheck_points
from ccfg.service.workers.backends import Backend
from ccfg.service.workers.tasks import answer_document
from ccfg.synthesis.options import GraspOptions

router = APIRouter(tags=["grasps"])

#: The multipart form: the mesh and how it is labelled, then every option of :class:`GraspOptionsIn`.
GRASP_FORM = {
    "mesh": {"type": "string", "format": "binary", "description": "OBJ, STL, PLY, GLB or OFF"},
    "category": {"type": "string", "description": "the mesh's category, when it comes with part labels (a PLY "
                                                  "face property 'part', or 'labels'); else codes are predicted"},
    "labels": {"type": "string", "contentMediaType": "application/json",
               "description": 'JSON {"face_labels": [...]} or {"vertex_labels": [...]}'},
    "units": {"type": "string", "enum": ["m", "mm", "auto"], "default": "auto"},
    "format": {"type": "string", "enum": ["ply", "obj", "stl", "glb", "off"]},
    **form_schema(GraspOptionsIn),
}
Rank = Annotated[int, Query(ge=0, description="candidate rank (0: the best)")]
MEDIA = {"glb": "model/gltf-binary", "png": "image/png"}


def links(answer_id: str, rank: int = 0) -> dict[str, str]:
    base = f"/v1/grasps/{answer_id}"
    return {"self": base, "scene": f"{base}/scene.glb?rank={rank}", "render": f"{base}/render.png?rank={rank}"}


def public(doc: JsonObject) -> JsonObject:
    """An answer as the API gives it (the mesh path under CCFG_HOME stays inside)."""
    out = dict(doc)
    out["object"] = {k: v for k, v in doc["object"].items() if k != "mesh_path"}
    out["links"] = links(doc["id"])
    return out


def check_k(options: GraspOptionsIn, settings: Settings) -> None:
    """422 when a request asks more candidates than the server gives (before any upload is written)."""
    if options.k > settings.max_candidates:
        raise Problem(422, f"k must be at most {settings.max_candidates}", "/problems/validation")


async def _options_and_subject(request: Request, settings: Settings, engine: Engine, ontologies: OntologyCache
                               ) -> tuple[GraspOptions, GraspSubject]:
    """The request's options (checked first) and its subject (uploads saved)."""
    kind, data = await read_body(request)
    if kind == "json":
        precheck_points(data, settings.max_points)
        req = parse(GraspRequest, data)
        check_k(req, settings)
        with session_scope(engine) as session:
            return req.grasp_options(settings.synthesis_steps), item_subject(session, req, settings)
    options = form_model(data, GraspOptionsIn)
    check_k(options, settings)
    files = form_files(data, "mesh")
    if len(files) != 1:
        raise Problem(422, "send one mesh file in the form field 'mesh'", "/problems/validation")
    category, labelling = form_text(data, "category") or None, None
    if category is not None:
        with session_scope(engine) as session:
            labelling = Labelling(category, ontologies.get(session).categories, form_json(data, "labels"))
    subject = await mesh_subject(files[0], settings, form_text(data, "units"), form_text(data, "format"), labelling)
    return options.grasp_options(settings.synthesis_steps), subject


@router.post("/grasps", status_code=201,
             responses=merge(json_answer("GraspAnswerOut", "The answer, stored under its id", 201),
                             problems(400, 404, 409, 413, 415, 422, 503, 504)),
             openapi_extra=body(GraspRequest, GRASP_FORM, ("mesh",)))
async def create_grasps(request: Request, settings: SettingsDep, engine: EngineDep, ontologies: OntologyCacheDep,
                        worker: WorkerDep) -> JSONResponse:
    """Ranked grasp candidates (``k``) for a stored ``object``, a ``touch_codes`` answer, a JSON ``point_cloud``
    or a mesh upload (multipart: with ``category`` and part labels its codes are the ontology's; without, the
    predictor's). Every candidate is the ``ccfg grasp --json`` record."""
    t0 = time.perf_counter()
    options, subject = await _options_and_subject(request, settings, engine, ontologies)
    try:
        doc = await call_worker(worker, settings, "grasps", GraspTask.of(subject, options).model_dump(mode="json"))
    finally:
        discard(settings.home, [subject])
    doc["timings"]["request_total"] = time.perf_counter() - t0
    out = public(doc)
    return JSONResponse(out, status_code=201, headers={"Location": out["links"]["self"]})


def expired(row: store.GraspAnswer, settings: Settings) -> Problem:
    """The 410 of an answer the sweep expired (:mod:`ccfg.service.workers.sweep`): when, and why (its time to
    live, or the cap on all answers: it was the oldest beyond it)."""
    ttl, created, at = settings.answer_ttl_s, row.created_at, row.expired_at or store.utcnow()
    reason = "ttl" if at >= created + timedelta(seconds=ttl) else "cap"
    why = (f"answers are kept {ttl:g} s" if reason == "ttl"
           else f"the oldest answers go first beyond {settings.answer_max_mb:g} MB of answers in all")
    return Problem(410, f"grasp answer {quoted(row.id)} expired at {at.isoformat(timespec='seconds')} ({why}); "
                   "ask again with POST /v1/grasps", "/problems/expired", expired_at=at.isoformat(),
                   created_at=created.isoformat(), reason=reason, ttl_s=ttl, max_mb=settings.answer_max_mb)


def stored_answer(session: Session, settings: Settings, answer_id: str) -> store.GraspAnswer:
    """The stored answer ``answer_id``: 404 when unknown, 410 when expired."""
    row = session.get(store.GraspAnswer, answer_id)
    if row is None:
        raise Problem(404, f"no grasp answer {quoted(answer_id)}", "/problems/not-found")
    if row.expired_at is not None:
        raise expired(row, settings)
    return row


@router.get("/grasps/{answer_id}", responses=merge(json_answer("GraspAnswerOut", "A stored answer"),
                                                   problems(404, 410)))
def grasp_answer(answer_id: str, session: SessionDep, settings: SettingsDep) -> JSONResponse:
    """A stored grasp answer with every candidate."""
    return JSONResponse(public(answer_document(stored_answer(session, settings, answer_id))))


def _check_kept(engine: Engine, settings: Settings, answer_id: str) -> None:
    """404 or 410 before a worker is asked to draw an answer that is not kept (a short session of its own: none
    stays open while the worker draws)."""
    with session_scope(engine) as session:
        stored_answer(session, settings, answer_id)


async def _picture(worker: Backend, settings: Settings, engine: Engine, answer_id: str, rank: int,
                   fmt: str) -> FileResponse:
    await run_in_threadpool(_check_kept, engine, settings, answer_id)
    what = AnswerPicture(id=answer_id, rank=rank, format=fmt)  # type: ignore[arg-type]  # "glb" or "png"
    try:
        out = await call_worker(worker, settings, "render", what.model_dump())
        path = settings.home / out["path"]
        if not path.is_file():
            raise FileNotFoundError("the drawn file is gone")
    except Exception:  # the answer may have expired while it was drawn: then 410, not what the worker met
        await run_in_threadpool(_check_kept, engine, settings, answer_id)
        raise
    return FileResponse(path, media_type=MEDIA[fmt], filename=f"grasp-{answer_id[:8]}-{rank}.{fmt}")


@router.get("/grasps/{answer_id}/scene.glb", response_class=FileResponse,
            responses=merge(binary({"model/gltf-binary": "object parts by touch code and hand links, object frame, "
                                    "metres"}, "The candidate's scene"), problems(404, 410, 422, 503, 504)))
async def scene(answer_id: str, settings: SettingsDep, engine: EngineDep, worker: WorkerDep,
                rank: Rank = 0) -> FileResponse:
    """The candidate as a GLB scene: one node per object part (``object/<part>``) and hand link (``hand/<link>``)."""
    return await _picture(worker, settings, engine, answer_id, rank, "glb")


@router.get("/grasps/{answer_id}/render.png", response_class=FileResponse,
            responses=merge(binary({"image/png": "multi-view picture"}, "The candidate's picture"),
                            problems(404, 410, 422, 503, 504)))
async def render(answer_id: str, settings: SettingsDep, engine: EngineDep, worker: WorkerDep,
                 rank: Rank = 0) -> FileResponse:
    """The candidate drawn from several views, the object coloured by touch code."""
    return await _picture(worker, settings, engine, answer_id, rank, "png")
