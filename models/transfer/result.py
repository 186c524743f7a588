"""The record of one touch-code prediction: :class:`TouchCodeResult`, with one serialiser.

Used by the library, the CLI (``--json``), the report files and (later) the API. Lengths are metres.
Per-point arrays are given at the points the prediction was made at, in the caller's frame and in the
normalised (PCA) frame grasp synthesis works in; ``frame`` maps one to the other. What grasp synthesis
needs comes straight out of :meth:`TouchCodeResult.synthesis_inputs`::

    points, normals, codes, frame = result.synthesis_inputs()
    synthesize(PointSet(points, normals, codes), grasp_type=result.grasp_type, frame=frame, units=result.units)
"""

from __future__ import annotations

import json
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ccfg.kg.mesh.frame import ObjectFrame

SCHEMA_VERSION = 1


class Part(BaseModel):
    """A predicted part: a connected region of points with one code."""

    model_config = ConfigDict(extra="forbid")

    id: int
    code: int
    code_text: str
    hand_parts: list[str]
    points: int
    centroid_m: list[float] = Field(description="centroid in the caller's frame, metres")
    centroid_normalised_m: list[float]


class Groups(BaseModel):
    """The group of one similarity kind: the one used, and the classifier's probability of every group."""

    model_config = ConfigDict(extra="forbid")

    group: str
    source: str = Field(description="'given' or the classifier that predicted it")
    probability: float
    probabilities: dict[str, float]


class Contributor(BaseModel):
    """A known object the query received touch information from."""

    model_config = ConfigDict(extra="forbid")

    key: str
    category: str
    relation_kinds: list[str] = Field(description="shared groups (shape, layout, grasp_type) and 'embedding' when "
                                                  "it is among the query's nearest known objects by z (computed)")
    admin_link: bool
    attention: float
    in_training_graph: bool
    similarity: float | None = Field(default=None, description="cosine of the two objects' z where the embedding "
                                                               "relation joins them")


class RetrievedObject(BaseModel):
    """A known object aligned to the query whose codes voted (retrieval and alignment)."""

    model_config = ConfigDict(extra="forbid")

    key: str
    category: str
    fit_distance: float = Field(description="symmetric chamfer distance after alignment, normalised units "
                                            "(the object's radius is 1)")
    weight: float = Field(description="share of the votes (sums to 1 over the retrieved objects)")


class TouchCodeFallback(BaseModel):
    """Why the codes are not the method's own: ``level`` ``"touch_codes"``, ``method``, ``detail`` in words."""

    model_config = ConfigDict(extra="forbid")

    level: Literal["touch_codes"] = "touch_codes"
    method: str
    detail: str


class TouchCodeResult(BaseModel):
    """See the module docstring."""

    model_config = ConfigDict(extra="forbid")

    schema_version: int = SCHEMA_VERSION
    units: str
    n_points: int
    points_m: list[list[float]]
    normals: list[list[float]]
    points_normalised_m: list[list[float]]
    normals_normalised: list[list[float]]
    codes: list[int]
    part_ids: list[int]
    parts: list[Part]
    groups: dict[str, Groups]
    grasp_type: str
    explanation: list[Contributor]
    self_attention: float
    frame: dict[str, Any]
    timings: dict[str, float]
    model: dict[str, str]
    graph: dict[str, Any]
    method: str = Field("gat", description="how the codes were made: 'gat' (the paper's transfer over the "
                                           "graph), 'retrieval' (aligned nearest known objects) or 'fused'")
    retrieved: list[RetrievedObject] = Field(default_factory=list)
    fallback: TouchCodeFallback | None = None

    def to_dict(self, points: bool = True) -> dict[str, Any]:
        """Plain data; ``points=False`` leaves out the per-point arrays (a summary)."""
        d = self.model_dump()
        if not points:
            for k in ("points_m", "normals", "points_normalised_m", "normals_normalised", "codes", "part_ids"):
                d.pop(k)
        return d

    def to_json(self, points: bool = True, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(points), indent=indent)

    def object_frame(self) -> ObjectFrame:
        """The caller -> normalised map (``x_norm = R @ (scale * x - centre)``)."""
        f = self.frame
        return ObjectFrame(float(f["scale_to_m"]), np.asarray(f["rotation"]), np.asarray(f["centre_m"]))

    def synthesis_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, ObjectFrame]:
        """``(points in caller units, normals, codes, frame)`` for ``synthesize(PointSet(...), frame=...)``."""
        fr = self.object_frame()
        pts = np.asarray(self.points_m, dtype=np.float64) / fr.scale
        return pts, np.asarray(self.normals, dtype=np.float64), np.asarray(self.codes, dtype=np.int64), fr
