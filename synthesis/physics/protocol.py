"""The grasp success protocol: its constants, the execution phases, the disturbances and the verdict.

The protocol is fixed here, once, so that it cannot be tuned to pass (Wu et al. 2024, Sec. IV-B, made
precise). It executes the grasp's own execution targets (:mod:`ccfg.synthesis.execution`, the
``execution`` of every grasp record), in order, as a position-controlled robot would (the pre-grasp ->
grasp -> squeeze sequence of BODex and DexGraspBench, which warn that merging the stages costs success):
the hand is held by a constraint at the synthesised palm pose with its joints at the **pre-grasp**
targets (the closing joints opened); its joints are driven to the **grasp** targets (the contact
posture) for :attr:`Protocol.grasp_s`, then to the **squeeze** targets (each closing joint a stated
amount past contact) for :attr:`Protocol.squeeze_s`, gravity off throughout; gravity is switched on and
the hand lifts :attr:`Protocol.lift_m` against it
(over :attr:`Protocol.lift_ramp_s`, then holds; :attr:`Protocol.lift_s` in all); then for
:attr:`Protocol.disturb_s` a force of magnitude ``m g`` acts on the object's centre of mass, its
direction redrawn uniformly on the sphere every :attr:`Protocol.disturb_period_s` from a seeded
generator. Success: at the end the object's centre of mass has moved less than
:attr:`Protocol.max_translation_m` and the object has turned less than :attr:`Protocol.max_rotation_deg`
relative to the palm, compared with the synthesised grasp (before the pre-grasp is driven). The protocol
adds nothing of its own to the targets (the +0.1 rad closing step of ``PHYSICS_VERSION`` 1 is gone: what
is simulated is what a robot user is given).

Frames and units: metres, seconds, radians (degrees only where the name says so); gravity directions
are named axes of the object's frame (``"-z"``: the object's -z, its down for catalog objects).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias, cast

import numpy as np

from ccfg.kg.errors import CcfgError

#: Why a failed trial failed, in the order they are tested (the first that applies is reported).
FailureReason: TypeAlias = Literal["penetration_at_start", "self_collision", "missed_contact", "slip"]
FAILURE_REASONS: tuple[str, ...] = ("penetration_at_start", "self_collision", "missed_contact", "slip")

#: The six gravity directions of the stricter row (DexGraspNet's test), as object-frame unit vectors.
AXES: dict[str, tuple[float, float, float]] = {
    "-z": (0.0, 0.0, -1.0), "+z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0), "+x": (1.0, 0.0, 0.0),
    "-y": (0.0, -1.0, 0.0), "+y": (0.0, 1.0, 0.0),
}
#: Gravity along the object's -z only: catalog objects stand upright in their frame.
DOWN: tuple[str, ...] = ("-z",)
#: All six axes.
SIX_AXES: tuple[str, ...] = tuple(AXES)

#: Joints that close each finger, with the sign that closes (flexion toward the palm, -y of the palm
#: frame; the thumb's THJ3 lifts it toward the palm side, THJ1/THJ0 flex it toward the fingers). Spread
#: joints (J3, LFJ4, THJ4, THJ2) keep their synthesised angle. Each finger's coupled J0 closes by the
#: tendon ratio times its J1's step (MuJoCo's tendon does this by itself; pybullet is commanded so).
CLOSING_SIGN: dict[str, float] = {
    **{f"robot0:{f}J{j}": 1.0 for f in ("FF", "MF", "RF", "LF") for j in (2, 1, 0)},
    "robot0:THJ3": 1.0, "robot0:THJ1": -1.0, "robot0:THJ0": -1.0,
}
#: ``d J0 / d J1`` of the Shadow hand's coupling tendons (0.00805 / 0.00705).
COUPLING_RATIO = 0.00805 / 0.00705


class ProtocolError(CcfgError):
    """A request the protocol cannot run (unknown gravity axis, bad inputs)."""


@dataclass(frozen=True)
class Protocol:
    """The constants of the success test (see the module docstring).

    Attributes:
        grasp_s: the phase driving the joints from the pre-grasp to the grasp targets, gravity off (s).
        squeeze_s: the phase driving them on to the squeeze targets, gravity off (s).
        lift_s: lift-and-hold phase with gravity on (s).
        lift_m: how far the hand lifts against gravity (m), over ``lift_ramp_s`` (min-jerk profile).
        lift_ramp_s: duration of the lift motion (s).
        disturb_s: disturbance phase, gravity still on (s).
        disturb_period_s: a new random force direction every this long (s).
        disturb_force_g: force magnitude in units of the object's weight ``m g``.
        gravity: m/s^2.
        friction: Coulomb friction coefficient of every hand-object contact.
        max_translation_m: success if the centre of mass moved less than this relative to the palm.
        max_rotation_deg: ... and the object turned less than this relative to the palm.
        drop_m: a trial stops early as dropped once the centre of mass is this far from its start and
            nothing of the hand touches the object (it cannot come back within ``max_translation_m``).
        start_penetration_m: a failure is blamed on penetration at start when the simulator's initial
            hand-object penetration exceeds this.
        self_collision_m: ... on self-collision when two hand links start this deep in each other.
        min_contact_links: ... on a missed contact when fewer hand links than this touch the object
            after the squeeze.
    """

    grasp_s: float = 0.3
    squeeze_s: float = 0.5
    lift_s: float = 5.0
    lift_m: float = 0.1
    lift_ramp_s: float = 1.0
    disturb_s: float = 5.0
    disturb_period_s: float = 0.5
    disturb_force_g: float = 1.0
    gravity: float = 9.81
    friction: float = 1.0
    max_translation_m: float = 0.02
    max_rotation_deg: float = 20.0
    drop_m: float = 0.3
    start_penetration_m: float = 0.005
    self_collision_m: float = 0.002
    min_contact_links: int = 2

    @property
    def duration_s(self) -> float:
        """Simulated time of a full trial (s)."""
        return self.grasp_s + self.squeeze_s + self.lift_s + self.disturb_s

    @property
    def closed_s(self) -> float:
        """Simulated time at which the squeeze phase ends and gravity comes on (s)."""
        return self.grasp_s + self.squeeze_s

    def replace(self, **changes: float) -> Protocol:
        """A copy with some constants changed (for tests and ablations; reports state every constant)."""
        return dataclasses.replace(self, **cast("dict[str, Any]", changes))

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


#: The protocol every reported figure uses.
PROTOCOL = Protocol()


def gravity_vector(axis: str, protocol: Protocol = PROTOCOL) -> np.ndarray:
    """Gravity ``[3]`` (m/s^2) along a named object-frame axis (a key of :data:`AXES`)."""
    if axis not in AXES:
        raise ProtocolError(f"unknown gravity axis {axis!r}; use one of {', '.join(AXES)}")
    return protocol.gravity * np.asarray(AXES[axis], dtype=np.float64)


def closing_direction(joint_names: tuple[str, ...] | list[str]) -> np.ndarray:
    """``[J]``: per joint, how far it moves per radian a finger closes (rad/rad): :data:`CLOSING_SIGN` on
    the closing joints, a coupled finger J0 ``COUPLING_RATIO`` times its J1's sign (the tendon's ratio),
    0 on the spread joints."""
    out = np.zeros(len(joint_names))
    for k, name in enumerate(joint_names):
        sign = CLOSING_SIGN.get(name)
        if sign is not None:
            ratio = COUPLING_RATIO if name.endswith("J0") and not name.startswith("robot0:TH") else 1.0
            out[k] = sign * ratio
    return out


def min_jerk(s: float) -> float:
    """The minimum-jerk (quintic) profile ``10 s^3 - 15 s^4 + 6 s^5`` of a motion ``s`` (0..1, clipped) of
    the way through its duration: 0 -> 1 with zero velocity and acceleration at both ends."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def lift_offset(t: float, protocol: Protocol = PROTOCOL) -> float:
    """How far (m) the hand has lifted ``t`` seconds into the lift phase (minimum-jerk ramp, then held)."""
    return protocol.lift_m * min_jerk(t / protocol.lift_ramp_s)


def disturbance_directions(seed: int, axis: str, protocol: Protocol = PROTOCOL) -> np.ndarray:
    """Unit force directions ``[K, 3]`` (object frame), one per disturbance period, seeded by ``(seed, axis)``."""
    k = int(np.ceil(protocol.disturb_s / protocol.disturb_period_s - 1e-9))
    rng = np.random.default_rng([int(seed), list(AXES).index(axis) if axis in AXES else 99])
    d = rng.normal(size=(k, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def pose_change(start: np.ndarray, end: np.ndarray, com: np.ndarray) -> tuple[float, float]:
    """``(translation m, rotation deg)`` of an object between two poses relative to the palm.

    Args:
        start, end: 4x4 poses of the object frame in the palm frame.
        com: the centre of mass in the object frame (m); its displacement is the translation.
    """
    c = np.append(np.asarray(com, dtype=np.float64), 1.0)
    moved = float(np.linalg.norm((end @ c)[:3] - (start @ c)[:3]))
    rel = start[:3, :3].T @ end[:3, :3]
    cos = np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)
    return moved, float(np.degrees(np.arccos(cos)))


def verdict(translation_m: float, rotation_deg: float, protocol: Protocol = PROTOCOL) -> bool:
    """Success: moved less than ``max_translation_m`` and turned less than ``max_rotation_deg``."""
    return translation_m < protocol.max_translation_m and rotation_deg < protocol.max_rotation_deg


def failure_reason(start_penetration_m: float, self_penetration_m: float, links_after_close: int,
                   protocol: Protocol = PROTOCOL) -> FailureReason:
    """Why a failed trial failed: the first of :data:`FAILURE_REASONS` whose condition holds."""
    if start_penetration_m > protocol.start_penetration_m:
        return "penetration_at_start"
    if self_penetration_m > protocol.self_collision_m:
        return "self_collision"
    if links_after_close < protocol.min_contact_links:
        return "missed_contact"
    return "slip"
