"""Physics in the loop (ccfg.synthesis.physics.verify): held candidates first, every simulated one with its
verdict, a budget that runs out, the on-disk verdict cache, its own seed, the coarse collision shape and one
real MuJoCo verify trial end to end (the known-good cylinder grasp of test_simulate, and the same grasp with
the palm 20 cm away)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from ccfg.synthesis.grasp import Grasp, pose_dict
from ccfg.synthesis.options import OptionsError
from ccfg.synthesis.physics import verify
from ccfg.synthesis.physics.assets import cluster_pieces, coarse_pieces
from ccfg.synthesis.physics.protocol import PROTOCOL, SIX_AXES
from ccfg.synthesis.physics.verify import AxisVerdict, verify_grasps

DATA = json.loads((Path(__file__).parent / "data" / "cylinder_grasp.json").read_text())


def grasp_of(q: np.ndarray, palm: np.ndarray, reason: str | None = None) -> Grasp:
    """A full 22-joint grasp record of joints ``q`` (rad) and palm pose ``palm`` (4x4, object frame, m)."""
    from ccfg.synthesis.execution import execution_targets
    from ccfg.synthesis.synthesize import default_hand

    hand = default_hand()
    qt = torch.as_tensor(np.asarray(q, dtype=np.float64))[None].to(hand.lower.dtype)
    with torch.no_grad():
        act = [float(v) for v in hand.actuator_targets(qt)[0]]
        act_real = [float(v) for v in hand.actuator_targets(qt, real=True)[0]]
    pose = pose_dict(np.asarray(palm, dtype=np.float64), link="robot0:palm", units="m", frame="caller")
    return Grasp(
        schema_version=2, grasp_type="mug", seed=0, rank=0, success=True, reason=reason,
        joint_names=list(hand.joint_names), joint_positions=[float(v) for v in q],
        real_joint_names=list(hand.real_joint_names), actuator_names=list(hand.actuator_names),
        actuator_targets=act, real_actuator_names=list(hand.real_actuator_names), real_actuator_targets=act_real,
        palm_pose=pose, palm_pose_normalised=pose, approach_pose=pose, energy={"total": 0.0}, energy_terms={},
        energy_weights={}, link_distances=[], touch_satisfaction=1.0, penetration_m=0.0,
        rotation_candidate={"index": 0, "description": "test", "source": "given", "score": 0.0}, timings={},
        execution=execution_targets(np.asarray(q, dtype=np.float64), hand),
    )


@pytest.fixture(scope="module")
def good() -> Grasp:
    return grasp_of(np.array(DATA["joint_positions"]), np.array(DATA["palm_matrix"]))


@pytest.fixture(scope="module")
def away(good) -> Grasp:
    """The known-good grasp with the palm 20 cm back along its normal: nothing touches the cylinder."""
    palm = np.array(DATA["palm_matrix"])
    palm[:3, 3] += 0.2 * palm[:3, 1]
    return grasp_of(np.array(DATA["joint_positions"]), palm)


# ------------------------------------------------------------------------------ ordering (a scripted trial)
def _candidates(good: Grasp, n: int) -> list[Grasp]:
    """``n`` distinct candidates (their first joint differs: their verdicts are cached apart), ranks 0..n-1."""
    out = []
    for i in range(n):
        q = list(good.joint_positions)
        q[0] += 1e-3 * i
        out.append(good.model_copy(deep=True, update={"joint_positions": q, "rank": i, "reason": None}))
    return out


class Scripted:
    """A trial whose verdicts are given per candidate: ``fails[i]`` is the axis candidate ``i`` fails on
    (``None``: it holds everywhere); records each call."""

    def __init__(self, fails: list[str | None], seconds: float = 0.01):
        self.fails, self.seconds, self.calls = fails, seconds, []

    def __call__(self, grasp, mesh, body, axis, seed):
        i = int(round((grasp.joint_positions[0] - DATA["joint_positions"][0]) / 1e-3))
        self.calls.append((i, axis, seed))
        held = self.fails[i] != axis
        return AxisVerdict(axis, held, 0.004 if held else 0.3, 3.0 if held else 60.0, None if held else "slip",
                           self.seconds)


@pytest.fixture()
def scripted_home(tmp_path, monkeypatch):
    monkeypatch.setattr(verify, "verify_body", lambda mesh, mass_kg, home=None: None)  # the script needs none
    return tmp_path


def test_a_later_candidate_that_holds_ranks_first(good, cylinder, scripted_home):
    grasps = _candidates(good, 4)
    trial = Scripted(["-z", "+x", None, None])
    out = verify_grasps(grasps, cylinder, mass_kg=0.2, budget_s=30.0, home=scripted_home, trial=trial)
    assert [g.rank for g in out] == [0, 1, 2, 3]
    # held first; then held on some axes (grasp 1: -z, +z, -x); then not simulated (3); then failed on -z (0)
    assert [next(k for k, g in enumerate(grasps) if g is o) for o in out] == [2, 1, 3, 0]
    held = out[0].verified
    assert held is not None and held.held and held.axes_held == list(SIX_AXES) == held.axes_tried
    assert held.simulator == "mujoco" and held.drift_m == pytest.approx(0.004) and not held.cached
    first = grasps[0].verified
    assert first is not None and not first.held and first.axes_tried == ["-z"] and first.axes_held == []
    second = grasps[1].verified
    assert second is not None and second.axes_tried == list(SIX_AXES[:4]) and second.axes_held == list(SIX_AXES[:3])
    assert second.drift_m == pytest.approx(0.3) and second.rotation_deg == pytest.approx(60.0)  # the worst axis
    assert grasps[3].verified is None  # never simulated: one had held already
    assert "did not hold with gravity along -z" in grasps[0].reason and out[0].reason is None
    assert [c[:2] for c in trial.calls] == [(0, "-z")] + [(1, a) for a in SIX_AXES[:4]] + [(2, a) for a in SIX_AXES]
    assert {c[2] for c in trial.calls} == {verify.VERIFY_SEED} and verify.VERIFY_SEED != 0  # never the eval's seed


def test_none_held_says_so_plainly(good, cylinder, scripted_home):
    grasps = _candidates(good, 3)
    out = verify_grasps(grasps, cylinder, mass_kg=0.2, budget_s=30.0, home=scripted_home,
                        trial=Scripted(["-z", "-y", "+z"]))
    # none held: the most axes held first (-y fails after 4 axes, +z after 1), the -z failure last
    assert [next(k for k, g in enumerate(grasps) if g is o) for o in out] == [1, 2, 0]
    assert [g.rank for g in out] == [0, 1, 2]
    assert all(g.verified is not None and not g.verified.held for g in out)
    assert "verify: none of the 3 candidates simulated held on all 6 gravity axes" in out[0].reason


def test_a_budget_that_runs_out_leaves_the_rest_unverified(good, cylinder, scripted_home, monkeypatch):
    clock = {"t": 0.0}

    class Clock:
        @staticmethod
        def perf_counter() -> float:
            return clock["t"]

    class Slow(Scripted):
        def __call__(self, *args):
            clock["t"] += 0.5  # every trial takes half a second
            return super().__call__(*args)

    monkeypatch.setattr(verify, "time", Clock)
    grasps = _candidates(good, 4)
    trial = Slow([None, None, None, None])
    out = verify_grasps(grasps, cylinder, mass_kg=0.2, budget_s=1.2, home=scripted_home, trial=trial)
    assert len(trial.calls) == 3  # started at 0, 0.5 and 1.0 s; none at 1.5 s
    assert out == grasps
    first = out[0].verified
    assert first is not None and not first.held and first.axes_tried == list(SIX_AXES[:3]) == first.axes_held
    assert [g.verified for g in out[1:]] == [None, None, None]
    assert "held on 3 of 6 gravity axes" in out[0].reason and "3 not simulated: the budget ran out" in out[0].reason


def test_verdicts_come_from_the_cache_the_second_time(good, cylinder, scripted_home):
    first = Scripted(["-z", None])
    verify_grasps(_candidates(good, 2), cylinder, mass_kg=0.2, budget_s=30.0, home=scripted_home, trial=first)
    again = Scripted(["-z", None])
    out = verify_grasps(_candidates(good, 2), cylinder, mass_kg=0.2, budget_s=30.0, home=scripted_home, trial=again)
    assert len(first.calls) == 7 and again.calls == []
    assert out[0].verified is not None and out[0].verified.held and out[0].verified.cached
    other_mass = Scripted(["-z", None])  # the mass keys the verdict
    verify_grasps(_candidates(good, 2), cylinder, mass_kg=0.3, budget_s=30.0, home=scripted_home, trial=other_mass)
    assert len(other_mass.calls) == 7


def test_a_budget_must_be_positive(good, cylinder, scripted_home):
    with pytest.raises(OptionsError):
        verify_grasps([good], cylinder, mass_kg=0.2, budget_s=0.0, home=scripted_home, trial=Scripted([None]))


def test_no_mesh_leaves_verdicts_null(good):
    out = verify.mark_no_mesh([good.model_copy(deep=True)])
    assert out[0].verified is None and "verify needs a mesh" in out[0].reason


# ------------------------------------------------------------------------------ the collision shape
def test_coarse_pieces_cap_pieces_and_vertices():
    rng = np.random.default_rng(0)
    pieces = [rng.normal(size=(200, 3)) * 0.01 + [0.03 * k, 0.0, 0.0] for k in range(10)]
    out = coarse_pieces(pieces, max_pieces=3, max_vertices=16)
    assert len(out) == 3 and all(4 <= len(p) <= 16 for p in out)
    lo, hi = np.min([p.min(0) for p in pieces], 0), np.max([p.max(0) for p in pieces], 0)
    assert np.all(np.min([p.min(0) for p in out], 0) >= lo - 1e-12)  # inside the originals' hulls
    assert np.all(np.max([p.max(0) for p in out], 0) <= hi + 1e-12)
    kept = coarse_pieces(pieces[:2], max_pieces=8, max_vertices=1000)
    assert len(kept) == 2  # under the cap: nothing merged


def test_cluster_pieces_cover_an_elongated_object_in_slabs():
    box = trimesh.creation.box((0.2, 0.03, 0.02))
    out = cluster_pieces(box, n_pieces=4, max_vertices=32)
    assert len(out) == 4 and all(len(p) <= 32 for p in out)
    lo, hi = np.min([p.min(0) for p in out], 0), np.max([p.max(0) for p in out], 0)
    assert np.allclose(lo, box.bounds[0], atol=0.004) and np.allclose(hi, box.bounds[1], atol=0.004)
    for p in out:  # each chunk spans the cross-section (a slab), not one face of it
        assert np.ptp(p[:, 1]) > 0.025 and np.ptp(p[:, 2]) > 0.015
    assert [q.tolist() for q in cluster_pieces(box, 4, 32)] == [q.tolist() for q in out]  # seeded


# ------------------------------------------------------------------------------ real MuJoCo
def test_the_verify_trial_is_short_and_on_its_own_seed():
    assert verify.VERIFY_PROTOCOL.duration_s < PROTOCOL.duration_s / 3
    for phase in (verify.VERIFY_PROTOCOL.lift_s, verify.VERIFY_PROTOCOL.disturb_s,
                  verify.VERIFY_PROTOCOL.disturb_period_s, verify.VERIFY_PROTOCOL.lift_ramp_s):
        assert abs(phase / verify.TIME_STEP_S - round(phase / verify.TIME_STEP_S)) < 1e-9  # whole steps
    assert verify.settings()["mujoco"]["time_step_s"] == verify.TIME_STEP_S


def test_real_verify_puts_the_held_grasp_first(good, away, cylinder, tmp_path):
    grasps = [away.model_copy(deep=True), good.model_copy(deep=True, update={"rank": 1})]
    out = verify_grasps(grasps, cylinder, mass_kg=0.2, budget_s=60.0, home=tmp_path)
    assert out[0].joint_positions == good.joint_positions and out[0].rank == 0 and out[1].rank == 1
    top, rest = out[0].verified, out[1].verified
    assert top is not None and top.held and top.axes_held == list(SIX_AXES) and top.drift_m < 0.02
    assert rest is not None and not rest.held and rest.axes_tried == ["-z"]
    assert top.seconds < 20 and not top.cached
    again = verify_grasps([g.model_copy(deep=True) for g in grasps], cylinder, mass_kg=0.2, budget_s=60.0,
                          home=tmp_path)
    assert again[0].verified is not None and again[0].verified.cached and again[0].verified.held
