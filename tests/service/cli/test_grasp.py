import json
import subprocess
import sys

import pytest

from ccfg.kg.catalog.build import insert_object, make, plan_tasks
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.errors import CcfgError
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store.db import session_scope
from ccfg.service.cli.common import parse_support_plane
from ccfg.synthesis.tools import label_rotations as lr
from ccfg.synthesis.tools.bench import BENCH_CATEGORIES, bench_objects
from ccfg.synthesis.tools.evaluate import evaluate, report_markdown


def ccfg(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ccfg.service.cli", *args], capture_output=True, text=True,
                          env=env)


@pytest.fixture
def run_cli(monkeypatch, capsys):
    """Run ``ccfg ARGS`` in this process: (exit code, stdout, stderr)."""
    from ccfg.service.cli import main

    def run(*args):
        monkeypatch.setattr(sys, "argv", ["ccfg", *args])
        with pytest.raises(SystemExit) as exc:
            main()
        out = capsys.readouterr()
        return exc.value.code, out.out, out.err

    return run


def test_grasp_on_labelled_mesh_json_png_glb(tmp_path):
    generate("flashlight", 4).mesh.write_ply(tmp_path / "torch.ply")
    r = ccfg("grasp", str(tmp_path / "torch.ply"), "--category", "flashlight", "--candidates", "4", "--json",
             "--render", str(tmp_path / "g.png"), "--scene", str(tmp_path / "g.glb"))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["object"]["grasp_type"] == "electric_shaver" and len(doc["grasps"]) == 4
    best = doc["grasps"][0]
    assert best["schema_version"] >= 1 and len(best["joint_names"]) == 22
    assert "quaternion_wxyz" in best["palm_pose"]
    thumb = next(d for d in best["link_distances"] if d["hand_part"] == "thumb.distal")
    assert thumb["parts"] == ["switch"]
    assert (tmp_path / "g.png").stat().st_size > 20_000 and (tmp_path / "g.glb").stat().st_size > 20_000


@pytest.mark.parametrize("args, message", [
    ([], "either a MESH file or --object"),
    (["x.ply", "--object", "mug/0000"], "either a MESH file or --object"),
    (["nope.ply", "--category", "mug"], "no such file"),
    (["UNLABELLED", "--category", "mug"], "no part labels"),
    (["LABELLED", "--category", "mug", "--units", "inch"], "--units must be"),
    (["LABELLED", "--category", "hammer", "--units", "mm"], "a hand grasps objects"),
    (["LABELLED", "--category", "hammer", "--support-plane", "y=0"], "--support-plane must look like"),
])
def test_grasp_bad_input_is_one_line(tmp_path, run_cli, args, message):
    import trimesh
    trimesh.creation.box((0.1, 0.05, 0.05)).export(tmp_path / "box.ply")
    generate("hammer", 0).mesh.write_ply(tmp_path / "hammer.ply")
    paths = {"UNLABELLED": str(tmp_path / "box.ply"), "LABELLED": str(tmp_path / "hammer.ply")}
    code, _, err = run_cli("grasp", *[paths.get(a, a) for a in args])
    assert code != 0
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_support_plane_parsing():
    assert parse_support_plane("z=-0.05") == -0.05 and parse_support_plane(None) is None
    with pytest.raises(CcfgError, match="z=0.0"):
        parse_support_plane("z=low")


@pytest.fixture
def small_store(ccfg_home, sqlite_url, make_store):
    engine = make_store(ccfg_home)
    onto = default_ontology()
    tasks = [t for t in plan_tasks(onto, scale=0.02) if t.category in ("mug", "hammer")]
    with session_scope(engine) as s:
        for t in tasks:
            insert_object(s, make(t, ccfg_home))
    return ccfg_home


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
