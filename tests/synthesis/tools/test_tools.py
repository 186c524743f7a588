"""Synthesis tooling on a tiny store: rotation labels (resumable), evaluation, the bench's object set."""

import json

from ccfg.synthesis.tools import label_rotations as lr
from ccfg.synthesis.tools.bench import BENCH_CATEGORIES, bench_objects
from ccfg.synthesis.tools.evaluate import evaluate, report_markdown


def test_label_rotations_resumes(small_store, monkeypatch, tmp_path):
    calls = []

    def fake(key, seed=0, steps=None):
        calls.append(key)
        return {"key": key, "best": 0}

    monkeypatch.setattr(lr, "label_object", fake)
    out = tmp_path / "labels.jsonl"
    assert lr.label_rotations(out, per_category=1) == 2  # one training object per seen category here
    out.write_text(out.read_text() + '{"key": "trunc')  # an interrupt mid-line
    assert lr.label_rotations(out, per_category=2) == 2
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["key"] for x in lines] == ["hammer/0000", "mug/0000", "hammer/0001", "mug/0001"]


def test_label_object_runs_all_24_candidates(small_store):
    line = lr.label_object("mug/0000", steps=(10, 20))
    assert len(line["energies"]) == len(line["success"]) == 24
    assert 0 <= line["best"] < 24 and line["samples"].endswith("mug/0000.npz")
    if any(line["success"]):
        assert line["success"][line["best"]]


def test_evaluate_small(small_store):
    report = evaluate(per_category=1, k=2, categories=["mug"])
    assert report["overall"]["objects"] == 1 and report["objects"][0]["key"] == "mug/0002"
    row = report["objects"][0]
    assert row["joints_within_limits"] and row["coupling_violation_rad"] < 1e-6
    md = report_markdown(report)
    assert "| **all** | 1 |" in md


def test_bench_objects_span_the_grasp_types():
    objs = bench_objects()
    assert len(objs) == 10 == len(BENCH_CATEGORIES)
    assert len({o[3] for o in objs}) == 9
    assert all(o[0].startswith(c + "/") for o, c in zip(objs, BENCH_CATEGORIES))
