"""The success protocol end to end on a cylinder with a known-good grasp: holds; controls fail; deterministic.

The grasp (``data/cylinder_grasp.json``) was synthesised once by ``ccfg.synthesis`` and is kept fixed
so that this test checks the simulator, not the optimiser.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ccfg.synthesis.physics.protocol import PROTOCOL, ProtocolError
from ccfg.synthesis.physics.scene import HandPose
from ccfg.synthesis.physics.simulate import TrialSpec, object_body, simulate

DATA = json.loads((Path(__file__).parent / "data" / "cylinder_grasp.json").read_text())


@pytest.fixture(scope="module")
def home(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ccfg_home")


@pytest.fixture(scope="module")
def cylinder() -> trimesh.Trimesh:
    o = DATA["object"]
    return trimesh.creation.cylinder(radius=o["radius_m"], height=o["height_m"], sections=o["sections"])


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
    assert len(res.frames) == 5 and all(Path(f).stat().st_size > 1000 for f in res.frames)  # 0, .5, 1.5, 1.75, 2 s


def test_bad_requests(pose, cylinder, body):
    with pytest.raises(ProtocolError):
        simulate(pose, cylinder, trials=TrialSpec(gravity_axes=("down",)), body=body)
    with pytest.raises(ProtocolError):
        simulate(pose, cylinder, simulator="isaac", body=body)  # type: ignore[arg-type]
    with pytest.raises(ProtocolError):
        HandPose(np.zeros(21), np.eye(4))
