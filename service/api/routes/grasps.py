"""``/v1/grasps``: ranked functional Shadow-hand grasps of a mesh, a stored object or a touch-code answer.

Each answer is stored with its candidates under an ``id`` (``GET /v1/grasps/{id}``), with a GLB scene
and a PNG picture per candidate (drawn once, on first request, by a worker).
"""

from __future__ import annotations

import time
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import FileResponse, JSONResponse

from ccfg.kg import store
from ccfg.kg.store.db import session_scope
from ccfg.service.api.deps import SessionDep
from ccfg.service.api.dispatch import call_worker, form_files, form_float, form_int, form_json, form_text, read_body
from ccfg.service.api.openapi import binary, body, json_answer, merge, problems
from ccfg.service.api.schemas import MAX_SEED, GraspOptions, GraspRequest, JobItem, parse
from ccfg.service.api.subjects import discard, item_subject, mesh_subject
from ccfg.service.problems import Problem, quoted
from ccfg.service.uploads import precheck_points
from ccfg.service.workers.tasks import answer_document

router = APIRouter(tags=["grasps"])

GRASP_FORM = {
    "mesh": {"type": "string", "format": "binary", "description": "OBJ, STL, PLY, GLB or OFF"},
    "category": {"type": "string", "description": "the mesh's category, when it comes with part labels (a PLY "
                                                  "face property 'part', or 'labels'); else codes are predicted"},
    "labels": {"type": "string", "description": 'JSON {"face_labels": [...]} or {"vertex_labels": [...]}'},
    "units": {"type": "string", "enum": ["m", "mm", "auto"], "default": "auto"},
    "format": {"type": "string", "enum": ["ply", "obj", "stl", "glb", "off"]},
    "k": {"type": "integer", "default": 1, "minimum": 1, "description": "at most the server's max_candidates"},
    "seed": {"type": "integer", "default": 0, "minimum": 0, "maximum": MAX_SEED},
    "support_plane_z": {"type": "number", "description": "a finite number (caller's frame, m)"},
    "rotation_prior": {"type": "string", "enum": ["default", "none"], "default": "default"},
    "penetration": {"type": "string", "enum": ["estimate", "mesh"], "default": "estimate"},
    "mass_kg": {"type": "number", "exclusiveMinimum": 0, "maximum": 50,
                "description": "the object's mass (kg) for the holding measure of the success flag"},
}
Rank = Annotated[int, Query(ge=0, description="candidate rank (0: the best)")]


def links(answer_id: str, rank: int = 0) -> dict[str, str]:
    base = f"/v1/grasps/{answer_id}"
    return {"self": base, "scene": f"{base}/scene.glb?rank={rank}", "render": f"{base}/render.png?rank={rank}"}


def public(doc: dict[str, Any]) -> dict[str, Any]:
    """An answer as the API gives it (the mesh path under CCFG_HOME stays inside)."""
    out = dict(doc)
    out["object"] = {k: v for k, v in doc["object"].items() if k != "mesh_path"}
    out["links"] = links(doc["id"])
    return out


async def options_and_subject(request: Request) -> tuple[dict[str, Any], dict[str, Any]]:
    settings = request.app.state.settings
    kind, data = await read_body(request)
    if kind == "json":
        precheck_points(data, settings.max_points)
        req = parse(GraspRequest, data)
        item = JobItem(object=req.object, touch_codes=req.touch_codes, point_cloud=req.point_cloud)
        with session_scope(request.app.state.engine) as session:
            subject = item_subject(session, item, settings)
        options = GraspOptions.model_validate(req.model_dump(include=set(GraspOptions.model_fields))).model_dump()
    else:
        files = form_files(data, "mesh")
        if len(files) != 1:
            raise Problem(422, "send one mesh file in the form field 'mesh'", "/problems/validation")
        options = parse(GraspOptions, {"k": form_int(data, "k", 1), "seed": form_int(data, "seed", 0),
                                       "support_plane_z": form_float(data, "support_plane_z"),
                                       "rotation_prior": form_text(data, "rotation_prior", "default"),
                                       "penetration": form_text(data, "penetration", "estimate"),
                                       "mass_kg": form_float(data, "mass_kg")}).model_dump()
        category = form_text(data, "category") or None
        labels = form_json(data, "labels")
        categories = None
        if category is not None:
            with session_scope(request.app.state.engine) as session:
                categories = request.app.state.ontology.get(session).categories
        subject = await mesh_subject(files[0], settings, form_text(data, "units"), form_text(data, "format"),
                                     category, labels, categories)
    if options["k"] > settings.max_candidates:
        discard(settings.home, [subject])
        raise Problem(422, f"k must be at most {settings.max_candidates}", "/problems/validation")
    return options, subject


@router.post("/grasps", status_code=201,
             responses=merge(json_answer("GraspAnswerOut", "The answer, stored under its id", 201),
                             problems(400, 404, 413, 415, 422, 503, 504)),
             openapi_extra=body(GraspRequest, GRASP_FORM, ("mesh",)))
async def create_grasps(request: Request) -> JSONResponse:
    """Ranked grasp candidates (``k``) for a stored ``object``, a ``touch_codes`` answer, a JSON ``point_cloud``
    or a mesh upload (multipart: with ``category`` and part labels its codes are the ontology's; without, the
    predictor's). Every candidate is the ``ccfg grasp --json`` record."""
    t0 = time.perf_counter()
    options, subject = await options_and_subject(request)
    try:
        doc = await call_worker(request, "grasps", {**options, "subject": subject})
    finally:
        discard(request.app.state.settings.home, [subject])
    doc["timings"]["request_total"] = time.perf_counter() - t0
    out = public(doc)
    return JSONResponse(out, status_code=201, headers={"Location": out["links"]["self"]})


@router.get("/grasps/{answer_id}", responses=merge(json_answer("GraspAnswerOut", "A stored answer"), problems(404)))
def grasp_answer(answer_id: str, session: SessionDep) -> JSONResponse:
    """A stored grasp answer with every candidate."""
    row = session.get(store.GraspAnswer, answer_id)
    if row is None:
        raise Problem(404, f"no grasp answer {quoted(answer_id)}", "/problems/not-found")
    return JSONResponse(public(answer_document(row)))


async def _picture(request: Request, answer_id: str, rank: int, fmt: str, media: str) -> FileResponse:
    out = await call_worker(request, "render", {"what": "answer", "id": answer_id, "rank": rank, "format": fmt})
    return FileResponse(request.app.state.settings.home / out["path"], media_type=media,
                        filename=f"grasp-{answer_id[:8]}-{rank}.{fmt}")


@router.get("/grasps/{answer_id}/scene.glb", response_class=FileResponse,
            responses=merge(binary({"model/gltf-binary": "object parts by touch code and hand links, object frame, "
                                    "metres"}, "The candidate's scene"), problems(404, 422, 503, 504)))
async def scene(answer_id: str, request: Request, rank: Rank = 0) -> FileResponse:
    """The candidate as a GLB scene: one node per object part (``object/<part>``) and hand link (``hand/<link>``)."""
    return await _picture(request, answer_id, rank, "glb", "model/gltf-binary")


@router.get("/grasps/{answer_id}/render.png", response_class=FileResponse,
            responses=merge(binary({"image/png": "multi-view picture"}, "The candidate's picture"),
                            problems(404, 422, 503, 504)))
async def render(answer_id: str, request: Request, rank: Rank = 0) -> FileResponse:
    """The candidate drawn from several views, the object coloured by touch code."""
    return await _picture(request, answer_id, rank, "png", "image/png")
