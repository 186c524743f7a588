"""Request and response models of the API (pydantic; nothing heavy imported here).

The grasp candidates are :class:`ccfg.synthesis.grasp.Grasp` records, the same as ``ccfg grasp --json``
prints: workers serialise them with ``Grasp.to_dict()`` and the OpenAPI document takes their schema from
that model (:mod:`ccfg.service.api.grasp_schema`, imported only when the document is built, so the app starts
without torch).
"""

from __future__ import annotations

import dataclasses
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ccfg.service.api.openapi import ProblemDetail
from ccfg.service.problems import Problem, validation_errors
from ccfg.service.types import JsonObject
from ccfg.synthesis.options import (
    DEFAULT_VERIFY_BUDGET_S,
    MAX_K,
    MAX_MASS_KG,
    MAX_SEED,
    MAX_VERIFY_BUDGET_S,
    GraspOptions,
)

Units = Literal["m", "mm", "auto"]
Kind = Literal["shape", "layout", "grasp_type"]
#: One point or normal: three finite numbers.
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
#: A 16-bit touch code.
Code = Annotated[int, Field(ge=0, le=0xFFFF)]
#: Names a client gives (object keys, category, group and grasp-type names): short text.
Name = Annotated[str, Field(min_length=1, max_length=200)]
#: Fewest points of a point cloud whose touch codes are predicted: the predictor's minimum
#: (``ccfg.models.transfer.predictor.MIN_POINTS``, its encoder's first sampling; a test checks they agree).
MIN_CLOUD_POINTS = 128
#: Fewest points of a touch-code answer given back (the service's check in ``ccfg.service.uploads.parse_points``).
MIN_GIVEN_POINTS = 16
#: Largest ``|support_plane_z|`` (m): a support plane farther from the caller's origin is no physical table.
MAX_SUPPORT_PLANE_Z = 10.0
#: A touch code's text form (``ccfg.kg.touch_code.from_text``): five fingers of three bits, then the palm.
CODE_TEXT = r"^\s*[01]{3},[01]{3},[01]{3},[01]{3},[01]{3},[01]\s*$"


def exactly_one(*fields: str) -> dict[str, Any]:
    """JSON-schema ``oneOf``: exactly one of ``fields`` is given and not null (what a model validator checks)."""
    return {"oneOf": [{"required": [f], "properties": {f: {"not": {"type": "null"}}}} for f in fields]}


class _In(BaseModel):
    # NaN and infinities are refused (Python's json reads them, JSON itself has none)
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def parse(model: type[BaseModel], data: Any) -> Any:
    """``model`` validated from ``data``, or a 422 problem listing the errors."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise Problem(422, "request validation failed", "/problems/validation",
                      errors=validation_errors(exc.errors(), ("body",))) from None


# ------------------------------------------------------------------------------------ inputs


class PointCloud(_In):
    """A point cloud in the caller's frame: at least :data:`MIN_CLOUD_POINTS` points, optional outward normals."""

    points: list[Vec3] = Field(min_length=MIN_CLOUD_POINTS, description="[x, y, z] per point, in `units`")
    normals: list[Vec3] | None = Field(None, min_length=MIN_CLOUD_POINTS,
                                       description="outward unit normal per point, as many as points (estimated "
                                                   "when absent)")
    units: Units = Field("auto", description="m, mm, or auto (guessed from the size and reported)")


#: How the predictor makes codes (``ccfg.models.transfer.predictor.METHODS``); ``None``: the served one.
CodeMethod = Literal["gat", "retrieval", "fused"]


class TouchCodesRequest(PointCloud):
    """``POST /v1/touch-codes`` with a JSON point cloud, and how the codes are made."""

    method: CodeMethod | None = Field(None, description="gat (the paper's transfer over the graph), retrieval "
                                                        "(aligned nearest known objects) or fused; default the "
                                                        "served one")


class TouchCodesGiven(_In):
    """A touch-code answer given back for grasping: points with one code each and the grasp type."""

    points: list[Vec3] = Field(min_length=MIN_GIVEN_POINTS)
    normals: list[Vec3] = Field(min_length=MIN_GIVEN_POINTS, description="outward unit normal per point")
    codes: list[Code] = Field(min_length=MIN_GIVEN_POINTS, json_schema_extra={"contains": {"minimum": 1}},
                              description="16-bit touch code per point, at least one not 0 (a part to grasp by)")
    grasp_type: Name
    units: Literal["m", "mm"] = "m"

    @model_validator(mode="after")
    def _lengths(self) -> TouchCodesGiven:
        if not len(self.points) == len(self.normals) == len(self.codes):
            raise ValueError("points, normals and codes must have the same length")
        if not any(self.codes):
            raise ValueError("no point has a touch code: nothing to grasp by")
        return self


#: The library's defaults (:class:`ccfg.synthesis.options.GraspOptions`): the API's are the same, by construction.
_DEFAULT: JsonObject = {f.name: f.default for f in dataclasses.fields(GraspOptions)}
#: Options a client does not set: the server's ``CCFG_SYNTHESIS_STEPS``, the library's ``success`` and
#: ``candidates`` (evaluations and research); a test fails when a new option is in neither list.
SERVER_OPTIONS = ("steps", "success", "candidates")


class GraspOptionsIn(_In):
    """How many candidates and how they are made: the client's side of
    :class:`ccfg.synthesis.options.GraspOptions` (same names, defaults and limits)."""

    k: int = Field(_DEFAULT["k"], ge=1, le=MAX_K,
                   description="candidates, best first (at most the server's max_candidates)")
    seed: int = Field(_DEFAULT["seed"], ge=0, le=MAX_SEED)
    support_plane_z: float | None = Field(_DEFAULT["support_plane_z"], ge=-MAX_SUPPORT_PLANE_Z,
                                          le=MAX_SUPPORT_PLANE_Z,
                                          description="the object rests on z = this (caller's frame, m)")
    rotation_prior: Literal["default", "prior", "none"] = Field(
        _DEFAULT["rotation_prior"], description="which prior ranks the 24 palm rotations: 'default' (the committed "
                                                "prior for k = 1, the heuristic for k > 1), 'prior' (the committed "
                                                "prior at any k), 'none' (the heuristic); recorded in each grasp's "
                                                "rotation_candidate.source")
    penetration: Literal["estimate", "mesh"] = Field(
        _DEFAULT["penetration"], description="judge each candidate's success flag by the optimiser's penetration "
                                             "estimate, or by the mesh measure as well (a mesh is needed; 0.06-0.65 s "
                                             "per candidate checked)")
    mass_kg: float | None = Field(
        _DEFAULT["mass_kg"], gt=0, le=MAX_MASS_KG,
        description="the object's mass (kg) the holding measure of the success flag uses; default: a stored or "
                    "labelled object's category mass by its size (the ontology's masses), else the grasp type's "
                    "typical mass")
    verify: bool = Field(
        _DEFAULT["verify"], description="check the ranked candidates in simulation before answering (MuJoCo's "
                                        "verify trial on all six gravity axes, in rank order, until one holds or the "
                                        "budget is spent): held ones first, each simulated candidate's `verified` "
                                        "set; needs a mesh (a stored object or a mesh upload)")
    verify_budget_s: float | None = Field(
        _DEFAULT["verify_budget_s"], gt=0, le=MAX_VERIFY_BUDGET_S,
        description=f"the physics check's wall-time budget (s); default: the server's CCFG_VERIFY_BUDGET_S, else "
                    f"{DEFAULT_VERIFY_BUDGET_S:g}")

    def grasp_options(self, steps: tuple[int, int] | None = None) -> GraspOptions:
        """The library's options: these, with the server's optimiser ``steps``."""
        return GraspOptions(**self.model_dump(include=set(GraspOptionsIn.model_fields)), steps=steps)


class JobItem(_In):
    """One object to grasp: exactly one of a stored object, a touch-code answer, or an unlabelled point cloud."""

    model_config = ConfigDict(json_schema_extra=exactly_one("object", "touch_codes", "point_cloud"))

    object: Name | None = Field(None, description="a stored object key, e.g. drill/0000")
    touch_codes: TouchCodesGiven | None = None
    point_cloud: PointCloud | None = Field(None, description="unlabelled: touch codes come from the predictor")

    @model_validator(mode="after")
    def _one(self) -> JobItem:
        if sum(x is not None for x in (self.object, self.touch_codes, self.point_cloud)) != 1:
            raise ValueError("give exactly one of object, touch_codes, point_cloud")
        return self


class GraspRequest(JobItem, GraspOptionsIn):
    """A JSON grasp request: one object (as a job item) and the options."""


class JobRequest(GraspOptionsIn):
    """A JSON job: several objects for grasps (``k`` candidates each) or touch codes."""

    kind: Literal["grasps", "touch_codes"] = "grasps"
    items: list[JobItem] = Field(min_length=1, max_length=64)


class LinkRequest(_In):
    """An explicit similarity between two objects or two categories (exactly one pair, two different ends)."""

    model_config = ConfigDict(json_schema_extra=exactly_one("objects", "categories"))

    kind: Kind
    objects: tuple[Name, Name] | None = Field(None, description="two object keys",
                                              json_schema_extra={"uniqueItems": True})
    categories: tuple[Name, Name] | None = Field(None, description="two category names",
                                                 json_schema_extra={"uniqueItems": True})
    note: str = Field("", max_length=2000)

    @model_validator(mode="after")
    def _one(self) -> LinkRequest:
        if (self.objects is None) == (self.categories is None):
            raise ValueError("give exactly one of objects, categories")
        return self


#: Part, group and grasp-type names of a new category: no whitespace.
Word = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^\S+$")]


class PartIn(_In):
    name: Word
    touch_code: Code | Annotated[str, Field(max_length=32, pattern=CODE_TEXT)] = Field(
        description="integer 0..65535 or text ttt,iii,mmm,rrr,lll,p")
    required: bool = True


#: A category's size bound (m): the ontology's rule, 0.01-1 m.
SizeM = Annotated[float, Field(ge=0.01, le=1.0)]


class CategoryRequest(_In):
    """A new category: parts with touch codes, an existing grasp type, existing or new groups."""

    name: str = Field(min_length=1, max_length=64, pattern=r"^[a-z0-9_\-]+$")
    parent: str = Field("other", min_length=1, max_length=64)
    split: Literal["seen", "unseen"] = "unseen"
    grasp_type: Word
    shape_group: Annotated[str, Field(min_length=1, max_length=64)]
    layout_group: Annotated[str, Field(min_length=1, max_length=64)]
    shape_description: str | None = Field(None, max_length=2000, description="makes a new shape group of this name")
    layout_description: str | None = Field(None, max_length=2000,
                                           description="makes a new layout group of this name")
    size_m: tuple[SizeM, SizeM] = Field(description="range [low, high] of the longest extent, metres (low < high)")
    parts: list[PartIn] = Field(min_length=2, max_length=32)


# ------------------------------------------------------------------------------------ outputs


class Page(BaseModel):
    total: int
    limit: int
    offset: int


class PartOut(BaseModel):
    name: str
    required: bool
    touch_code: int
    touch_code_text: str
    hand_parts: list[str]


class CategoryOut(BaseModel):
    name: str
    parent: str
    split: str
    origin: str = Field(description="ontology (the packaged file) or api (made by an admin)")
    grasp_type: str
    shape_group: str
    layout_group: str
    size_m: list[float]
    parts: list[PartOut]


class GroupOut(BaseModel):
    kind: str
    name: str
    description: str
    categories: list[str]


class FingerGroupOut(BaseModel):
    fingers: list[str]
    action: str


class GraspTypeOut(BaseModel):
    name: str
    opposition: str
    summary: str
    finger_groups: list[FingerGroupOut]
    categories: list[str]
    pregrasp_picture: str = Field(description="URL of the pre-grasp picture (PNG)")


class LinkOut(BaseModel):
    id: int
    kind: str
    objects: list[str] | None
    categories: list[str] | None
    note: str
    created_at: str


class LinkPage(Page):
    items: list[LinkOut]


class NeighbourOut(BaseModel):
    key: str
    category: str
    kinds: list[str] = Field(description="relation kinds joining it to the object")
    link: bool = Field(description="an admin link joins them (object or category link)")
    source: str


class NeighboursOut(BaseModel):
    key: str
    category: str
    kinds: list[str]
    kg_version: int
    neighbours: list[NeighbourOut]
    total: int


class ChangeOut(BaseModel):
    version: int
    reason: str
    created_at: str


class ChangePage(Page):
    kg_version: int
    items: list[ChangeOut]


class ItemState(BaseModel):
    """How one item of a job ended: ``done`` (its answer is ``result.items[i]``) or ``failed`` (that is null)."""

    state: Literal["done", "failed"]
    problem: ProblemDetail | None = Field(None, description="when failed: what went wrong with this item")


class JobOut(BaseModel):
    id: str
    kind: str
    state: Literal["queued", "running", "done", "failed"]
    attempts: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    items: int
    result: JsonObject | None = Field(None, description="when done: {items: [answer per item, null for an item "
                                                        "that failed]}")
    problem: ProblemDetail | None = Field(None, description="when failed: what went wrong (the job could not run)")
    item_states: list[ItemState] | None = Field(None, description="when done: per item (same index as "
                                                                  "result.items), done or failed with its problem")


class AdminObjectOut(BaseModel):
    key: str
    category: str
    split: str
    kg_version: int
    encoded: bool = Field(description="the touch-code model encoded it (false while the model is not ready)")
    faces: int
    parts: dict[str, int] = Field(description="faces per part")


class Deleted(BaseModel):
    deleted: str
    kg_version: int


class ReadyOut(BaseModel):
    status: str
    checks: JsonObject
