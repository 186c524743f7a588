"""``/v1/admin``: edits of the knowledge graph that act at the next request (API key required).

Every write is one transaction recorded in the change log (``GET /v1/changes``); the worker follows the
new knowledge-graph version at its next task, and an added object is encoded at once so that the next
touch-code request can attach to it, without retraining or restart.
"""

from __future__ import annotations

import logging
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Path, Request
from fastapi.responses import JSONResponse
from sqlalchemy import exc as sa_exc
from starlette.concurrency import run_in_threadpool

from ccfg.kg import store
from ccfg.kg.store import edits
from ccfg.kg.store.db import session_scope
from ccfg.service.api.deps import AdminDep, EngineDep, OntologyCacheDep, OntologyDep, SettingsDep, WorkerDep
from ccfg.service.api.dispatch import call_worker, form_files, form_json, form_text, read_body, refuse_unknown
from ccfg.service.api.openapi import body, merge, problems
from ccfg.service.api.routes.ontology import category_out
from ccfg.service.api.schemas import AdminObjectOut, CategoryOut, CategoryRequest, Deleted, LinkOut, LinkRequest, parse
from ccfg.service.problems import Problem, clip, quoted
from ccfg.service.settings import Settings
from ccfg.service.subjects import EncodeTask
from ccfg.service.types import JsonObject
from ccfg.service.uploads import check_size, labels_for, mesh_format, parse_mesh, upload_name
from ccfg.service.workers.backends import Backend

log = logging.getLogger(__name__)
router = APIRouter(prefix="/admin", tags=["admin"], dependencies=[AdminDep])
AUTH = problems(401, 403)

OBJECT_FORM = {
    "mesh": {"type": "string", "format": "binary", "description": "OBJ, STL, PLY, GLB or OFF"},
    "category": {"type": "string"},
    "labels": {"type": "string", "contentMediaType": "application/json",
               "description": 'JSON {"face_labels": [part per face]} or {"vertex_labels": [part per vertex]}; a PLY '
                              'may carry a face property "part" instead'},
    "units": {"type": "string", "enum": ["m", "mm"], "default": "m"},
    "split": {"type": "string", "enum": ["train", "test"], "default": "train",
              "description": "train: a known object the predictor transfers from"},
    "format": {"type": "string", "enum": ["ply", "obj", "stl", "glb", "off"]},
}


def _edit_problem(exc: edits.EditError) -> Problem:
    if isinstance(exc, edits.NotFoundError):
        return Problem(404, clip(exc, 300), "/problems/not-found")
    if isinstance(exc, edits.ConflictError):
        return Problem(409, clip(exc, 300), "/problems/conflict")
    return Problem(422, clip(exc, 500), "/problems/invalid-input")


async def _encode(worker: Backend, settings: Settings, object_id: int) -> bool:
    """Have the worker encode the new object (its embeddings cached); ``False`` when the model is not ready."""
    try:
        out = await call_worker(worker, settings, "encode_object", EncodeTask(object_id=object_id).model_dump())
    except Problem as exc:
        log.warning("object %s stored but not encoded: %s", object_id, exc.detail)
        return False
    return bool(out.get("encoded"))


@router.post("/objects", status_code=201, response_model=AdminObjectOut,
             responses=merge(AUTH, problems(400, 409, 413, 415, 422)),
             openapi_extra=body(None, OBJECT_FORM, ("mesh", "category")))
async def add_object(request: Request, onto: OntologyDep, settings: SettingsDep, engine: EngineDep,
                     worker: WorkerDep) -> JSONResponse:
    """Add a labelled object (checked like ``ccfg catalog import``), stored, encoded, the graph version bumped."""
    kind, data = await read_body(request)
    if kind != "form":
        raise Problem(415, "send multipart/form-data: mesh, category, labels, units",
                      "/problems/unsupported-media-type")
    refuse_unknown(data, OBJECT_FORM)
    files = form_files(data, "mesh")
    category = form_text(data, "category")
    if len(files) != 1 or not category:
        raise Problem(422, "send one mesh file in 'mesh' and its 'category'", "/problems/validation")
    if category not in onto.categories:
        raise Problem(422, f"unknown category {quoted(category)}", "/problems/invalid-input")
    units = form_text(data, "units", "m") or "m"
    split = form_text(data, "split", "train") or "train"
    if units not in ("m", "mm") or split not in store.OBJECT_SPLITS:
        raise Problem(422, f"units must be m or mm and split train or test, got {quoted(units, 20)} and "
                           f"{quoted(split, 20)}", "/problems/validation")
    upload = files[0]
    name = upload_name(upload.filename)
    fmt = mesh_format(name, upload.content_type, form_text(data, "format"))
    raw = await upload.read(settings.max_upload_bytes + 1)
    check_size(len(raw), settings.max_upload_bytes, "bytes")
    parsed = await run_in_threadpool(parse_mesh, raw, name, fmt, settings)
    cat = onto.categories[category]
    labels = labels_for(parsed, cat, form_json(data, "labels"), onto.categories)
    try:
        item = await run_in_threadpool(edits.check_labelled, name, parsed.vertices, parsed.faces, labels, cat, units)
    except edits.EditError as exc:
        raise Problem(422, clip(exc, 500), "/problems/invalid-labels") from None
    try:  # all or nothing: no row and no file is left when this fails (kg.store.edits.store_object)
        key, object_id, version = await run_in_threadpool(edits.store_object, engine, settings.home, item,
                                                          split)
    except edits.EditError as exc:
        raise _edit_problem(exc) from None
    except sa_exc.IntegrityError:
        raise Problem(409, f"{clip(name)}: an object of this mesh was stored at the same time",
                      "/problems/conflict") from None
    encoded = await _encode(worker, settings, object_id)
    counts = np.bincount(item.mesh.face_part, minlength=len(cat.part_names))
    out = {"key": key, "category": category, "split": split, "kg_version": version, "encoded": encoded,
           "faces": int(len(item.mesh.face_part)),
           "parts": {n: int(c) for n, c in zip(cat.part_names, counts) if c}}
    return JSONResponse(out, status_code=201, headers={"Location": f"/v1/objects/{key}"})


@router.delete("/objects/{key:path}", response_model=Deleted, responses=merge(AUTH, problems(404)))
def delete_object(key: str, settings: SettingsDep, engine: EngineDep) -> JsonObject:
    """Delete an object (its parts, links and cached embeddings go with it); the graph version is bumped."""
    try:  # one DELETE decides: of parallel deletes one is 200, the others 404 (kg.store.edits.remove_object)
        version = edits.remove_object(engine, settings.home, key)
    except edits.EditError as exc:
        raise _edit_problem(exc) from None
    return {"deleted": key, "kg_version": version}


@router.post("/similarity-links", status_code=201, response_model=LinkOut,
             responses=merge(AUTH, problems(400, 404, 409, 415, 422)), openapi_extra=body(LinkRequest))
async def add_link(request: Request, engine: EngineDep) -> JSONResponse:
    """Add an object-object or category-category similarity of kind shape, layout or grasp_type."""
    _, data = await read_body(request, form=False)
    req = parse(LinkRequest, data)
    ends = edits.LinkEnds(objects=tuple(req.objects) if req.objects else None,
                          categories=tuple(req.categories) if req.categories else None)

    def write() -> JsonObject:
        with session_scope(engine) as s:
            row = edits.add_link(s, req.kind, ends, req.note)
            return edits.link_record(s, row)

    try:
        out = await run_in_threadpool(write)
    except edits.EditError as exc:
        raise _edit_problem(exc) from None
    return JSONResponse(out, status_code=201, headers={"Location": f"/v1/similarity-links?kind={req.kind}"})


@router.delete("/similarity-links/{link_id}", response_model=Deleted, responses=merge(AUTH, problems(404, 422)))
def delete_link(link_id: Annotated[int, Path(ge=1, le=2**63 - 1)], engine: EngineDep) -> JsonObject:
    """Delete a similarity link; the graph version is bumped."""
    try:
        with session_scope(engine) as s:
            version = edits.delete_link(s, link_id)
    except edits.EditError as exc:
        raise _edit_problem(exc) from None
    return {"deleted": str(link_id), "kg_version": version}


@router.post("/categories", status_code=201, response_model=CategoryOut,
             responses=merge(AUTH, problems(400, 409, 415, 422)), openapi_extra=body(CategoryRequest))
async def add_category(request: Request, engine: EngineDep, cache: OntologyCacheDep) -> JSONResponse:
    """Add a category (origin ``api``: ``ccfg up``'s ontology sync leaves it alone) with parts, touch codes,
    an existing grasp type and existing or new shape and layout groups."""
    _, data = await read_body(request, form=False)
    req = parse(CategoryRequest, data)
    spec = edits.CategorySpec(
        name=req.name, parent=req.parent, grasp_type=req.grasp_type, shape_group=req.shape_group,
        layout_group=req.layout_group, size_m=req.size_m, split=req.split,
        parts=tuple(edits.PartSpec(p.name, p.touch_code, p.required) for p in req.parts),
        shape_description=req.shape_description, layout_description=req.layout_description)

    def write() -> JsonObject:
        with session_scope(engine) as s:
            edits.add_category(s, spec, cache.get(s))
        with session_scope(engine) as s:
            return category_out(cache.get(s), req.name, "api")

    try:
        out = await run_in_threadpool(write)
    except edits.EditError as exc:
        raise _edit_problem(exc) from None
    except sa_exc.IntegrityError:
        raise Problem(409, f"category {req.name!r} was made at the same time", "/problems/conflict") from None
    return JSONResponse(out, status_code=201, headers={"Location": f"/v1/categories/{req.name}"})
