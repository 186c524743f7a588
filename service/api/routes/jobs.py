"""``/v1/jobs``: long or batched work (several meshes or objects), run by a worker, kept in the store."""

from __future__ import annotations

import uuid
from typing import cast

import sqlalchemy as sa
from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy.engine import Engine
from starlette.datastructures import FormData

from ccfg.kg import store
from ccfg.kg.store.db import session_scope
from ccfg.service.api.deps import EngineDep, SessionDep, SettingsDep, WorkerDep
from ccfg.service.api.dispatch import form_files, form_model, form_schema, form_text, read_body
from ccfg.service.api.openapi import body, merge, problems
from ccfg.service.api.routes.grasps import check_k, public
from ccfg.service.api.schemas import GraspOptionsIn, JobOut, JobRequest, parse
from ccfg.service.api.subjects import discard, item_subject, mesh_subject, object_subject
from ccfg.service.problems import Problem, quoted
from ccfg.service.settings import Settings
from ccfg.service.subjects import GraspSubject, JobSpec, StoredObject
from ccfg.service.types import JsonObject
from ccfg.service.uploads import precheck_points
from ccfg.service.workers.backends import Unavailable

router = APIRouter(tags=["jobs"])

JOB_FORM = {
    "kind": {"type": "string", "enum": ["grasps", "touch_codes"], "default": "grasps"},
    "meshes": {"type": "array", "items": {"type": "string", "format": "binary"},
               "description": "mesh files (OBJ, STL, PLY, GLB, OFF): their touch codes are predicted"},
    "objects": {"type": "array", "items": {"type": "string"}, "description": "stored object keys"},
    "units": {"type": "string", "enum": ["m", "mm", "auto"], "default": "auto"},
    **form_schema(GraspOptionsIn),
}
MAX_ITEMS = 64


def job_out(job: store.Job) -> JsonObject:
    """A job as the API gives it: ``result`` (when done: ``{"items": [answer or null]}``) and, beside it,
    ``item_states`` (``{"state": "done" | "failed", "problem": ...}`` per item, kept in the row's ``result``;
    a job stored before item states were kept has every item done when it is done, none given when failed)."""
    stored = job.result or {}
    answers = stored.get("items") if job.state == "done" else None
    result = None
    if answers is not None:
        result = {"items": [public(doc) if doc is not None and job.kind == "grasps" else doc for doc in answers]}
    states = stored.get("item_states")
    if states is None and answers is not None:  # written before item states: every item was done
        states = [{"state": "done", "problem": None} for _ in answers]
    return {"id": job.id, "kind": job.kind, "state": job.state, "attempts": job.attempts,
            "created_at": job.created_at, "started_at": job.started_at, "finished_at": job.finished_at,
            "items": len(job.request.get("items", [])), "result": result, "item_states": states,
            "problem": job.problem}


async def _form_request(data: FormData, settings: Settings, engine: Engine, subjects: list[GraspSubject]
                        ) -> tuple[str, GraspOptionsIn]:
    """A multipart job: its kind and options; its items appended to ``subjects`` as they are saved."""
    job_kind = form_text(data, "kind", "grasps") or "grasps"
    if job_kind not in store.JOB_KINDS:
        raise Problem(422, f"kind must be one of {', '.join(store.JOB_KINDS)}", "/problems/validation")
    options = form_model(data, GraspOptionsIn)
    check_k(options, settings)
    keys = [v for v in data.getlist("objects") if isinstance(v, str) and v]
    files = form_files(data, "meshes")
    if not 0 < len(keys) + len(files) <= MAX_ITEMS:
        raise Problem(422, f"a job holds 1..{MAX_ITEMS} items (form fields 'objects' and 'meshes')",
                      "/problems/validation")
    with session_scope(engine) as s:
        subjects.extend(object_subject(s, k) for k in keys)
    for f in files:
        subjects.append(await mesh_subject(f, settings, form_text(data, "units")))
    return job_kind, options


async def _request(request: Request, settings: Settings, engine: Engine) -> tuple[str, JobSpec]:
    kind, data = await read_body(request)
    subjects: list[GraspSubject] = []
    try:
        if kind == "json":
            precheck_points(data, settings.max_points)
            req = parse(JobRequest, data)
            check_k(req, settings)
            with session_scope(engine) as s:
                for item in req.items:  # one by one: a later item's 4xx discards the earlier ones' uploads
                    subjects.append(item_subject(s, item, settings))
            job_kind, options = req.kind, cast(GraspOptionsIn, req)
        else:
            job_kind, options = await _form_request(data, settings, engine, subjects)
        if job_kind == "touch_codes" and any(isinstance(s, StoredObject) for s in subjects):
            raise Problem(422, "touch-code jobs take meshes or point clouds, not stored objects (their codes are "
                               "known: GET /v1/objects/{key})", "/problems/validation")
    except BaseException:  # a 4xx, or the client went away: nothing is kept
        discard(settings.home, subjects)
        raise
    return job_kind, JobSpec(items=subjects, options=options.grasp_options(settings.synthesis_steps).to_json())


@router.post("/jobs", status_code=202, response_model=JobOut,
             responses=merge({202: {"description": "queued; poll the Location", "headers": {
                 "Location": {"description": "the job's URL", "schema": {"type": "string"}}}}},
                 problems(400, 404, 413, 415, 422, 503)),
             openapi_extra=body(JobRequest, JOB_FORM, one_of_form=("objects", "meshes")))
async def create_job(request: Request, settings: SettingsDep, engine: EngineDep, worker: WorkerDep) -> JSONResponse:
    """Queue several objects (stored keys, point clouds, touch-code answers or mesh uploads) for grasps with ``k``
    candidates each, or meshes for touch codes. Answers 202 with the job's Location."""
    kind, spec = await _request(request, settings, engine)
    job_id = uuid.uuid4().hex
    try:
        with session_scope(engine) as s:
            job = store.Job(id=job_id, kind=kind, state="queued", request=spec.model_dump(mode="json"), attempts=0)
            s.add(job)
            s.flush()
            out = job_out(job)
    except BaseException:  # not stored (the store went away, the client left): its uploads go too
        discard(settings.home, spec.items)
        raise
    try:
        worker.submit_job(job_id)
    except Unavailable as exc:  # not handed to a worker: not accepted, nothing kept
        with session_scope(engine) as s:
            s.execute(sa.delete(store.Job).where(store.Job.id == job_id))
        discard(settings.home, spec.items)
        raise Problem(503, exc.detail, exc.type, headers={"Retry-After": str(exc.retry_after)},
                      retry_after_s=exc.retry_after) from None
    return JSONResponse(JobOut.model_validate(out).model_dump(mode="json"), status_code=202,
                        headers={"Location": f"/v1/jobs/{job_id}"})


@router.get("/jobs/{job_id}", response_model=JobOut, responses=problems(404))
def get_job(job_id: str, session: SessionDep) -> JsonObject:
    """A job: queued, running, done (one answer per item, ``null`` where the item failed, and ``item_states``
    saying which, with each failed item's problem) or failed (a problem document: it could not run, or every
    item failed)."""
    job = session.get(store.Job, job_id)
    if job is None:
        raise Problem(404, f"no job {quoted(job_id)}", "/problems/not-found")
    return job_out(job)
