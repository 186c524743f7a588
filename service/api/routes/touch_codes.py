"""``POST /v1/touch-codes``: per-point touch codes of an object nobody labelled, from the predictor."""

from __future__ import annotations

import time
from typing import Any, cast, get_args

from fastapi import APIRouter, Request

from ccfg.service.api.deps import SettingsDep, WorkerDep
from ccfg.service.api.dispatch import call_worker, form_files, form_text, read_body, refuse_unknown
from ccfg.service.api.openapi import body, merge, problems
from ccfg.service.api.schemas import CodeMethod, TouchCodesRequest, parse
from ccfg.service.api.subjects import discard, mesh_subject, points_subject
from ccfg.service.problems import Problem
from ccfg.service.settings import Settings
from ccfg.service.subjects import CodeTask, MeshUpload, PointsUpload
from ccfg.service.types import JsonObject
from ccfg.service.uploads import check_size, precheck_points

router = APIRouter(tags=["touch codes"])
METHODS: tuple[str, ...] = get_args(CodeMethod)

MESH_FORM = {
    "mesh": {"type": "string", "format": "binary", "description": "OBJ, STL, PLY, GLB or OFF"},
    "units": {"type": "string", "enum": ["m", "mm", "auto"], "default": "auto"},
    "format": {"type": "string", "enum": ["ply", "obj", "stl", "glb", "off"],
               "description": "mesh format, when the file name and content type do not tell"},
    "method": {"type": "string", "enum": list(METHODS),
               "description": "how the codes are made (default the served one)"},
}
ANSWER: dict[int | str, JsonObject] = {200: {
    "description": "per-point touch codes, parts with one code each, predicted groups with probabilities, the "
                   "explanation (contributing known objects and relation kinds), timings, model and graph versions "
                   "(the predictor's TouchCodeResult, plus 'input': name, units and how they were told)",
    "content": {"application/json": {"schema": {"type": "object", "additionalProperties": True}}}}}


async def subject_of(request: Request, settings: Settings) -> tuple[MeshUpload | PointsUpload, CodeMethod | None]:
    """The object of a touch-code request (a mesh upload or a JSON point cloud) and the method asked for."""
    kind, data = await read_body(request)
    if kind == "json":
        precheck_points(data, settings.max_points)
        pc = parse(TouchCodesRequest, data)
        check_size(len(pc.points), settings.max_points, "points")
        return points_subject(pc, settings), pc.method
    refuse_unknown(data, MESH_FORM)
    method = form_text(data, "method")
    if method is not None and method not in METHODS:
        raise Problem(422, f"method must be one of {', '.join(METHODS)}, got {method!r}", "/problems/validation")
    files = form_files(data, "mesh")
    if len(files) != 1:
        raise Problem(422, "send one mesh file in the form field 'mesh'", "/problems/validation")
    subject = await mesh_subject(files[0], settings, form_text(data, "units"), form_text(data, "format"))
    assert isinstance(subject, MeshUpload)  # no labelling: an unlabelled mesh
    return subject, cast(CodeMethod, method)


@router.post("/touch-codes", responses=merge(ANSWER, problems(400, 413, 415, 422, 503, 504)),
             openapi_extra=body(TouchCodesRequest, MESH_FORM, ("mesh",)))
async def touch_codes(request: Request, settings: SettingsDep, worker: WorkerDep) -> Any:
    """Touch codes of a mesh (multipart ``mesh``; units m or mm, declared or guessed from the size) or of a JSON
    point cloud. 503 "model not ready" while the touch-code model is not loaded."""
    t0 = time.perf_counter()
    subject, method = await subject_of(request, settings)
    try:
        answer = await call_worker(worker, settings, "touch_codes",
                                   CodeTask(subject=subject, method=method).model_dump(mode="json"))
    finally:
        discard(settings.home, [subject])
    answer.setdefault("timings", {})["request_total"] = time.perf_counter() - t0
    return answer
