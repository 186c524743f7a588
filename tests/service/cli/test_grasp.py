import json
import subprocess
import sys

import pytest

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.errors import CcfgError
from ccfg.service.cli.common import parse_support_plane


def ccfg(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ccfg.service.cli", *args], capture_output=True, text=True,
                          env=env)


def test_grasp_on_labelled_mesh_json_png_glb(tmp_path):
    generate("flashlight", 4).mesh.write_ply(tmp_path / "torch.ply")
    r = ccfg("grasp", str(tmp_path / "torch.ply"), "--category", "flashlight", "--candidates", "4", "--json",
             "--render", str(tmp_path / "g.png"), "--scene", str(tmp_path / "g.glb"), "--penetration", "mesh")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["object"]["grasp_type"] == "electric_shaver" and len(doc["grasps"]) == 4
    best = doc["grasps"][0]
    assert best["schema_version"] >= 1 and len(best["joint_names"]) == 22
    assert "quaternion_wxyz" in best["palm_pose"]
    thumb = next(d for d in best["link_distances"] if d["hand_part"] == "thumb.distal")
    assert thumb["parts"] == ["switch"]
    if best["success"]:  # the mesh measure judged the best grasp's flag too
        assert "mesh_penetration_check" in best["timings"]
    assert (tmp_path / "g.png").stat().st_size > 20_000 and (tmp_path / "g.glb").stat().st_size > 20_000


@pytest.mark.parametrize("args, message", [
    ([], "either a MESH file or --object"),
    (["x.ply", "--object", "mug/0000"], "either a MESH file or --object"),
    (["nope.ply", "--category", "mug"], "no such file"),
    (["UNLABELLED", "--category", "mug"], "no part labels"),
    (["LABELLED", "--category", "mug", "--units", "inch"], "--units must be"),
    (["LABELLED", "--category", "hammer", "--units", "mm"], "a hand grasps objects"),
    (["LABELLED", "--category", "hammer", "--support-plane", "y=0"], "--support-plane must look like"),
    (["LABELLED", "--category", "hammer", "--penetration", "exact"], "--penetration must be"),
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


def test_grasp_stored_object_warns_of_a_checkpoint_of_another_catalog(small_store, run_cli):
    from ccfg.kg import store
    from ccfg.kg.catalog.build import FINGERPRINT_META
    from ccfg.kg.store import db

    engine = db.make_engine()
    with db.session_scope(engine) as s:
        store.set_meta(s, FINGERPRINT_META, {"sha256": "f" * 64, "objects": 4})
    engine.dispose()
    code, out, err = run_cli("grasp", "--object", "mug/0000", "--candidates", "1")
    assert code in (0, None) and out.startswith("mug/0000: mug grasp")
    warnings = [line for line in err.splitlines() if line.startswith("warning: ")]
    assert warnings and "rotation_prior.pt was trained on catalog" in warnings[0] and "ffffffffffff" in warnings[0]
