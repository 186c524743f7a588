"""Response models that hold :class:`~ccfg.synthesis.grasp.Grasp` records (this imports torch).

Imported by workers and when the OpenAPI document is built, never at app start-up: the API passes the
workers' ``Grasp.to_dict()`` output through unchanged, so there is one schema and one serialiser.
"""

from __future__ import annotations

from pydantic import BaseModel, Field

from ccfg.service.types import JsonObject
from ccfg.synthesis.grasp import Grasp


class GraspSubjectOut(BaseModel):
    """What was grasped."""

    name: str | None = Field(description="object key or upload name")
    object: str | None = Field(None, description="the stored object's key, when it was one")
    category: str | None = Field(description="category (null when touch codes were predicted or given)")
    grasp_type: str
    units_in: str = Field(description="the units the input came in (answers are in metres)")
    part_names: list[str] | None = None
    touch_codes: list[int] | None = Field(None, description="one per part")
    frame: str
    prediction: JsonObject | None = Field(None, description="the touch-code answer, when predicted")


class GraspAnswerOut(BaseModel):
    """An answer of ``POST /v1/grasps``: candidates best first (held by the physics check first when verified,
    then successes, then by energy). Each candidate (grasp record ``schema_version`` 2) carries its execution
    targets (``execution``: pre-grasp, grasp, squeeze), the physics check's verdict (``verified``, null when
    not checked) and how it was found when the touch codes touch nothing (``fallback``, null normally)."""

    id: str
    kg_version: int
    object: GraspSubjectOut
    grasps: list[Grasp]
    timings: dict[str, float] = Field(description="seconds: queue wait, synthesis, worker total, request total")
    links: dict[str, str] = Field(description="self, scene (GLB) and render (PNG) of the best candidate")


MODELS: list[type[BaseModel]] = [GraspAnswerOut]
