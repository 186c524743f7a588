"""``/v1/ontology`` and ``/v1/categories``: the grasp ontology as stored."""

from __future__ import annotations

from fastapi import APIRouter

from ccfg.kg import touch_code as tc
from ccfg.kg.ontology import default_ontology
from ccfg.kg.ontology.doc import summary_json
from ccfg.service.problems import Problem

router = APIRouter(tags=["ontology"])


def _category(name: str) -> dict:
    c = default_ontology().categories[name]
    return {
        "name": c.name, "parent": c.parent, "split": c.split, "grasp_type": c.grasp_type,
        "shape_group": c.shape, "layout_group": c.layout, "size_m": list(c.size_m),
        "parts": [
            {"name": p.name, "required": p.required, "touch_code": p.touch_code, "touch_code_text": p.touch_text,
             "hand_parts": tc.to_parts(p.touch_code)}
            for p in c.parts
        ],
    }


@router.get("/ontology")
def ontology() -> dict:
    """Counts, grasp types and the members of every similarity group."""
    onto = default_ontology()
    out = summary_json(onto)
    out["grasp_type_details"] = {
        g.name: {"opposition": g.opposition, "summary": g.summary,
                 "finger_groups": [{"fingers": list(fg.fingers), "action": fg.action} for fg in g.finger_groups]}
        for g in onto.grasp_types.values()
    }
    out["touch_code_bits"] = list(tc.HAND_PARTS)
    return out


@router.get("/categories")
def categories() -> list[dict]:
    """Every category with its groups, split and parts (touch codes as integers and text)."""
    return [_category(n) for n in default_ontology().categories]


@router.get("/categories/{name}")
def category(name: str) -> dict:
    """One category."""
    if name not in default_ontology().categories:
        raise Problem(404, f"no category {name!r}", "/problems/not-found")
    return _category(name)
