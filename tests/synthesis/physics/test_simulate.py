"""The success protocol end to end on a cylinder with a known-good grasp: holds; controls fail; deterministic.

The trials execute the grasp's execution targets (pre-grasp, grasp, squeeze). The grasp
(``data/cylinder_grasp.json``) was synthesised once by ``ccfg.synthesis`` and is kept fixed so that this test
checks the simulator, not the optimiser.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ccfg.synthesis.physics.protocol import PROTOCOL, ProtocolError
from ccfg.synthesis.physics.scene import HandPose
from ccfg.synthesis.physics.simulate import TrialSpec, object_body, simulate

DATA = json.loads((Path(__file__).parent / "data" / "cylinder_grasp.json").read_text())


@pytest.fixture(scope="module")
def home(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ccfg_home")


@pytest.fixture(scope="module")
def pose() -> HandPose:
    return HandPose(np.array(DATA["joint_positions"]), np.array(DATA["palm_matrix"]))


@pytest.fixture(scope="module")
def body(cylinder, home):
    return object_body(cylinder, home=home)


@pytest.fixture(scope="module")
def held(pose, cylinder, body):
    return simulate(pose, cylinder, body=body)


def test_known_good_grasp_holds(held, body):
    trial = held.trials[0]
    assert held.success and trial.success and trial.reason is None
    assert trial.translation_m < 0.01 and trial.rotation_deg < 10.0
    assert trial.dropped_at_s is None and trial.simulated_s == pytest.approx(PROTOCOL.duration_s, abs=0.01)
    assert len(trial.contact_links_end) >= 5
    volume = np.pi * DATA["object"]["radius_m"] ** 2 * DATA["object"]["height_m"]
    assert held.mass.volume_source == "mesh" and held.mass.mass == pytest.approx(500 * volume, rel=0.01)
    assert held.pieces == len(body.pieces) >= 1


def test_deterministic(pose, cylinder, body):
    short = PROTOCOL.replace(lift_s=1.5, disturb_s=1.0)  # lift and disturbances, at a third of the cost
    a, b = (simulate(pose, cylinder, body=body, trials=TrialSpec(protocol=short)).trials[0] for _ in range(2))
    assert (a.translation_m, a.rotation_deg, a.contact_links_end) == (b.translation_m, b.rotation_deg,
                                                                      b.contact_links_end)
    c = simulate(pose, cylinder, body=body, trials=TrialSpec(protocol=short, seed=1)).trials[0]
    assert c.translation_m != a.translation_m  # the seed draws other disturbances


@pytest.mark.parametrize("control", ["opened", "no_hand", "friction_0"])
def test_controls_fail(control, pose, cylinder, body):
    grasp = pose.opened() if control == "opened" else pose
    spec = TrialSpec(with_hand=control != "no_hand",
                     protocol=PROTOCOL.replace(friction=0.0) if control == "friction_0" else PROTOCOL)
    res = simulate(grasp, cylinder, body=body, trials=spec)
    trial = res.trials[0]
    assert not res.success and trial.reason in ("missed_contact", "slip")
    assert trial.dropped_at_s is not None and trial.translation_m > PROTOCOL.drop_m


def test_mujoco_cross_check_holds(pose, cylinder, body):
    res = simulate(pose, cylinder, simulator="mujoco", body=body)
    assert res.success and res.trials[0].translation_m < 0.02
    assert simulate(pose, cylinder, simulator="mujoco", body=body, trials=TrialSpec(with_hand=False)).success is False


def test_axes_reset_between_trials(pose, cylinder, body):
    """A trial run second in one world equals the same trial run alone (the world resets fully)."""
    opened = pose.opened()
    both = simulate(opened, cylinder, trials=TrialSpec(gravity_axes=("-z", "+x")), body=body)
    alone = simulate(opened, cylinder, trials=TrialSpec(gravity_axes=("+x",)), body=body)
    assert both.trials[1].translation_m == alone.trials[0].translation_m


def test_frames(pose, cylinder, body, tmp_path, monkeypatch):
    from ccfg.synthesis.physics import frames

    monkeypatch.setattr(frames, "FRAME_PX", 96)
    res = simulate(pose, cylinder, body=body, simulator="mujoco", frames_dir=tmp_path,
                   trials=TrialSpec(protocol=PROTOCOL.replace(lift_s=1.0, disturb_s=0.5)))
    assert len(res.frames) == 6 and all(Path(f).stat().st_size > 1000 for f in res.frames)  # 0 .3 .8 1.8 2.05 2.3 s
    assert [Path(f).name.split("_")[3] for f in res.frames][:3] == ["start", "grasp", "squeeze"]


def test_bad_requests(pose, cylinder, body):
    with pytest.raises(ProtocolError):
        simulate(pose, cylinder, trials=TrialSpec(gravity_axes=("down",)), body=body)
    with pytest.raises(ProtocolError):
        simulate(pose, cylinder, simulator="isaac", body=body)  # type: ignore[arg-type]
    with pytest.raises(ProtocolError):
        HandPose(np.zeros(21), np.eye(4))


#: A tiny trial: the grasp and squeeze phases in full, lift and disturbances cut to a few steps.
TINY = PROTOCOL.replace(lift_s=0.05, lift_ramp_s=0.02, disturb_s=0.05, disturb_period_s=0.05)


@pytest.mark.parametrize("simulator", ["pybullet", "mujoco"])
def test_trial_executes_the_stages_in_order(simulator, pose, cylinder, body):
    """Hand far from the object (nothing blocks the fingers): it starts at the pre-grasp, reaches the grasp at the
    end of the grasp phase and the squeeze at the end of the squeeze phase; a given execution is executed as given."""
    from ccfg.synthesis.execution import execution_targets
    from ccfg.synthesis.grasp import StageTargets
    from ccfg.synthesis.synthesize import default_hand

    hand = default_hand()
    away = pose.palm.copy()
    away[:3, 3] += (0.0, 0.0, 1.0)  # a metre above the cylinder
    ex = execution_targets(pose.q, hand)
    names = list(hand.joint_names)
    k = names.index("robot0:MFJ2")
    custom = list(ex.squeeze.joint_positions)
    custom[k] = ex.grasp.joint_positions[k] + 0.3  # the record's own squeeze, not one the protocol makes
    ex = ex.model_copy(update={"squeeze": StageTargets(joint_positions=custom,
                                                       actuator_targets=ex.squeeze.actuator_targets)})
    times = (0.0, TINY.grasp_s, TINY.closed_s)
    res = simulate(HandPose(pose.q, away, ex), cylinder, simulator=simulator, body=body,
                   trials=TrialSpec(protocol=TINY, snapshot_times=times))
    snaps = res.trials[0].snapshots
    assert [s.phase for s in snaps] == ["start", "grasp", "squeeze"]
    stages = [np.asarray(ex.pregrasp.joint_positions), pose.q, np.asarray(custom)]
    np.testing.assert_allclose(snaps[0].q, stages[0], atol=1e-6)  # built and reset at the pre-grasp
    free = [names.index(n) for n in ("robot0:FFJ2", "robot0:MFJ2", "robot0:RFJ2", "robot0:LFJ2", "robot0:THJ3")]
    # actuated joints track within a few degrees (the ring finger lags most under the squeeze; a finger's J0
    # follows its tendon's band in MuJoCo and is not checked)
    for snap, want, tol in zip(snaps[1:], stages[1:], (0.05, 0.1), strict=True):
        assert np.abs(np.asarray(snap.q)[free] - want[free]).max() < tol, (snap.phase, simulator)
    assert snaps[2].q[k] - snaps[1].q[k] > 0.2  # the custom squeeze was driven
    assert not res.success and res.trials[0].contact_links_start == []


def test_simulate_a_grasp_record_uses_its_execution(pose, cylinder, body, monkeypatch):
    """``simulate(grasp)`` hands the world and the trial the record's own stages (not ones made afresh)."""
    from types import SimpleNamespace

    from ccfg.synthesis.execution import execution_targets, record_stages
    from ccfg.synthesis.physics import simulate as sim_module
    from ccfg.synthesis.synthesize import default_hand

    ex = execution_targets(pose.q, default_hand(), squeeze_rad=0.05, open_rad=0.02)
    grasp = SimpleNamespace(q=lambda: pose.q, palm_matrix=lambda: pose.palm, execution=ex)
    seen = {}

    def fake_trial(world, stages, joints, props, axis, spec):
        world.reset()
        seen["stages"], seen["start"] = stages, world.joint_positions()
        raise RuntimeError("stop")

    monkeypatch.setattr(sim_module, "run_trial", fake_trial)
    with pytest.raises(RuntimeError, match="stop"):
        simulate(grasp, cylinder, body=body)
    want = record_stages(ex)
    for got, w in zip(seen["stages"], want, strict=True):
        np.testing.assert_array_equal(got, w)
    np.testing.assert_allclose(seen["start"], want.pregrasp, atol=1e-9)
