import json
import subprocess
import sys

import pytest


def ccfg(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ccfg.service.cli", *args], capture_output=True, text=True, env=env)


def test_ontology_show_json():
    r = ccfg("ontology", "show", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert {k: out[k] for k in ("categories", "groups", "seen_categories", "unseen_categories")} == {
        "categories": 51, "groups": {"shape": 12, "layout": 17, "grasp_type": 9},
        "seen_categories": 36, "unseen_categories": 15,
    }


def test_ontology_check_ok():
    r = ccfg("ontology", "check")
    assert r.returncode == 0 and "ontology ok" in r.stdout


@pytest.mark.parametrize("content", ["categories: [", "version: 1\n"])
def test_bad_file_is_one_line_error(tmp_path, content):
    f = tmp_path / "o.yaml"
    f.write_text(content)
    r = ccfg("ontology", "check", "--file", str(f))
    assert r.returncode != 0
    assert r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_check_fails_naming_the_problem(tmp_path):
    from ccfg.kg.ontology import DATA_FILE
    f = tmp_path / "o.yaml"
    text = DATA_FILE.read_text()
    f.write_text(text.replace("    split: unseen\n    grasp_type: drill", "    split: seen\n    grasp_type: drill", 1))
    r = ccfg("ontology", "check", "--file", str(f))
    assert r.returncode == 1
    assert "'drill' must be unseen" in r.stderr


def test_up_prepares_store_and_catalog(tmp_path, small_catalog):
    """``ccfg up`` on a copy of the session's scale-0.02 catalog (the build itself is tested in
    tests/kg/catalog/test_build.py): it migrates, loads the ontology and finds the catalog whole."""
    import os
    import shutil

    _, built, fp, _ = small_catalog
    shutil.copytree(built, tmp_path / "home")
    env = dict(os.environ, CCFG_HOME=str(tmp_path / "home"))
    env.pop("CCFG_DATABASE_URL", None)
    r = ccfg("up", "--no-serve", "--scale", "0.02", env=env)
    assert r.returncode == 0, r.stderr
    assert f"catalog: 170 objects, fingerprint {fp['sha256'][:16]}" in r.stdout
    stats = json.loads(ccfg("catalog", "stats", "--json", env=env).stdout)
    assert stats["objects"] == 170 and stats["categories"] == 51
    r = ccfg("catalog", "render", "--out", str(tmp_path / "mugs.png"), "--category", "mug", env=env)
    assert r.returncode == 0 and (tmp_path / "mugs.png").stat().st_size > 10_000
    r = ccfg("catalog", "export", str(tmp_path / "out"), "--key", "mug/0000", env=env)
    assert r.returncode == 0 and (tmp_path / "out" / "mug__0000.json").exists()
    r = ccfg("catalog", "export", str(tmp_path / "out"), "--key", "mug/9999", env=env)
    assert r.returncode == 1 and r.stderr.startswith("error: no such object")
    r = ccfg("catalog", "render", "--out", str(tmp_path / "x.png"), "--category", "spaceship", env=env)
    assert r.returncode == 1 and "unknown category" in r.stderr
