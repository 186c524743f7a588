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


def test_grasp_types_eval_small(small_store, tmp_path):
    """The grasp-type report end to end on two tiny-catalog objects (few steps): both variants measured,
    the report's keys as fractions, resumed from its cache."""
    from ccfg.kg.ontology import default_ontology
    from ccfg.synthesis.tools.grasp_types_eval import KEYS, TypesConfig
    from ccfg.synthesis.tools.grasp_types_eval import evaluate as types_eval
    from ccfg.synthesis.tools.grasp_types_eval import report_markdown as types_md

    cfg = TypesConfig(per_type=1, k=2, ycb=False, grasp_types=["hammer", "mug"], steps=(10, 20))
    rep = types_eval(cfg, tmp_path / "cache")
    assert set(rep["per_type"]) == {"hammer", "mug"} and rep["overall"]["n"] == 2 and rep["before"]["n"] == 2
    for block in (*rep["per_type"].values(), rep["overall"], rep["before"]):
        assert set(KEYS) <= set(block)
        assert all(block[k] is None or 0 <= block[k] <= 1 for k in KEYS if k != "n")
    rows = rep["rows"]
    assert {r["variant"] for r in rows} == {"after", "before"}
    for r in rows:
        assert r["sim_real"]["success"] in (True, False) and r["sim_uniform"]["success"] in (True, False)
        lo, hi = default_ontology().masses[r["category"]].kg
        assert lo <= r["mass"]["mass_kg"] <= hi and "source" in r["mass"]
        if r["variant"] == "before":  # success="contact" grasps carry no criterion: not assessed
            assert r["criterion"] is None and r["measures"] is None
        elif r["criterion"] is not None:  # read off the grasp record (assessed where contact and penetration passed)
            assert isinstance(r["criterion"], bool) and r["measures"]
        else:
            assert not (r["contact"] and r["flag"])
    assert rep["before"]["criterion"] is None and rep["before"]["criterion_assessed"] == 0.0
    after = [r for r in rows if r["variant"] == "after"]
    for r in after:  # the flag says yes only where contact, criterion and holding all do
        assert not r["flag"] or (r["contact"] and r["criterion"] and r["holding"]["holds"])
    md = types_md(rep)
    assert "| **after, all** | 2 |" in md and "hammer (before)" in md
    again = types_eval(cfg, tmp_path / "cache")  # everything from the cache
    assert again["rows"] == rows and again["seconds"] < rep["seconds"]


def test_grasp_types_criterion_rate_is_over_the_assessed_grasps():
    from ccfg.synthesis.tools.grasp_types_eval import block

    sim = {"success": True, "reason": None, "wall_s": 1.0}
    rows = [{"criterion": True, "contact": True, "penetration_ok": True, "sim_real": sim, "flag": True},
            {"criterion": False, "contact": True, "penetration_ok": True, "sim_real": sim, "flag": False},
            {"criterion": None, "contact": False, "penetration_ok": True, "sim_real": sim, "flag": False}]
    b = block(rows)
    assert b["n"] == 3 and b["criterion"] == 0.5 and b["criterion_assessed"] == round(2 / 3, 4)
    assert b["flag_agrees"] == round(1 / 3, 4) and b["contact"] == round(2 / 3, 4)
