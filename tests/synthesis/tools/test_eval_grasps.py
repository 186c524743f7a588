"""Table 2's evaluation on the tiny catalog: variants, sharding and the merge, functional_held, the per-type
counts and the report's keys (real synthesis with few steps; the simulation is a stand-in)."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import pytest

from ccfg.synthesis.tools import eval_grasps as ev
from ccfg.synthesis.tools.eval_figures import figures, per_grasp_type, rates, top_level

TOP_KEYS = {"predicted", "ground_truth", "six_axis", "uniform_density", "ycb", "agreement_mujoco", "masses"}


# ------------------------------------------------------------------------------ made-up rows
def _sim(ok: bool, reason: str = "slip") -> dict:
    t = {"success": ok, "reason": None if ok else reason, "translation_m": 0.001, "rotation_deg": 1.0,
         "dropped_at_s": None, "wall_s": 1.0}
    return {"success": ok, "reason": None if ok else reason, "mass_kg": 0.1, "volume_source": "mesh", "pieces": 1,
            "wall_s": 1.0, "trials": {"-z": t}}


def _row(name: str, cat: str, split: str, source: str, variant: str, pb: bool, mj: bool, gtype: str = "mug",
         functional: bool | None = None, **more) -> dict:
    row = {"name": name, "category": cat, "split": split, "source": source, "variant": variant, "grasp_type": gtype,
           "grasp": {"synth_success": pb, "synth_reason": None, "synth_penetration_m": 0.001,
                     "mesh_penetration_m": 0.001, "touch_satisfaction": 1.0, "seconds": 1.0},
           "pybullet": _sim(pb), "mujoco": _sim(mj)}
    if source == "predicted":
        row["functional"] = functional
    return row | more


def test_functional_held_needs_held_and_the_right_part():
    rows = [_row("mug/1", "mug", "seen", "predicted", "verify_off", True, True, functional=True),
            _row("mug/2", "mug", "seen", "predicted", "verify_off", True, True, functional=False),  # wrong part
            _row("mug/3", "mug", "seen", "predicted", "verify_off", False, True, functional=True),  # dropped
            {"name": "mug/4", "category": "mug", "split": "seen", "source": "predicted", "variant": "verify_off",
             "grasp_type": "mug", "error": "nothing to grasp", "no_grasp_for": ["pybullet"], "functional": None}]
    block = figures(rows)["predicted"]
    assert block["pybullet"]["per_category"] == {"mug": pytest.approx(0.5)}
    assert block["functional_held"]["per_category"] == {"mug": 0.25}  # only mug/1; no grasp is a failure
    assert block["functional"] == {"n": 3, "rate": pytest.approx(2 / 3)}
    assert block["no_grasp"] == {"errors": 1, "nothing_to_grasp": ["mug/4"], "fallback": []}
    assert top_level({"figures": figures(rows)})["predicted"]["functional_held"]["seen_avg"] == 0.25


def test_per_grasp_type_counts_and_reasons():
    rows = [_row("mug/1", "mug", "seen", "ground_truth", "verify_off", True, True, "mug"),
            _row("mug/2", "mug", "seen", "ground_truth", "verify_off", False, True, "mug"),
            _row("cup/1", "cup", "seen", "ground_truth", "verify_off", False, True, "mug"),
            _row("hammer/1", "hammer", "unseen", "ground_truth", "verify_off", True, False, "hammer"),
            {"name": "hammer/2", "category": "hammer", "split": "unseen", "source": "ground_truth",
             "grasp_type": "hammer", "error": "x", "no_grasp_for": ["pybullet", "mujoco"]}]
    got = per_grasp_type(rows, "pybullet")
    assert {t: (v["n"], v["held"]) for t, v in got.items()} == {"hammer": (2, 1), "mug": (3, 1)}
    assert got["mug"]["failure_reasons"] == {"slip": 2} and got["hammer"]["failure_reasons"] == {"no_grasp": 1}
    top = top_level({"figures": figures(rows)})
    assert top["per_grasp_type"]["mug"]["n"] == 3 and top["per_grasp_type"]["hammer"]["rate"] == 0.5


def test_report_keys_verify_on_and_mujoco_beside_the_verify_off_ones():
    verified = {"simulator": "mujoco", "held": True, "axes_held": ["-z"], "axes_tried": ["-z"], "seconds": 0.5}
    rows = []
    for source in ("ground_truth", "predicted"):
        rows += [_row("mug/1", "mug", "seen", source, "verify_off", False, False, functional=True),
                 _row("mug/1", "mug", "seen", source, "verify_on", True, False, functional=True, verified=verified),
                 _row("mug/1", "mug", "seen", source, "before", False, True, functional=True,
                      pybullet_legacy=_sim(True), mujoco_legacy=_sim(True))]
    top = top_level({"figures": figures(rows)})
    assert TOP_KEYS | {"per_grasp_type", "verify_on", "mujoco", "before", "judging"} <= set(top)
    assert TOP_KEYS <= set(top["verify_on"]) and TOP_KEYS <= set(top["mujoco"]["verify_off"])
    assert TOP_KEYS <= set(top["mujoco"]["verify_on"])
    assert top["ground_truth"]["seen_avg"] == 0.0 and top["verify_on"]["ground_truth"]["seen_avg"] == 1.0
    assert top["mujoco"]["verify_on"]["ground_truth"]["seen_avg"] == 0.0
    assert top["mujoco"]["verify_off"]["judged_by"] == "mujoco"
    assert top["judging"]["verify_simulator"] == "mujoco" and top["judging"]["verify_on_goals_judged_by"] == "pybullet"
    assert top["judging"]["same_simulator_figure"] == "mujoco.verify_on"
    b = top["before"]["ground_truth"]
    assert b["legacy_close"]["seen_avg"] == 1.0 and b["execution_targets"]["seen_avg"] == 0.0
    assert figures(rows)["verify_on"]["ground_truth"]["verified"]["verified_held"] == 1.0


def test_shards_take_disjoint_categories_and_all_of_them():
    items = [ev.Item(f"{c}/{i}", c, "seen", load=lambda: None) for c in ("mug", "hammer", "pen", "key", "drill")
             for i in range(3)] + [ev.Item("025_mug", "mug", "ycb", load=lambda: None)]
    parts = [ev.shard_items(items, (i, 2)) for i in range(2)]
    cats = [{it.category for it in p} for p in parts]
    assert not cats[0] & cats[1] and cats[0] | cats[1] == {"mug", "hammer", "pen", "key", "drill"}
    assert sorted(it.name for p in parts for it in p) == sorted(it.name for it in items)
    assert any(it.name == "025_mug" for it in parts[0 if "mug" in cats[0] else 1])  # a scan goes with its category
    weights = sorted(sum(2.0 if it.split == "ycb" else 1.0 for it in p) for p in parts)
    assert weights == [8.0, 9.0]  # 17 in all (mug: 3 objects and a scan of weight 2): as even as it gets
    with pytest.raises(ev.EvalError):
        ev.EvalConfig(shard=(2, 2))


def test_columns_of_each_variant():
    cfg = ev.EvalConfig()
    item = ev.Item("mug/1", "mug", "seen", load=lambda: None)
    assert set(ev.columns_for(item, "verify_off", cfg, six_here=True)) == {
        "pybullet", "mujoco", "pybullet_uniform", "mujoco_uniform", "six_axis", "six_axis_mujoco"}
    assert set(ev.columns_for(item, "verify_on", cfg, six_here=False)) == {"pybullet", "mujoco"}
    before = ev.columns_for(item, "before", cfg, six_here=True)
    assert set(before) == {"pybullet", "mujoco", "pybullet_legacy", "mujoco_legacy"}
    assert before["pybullet_legacy"].protocol == "legacy" and before["pybullet"].protocol == "current"
    scan = ev.columns_for(ev.Item("025_mug", "mug", "ycb", load=lambda: None), "before", cfg, six_here=False)
    assert set(scan) == {"six_axis", "six_axis_mujoco", "six_axis_legacy"}


def test_verify_on_options():
    from ccfg.synthesis.options import GraspOptions

    cfg = ev.EvalConfig(k=2, verify_budget_s=1.5)
    assert ev.grasp_options(cfg, "verify_off") == GraspOptions(k=2, rotation_prior="default")
    if "verify" in GraspOptions.__dataclass_fields__:
        on = ev.grasp_options(cfg, "verify_on")
        assert on.verify is True and on.verify_budget_s == 1.5  # type: ignore[attr-defined]
    else:  # before the verify option exists: a one-line error, not a row of failures
        with pytest.raises(ev.EvalError, match="verify"):
            ev.grasp_options(cfg, "verify_on")


# ------------------------------------------------------------------------------ the tiny catalog
@pytest.fixture(scope="module")
def _real_grasps() -> dict:
    return {}


def _fake_world(monkeypatch, store_grasps: dict) -> list[tuple]:
    """A real synthesis (few steps, cached per object) behind a stand-in that marks verify-on grasps as verified;
    a stand-in simulation (held when the palm is above the object's centre); returns the trials run."""
    from ccfg.synthesis import synthesize as synth

    real = synth.synthesize
    ran: list[tuple] = []

    def synthesize(target, opts, tuning=None):
        ran.append(("synthesize", target.mesh is not None))
        verify = bool(getattr(opts, "verify", False)) or opts.seed == 7
        key = target.obj.mesh.vertices.shape[0]  # the object's (the predicted stand-in's is its ground truth's)
        if key not in store_grasps:  # the plain options: the real verify step is not what this tests
            plain = dataclasses.replace(opts, seed=0, **({"verify": False} if hasattr(opts, "verify") else {}))
            store_grasps[key] = real(target, plain, tuning)[0].to_dict()
        d = copy.deepcopy(store_grasps[key])
        if verify:
            d["verified"] = {"simulator": "mujoco", "held": True, "axes_held": ["-z"], "axes_tried": ["-z"],
                             "drift_m": 0.001, "rotation_deg": 1.0, "seconds": 0.2, "cached": False}
        return [type("G", (), {"to_dict": lambda self, d=d: d})()]

    def trial(grasp_json, mesh, item, column, ctx):
        ran.append((item.name, column.simulator, column.axes, column.mass, column.protocol))
        ok = bool(grasp_json.get("verified")) or column.protocol == "legacy"
        return {"success": ok, "reason": None if ok else "slip", "mass": {"mass_kg": 0.2, "volume_source": "mesh"},
                "pieces": 1, "timings": {"total": 0.01},
                "trials": [{"axis": a, "success": ok, "reason": None if ok else "slip", "translation_m": 0.001,
                            "rotation_deg": 1.0, "dropped_at_s": None, "wall_s": 0.01} for a in column.axes]}

    monkeypatch.setattr(synth, "synthesize", synthesize)
    monkeypatch.setattr(ev, "trial", trial)
    return ran


def _verify_on_options(monkeypatch):
    """``GraspOptions(verify=True)`` where the option exists; before it does, a seed of 7 stands for it."""
    from ccfg.synthesis.options import GraspOptions

    if "verify" not in GraspOptions.__dataclass_fields__:
        real = ev.grasp_options
        monkeypatch.setattr(ev, "grasp_options", lambda cfg, variant: dataclasses.replace(
            real(cfg, "verify_off"), seed=7) if variant == "verify_on" else real(cfg, variant))


def test_shards_then_merge_on_the_tiny_catalog(small_store, monkeypatch, tmp_path: Path, _real_grasps):
    ran = _fake_world(monkeypatch, _real_grasps)
    _verify_on_options(monkeypatch)
    # fixed fingerprints: the sources may change under a shared working tree between the shards and the merge
    monkeypatch.setattr(ev, "synthesis_fingerprint", lambda: "synth")
    monkeypatch.setattr(ev, "simulation_fingerprint", lambda simulator, protocol="current": simulator + protocol)
    cache = tmp_path / "cache.jsonl"
    # the predicted codes stand-in: the labelled mesh itself (the ground truth's grasp then measured on its own
    # ground truth; the stand-in synthesiser makes the ground-truth rows first)
    monkeypatch.setattr(ev, "predictor", lambda: None)
    monkeypatch.setattr(ev, "predicted_input", lambda mesh, seed: (mesh, "pca", "mug", {"codes": "predicted"}))
    cfg = dict(per_category=1, k=1, steps=(5, 10), ycb=False, six_axis_per_category=1)
    with pytest.raises(ev.EvalError, match="not in the cache"):
        ev.evaluate(ev.EvalConfig(**cfg), cache, merge=True)
    reps = [ev.evaluate(ev.EvalConfig(**cfg, shard=(i, 2)), cache) for i in range(2)]
    cats = [{r["category"] for r in rep["rows"]} for rep in reps]
    assert not cats[0] & cats[1] and cats[0] | cats[1] == {"mug", "hammer"}
    assert all(t[1] for t in ran if t[0] == "synthesize")  # verify has the mesh to simulate
    n_trials = len(ran)
    merged = ev.evaluate(ev.EvalConfig(**cfg), cache, merge=True)
    assert len(ran) == n_trials  # the merge simulates nothing
    rows = merged["rows"]
    assert {(r["name"].split("/")[0], r["source"], r["variant"]) for r in rows} == {
        (c, s, v) for c in ("mug", "hammer") for s in ("ground_truth", "predicted")
        for v in ("verify_off", "verify_on", "before")}
    assert all(isinstance(r["functional"], bool) for r in rows if r["source"] == "predicted")
    assert sorted(rows, key=str) == sorted(reps[0]["rows"] + reps[1]["rows"], key=str)
    assert merged["wall"]["per_shard_s"].keys() == {"0/2", "1/2"} and merged["wall"]["span_s"] > 0
    top = top_level(merged)
    assert not [r["error"] for r in rows if "error" in r]
    assert top["ground_truth"]["seen_avg"] == 0.0  # verify off: the stand-in drops unverified grasps
    assert top["verify_on"]["ground_truth"]["seen_avg"] == 1.0  # the verified grasp of the verify-on answer
    assert top["before"]["ground_truth"]["legacy_close"]["seen_avg"] == 1.0
    fh = top["verify_on"]["predicted"]["functional_held"]
    assert fh["per_category"].keys() == {"mug", "hammer"}
    assert all(fh["per_category"][c] <= 1.0 for c in fh["per_category"])
    on = [r for r in rows if r["variant"] == "verify_on"]
    assert all(r["verified"]["held"] and r["verified"]["simulator"] == "mujoco" for r in on)
    assert {(t[3], t[2]) for t in ran if len(t) == 5 and t[1] == "pybullet" and t[4] == "current"} >= {
        ("real", ("-z",)), ("uniform", ("-z",)), ("real", ev.SIX_AXES)}
    again = ev.evaluate(ev.EvalConfig(**cfg, shard=(0, 2)), cache)  # resumed: rows from the cache
    assert len(ran) == n_trials and again["rows"] == reps[0]["rows"] and not merged["code_changed_since"]
    # the code changes after the shards ran: the merge still takes their rows (of one version), and says so
    monkeypatch.setattr(ev, "synthesis_fingerprint", lambda: "synth, changed")
    later = ev.evaluate(ev.EvalConfig(**cfg), cache, merge=True)
    assert later["code_changed_since"] and sorted(later["rows"], key=str) == sorted(rows, key=str)
    ev.evaluate(ev.EvalConfig(**cfg, shard=(0, 2)), cache)  # one shard again, on the new code: recomputed
    assert len(ran) > n_trials
    with pytest.raises(ev.EvalError, match="2 code versions"):
        ev.evaluate(ev.EvalConfig(**cfg), cache, merge=True)


def test_ground_truth_link_distances_reproduce_the_grasps_own(small_store):
    """A ground-truth grasp measured on its own ground truth gives back its own link distances (the frame map
    from the caller's frame to the model's is right), and it is functional exactly when they are in 1 cm."""
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import synthesize

    gi = from_store("mug/0002")
    g = synthesize(gi.target(), GraspOptions(k=1, steps=(10, 20)))[0]
    got = ev.ground_truth_link_distances(g.to_dict(), gi.mesh_in_metres(), list(gi.touch_codes), gi.frame)
    own = {d.link: d.distance_m for d in g.link_distances if d.required}
    assert set(got["required"]) == set(own)
    for link, d in own.items():
        assert got["distance_m"][link] == pytest.approx(d, abs=2e-4)
    assert got["functional"] == all(d <= ev.FUNCTIONAL_M for d in own.values())
    far = g.to_dict()
    far["palm_pose"]["matrix"][0][3] += 0.2  # the hand 20 cm off: no link on its part
    assert not ev.ground_truth_link_distances(far, gi.mesh_in_metres(), list(gi.touch_codes), gi.frame)["functional"]


def test_rates_of_a_verdict_function():
    rows = [_row("mug/1", "mug", "seen", "ground_truth", "verify_off", True, False)]
    assert rates(rows, lambda r: not r["pybullet"]["success"])["per_category"] == {"mug": 0.0}



def test_the_old_protocol_steps_the_closing_joints_0_1_rad_from_the_contact_posture():
    import numpy as np

    pytest.importorskip("ccfg.synthesis.execution")
    from ccfg.synthesis.physics.protocol import closing_direction
    from ccfg.synthesis.synthesize import default_hand

    hand = default_hand()
    lower, upper = hand.lower.double().numpy(), hand.upper.double().numpy()
    q = (lower + upper) / 2
    pose = ev.legacy_pose({"joint_positions": q.tolist(), "palm_pose": {"matrix": np.eye(4).tolist()}})
    stages = pose.stages()
    closed = np.clip(q + 0.1 * closing_direction(hand.joint_names), lower, upper)
    assert np.allclose(stages.pregrasp, q) and np.allclose(stages.grasp, closed) and np.allclose(stages.squeeze, closed)
    assert (closed != q).sum() >= 10  # the flexion joints of five fingers moved
    proto = ev.legacy_protocol()
    assert proto.grasp_s == 0.0 and proto.squeeze_s == ev.LEGACY_CLOSE_S


def test_the_before_synthesiser_switches_off_this_issues_optimiser_terms(monkeypatch):
    from ccfg.synthesis import optimizer

    real = optimizer.OptimizerConfig
    on = dataclasses.replace(real(), weights=dataclasses.replace(real().weights, wrench=2.0, pinch=1.0),
                             contact_offset_m=0.002)
    monkeypatch.setattr(optimizer, "OptimizerConfig", lambda: on)
    cfg = ev.before_tuning().config
    assert cfg.weights.wrench == 0.0 and cfg.weights.pinch == 0.0 and cfg.contact_offset_m == 0.0
    assert cfg.weights.attraction == on.weights.attraction and cfg.steps2 == on.steps2
    monkeypatch.setattr(optimizer, "OptimizerConfig", real)
    d = real()
    if all(getattr(d.weights, k) == v for k, v in ev.BEFORE_WEIGHTS.items()) and all(
            getattr(d, k) == v for k, v in ev.BEFORE_CONFIG.items()):  # off by default: the verify-off grasps
        assert ev.before_tuning() is None
