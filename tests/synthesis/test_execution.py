"""Execution targets: the squeeze goes past the contact posture on the closing joints only (sign, tendon
coupling, limits), the pre-grasp opens them, and every stage comes with its actuator targets."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccfg.synthesis.execution import (
    FINGERS,
    PREGRASP_OPEN_RAD,
    SQUEEZE_RAD,
    ExecutionError,
    execution_targets,
    record_stages,
    stage_joints,
)
from ccfg.synthesis.physics.protocol import CLOSING_SIGN, COUPLING_RATIO
from ccfg.synthesis.synthesize import default_hand


@pytest.fixture(scope="module")
def hand():
    return default_hand()


@pytest.fixture(scope="module")
def limits(hand):
    return tuple(hand.joint_names), hand.lower.double().numpy(), hand.upper.double().numpy()


def _mid(limits) -> np.ndarray:
    _, lo, hi = limits
    return (lo + hi) / 2


def test_squeeze_is_beyond_contact_on_closing_joints_only(limits):
    names, lo, hi = limits
    q = _mid(limits)
    st = stage_joints(q, names, lo, hi)
    step = dict(zip(names, st.squeeze - q))
    s = SQUEEZE_RAD["index"]
    assert s > 0 and step["robot0:FFJ2"] == pytest.approx(s) and step["robot0:FFJ1"] == pytest.approx(s)
    assert step["robot0:FFJ0"] == pytest.approx(COUPLING_RATIO * s)  # the tendon's ratio times J1's step
    assert step["robot0:THJ3"] == pytest.approx(SQUEEZE_RAD["thumb"])
    assert step["robot0:THJ1"] == pytest.approx(-SQUEEZE_RAD["thumb"])  # the thumb flexes negative
    assert step["robot0:THJ0"] == pytest.approx(-SQUEEZE_RAD["thumb"])
    for name in ("robot0:FFJ3", "robot0:LFJ4", "robot0:THJ4", "robot0:THJ2"):  # spread joints keep the grasp
        assert step[name] == 0.0
    closing = np.array([n in CLOSING_SIGN for n in names])
    sign = np.array([CLOSING_SIGN.get(n, 0.0) for n in names])
    assert (sign[closing] * (st.squeeze - q)[closing] > 0).all()  # strictly past contact, each closing joint
    np.testing.assert_array_equal(st.grasp, q)


def test_pregrasp_is_more_open_than_the_grasp(limits):
    names, lo, hi = limits
    q = _mid(limits)
    st = stage_joints(q, names, lo, hi)
    sign = np.array([CLOSING_SIGN.get(n, 0.0) for n in names])
    closing = sign != 0
    assert (sign[closing] * (st.pregrasp - q)[closing] < 0).all()
    assert dict(zip(names, q - st.pregrasp))["robot0:FFJ2"] == pytest.approx(PREGRASP_OPEN_RAD)
    np.testing.assert_array_equal(st.pregrasp[~closing], q[~closing])
    # a caller's approach posture: its spread joints kept, never closer than the opened grasp
    given = q.copy()
    given[names.index("robot0:FFJ2")] = lo[names.index("robot0:FFJ2")]  # wide open: taken
    given[names.index("robot0:MFJ2")] = q[names.index("robot0:MFJ2")] + 0.3  # closer than the grasp: not
    given[names.index("robot0:FFJ3")] = 0.1
    pre = dict(zip(names, stage_joints(q, names, lo, hi, given).pregrasp))
    assert pre["robot0:FFJ2"] == lo[names.index("robot0:FFJ2")] and pre["robot0:FFJ3"] == 0.1
    assert pre["robot0:MFJ2"] == pytest.approx(q[names.index("robot0:MFJ2")] - PREGRASP_OPEN_RAD)


def test_targets_stay_within_limits(limits):
    names, lo, hi = limits
    for q in (hi.copy(), lo.copy()):
        st = stage_joints(q, names, lo, hi, squeeze_rad=0.5, open_rad=0.5)
        for stage in st:
            assert (stage >= lo).all() and (stage <= hi).all()
    st = stage_joints(hi, names, lo, hi)
    plus = np.array([CLOSING_SIGN.get(n, 0.0) > 0 for n in names])
    np.testing.assert_array_equal(st.squeeze[plus], hi[plus])  # closed as far as they go: clipped, not past
    # per finger: only the named finger squeezes
    st = stage_joints(_mid(limits), names, lo, hi, squeeze_rad={"ring": 0.2})
    moved = {n for n, d in zip(names, st.squeeze - st.grasp) if d != 0}
    assert moved == {"robot0:RFJ2", "robot0:RFJ1", "robot0:RFJ0"}


def test_execution_record_has_actuator_targets_per_stage(hand, limits):
    q = _mid(limits)
    rec = execution_targets(q, hand)
    stages = record_stages(rec)
    np.testing.assert_array_equal(stages.grasp, q)
    assert rec.grasp.joint_positions == [float(v) for v in q]
    assert set(rec.squeeze_rad) == set(FINGERS.values()) and rec.squeeze_rad == SQUEEZE_RAD
    for name, st in zip(("pregrasp", "grasp", "squeeze"), stages, strict=True):
        got = getattr(rec, name).actuator_targets
        want = hand.actuator_targets(torch.as_tensor(st, dtype=hand.lower.dtype)[None])[0].double().numpy()
        assert len(got) == len(hand.actuator_names) == 20
        np.testing.assert_allclose(got, want)
    acts = dict(zip(hand.actuator_names, np.subtract(rec.squeeze.actuator_targets, rec.grasp.actuator_targets)))
    assert acts["robot0:A_FFJ2"] > 0 and acts["robot0:A_FFJ3"] == 0.0


def test_bad_postures_are_refused(hand, limits):
    names, lo, hi = limits
    with pytest.raises(ExecutionError, match="22"):
        execution_targets(np.zeros(21), hand)
    with pytest.raises(ExecutionError, match="finite"):
        stage_joints(np.full(22, np.nan), names, lo, hi)
    with pytest.raises(ExecutionError, match="unknown fingers"):
        stage_joints(_mid(limits), names, lo, hi, squeeze_rad={"pinky": 0.1})
