"""``ccfg simulate`` end to end (GRASP.json MESH, MuJoCo, one axis) and its one-line user errors.

Lives here (not under tests/service) because it exercises the physics; the commands are registered on
a fresh app exactly as ``ccfg.service.cli`` does.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import trimesh
from typer.testing import CliRunner

from ccfg.service.cli.common import new_app
from ccfg.service.cli.simulate import register

DATA = Path(__file__).parent / "data" / "cylinder_grasp.json"


@pytest.fixture(scope="module")
def app():
    app, ev, bench = new_app("test"), new_app("eval"), new_app("bench")
    app.add_typer(ev, name="eval")
    app.add_typer(bench, name="bench")
    register(app, ev, bench)
    return app


@pytest.fixture()
def files(tmp_path):
    o = json.loads(DATA.read_text())["object"]
    mesh = trimesh.creation.cylinder(radius=o["radius_m"], height=o["height_m"], sections=o["sections"])
    mesh.apply_scale(1000.0)  # written in millimetres
    path = tmp_path / "cylinder.ply"
    mesh.export(path)
    return DATA, path


def test_simulate_grasp_file(app, files, ccfg_home):
    grasp, mesh = files
    res = CliRunner().invoke(app, ["simulate", str(grasp), str(mesh), "--units", "mm", "--simulator", "mujoco",
                                   "--axes", "-z", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["success"] and out["simulator"] == "mujoco" and [t["axis"] for t in out["trials"]] == ["-z"]
    assert out["mass"]["volume_source"] == "mesh" and out["trials"][0]["translation_m"] < 0.02


@pytest.mark.parametrize("args, message", [
    (["simulate"], "give GRASP.json and MESH"),
    (["simulate", "{grasp}", "{mesh}", "--units", "km"], "--units must be m or mm"),
    (["simulate", "{grasp}", "{mesh}", "--axes", "down-ish"], "--axes"),
    (["simulate", "{grasp}", "{mesh}", "--simulator", "isaac"], "--simulator must be"),
    (["simulate", "{grasp}", "missing.ply"], "no such file"),
    (["simulate", "{mesh}", "{mesh}"], "is not JSON"),
    (["simulate", "{grasp}", "{mesh}", "--object", "drill/0000"], "not both"),
])
def test_user_errors(app, files, args, message):
    grasp, mesh = files
    argv = [a.format(grasp=grasp, mesh=mesh) for a in args]
    res = CliRunner().invoke(app, argv)
    assert res.exit_code == 1 and message in res.output and "Traceback" not in res.output
