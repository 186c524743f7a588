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
from ccfg.synthesis.options import MAX_K, MAX_MASS_KG, MAX_SEED, GraspOptions

Units = Literal["m", "mm", "auto"]
Kind = Literal["shape", "layout", "grasp_type"]
#: One point or normal: three finite numbers.
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
#: A 16-bit touch code.
Code = Annotated[int, Field(ge=0, le=0xFFFF)]
#: Names a client gives (object keys, category, group and grasp-type names): short text.
Name = Annotated[str, Field(min_length=1, max_length=200)]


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
    """A point cloud in the caller's frame: at least 16 points, optional outward normals."""

    points: list[Vec3] = Field(min_length=16, description="[x, y, z] per point, in `units`")
    normals: list[Vec3] | None = Field(None, description="outward unit normal per point (estimated when absent)")
    units: Units = Field("auto", description="m, mm, or auto (guessed from the size and reported)")


class TouchCodesGiven(_In):
    """A touch-code answer given back for grasping: points with one code each and the grasp type."""

    points: list[Vec3] = Field(min_length=16)
    normals: list[Vec3]
    codes: list[Code] = Field(description="16-bit touch code per point")
    grasp_type: Name
    units: Literal["m", "mm"] = "m"

    @model_validator(mode="after")
    def _lengths(self) -> TouchCodesGiven:
        if not len(self.points) == len(self.normals) == len(self.codes):
            raise ValueError("points, normals and codes must have the same length")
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
    support_plane_z: float | None = Field(_DEFAULT["support_plane_z"],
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

    def grasp_options(self, steps: tuple[int, int] | None = None) -> GraspOptions:
        """The library's options: these, with the server's optimiser ``steps``."""
        return GraspOptions(**self.model_dump(include=set(GraspOptionsIn.model_fields)), steps=steps)


class JobItem(_In):
    """One object to grasp: exactly one of a stored object, a touch-code answer, or an unlabelled point cloud."""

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
    """An explicit similarity between two objects or two categories (exactly one pair)."""

    kind: Kind
    objects: tuple[Name, Name] | None = Field(None, description="two object keys")
    categories: tuple[Name, Name] | None = Field(None, description="two category names")
    note: str = Field("", max_length=2000)

    @model_validator(mode="after")
    def _one(self) -> LinkRequest:
        if (self.objects is None) == (self.categories is None):
            raise ValueError("give exactly one of objects, categories")
        return self


class PartIn(_In):
    name: str = Field(min_length=1, max_length=64)
    touch_code: Code | Annotated[str, Field(max_length=32)] = Field(
        description="integer 0..65535 or text ttt,iii,mmm,rrr,lll,p")
    required: bool = True


class CategoryRequest(_In):
    """A new category: parts with touch codes, an existing grasp type, existing or new groups."""

    name: str = Field(min_length=1, max_length=64, pattern=r"^[a-z0-9_\-]+$")
    parent: str = Field("other", min_length=1, max_length=64)
    split: Literal["seen", "unseen"] = "unseen"
    grasp_type: Annotated[str, Field(max_length=64)]
    shape_group: Annotated[str, Field(max_length=64)]
    layout_group: Annotated[str, Field(max_length=64)]
    shape_description: str | None = Field(None, max_length=2000, description="makes a new shape group of this name")
    layout_description: str | None = Field(None, max_length=2000,
                                           description="makes a new layout group of this name")
    size_m: tuple[float, float] = Field(description="range of the longest extent, metres")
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


class JobOut(BaseModel):
    id: str
    kind: str
    state: Literal["queued", "running", "done", "failed"]
    attempts: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    items: int
    result: JsonObject | None = Field(None, description="when done: {items: [answer per item]}")
    problem: ProblemDetail | None = Field(None, description="when failed: what went wrong")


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
