"""``/v1/catalog`` and ``/v1/objects``: the stored objects, their labelled parts and meshes."""

from __future__ import annotations

from typing import Annotated

import sqlalchemy as sa
from fastapi import APIRouter, Query, Request
from fastapi.responses import FileResponse
from sqlalchemy.orm import selectinload

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.service.api.deps import SessionDep, SettingsDep, WorkerDep
from ccfg.service.api.dispatch import call_worker
from ccfg.service.api.openapi import binary, merge, problems
from ccfg.service.api.routes.graph import MAX_OFFSET
from ccfg.service.problems import Problem, quoted
from ccfg.service.subjects import ObjectScene
from ccfg.service.types import JsonObject
from ccfg.service.workers.subjects import object_files_missing

router = APIRouter(tags=["catalog"])
FRAME = ("object frame: origin at the bounding-box centre, +z up as the object stands or is held in use; "
         "metres")
PLY_MEDIA, GLB_MEDIA = "application/x-ply", "model/gltf-binary"
PLY_ACCEPT = (PLY_MEDIA, "model/ply", "application/ply", "*/*", "model/*", "application/*")


def _object(o: store.Object, parts: bool) -> dict:
    out: JsonObject = {
        "key": o.key, "category": o.category.name, "source": o.source, "split": o.split,
        "mesh_sha256": o.mesh_sha256, "units": "m", "source_units": o.units, "frame": FRAME,
        "created_at": o.created_at.isoformat(),
        "mesh": {"ply": f"/v1/objects/{o.key}/mesh?format=ply", "glb": f"/v1/objects/{o.key}/mesh?format=glb"},
    }
    if parts:
        out["generator_params"] = o.generator_params
        out["parts"] = [
            {"name": p.part_template.name, "touch_code": p.touch_code, "touch_code_text": tc.to_text(p.touch_code),
             "hand_parts": tc.to_parts(p.touch_code), "face_count": p.face_count, "area_fraction": p.area_fraction}
            for p in sorted(o.parts, key=lambda p: p.part_template.position)
        ]
    return out


@router.get("/catalog/stats")
def stats(session: SessionDep) -> dict:
    """Object counts by split and category; the generated catalog's fingerprint (as checkpoints cite it),
    ``modified`` (the objects present now are not those it describes: admins deleted or added objects) and
    ``digest_now`` (the same digest over the objects present now; equal to the fingerprint's when unmodified)."""
    from ccfg.kg.catalog.build import catalog_stats

    return catalog_stats(session)


@router.get("/objects", responses=problems(422))
def objects(
    session: SessionDep,
    category: str | None = None,
    split: Annotated[str | None, Query(pattern="^(train|test)$")] = None,
    source: Annotated[str | None, Query(pattern="^(catalog|import|upload|scan)$")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=MAX_OFFSET)] = 0,
) -> dict:
    """A page of objects, filtered by category, split and source, in key order."""
    q = sa.select(store.Object).join(store.Category).options(selectinload(store.Object.category))
    if category:
        q = q.where(store.Category.name == category)
    if split:
        q = q.where(store.Object.split == split)
    if source:
        q = q.where(store.Object.source == source)
    total = session.scalar(sa.select(sa.func.count()).select_from(q.subquery()))
    rows = session.scalars(q.order_by(store.Object.key).limit(limit).offset(offset)).all()
    return {"total": total, "limit": limit, "offset": offset, "items": [_object(o, False) for o in rows]}


def _mesh_format(fmt: str | None, accept: str) -> str:
    if fmt:
        return fmt
    types = [t.split(";")[0].strip().lower() for t in accept.split(",") if t.strip()]
    if not types:
        return "ply"
    for t in types:  # the client's order
        if t == GLB_MEDIA:
            return "glb"
        if t in PLY_ACCEPT:
            return "ply"
    raise Problem(406, f"the mesh comes as {PLY_MEDIA} or {GLB_MEDIA}, not {quoted(accept)}",
                  "/problems/not-acceptable")


# declared before the catch-all /objects/{key:path}: keys hold a '/'
@router.get("/objects/{key:path}/mesh", response_class=FileResponse,
            responses=merge(binary({PLY_MEDIA: "binary PLY, metres, face property 'part' (index into the "
                                    "category's parts, named in a header comment)",
                                    GLB_MEDIA: "glTF binary, one node per part coloured by its touch code"},
                                   "The object's mesh"), problems(404, 406, 409, 422, 503, 504)))
async def object_mesh(
    key: str,
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    worker: WorkerDep,
    format: Annotated[str | None, Query(pattern="^(ply|glb)$", description="ply or glb (else by Accept)")] = None,
) -> FileResponse:
    """The object's labelled mesh: PLY as stored, or GLB coloured by touch code (by ``format`` or Accept)."""
    fmt = _mesh_format(format, request.headers.get("accept", ""))
    row = session.execute(sa.select(store.Object.mesh_path).where(store.Object.key == key)).first()
    if row is None:
        raise Problem(404, f"no object {quoted(key)}", "/problems/not-found")
    name = key.replace("/", "_")
    home = settings.home
    if fmt == "ply":
        if not (home / row[0]).is_file():
            exc = object_files_missing(key, "its mesh file is missing")
            raise Problem(exc.status, exc.detail, exc.type, **exc.extra)
        return FileResponse(home / row[0], media_type=PLY_MEDIA, filename=f"{name}.ply")
    out = await call_worker(worker, settings, "render", ObjectScene(key=key).model_dump())
    return FileResponse(home / out["path"], media_type=GLB_MEDIA, filename=f"{name}.glb")


@router.get("/objects/{key:path}", responses=problems(404))
def object_(key: str, session: SessionDep) -> dict:
    """One object with its parts and touch codes."""
    o = session.scalar(sa.select(store.Object).where(store.Object.key == key)
                       .options(selectinload(store.Object.parts).selectinload(store.ObjectPart.part_template)))
    if o is None:
        raise Problem(404, f"no object {quoted(key)}", "/problems/not-found")
    return _object(o, True)
