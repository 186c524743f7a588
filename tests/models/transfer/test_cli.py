"""The touch-code commands through typer, on the tiny store."""

import json

import pytest
import typer
from typer.testing import CliRunner

from ccfg.kg.settings import get_settings
from ccfg.service.cli import touch_codes
from ccfg.service.cli.common import new_app


@pytest.fixture
def app():
    app, train, ev, bench = new_app("t"), new_app("train"), new_app("eval"), new_app("bench")
    touch_codes.register(app, train, ev, bench)
    app.add_typer(train, name="train")
    app.add_typer(ev, name="eval")
    app.add_typer(bench, name="bench")
    return app


@pytest.fixture
def env(tiny, monkeypatch):
    engine, home = tiny
    monkeypatch.setenv("CCFG_HOME", str(home))
    monkeypatch.setenv("CCFG_DATABASE_URL", str(engine.url))
    get_settings.cache_clear()
    yield home
    get_settings.cache_clear()


def test_touch_code_of_a_mesh_file(app: typer.Typer, env, tiny_weights, tmp_path):
    mesh = env / "catalog" / "meshes" / "flashlight" / "0000.ply"
    res = CliRunner().invoke(app, ["touch-code", str(mesh), "--json", "--weights", str(tiny_weights[0]),
                                   "--render", str(tmp_path / "f.png")])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["schema_version"] == 1 and doc["n_points"] == 2048 and doc["parts"]
    assert (tmp_path / "f.png").stat().st_size > 1000
    res = CliRunner().invoke(app, ["touch-code", str(mesh), "--weights", str(tiny_weights[0])])
    assert res.exit_code == 0 and "grasp type" in res.stdout and "part 0:" in res.stdout
    assert doc["method"] == "retrieval" and doc["retrieved"] and "retrieval: aligned" in res.stdout
    res = CliRunner().invoke(app, ["touch-code", str(mesh), "--json", "--method", "gat", "--weights",
                                   str(tiny_weights[0])])
    assert res.exit_code == 0 and json.loads(res.stdout)["method"] == "gat"


def test_user_errors_are_one_line(app: typer.Typer, env, tiny_weights, tmp_path):
    res = CliRunner().invoke(app, ["touch-code", str(tmp_path / "nope.ply"), "--weights", str(tiny_weights[0])])
    assert res.exit_code == 1 and res.output.strip().startswith("error: no such mesh file")
    mesh = env / "catalog" / "meshes" / "mug" / "0000.ply"
    res = CliRunner().invoke(app, ["touch-code", str(mesh), "--weights", str(tmp_path)])
    assert res.exit_code == 1 and res.output.startswith("error: no checkpoint") and "ccfg train" in res.output
    res = CliRunner().invoke(app, ["touch-code", str(mesh), "--units", "km", "--weights", str(tiny_weights[0])])
    assert res.exit_code == 2 and "m or mm" in res.output
    res = CliRunner().invoke(app, ["touch-code", str(mesh), "--method", "magic", "--weights", str(tiny_weights[0])])
    assert res.exit_code == 2 and "gat, retrieval, fused" in res.output


def test_bench_json(app: typer.Typer, env, tiny_weights):
    res = CliRunner().invoke(app, ["bench", "touch-code", "--json", "--runs", "2", "--weights", str(tiny_weights[0])])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert 0 < doc["p50_s"] <= doc["p90_s"] and doc["sample_order"]["runs"] == 2
    assert doc["method"] == "retrieval" and set(doc["by_method_p50_s"]) == {"gat", "retrieval", "fused"}
    assert "retrieval" in doc["raw_points"]["stages_p50_s"]


def test_ccfg_train_alone_is_the_served_training(tmp_path, monkeypatch, make_store):
    """``ccfg train`` (no sub-command) trains what ``ccfg up`` serves; ``--table1``/``--quick`` are its
    options and the rotation-prior commands stay below it; an empty store is one error line."""
    from ccfg.service.cli import app as ccfg_app

    engine = make_store(tmp_path)
    monkeypatch.setenv("CCFG_HOME", str(tmp_path))
    monkeypatch.setenv("CCFG_DATABASE_URL", str(engine.url))
    get_settings.cache_clear()
    try:
        res = CliRunner().invoke(ccfg_app, ["train", "--help"])
        assert res.exit_code == 0
        assert all(w in res.output for w in ("--table1", "--quick", "rotation-prior", "rotation-labels"))
        res = CliRunner().invoke(ccfg_app, ["train", "--quick", "--out", str(tmp_path / "w")])
        assert res.exit_code == 1 and res.output.startswith("error: no catalog training objects"), res.output
        assert not (tmp_path / "w").exists()
    finally:
        get_settings.cache_clear()
