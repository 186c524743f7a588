"""Protocol pieces: closing direction, disturbance directions, pose change, verdict and failure reasons."""

from __future__ import annotations

import numpy as np
import pytest

from ccfg.synthesis.execution import stage_joints
from ccfg.synthesis.physics.protocol import (
    AXES,
    COUPLING_RATIO,
    PROTOCOL,
    ProtocolError,
    closing_direction,
    disturbance_directions,
    failure_reason,
    gravity_vector,
    lift_offset,
    pose_change,
    verdict,
)
from ccfg.synthesis.rotation import quat_wxyz_to_matrix
from ccfg.synthesis.synthesize import default_hand


def test_closing_direction_is_flexion_only():
    names = tuple(default_hand().joint_names)
    step = dict(zip(names, closing_direction(names)))
    assert step["robot0:FFJ2"] == 1.0 and step["robot0:FFJ1"] == 1.0
    assert step["robot0:FFJ0"] == pytest.approx(COUPLING_RATIO)
    assert step["robot0:FFJ3"] == 0.0 and step["robot0:LFJ4"] == 0.0 and step["robot0:THJ4"] == 0.0
    assert step["robot0:THJ3"] == 1.0 and step["robot0:THJ1"] == -1.0 and step["robot0:THJ0"] == -1.0
    assert PROTOCOL.duration_s == pytest.approx(PROTOCOL.grasp_s + PROTOCOL.squeeze_s + PROTOCOL.lift_s
                                                + PROTOCOL.disturb_s)
    assert not hasattr(PROTOCOL, "close_rad")  # the protocol adds no closing step of its own


def test_closing_moves_fingertips_toward_the_palm_side():
    hand = default_hand()
    import torch

    names = tuple(hand.joint_names)
    lo, hi = hand.lower.double().numpy(), hand.upper.double().numpy()
    q = np.clip(np.full(22, 0.4), lo, hi)
    q[names.index("robot0:THJ0")] = -0.4
    q[names.index("robot0:THJ1")] = 0.0
    tips = [hand.fingertips(torch.as_tensor(v, dtype=hand.lower.dtype)[None])[0].numpy()
            for v in (q, stage_joints(q, names, lo, hi).squeeze)]
    assert (tips[1][1:, 1] < tips[0][1:, 1]).all()  # the four fingers move along the palm normal (-y)


def test_disturbances_are_seeded_unit_vectors():
    d = disturbance_directions(0, "-z")
    assert d.shape == (10, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    np.testing.assert_array_equal(d, disturbance_directions(0, "-z"))
    assert not np.allclose(d, disturbance_directions(1, "-z")) and not np.allclose(d, disturbance_directions(0, "+x"))


def test_gravity_lift_and_axes():
    np.testing.assert_allclose(gravity_vector("-z"), [0, 0, -9.81])
    assert set(AXES) == {"-x", "+x", "-y", "+y", "-z", "+z"}
    with pytest.raises(ProtocolError):
        gravity_vector("down")
    assert lift_offset(0.0) == 0.0 and lift_offset(PROTOCOL.lift_ramp_s) == pytest.approx(PROTOCOL.lift_m)
    assert lift_offset(3.0) == pytest.approx(PROTOCOL.lift_m)


def test_pose_change_and_verdict():
    start = np.eye(4)
    end = np.eye(4)
    end[:3, :3] = quat_wxyz_to_matrix(np.array([np.cos(np.radians(15)), 0, 0, np.sin(np.radians(15))]))
    end[:3, 3] = [0.01, 0, 0]
    moved, turned = pose_change(start, end, np.zeros(3))
    assert moved == pytest.approx(0.01) and turned == pytest.approx(30.0)
    moved_c, _ = pose_change(start, end, np.array([0.1, 0, 0]))  # the centre of mass swings with the turn
    assert moved_c > moved
    assert verdict(0.019, 19.9) and not verdict(0.021, 1.0) and not verdict(0.001, 20.5)


def test_failure_reasons_in_order():
    assert failure_reason(0.006, 0.01, 0) == "penetration_at_start"
    assert failure_reason(0.004, 0.003, 0) == "self_collision"
    assert failure_reason(0.004, 0.001, 1) == "missed_contact"
    assert failure_reason(0.004, 0.001, 5) == "slip"
