"""``ccfg eval grasps`` (service/cli/evaluate.py): flags to the evaluation's config, the report files, one-line
errors (the evaluation itself is a stand-in here; tests/synthesis/tools/test_eval_grasps.py runs it)."""

from __future__ import annotations

import json

import pytest
import typer
from typer.testing import CliRunner

from ccfg.kg.errors import CcfgError
from ccfg.service.cli.evaluate import grasps


def _app() -> typer.Typer:
    app = typer.Typer()
    app.command()(grasps)
    app.command("other")(lambda: None)  # two commands: typer keeps the command's name as a subcommand
    return app


def _report(cfg) -> dict:
    from ccfg.synthesis.physics.protocol import PROTOCOL
    from ccfg.synthesis.tools.eval_figures import figures

    sim = {"success": True, "reason": None, "mass_kg": 0.1, "volume_source": "mesh", "pieces": 1, "wall_s": 1.0,
           "trials": {"-z": {"success": True, "reason": None, "translation_m": 0.0, "rotation_deg": 0.0,
                             "dropped_at_s": None}}}
    rows = [{"name": "mug/1", "category": "mug", "split": "seen", "source": "ground_truth", "variant": v,
             "grasp_type": "mug", "pybullet": sim, "mujoco": sim,
             "grasp": {"synth_success": True, "synth_reason": None, "synth_penetration_m": 0.0,
                       "mesh_penetration_m": 0.0, "touch_satisfaction": 1.0, "seconds": 1.0}}
            for v in cfg.variants]
    wall = {"runs": [{"shard": "0/2", "seconds": 60.0}], "per_shard_s": {"0/2": 60.0}, "span_s": 60.0, "objects": 1}
    return {"command": "ccfg eval grasps", "seed": 0, "config": {"k": cfg.k}, "machine": "test", "ccfg_home": "/h",
            "catalog_fingerprint": None, "simulator": "pybullet", "protocol": PROTOCOL.as_dict(),
            "legacy_protocol": PROTOCOL.as_dict(), "settings": {"pybullet": {}, "mujoco": {}, "vhacd": {},
                                                                 "density_kg_m3": 500.0},
            "figures": figures(rows), "rows": rows, "seconds": 1.0, "wall": wall, "merged": False}


def test_flags_reach_the_config_and_the_report_has_its_keys(monkeypatch, tmp_path):
    from ccfg.synthesis.tools import eval_grasps as ev

    seen = {}

    def evaluate(cfg, cache, progress=None, command="", merge=False):
        seen.update(cfg=cfg, cache=cache, merge=merge)
        return _report(cfg)

    monkeypatch.setattr(ev, "evaluate", evaluate)
    out = tmp_path / "gs.json"
    r = CliRunner().invoke(_app(), ["grasps", "--shard", "1/2", "--variants", "verify_off,before", "--per-category",
                                    "2", "--categories", "mug,hammer", "--no-ycb", "--cache", str(tmp_path / "c.jsonl"),
                                    "--out", str(out), "--verify-budget-s", "2"])
    assert r.exit_code == 0, r.output
    cfg = seen["cfg"]
    assert cfg.shard == (1, 2) and cfg.variants == ("verify_off", "before") and cfg.per_category == 2
    assert cfg.categories == ["mug", "hammer"] and not cfg.ycb and cfg.verify_budget_s == 2.0 and not seen["merge"]
    assert cfg.six_axis == "all" and cfg.six_axis_per_category == 3 and cfg.mujoco == "all"  # issue 20's defaults
    doc = json.loads(out.read_text())
    assert {"predicted", "ground_truth", "six_axis", "uniform_density", "ycb", "agreement_mujoco", "per_grasp_type",
            "verify_on", "mujoco", "before", "judging", "wall", "report"} <= set(doc)
    assert doc["ground_truth"]["seen_avg"] == 1.0 and doc["per_grasp_type"]["mug"] == {
        "n": 1, "held": 1, "rate": 1.0, "failure_reasons": {}}
    md = out.with_suffix(".md").read_text()
    assert "## Wall time" in md and "## Before" in md and "## Per grasp type" in md
    r = CliRunner().invoke(_app(), ["grasps", "--merge", "--cache", str(tmp_path / "c.jsonl")])
    assert r.exit_code == 0 and seen["merge"] and seen["cfg"].shard == (0, 1)


@pytest.mark.parametrize("args, message", [
    (["--shard", "2/2"], "--shard must be i/n"),
    (["--shard", "x"], "--shard must be i/n"),
    (["--variants", "verify_off,sometimes"], "--variants must be one of"),
    (["--uniform", "half"], "--uniform must be one of"),
    (["--mujoco", "some"], "--mujoco must be one of"),
])
def test_bad_flags_are_one_line_errors(args, message, tmp_path):
    r = CliRunner().invoke(_app(), ["grasps", *args, "--cache", str(tmp_path / "c.jsonl")])
    assert isinstance(r.exception, CcfgError) and message in str(r.exception)
    assert "\n" not in str(r.exception)
