"""``ccfg grasp --verify``: one-line errors for a bad budget, and a real verified answer of a small hammer."""

from __future__ import annotations

import json

import pytest

from ccfg.kg.catalog.shapes import generate
from tests.service.conftest import one_error_line


@pytest.fixture()
def hammer_ply(tmp_path):
    path = tmp_path / "hammer.ply"
    generate("hammer", 0).mesh.write_ply(path)
    return path


@pytest.mark.parametrize("args, word", [
    (["--verify", "--verify-budget", "0"], "--verify-budget must be in (0, 60] s"),
    (["--verify", "--verify-budget", "600"], "--verify-budget must be in (0, 60] s"),
    (["--verify", "--verify-budget", "nan"], "--verify-budget must be a finite number"),
])
def test_a_bad_verify_budget_is_one_line(hammer_ply, run_cli, args, word):
    code, _, err = run_cli("grasp", str(hammer_ply), "--category", "hammer", *args)
    one_error_line(code, err, word)


def test_a_bad_budget_in_the_environment_is_one_line(hammer_ply, run_cli, monkeypatch):
    monkeypatch.setenv("CCFG_VERIFY_BUDGET_S", "soon")
    code, _, err = run_cli("grasp", str(hammer_ply), "--category", "hammer", "--verify")
    one_error_line(code, err, "CCFG_VERIFY_BUDGET_S must be a number of seconds")


def test_verify_simulates_candidates_and_says_so(hammer_ply, run_cli, monkeypatch):
    monkeypatch.setenv("CCFG_VERIFY_BUDGET_S", "1.0")
    code, out, err = run_cli("grasp", str(hammer_ply), "--category", "hammer", "--candidates", "2", "--verify",
                             "--json")
    assert code in (0, None), err
    grasps = json.loads(out)["grasps"]
    assert [g["rank"] for g in grasps] == [0, 1]
    tried = [g["verified"] for g in grasps if g["verified"] is not None]
    assert tried, "the first candidate is always simulated"
    for v in tried:
        assert v["simulator"] == "mujoco" and v["axes_tried"] and set(v["axes_held"]) <= set(v["axes_tried"])
        assert v["held"] == (len(v["axes_held"]) == 6)
    if any(v["held"] for v in tried):
        assert grasps[0]["verified"]["held"]  # a held candidate ranks first
    else:
        assert "verify: none of the" in grasps[0]["reason"]
    code, out, _ = run_cli("grasp", str(hammer_ply), "--category", "hammer", "--candidates", "2", "--verify")
    assert code in (0, None) and out.splitlines()[-1].startswith(("verified: held", "not verified:"))
