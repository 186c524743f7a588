"""Execution targets: the pre-grasp -> grasp -> squeeze joints a position-controlled hand is sent to.

A synthesised grasp is a *contact* posture: sent exactly there, a position-controlled hand touches the
object and presses on it with almost no force (the error its controller sees is zero). The field's
strongest synthesisers therefore hand the robot a sequence (BODex, ICRA 2025, ``pregrasp``/``grasp``/
``squeeze`` qpos in its output; DexGraspBench's ``eval`` drives the same three stages and warns that
merging them "drops performance a lot"; Get a Grip gives joint-angle targets beyond contact):

* **pregrasp**: the grasp with every closing joint opened :data:`PREGRASP_OPEN_RAD` (away from the
  object: the approach posture, palm already at the grasp pose), clipped to the joint limits;
* **grasp**: the contact posture itself;
* **squeeze**: every closing joint driven :data:`SQUEEZE_RAD` ``[finger]`` past contact, clipped to
  the limits; the fingers stop on the object and the position control presses with the remaining error.

The closing joints and their closing signs are :data:`~ccfg.synthesis.physics.protocol.CLOSING_SIGN`
(flexion toward the palm, -y of the palm frame; the thumb's THJ3 lifts, THJ1/THJ0 flex); a finger's
coupled J0 moves :data:`~ccfg.synthesis.physics.protocol.COUPLING_RATIO` times its J1's step (the
tendon's ratio), spread joints keep the grasp's angle. Every stage comes as the 22 joint angles (rad,
MJCF order of :attr:`ShadowHand.joint_names`) and the 20 MJCF actuator targets they make
(:meth:`ShadowHand.actuator_targets`). The physics protocol (:mod:`ccfg.synthesis.physics.protocol`)
executes exactly these targets, so what is simulated is what the user gets.

The constants were chosen once on **training** objects (never the test split or the YCB scans) by
``reports/execution/squeeze_sweep.py`` (``reports/execution/squeeze_sweep.json``; AMD EPYC, 2 cores): the
best of 8 grasps of 14 training objects (one category per grasp type, then a second), real masses, gravity
-z, held in pybullet / MuJoCo of 14:

=====================  ======  ======  ======  ======  ======
squeeze (rad)          0       0.1     0.15    0.2     0.3
=====================  ======  ======  ======  ======  ======
pre-grasp open 0.05    6 / 3   8 / 6   7 / 6   4 / 3   3 / 4
pre-grasp open 0.10    5 / 3   4 / 4   3 / 4   3 / 3   2 / 3
=====================  ======  ======  ======  ======  ======

(pre-grasp open 0.2, squeeze 0.15: 2 / 2; starting at the contact posture with 0.1 rad, as
``PHYSICS_VERSION`` 1 did: 8 / 7.) A squeeze is needed (0 rad: 3 held in MuJoCo instead of 6, more
"missed contact"), and more than 0.15 rad loses grasps to slip and turn (the fingers press the free object
round before it is lifted); 0.1 rad is best or tied in every column, so :data:`SQUEEZE_RAD` is 0.1 for
every finger. Opening the pre-grasp further costs grasps: with the palm already at the grasp pose, fingers
that come from further away push the free object round on their way in, and opening along the closing
direction moves a link that touches with its side or back *into* the object (measured: start
penetration up to 9 mm at 0.1 rad); so :data:`PREGRASP_OPEN_RAD` is 0.05 rad (the fingertips a few
millimetres off contact). The farther approach (palm backed off, the grasp type's pre-grasp joints) is the
record's ``approach_pose``; an object-aware pre-grasp (open each finger as far as it stays clear) is left
for later.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ccfg.kg.errors import CcfgError
from ccfg.synthesis.grasp import ExecutionRecord, StageTargets
from ccfg.synthesis.physics.protocol import closing_direction

if TYPE_CHECKING:
    from ccfg.synthesis.hand.shadow_hand import ShadowHand

#: The fingers by the prefix of their MJCF joints (``robot0:FFJ2`` ... -> ``index``).
FINGERS: dict[str, str] = {"TH": "thumb", "FF": "index", "MF": "middle", "RF": "ring", "LF": "little"}
#: How far past contact each finger's closing joints are driven in the squeeze stage (rad).
SQUEEZE_RAD: dict[str, float] = {finger: 0.1 for finger in FINGERS.values()}
#: How far each closing joint is opened from the grasp for the pre-grasp (rad; J0 by the tendon ratio).
PREGRASP_OPEN_RAD = 0.05
UNITS = ("radians; joint_positions in joint_names order (22 MJCF finger joints), actuator_targets in "
         "actuator_names order (20 MJCF position actuators); the palm held at palm_pose throughout; "
         "squeeze_rad per finger, past contact")


class ExecutionError(CcfgError):
    """Execution targets asked of a malformed posture (wrong length, not finite, unknown finger)."""


class StageJoints(NamedTuple):
    """The three stages' joint angles, each ``[22]`` (rad, the hand's joint order)."""

    pregrasp: np.ndarray
    grasp: np.ndarray
    squeeze: np.ndarray


def _finger_of(name: str) -> str | None:
    return FINGERS.get(name.removeprefix("robot0:")[:2])


def _posture(q: np.ndarray, n: int, what: str) -> np.ndarray:
    out = np.asarray(q, dtype=np.float64).reshape(-1)
    if out.shape != (n,) or not np.isfinite(out).all():
        raise ExecutionError(f"{what} needs {n} finite joint angles (rad), got shape {np.shape(q)}")
    return out


def stage_joints(q_grasp: np.ndarray, joint_names: tuple[str, ...] | list[str], lower: np.ndarray,
                 upper: np.ndarray, q_pregrasp: np.ndarray | None = None, *,
                 squeeze_rad: dict[str, float] | float | None = None,
                 open_rad: float = PREGRASP_OPEN_RAD) -> StageJoints:
    """The pre-grasp, grasp and squeeze joints of a grasp posture (see the module docstring).

    Args:
        q_grasp: ``[J]`` the contact posture (rad).
        joint_names, lower, upper: the hand's joint order and limits (rad).
        q_pregrasp: an approach posture of the caller's (say, the optimiser's start): its spread joints
            are kept, and each closing joint is the more open of it and the grasp opened ``open_rad``
            (so the pre-grasp is never closer to the object than that). ``None``: the grasp opened.
        squeeze_rad: per finger (or one value for all) past contact; default :data:`SQUEEZE_RAD`.
        open_rad: how far the pre-grasp opens each closing joint (rad).
    """
    n = len(joint_names)
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    q = _posture(q_grasp, n, "a grasp")
    direction = closing_direction(joint_names)
    squeeze = SQUEEZE_RAD if squeeze_rad is None else squeeze_rad
    if isinstance(squeeze, dict):
        unknown = set(squeeze) - set(FINGERS.values())
        if unknown:
            raise ExecutionError(f"squeeze_rad names unknown fingers {sorted(unknown)}; "
                                 f"use {', '.join(FINGERS.values())}")
        amount = np.array([float(squeeze.get(_finger_of(nm) or "", 0.0)) for nm in joint_names])
    else:
        amount = np.full(n, float(squeeze))
    opened = q - direction * float(open_rad)
    if q_pregrasp is not None:
        given = _posture(q_pregrasp, n, "a pre-grasp")
        closing = direction != 0
        # more open = smaller along the closing direction
        more_open = np.where(direction * given < direction * opened, given, opened)
        opened = np.where(closing, more_open, given)
    return StageJoints(np.clip(opened, lower, upper), q.copy(), np.clip(q + direction * amount, lower, upper))


def execution_targets(q_grasp: np.ndarray, hand: ShadowHand, q_pregrasp: np.ndarray | None = None, *,
                      squeeze_rad: dict[str, float] | float | None = None,
                      open_rad: float = PREGRASP_OPEN_RAD) -> ExecutionRecord:
    """The :class:`~ccfg.synthesis.grasp.ExecutionRecord` of a grasp posture ``q_grasp [22]`` (rad).

    The grasp stage is ``q_grasp`` exactly; see :func:`stage_joints` for the other two and the arguments.
    """
    import torch

    lower, upper = hand.lower.double().numpy(), hand.upper.double().numpy()
    stages = stage_joints(q_grasp, tuple(hand.joint_names), lower, upper, q_pregrasp, squeeze_rad=squeeze_rad,
                          open_rad=open_rad)
    with torch.no_grad():
        acts = hand.actuator_targets(torch.as_tensor(np.stack(stages), dtype=hand.lower.dtype)).double().numpy()
    per_finger = squeeze_rad if isinstance(squeeze_rad, dict) else (
        SQUEEZE_RAD if squeeze_rad is None else {f: float(squeeze_rad) for f in FINGERS.values()})
    record = {name: StageTargets(joint_positions=[float(v) for v in q], actuator_targets=[float(v) for v in a])
              for name, q, a in zip(StageJoints._fields, stages, acts, strict=True)}
    return ExecutionRecord(**record, squeeze_rad={f: float(per_finger.get(f, 0.0)) for f in FINGERS.values()},
                           units=UNITS)


def record_stages(record: ExecutionRecord) -> StageJoints:
    """The joint angles ``[22]`` (rad) of an execution record's three stages."""
    return StageJoints(*(np.asarray(getattr(record, s).joint_positions, dtype=np.float64)
                         for s in StageJoints._fields))
