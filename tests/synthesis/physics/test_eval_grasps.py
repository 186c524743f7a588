"""The Table 2 evaluation's bookkeeping: the resumable cache and the summaries (on made-up rows)."""

from __future__ import annotations

import pytest

from ccfg.synthesis.tools.eval_grasps import Cache, headline, summarise


def _trial(success: bool, reason: str | None = None) -> dict:
    t = {"success": success, "reason": reason, "translation_m": 0.001 if success else 0.5, "rotation_deg": 1.0,
         "translation_after_close_m": 0.001, "rotation_after_close_deg": 1.0, "start_penetration_m": 0.001,
         "self_penetration_m": 0.0, "dropped_at_s": None if success else 1.0, "wall_s": 1.0, "links_closed": 5}
    return {"success": success, "reason": reason, "mass_kg": 0.1, "volume_source": "mesh", "pieces": 2, "wall_s": 1.0,
            "trials": {"-z": t}}


def _row(name, cat, split, pb, mj, source="ground_truth"):
    return {"name": name, "category": cat, "split": split, "source": source, "grasp_type": "hammer",
            "grasp": {"synth_success": True, "synth_reason": None, "synth_penetration_m": 0.001,
                      "mesh_penetration_m": 0.002, "touch_satisfaction": 1.0, "seconds": 1.0},
            "pybullet": _trial(pb, None if pb else "slip"), "mujoco": _trial(mj, None if mj else "slip")}


def test_cache_resumes_and_survives_a_cut_line(tmp_path):
    path = tmp_path / "c.jsonl"
    c = Cache(path)
    c.put("a", {"x": 1})
    c.put("b", [1, 2])
    with open(path, "a") as f:
        f.write('{"key": "c", "val')  # a crash in the middle of a write
    again = Cache(path)
    assert again.get("a") == {"x": 1} and again.get("b") == [1, 2] and again.get("c") is None


def test_summaries():
    rows = [_row("bottle/1", "bottle", "seen", True, True), _row("bottle/2", "bottle", "seen", False, True),
            _row("drill/1", "drill", "unseen", True, False), _row("drill/2", "drill", "unseen", True, True),
            _row("knife/1", "knife", "seen", True, True)]
    fig = summarise(rows)
    gt = fig["ground_truth"]
    assert gt["pybullet"]["per_category"] == {"bottle": 0.5, "drill": 1.0, "knife": 1.0}
    assert gt["pybullet"]["seen_avg"] == pytest.approx(0.75) and gt["pybullet"]["unseen_avg"] == 1.0
    assert gt["pybullet"]["seen_objects"] == {"n": 3, "rate": pytest.approx(2 / 3)}
    assert gt["agreement_mujoco"]["rate"] == pytest.approx(0.6) and gt["agreement_mujoco"]["n"] == 5
    assert gt["failure_reasons"] == {"slip": 1}
    assert fig["predicted"] is None
    h = headline({"figures": fig})
    assert h["predicted"] is None and h["ground_truth"]["seen_avg"] == pytest.approx(0.75)
    assert h["agreement_mujoco"] == pytest.approx(0.6)


def test_no_grasp_counts_as_a_failed_trial():
    """A pipeline that gives no grasp (predicted codes touching nothing) fails every trial it was due, with
    reason no_grasp; it never enters the simulator agreement."""
    nothing = {"name": "drill/3", "category": "drill", "split": "unseen", "source": "predicted",
               "grasp_type": "drill", "error": "ObjectModelError: nothing to grasp", "no_grasp_for": ["pybullet"]}
    scan = {"name": "006_mustard_bottle", "category": "bottle", "split": "ycb", "source": "predicted",
            "grasp_type": "bottle", "error": "ObjectModelError: nothing to grasp", "no_grasp_for": ["six_axis"]}
    rows = [_row("drill/1", "drill", "unseen", True, True, "predicted"), nothing, scan]
    fig = summarise(rows)["predicted"]
    assert fig["pybullet"]["per_category"] == {"drill": 0.5}
    assert fig["failure_reasons"] == {"no_grasp": 1}
    assert fig["mujoco"]["per_category"] == {"drill": 1.0} and fig["agreement_mujoco"]["n"] == 1
    assert fig["ycb"]["per_object"] == {"006_mustard_bottle": False} and fig["ycb"]["avg"] == 0.0


def test_uniform_density_row_beside_the_real_mass_rows():
    """Real-mass verdicts fill the pybullet row, the same grasps at the uniform density their own row."""
    rows = [_row("bottle/1", "bottle", "seen", True, True) | {"pybullet_uniform": _trial(False, "slip")},
            _row("drill/1", "drill", "unseen", False, True) | {"pybullet_uniform": _trial(True)}]
    fig = summarise(rows)["ground_truth"]
    assert fig["pybullet"]["per_category"] == {"bottle": 1.0, "drill": 0.0}
    assert fig["uniform_density"]["per_category"] == {"bottle": 0.0, "drill": 1.0}
    h = headline({"figures": {"ground_truth": fig, "predicted": None}})
    assert h["uniform_density"]["ground_truth"]["seen_avg"] == 0.0 and h["uniform_density"]["predicted"] is None
    assert "real masses" in h["masses"]


def _two_rows_of_one_object(monkeypatch, tmp_path, bodies) -> list[str]:
    """The trials ``iter_rows`` runs for one catalog object's two rows (ground-truth and predicted grasps):
    pybullet at real mass, at uniform density, MuJoCo and six axes each; the simulation and the body are
    stand-ins (this counts the bodies built, nothing else). Returns the masses of the bodies built."""
    from types import SimpleNamespace

    import trimesh

    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.physics import simulate as sim
    from ccfg.synthesis.physics.protocol import DOWN, SIX_AXES
    from ccfg.synthesis.tools import eval_grasps as ev

    built: list[str] = []
    monkeypatch.setattr(ev, "_body", lambda mesh, item, mass, density: built.append(mass) or mass)
    monkeypatch.setattr(sim, "simulate", lambda g, mesh, **kw: SimpleNamespace(as_dict=lambda: {"body": kw["body"]}))
    monkeypatch.setattr(Grasp, "from_dict", staticmethod(lambda d: SimpleNamespace(
        joint_positions=d["q"], palm_pose=SimpleNamespace(matrix=[[1.0]]))))
    mesh = SimpleNamespace(mesh=trimesh.creation.box())
    item = ev.Item("box/0", "mug", "seen", load=lambda: None)
    ctx = ev.TrialContext(Cache(tmp_path / "c.jsonl"), bodies=bodies)
    for q in ([0.1], [0.2]):
        for column in (ev.Column("pybullet", DOWN), ev.Column("pybullet", DOWN, "uniform"),
                       ev.Column("mujoco", DOWN), ev.Column("pybullet", SIX_AXES)):
            assert ev.trial({"q": q}, mesh, item, column, ctx) == {"body": column.mass}
    return built


def test_an_objects_real_and_uniform_bodies_are_each_built_once(monkeypatch, tmp_path):
    from ccfg.synthesis.physics.simulate import BodyCache

    assert _two_rows_of_one_object(monkeypatch, tmp_path, BodyCache()) == ["real", "uniform"]
    # one entry (the old clear-on-miss cache): the real-mass body is built again after every uniform trial
    assert _two_rows_of_one_object(monkeypatch, tmp_path / "one", BodyCache(size=1)) == [
        "real", "uniform", "real", "uniform", "real"]


def test_body_cache_drops_the_least_recently_used():
    from ccfg.synthesis.physics.simulate import BodyCache

    cache = BodyCache(size=2)
    for key in ("a", "b", "a", "c", "a", "b"):
        cache.get(key, lambda key=key: key.upper())
    assert cache.built == 4  # a, b, c, then b again (dropped when c came: a was used after it)
