"""What a request asks about, as the API hands it to a worker: one :data:`GraspSubject` type per kind of
object, and the task records that carry a subject and its options.

Both halves share these: the API makes a subject from a request (:mod:`ccfg.service.api.subjects`:
uploads parsed, checked and saved under ``$CCFG_HOME/uploads``), the worker resolves it to what synthesis
needs (:mod:`ccfg.service.workers.subjects`). They travel as JSON (the in-process queue, Redis, a job's
row), so each carries a ``kind`` that says which it is.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from ccfg.service.types import JsonObject
from ccfg.synthesis.options import GraspOptions


class _Subject(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="object key or upload name")


class StoredObject(_Subject):
    """A stored object (catalog, import, admin upload) by key."""

    kind: Literal["stored"] = "stored"
    object: str


class _Upload(_Subject):
    arrays: str = Field(description="the upload's arrays under $CCFG_HOME (uploads/<id>.npz), removed when done")
    units: Literal["m", "mm"]
    units_how: str | None = Field(default=None, description="declared, or how they were guessed")
    format: str


class LabelledUpload(_Upload):
    """An uploaded mesh with its category and part labels (a PLY face property, or ``labels``)."""

    kind: Literal["labelled"] = "labelled"
    faces: int
    category: str
    labels: JsonObject | None = None


class MeshUpload(_Upload):
    """An uploaded mesh nobody labelled: its touch codes are predicted."""

    kind: Literal["mesh"] = "mesh"
    faces: int


class PointsUpload(_Upload):
    """An unlabelled point cloud (optional normals): its touch codes are predicted."""

    kind: Literal["points"] = "points"


class GivenCodes(_Upload):
    """A touch-code answer given back: points, normals, a code per point, and the grasp type."""

    kind: Literal["codes"] = "codes"
    grasp_type: str


#: Anything a grasp request may grasp.
GraspSubject = Annotated[StoredObject | LabelledUpload | MeshUpload | PointsUpload | GivenCodes,
                         Field(discriminator="kind")]
#: Anything a touch-code request may code.
CodeSubject = Annotated[MeshUpload | PointsUpload, Field(discriminator="kind")]
#: A subject that holds an upload.
Upload = LabelledUpload | MeshUpload | PointsUpload | GivenCodes


class GraspTask(BaseModel):
    """The ``grasps`` task: a subject and the request's options (:meth:`GraspOptions.to_json` data)."""

    model_config = ConfigDict(extra="forbid")

    subject: GraspSubject
    options: JsonObject = Field(default_factory=dict)
    queued_s: float = Field(default=0.0, description="seconds the request waited for the worker (set by the backend)")

    @classmethod
    def of(cls, subject: StoredObject | LabelledUpload | MeshUpload | PointsUpload | GivenCodes,
           options: GraspOptions) -> GraspTask:
        """The task of ``subject`` with ``options`` (as :meth:`GraspOptions.to_json` data)."""
        return cls(subject=subject, options=options.to_json())

    def grasp_options(self) -> GraspOptions:
        return GraspOptions.from_json(self.options)


class CodeTask(BaseModel):
    """The ``touch_codes`` task: an unlabelled mesh or point cloud."""

    model_config = ConfigDict(extra="forbid")

    subject: CodeSubject
    method: Literal["gat", "retrieval", "fused"] | None = None
    queued_s: float = 0.0


def _untagged(doc: Any) -> Any:
    """A subject as the versions before subject kinds stored it in a job's row (no ``kind``), tagged by its fields."""
    if not isinstance(doc, dict) or "kind" in doc:
        return doc
    doc = {k: v for k, v in doc.items() if k != "given"}
    if "object" in doc:
        kind = "stored"
    elif "grasp_type" in doc:
        kind = "codes"
    elif doc.get("category"):
        kind = "labelled"
    elif "faces" in doc:
        kind, doc = "mesh", {k: v for k, v in doc.items() if k not in ("category", "labels")}
    else:
        kind = "points"
    return doc | {"kind": kind}


class JobSpec(BaseModel):
    """What a job's row holds: its items (the task's subject each) and the options they share."""

    model_config = ConfigDict(extra="forbid")

    items: list[GraspSubject]
    options: JsonObject = Field(default_factory=dict)

    @field_validator("items", mode="before")
    @classmethod
    def _tag(cls, items: Any) -> Any:
        return [_untagged(i) for i in items] if isinstance(items, list) else items

    def task(self, kind: str, i: int) -> JsonObject:
        """The payload of item ``i``'s task (``grasps`` or ``touch_codes``)."""
        if kind == "grasps":
            return GraspTask(subject=self.items[i], options=self.options).model_dump(mode="json")
        return CodeTask.model_validate({"subject": self.items[i].model_dump(mode="json")}).model_dump(mode="json")


class _Task(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class AnswerPicture(_Task):
    """The ``render`` task for a grasp answer's candidate: its GLB scene or PNG picture."""

    what: Literal["answer"] = "answer"
    id: str
    rank: int = Field(default=0, ge=0)
    format: Literal["glb", "png"]


class ObjectScene(_Task):
    """The ``render`` task for a stored object's GLB, coloured by touch code."""

    what: Literal["object"] = "object"
    key: str


class PregraspPicture(_Task):
    """The ``render`` task for a grasp type's pre-grasp picture (PNG)."""

    what: Literal["pregrasp"] = "pregrasp"
    grasp_type: str


#: What the ``render`` task draws (once: later calls get the cached file).
RenderTask = Annotated[AnswerPicture | ObjectScene | PregraspPicture, Field(discriminator="what")]


class EncodeTask(_Task):
    """The ``encode_object`` task: an object an admin added, encoded for the next prediction."""

    object_id: int


class JobTask(_Task):
    """The ``job`` task (Celery): claim and run this job."""

    job_id: str


class SubjectRecord(BaseModel):
    """What a grasp answer says of its object (``object`` of the answer; ``mesh_path`` stays inside)."""

    model_config = ConfigDict(extra="forbid")

    name: str | None = None
    object: str | None = None
    category: str | None = None
    mesh_path: str | None = None
    grasp_type: str | None = None
    units_in: str | None = None
    part_names: list[str] | None = None
    touch_codes: list[int] | None = None
    prediction: JsonObject | None = None
    frame: str | None = None

    def document(self) -> JsonObject:
        """The record as stored: the fields that were given (a predicted subject's ``category`` is ``None``)."""
        return self.model_dump(exclude_unset=True)
