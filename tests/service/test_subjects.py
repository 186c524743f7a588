"""The subjects and task records the API hands a worker: typed, told apart by kind, JSON and back."""

from __future__ import annotations

import pytest
from pydantic import TypeAdapter, ValidationError

from ccfg.service.subjects import (
    CodeTask,
    GivenCodes,
    GraspSubject,
    GraspTask,
    JobSpec,
    LabelledUpload,
    MeshUpload,
    PointsUpload,
    StoredObject,
    SubjectRecord,
)
from ccfg.synthesis.options import GraspOptions

SUBJECTS = [
    StoredObject(name="mug/0001", object="mug/0001"),
    LabelledUpload(name="m.ply", arrays="uploads/a.npz", units="m", format="ply", faces=10, category="mug"),
    MeshUpload(name="m.obj", arrays="uploads/b.npz", units="mm", units_how="guessed", format="obj", faces=12),
    PointsUpload(name="point cloud", arrays="uploads/c.npz", units="m", format="points"),
    GivenCodes(name="touch codes", arrays="uploads/d.npz", units="m", format="points", grasp_type="mug"),
]


@pytest.mark.parametrize("subject", SUBJECTS, ids=lambda s: s.kind)
def test_a_subject_comes_back_as_its_own_kind(subject):
    doc = subject.model_dump(mode="json")
    assert TypeAdapter(GraspSubject).validate_python(doc) == subject
    task = GraspTask.of(subject, GraspOptions(k=2, seed=4))
    again = GraspTask.model_validate(task.model_dump(mode="json"))
    assert again.subject == subject and again.grasp_options() == GraspOptions(k=2, seed=4)


def test_touch_code_tasks_take_unlabelled_uploads_only():
    CodeTask.model_validate({"subject": SUBJECTS[2].model_dump()})
    with pytest.raises(ValidationError):
        CodeTask.model_validate({"subject": SUBJECTS[0].model_dump()})
    with pytest.raises(ValidationError):  # an unknown kind, or a field a subject does not have
        TypeAdapter(GraspSubject).validate_python({"kind": "stored", "name": "a", "object": "a", "extra": 1})


def test_a_job_gives_each_item_its_task():
    spec = JobSpec(items=SUBJECTS[:1] + SUBJECTS[2:4], options=GraspOptions(k=3).to_json())
    spec = JobSpec.model_validate(spec.model_dump(mode="json"))
    grasps = GraspTask.model_validate(spec.task("grasps", 0))
    assert grasps.subject == SUBJECTS[0] and grasps.grasp_options().k == 3
    assert CodeTask.model_validate(spec.task("touch_codes", 1)).subject == SUBJECTS[2]


def test_jobs_stored_before_subject_kinds_still_run():
    """A job row written by the version before subject kinds (items without ``kind``) reads as the same subjects."""
    old = {"items": [{"object": "mug/0001", "name": "mug/0001"},
                     {"arrays": "uploads/d.npz", "given": True, "name": "touch codes", "units": "m",
                      "grasp_type": "mug", "format": "points"},
                     {"arrays": "uploads/b.npz", "name": "m.obj", "format": "obj", "units": "mm",
                      "units_how": "guessed", "faces": 12},
                     {"arrays": "uploads/c.npz", "name": "point cloud", "units": "m", "units_how": "declared",
                      "format": "points"}],
           "options": {"k": 1, "seed": 0}}
    spec = JobSpec.model_validate(old)
    assert [s.kind for s in spec.items] == ["stored", "codes", "mesh", "points"]
    assert spec.items[0] == SUBJECTS[0] and GraspOptions.from_json(spec.options) == GraspOptions()


def test_the_answer_record_keeps_the_fields_given():
    record = SubjectRecord(name="touch codes", category=None, grasp_type="mug", units_in="m")
    assert record.document() == {"name": "touch codes", "category": None, "grasp_type": "mug", "units_in": "m"}
