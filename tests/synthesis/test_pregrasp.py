"""Pre-grasp poses: complete, inside the limits and the tendon band as written, distinct, and shaped
like their grasp types (checked on fingertip positions in the palm frame: fingers +z, palm normal -y,
thumb +x)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.pregrasp import (
    COUPLING_RATIO,
    GRASP_TYPES_ORDER,
    PREGRASPS,
    SUMMARIES,
    describe,
    pregrasp_q,
    render_pregrasp_sheet,
)

T, I, M, R, L = range(5)  # fingertip rows of ShadowHand.fingertips


@pytest.fixture(scope="module")
def hand() -> ShadowHand:
    return ShadowHand(dtype=torch.float64)


@pytest.fixture(scope="module")
def tips(hand) -> dict[str, np.ndarray]:
    """Fingertip positions ``[5, 3]`` (palm frame) of every pre-grasp."""
    return {g: hand.fingertips(pregrasp_q(hand, g)[None])[0].numpy() for g in GRASP_TYPES_ORDER}


def _link_point(hand, grasp: str, link: str, local=(0.0, 0.0, 0.0)) -> np.ndarray:
    tf = hand(pregrasp_q(hand, grasp)[None])[0, hand.link_names.index(link)].numpy()
    return tf[:3, :3] @ np.asarray(local) + tf[:3, 3]


def _dist(p: np.ndarray, a: int, b: int) -> float:
    return float(np.linalg.norm(p[a] - p[b]))


def test_one_pose_per_ontology_grasp_type():
    assert tuple(default_ontology().grasp_types) == GRASP_TYPES_ORDER
    assert set(PREGRASPS) == set(GRASP_TYPES_ORDER) == set(SUMMARIES)
    text = describe()
    assert all(g in text for g in GRASP_TYPES_ORDER)


def test_coupling_ratio_matches_the_model(hand):
    assert np.allclose(hand.coupling.ratio, COUPLING_RATIO)


@pytest.mark.parametrize("grasp", GRASP_TYPES_ORDER)
def test_pose_is_inside_limits_and_band_as_written(hand, grasp):
    pose = PREGRASPS[grasp]
    assert set(pose) <= set(hand.joint_names)
    raw = torch.tensor([[pose.get(n, 0.0) for n in hand.joint_names]], dtype=torch.float64)
    assert torch.all(raw >= hand.lower) and torch.all(raw <= hand.upper)
    assert float(hand.coupling_violation(raw).max()) == 0.0
    q = pregrasp_q(hand, grasp)
    assert q.shape == (22,) and q.dtype == torch.float64
    assert torch.equal(q, raw[0])  # nothing had to be clamped or projected


def test_pregrasp_q_follows_the_hand_dtype_and_rejects_unknown_types():
    h32 = ShadowHand(dtype=torch.float32)
    q = pregrasp_q(h32, "pen")
    assert q.dtype == torch.float32 and float(h32.coupling_violation(q[None]).max()) == 0.0
    with pytest.raises(KeyError):
        pregrasp_q(h32, "frisbee")


def test_poses_are_pairwise_different(hand):
    qs = {g: pregrasp_q(hand, g) for g in GRASP_TYPES_ORDER}
    for a, b in itertools.combinations(GRASP_TYPES_ORDER, 2):
        assert float((qs[a] - qs[b]).abs().max()) > 0.2, (a, b)


def test_pen_tripod_converges(tips):
    spread = lambda p: _dist(p, T, I) + _dist(p, T, M) + _dist(p, I, M)  # noqa: E731
    assert spread(tips["pen"]) < 0.6 * spread(tips["hammer"])
    assert max(_dist(tips["pen"], a, b) for a, b in ((T, I), (T, M), (I, M))) < 0.03
    # ring and little curled in: their tips far below (-z) the tripod and close to the palm (y ~ 0)
    assert tips["pen"][[R, L], 2].max() < tips["pen"][[T, I, M], 2].min() - 0.02
    assert tips["pen"][[R, L], 1].min() > tips["pen"][[I, M], 1].max() + 0.02


def test_drill_index_is_hooked_ahead_of_the_grip(hand, tips):
    p = tips["drill"]
    assert p[I, 2] > p[M, 2] + 0.01  # index tip farther out along the fingers than the middle's
    assert p[I, 1] > p[M, 1] + 0.01  # and less deep in the curl (nearer the palm plane)
    assert _dist(p, I, M) > _dist(tips["hammer"], I, M) + 0.005  # separated from the grip fingers
    pose = PREGRASPS["drill"]
    assert pose["robot0:FFJ2"] < pose["robot0:MFJ2"] and pose["robot0:FFJ1"] > pose["robot0:FFJ2"]


def test_lotion_pump_index_is_raised_over_the_others(tips):
    """'Above' = farther out along the fingers (+z) and toward the radial side (+x), i.e. up the body
    held across the palm (index side up), and out of the curl (nearer the palm plane, larger y)."""
    p = tips["lotion_pump"]
    assert p[I, 2] > p[[M, R, L], 2].max() + 0.03
    assert p[I, 0] > tips["hammer"][I, 0] + 0.01
    assert p[I, 1] > p[[M, R, L], 1].max() + 0.02


def test_mug_fingers_hook_and_thumb_lies_up_over_the_index(hand, tips):
    pose = PREGRASPS["mug"]
    for f in ("FF", "MF", "RF"):
        assert pose[f"robot0:{f}J1"] > 2 * pose[f"robot0:{f}J2"]  # hooks: middle joints, not knuckles
    p = tips["mug"]
    assert p[T, 0] > p[I, 0] + 0.01  # thumb on the radial side of the index
    assert p[T, 2] > tips["hammer"][T, 2] + 0.02  # pointing up along the fingers
    assert p[T, 1] > tips["hammer"][T, 1] + 0.03  # lying near the fingers, not opposed across


def test_mouse_fingers_nearly_straight_and_spread(tips):
    p, h = tips["mouse"], tips["hammer"]
    assert p[[I, M], 2].min() > 0.17 and p[[I, M], 1].max() > -0.05
    assert p[I, 0] - p[L, 0] > h[I, 0] - h[L, 0] + 0.02
    assert p[T, 0] > 0.08  # thumb out to the side


def test_scissors_thumb_opposes_index_and_middle_with_an_opening(tips):
    p = tips["scissors"]
    assert 0.05 < _dist(p, T, I) < 0.09 and 0.05 < _dist(p, T, M) < 0.09
    assert _dist(p, T, I) > 3 * _dist(tips["pen"], T, I)
    assert p[[R, L], 2].max() < p[[I, M], 2].min() - 0.04  # ring and little curled under


def test_key_thumb_pad_over_the_radial_side_of_the_index_middle_segment(hand, tips):
    mid = _link_point(hand, "key", "robot0:ffmiddle", (0.0, 0.0, 0.0125))
    thumb = tips["key"][T]
    assert 0.02 < thumb[0] - mid[0] < 0.05  # beside it on the radial (+x) side, a key's gap away
    assert np.linalg.norm((thumb - mid)[1:]) < 0.015  # level with it
    assert PREGRASPS["key"]["robot0:FFJ1"] > 1.0  # index curled


def test_electric_shaver_thumb_is_straight_and_not_opposed(tips):
    pose = PREGRASPS["electric_shaver"]
    assert abs(pose.get("robot0:THJ1", 0.0)) < 0.1 and abs(pose.get("robot0:THJ0", 0.0)) < 0.1
    assert tips["electric_shaver"][T, 0] > tips["hammer"][T, 0] + 0.03
    # four fingers wrap exactly as in the hammer pre-shape
    assert np.allclose(tips["electric_shaver"][1:], tips["hammer"][1:])


def test_render_pregrasp_sheet_small(tmp_path, hand):
    from PIL import Image

    out = render_pregrasp_sheet(tmp_path / "sheet.png", tile=48, hand=hand)
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[1] == 6 * 48 and (img < 200).any()
    assert (tmp_path / "sheet.LICENSE.md").read_text().strip()
