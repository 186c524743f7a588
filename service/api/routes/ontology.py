"""``/v1/ontology``, ``/v1/categories``, ``/v1/groups``, ``/v1/grasp-types``: the grasp ontology as stored.

Read from the store (the packaged file's categories plus those an admin made through the API), cached
per knowledge-graph version.
"""

from __future__ import annotations

from typing import Annotated

import sqlalchemy as sa
from fastapi import APIRouter, Query
from fastapi.responses import FileResponse

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.kg.ontology import Ontology
from ccfg.kg.ontology.doc import summary_json
from ccfg.service.api.deps import OntologyDep, SessionDep, SettingsDep, WorkerDep
from ccfg.service.api.dispatch import call_worker
from ccfg.service.api.openapi import binary, merge, problems
from ccfg.service.api.schemas import CategoryOut, GraspTypeOut, GroupOut
from ccfg.service.problems import Problem, quoted
from ccfg.service.subjects import PregraspPicture

router = APIRouter(tags=["ontology"])
KindQuery = Annotated[str | None, Query(pattern="^(shape|layout|grasp_type)$",
                                        description="shape, layout or grasp_type")]


def category_out(onto: Ontology, name: str, origin: str = "ontology") -> dict:
    c = onto.categories[name]
    return {
        "name": c.name, "parent": c.parent, "split": c.split, "origin": origin, "grasp_type": c.grasp_type,
        "shape_group": c.shape, "layout_group": c.layout, "size_m": list(c.size_m),
        "parts": [
            {"name": p.name, "required": p.required, "touch_code": p.touch_code, "touch_code_text": p.touch_text,
             "hand_parts": tc.to_parts(p.touch_code)}
            for p in c.parts
        ],
    }


def _origins(session: SessionDep) -> dict[str, str]:
    return dict(session.execute(sa.select(store.Category.name, store.Category.origin)).all())


@router.get("/ontology")
def ontology(onto: OntologyDep) -> dict:
    """Counts, grasp types and the members of every similarity group."""
    out = summary_json(onto)
    out["grasp_type_details"] = {
        g.name: {"opposition": g.opposition, "summary": g.summary,
                 "finger_groups": [{"fingers": list(fg.fingers), "action": fg.action} for fg in g.finger_groups]}
        for g in onto.grasp_types.values()
    }
    out["touch_code_bits"] = list(tc.HAND_PARTS)
    return out


@router.get("/categories", response_model=list[CategoryOut])
def categories(onto: OntologyDep, session: SessionDep) -> list[dict]:
    """Every category with its groups, split, origin and parts (touch codes as integers and text)."""
    origins = _origins(session)
    return [category_out(onto, n, origins.get(n, "ontology")) for n in onto.categories]


@router.get("/categories/{name}", response_model=CategoryOut, responses=problems(404))
def category(name: str, onto: OntologyDep, session: SessionDep) -> dict:
    """One category."""
    if name not in onto.categories:
        raise Problem(404, f"no category {quoted(name)}", "/problems/not-found")
    return category_out(onto, name, _origins(session).get(name, "ontology"))


@router.get("/groups", response_model=list[GroupOut], responses=problems(422))
def groups(onto: OntologyDep, kind: KindQuery = None) -> list[dict]:
    """Similarity groups (all kinds, or one) with their member categories."""
    kinds = [kind] if kind else list(onto.groups)
    return [{"kind": k, "name": g, "description": d, "categories": onto.members(k, g)}
            for k in kinds for g, d in onto.groups[k].items()]


def _grasp_type(onto: Ontology, name: str) -> dict:
    g = onto.grasp_types[name]
    return {"name": g.name, "opposition": g.opposition, "summary": g.summary,
            "finger_groups": [{"fingers": list(fg.fingers), "action": fg.action} for fg in g.finger_groups],
            "categories": onto.members("grasp_type", g.name),
            "pregrasp_picture": f"/v1/grasp-types/{g.name}/pregrasp.png"}


@router.get("/grasp-types", response_model=list[GraspTypeOut])
def grasp_types(onto: OntologyDep) -> list[dict]:
    """The nine functional grasp types."""
    return [_grasp_type(onto, n) for n in onto.grasp_types]


@router.get("/grasp-types/{name}", response_model=GraspTypeOut, responses=problems(404))
def grasp_type(name: str, onto: OntologyDep) -> dict:
    """One grasp type: opposition, finger groups, member categories and the URL of its pre-grasp picture."""
    if name not in onto.grasp_types:
        raise Problem(404, f"no grasp type {quoted(name)}", "/problems/not-found")
    return _grasp_type(onto, name)


@router.get("/grasp-types/{name}/pregrasp.png", response_class=FileResponse,
            responses=merge(binary({"image/png": "palm and side view"}, "The pre-grasp of the grasp type"),
                            problems(404, 503, 504)))
async def pregrasp_picture(name: str, settings: SettingsDep, worker: WorkerDep) -> FileResponse:
    """The hand in the grasp type's pre-grasp, fingers coloured by finger group (drawn once by a worker)."""
    out = await call_worker(worker, settings, "render", PregraspPicture(grasp_type=name).model_dump())
    return FileResponse(settings.home / out["path"], media_type="image/png")
