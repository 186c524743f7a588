"""One trial of the success protocol on any :class:`~ccfg.synthesis.physics.scene.World`.

The same code drives pybullet and MuJoCo, so the two differ only in their physics. A trial is the
phases of :mod:`ccfg.synthesis.physics.protocol` for one gravity axis; it records the verdict, how far
the object moved and turned relative to the palm, the contacts, why it failed, and optional snapshots
for pictures (times, joints, palm and object poses in the *lab frame*: the object's frame at the start,
where gravity is the named axis).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from ccfg.synthesis.execution import StageJoints
from ccfg.synthesis.physics.protocol import (
    DOWN,
    PROTOCOL,
    Protocol,
    disturbance_directions,
    failure_reason,
    gravity_vector,
    lift_offset,
    min_jerk,
    pose_change,
    verdict,
)
from ccfg.synthesis.physics.scene import World

if TYPE_CHECKING:
    from ccfg.synthesis.physics.mass import MassProperties

#: The drop check runs every this many seconds of simulated time.
DROP_CHECK_S = 0.1


@dataclass(frozen=True)
class TrialSpec:
    """The trials of one simulation: gravity axes, disturbance seed, protocol, snapshots, the hand control.

    Attributes:
        gravity_axes: object-frame axes gravity acts along, one trial each (``DOWN`` or ``SIX_AXES``).
        seed: seeds the disturbance directions.
        protocol: the protocol constants (change them only for tests and ablations).
        snapshot_times: simulated times (s) at which to record a :class:`Snapshot` (by
            :func:`~ccfg.synthesis.physics.simulate.simulate`: in its first trial only).
        with_hand: ``False`` simulates the object alone (a control: it must fall).
    """

    gravity_axes: tuple[str, ...] = DOWN
    seed: int = 0
    protocol: Protocol = PROTOCOL
    snapshot_times: tuple[float, ...] = ()
    with_hand: bool = True


@dataclass(frozen=True)
class HandJoints:
    """The hand's joints as a trial drives them, in the hand's joint order.

    Attributes:
        names: the joint names.
        lower, upper: ``[J]`` joint limits (rad).
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray


@dataclass
class Snapshot:
    """The scene at one instant, in the lab frame (the object frame at the start; metres, radians)."""

    t: float
    phase: str
    q: list[float]
    palm: list[list[float]]
    object: list[list[float]]
    force: list[float]


@dataclass
class TrialResult:
    """The outcome of one trial (one gravity axis).

    Attributes:
        axis: gravity direction, a named object-frame axis (``"-z"`` ...).
        success: the verdict.
        translation_m: centre-of-mass displacement relative to the palm at the end, from the start (m).
        rotation_deg: rotation relative to the palm at the end, from the start (degrees).
        translation_after_close_m, rotation_after_close_deg: the same from the end of the squeeze
            phase (a diagnostic: how much of the motion the grasp and squeeze caused is left out).
        reason: why it failed (``None`` on success): penetration_at_start, self_collision,
            missed_contact or slip.
        start_penetration_m: deepest hand-object penetration of the simulator's shapes at the start.
        self_penetration_m: deepest hand-hand penetration at the start.
        contact_links_start / contact_links_closed / contact_links_end: hand links touching the object
            at the start (the pre-grasp), after the squeeze and at the end.
        dropped_at_s: simulated time the trial stopped as dropped (``None`` if it ran to the end).
        simulated_s, steps, wall_s: simulated seconds, steps and wall-clock seconds.
    """

    axis: str
    success: bool
    translation_m: float
    rotation_deg: float
    translation_after_close_m: float
    rotation_after_close_deg: float
    reason: str | None
    start_penetration_m: float
    self_penetration_m: float
    contact_links_start: list[str]
    contact_links_closed: list[str]
    contact_links_end: list[str]
    dropped_at_s: float | None
    simulated_s: float
    steps: int
    wall_s: float
    snapshots: list[Snapshot] = field(default_factory=list)

    def as_dict(self, snapshots: bool = False) -> dict:
        out = asdict(self)
        if not snapshots:
            out.pop("snapshots")
        return out


class _TrialState(TypedDict):
    """The running state of :func:`run_trial`: simulated time (s), steps and the applied force (N, world)."""

    t: float
    steps: int
    force: np.ndarray


def _steps(seconds: float, dt: float) -> int:
    return int(round(seconds / dt))


def run_trial(world: World, stages: StageJoints, joints: HandJoints, props: MassProperties, axis: str,
              spec: TrialSpec | None = None) -> TrialResult:
    """Run the protocol once with gravity along ``axis`` of the object frame.

    The world starts where it was built (:meth:`~ccfg.synthesis.physics.scene.HandPose.at_start`: the
    pre-grasp joints); the trial drives the grasp targets for ``grasp_s``, the squeeze targets for
    ``squeeze_s``, then lifts and disturbs.

    Args:
        world: a built simulator world (it is reset first), built at the pre-grasp.
        stages: the execution's joints ``[22]`` per stage (rad; :meth:`HandPose.stages`).
        joints: the hand's joint names and limits (rad).
        props: the object's mass properties: its centre of mass (object frame, m) and its mass (kg),
            for the disturbance force ``m g``.
        axis: gravity axis name (see :data:`~ccfg.synthesis.physics.protocol.AXES`).
        spec: the seed of the disturbance directions, the protocol constants and the simulated
            times (s) at which to record a :class:`Snapshot` (its gravity axes and hand control are the
            caller's: ``axis`` and ``world``).
    """
    spec = TrialSpec() if spec is None else spec
    seed, protocol, snapshot_times = spec.seed, spec.protocol, spec.snapshot_times
    com, mass = props.com, props.mass
    t_wall = time.perf_counter()
    g_obj = gravity_vector(axis, protocol)
    directions = disturbance_directions(seed, axis, protocol)
    world.reset()
    palm0, obj0 = world.palm_pose(), world.object_pose()
    lab = np.linalg.inv(obj0)  # world -> lab (the object's start frame)
    rot = obj0[:3, :3]  # lab -> world rotation
    start_rel = np.linalg.inv(palm0) @ obj0
    contacts0 = world.hand_object_contacts(detect=True)
    self_pen = world.self_penetration(detect=True)
    dt = world.dt
    pending = sorted(snapshot_times)
    snaps: list[Snapshot] = []
    state: _TrialState = {"t": 0.0, "steps": 0, "force": np.zeros(3)}

    def snap(phase: str) -> None:
        while pending and pending[0] <= state["t"] + 1e-9:
            pending.pop(0)
            snaps.append(Snapshot(round(state["t"], 6), phase, [float(v) for v in world.joint_positions()],
                                  (lab @ world.palm_pose()).tolist(), (lab @ world.object_pose()).tolist(),
                                  [float(v) for v in rot.T @ state["force"]]))

    def advance(n: int, phase: str) -> None:
        world.step(n)
        state["t"] += n * dt
        state["steps"] += n
        snap(phase)

    def dropped() -> bool:
        rel = np.linalg.inv(world.palm_pose()) @ world.object_pose()
        moved, _ = pose_change(start_rel, rel, com)
        return moved > protocol.drop_m and not world.hand_object_contacts()

    snap("start")
    # each stage's targets move from the last stage's over its phase on a minimum-jerk (quintic) profile,
    # stage by stage (DexGraspBench's eval: pre-grasp -> grasp, then grasp -> squeeze, never merged), so
    # the fingers reach the contact posture slowly instead of striking the free object
    previous = stages.pregrasp
    for target, seconds, phase in ((stages.grasp, protocol.grasp_s, "grasp"),
                                   (stages.squeeze, protocol.squeeze_s, "squeeze")):
        n = _steps(seconds, dt)
        for i in range(n):
            world.set_targets(previous + (target - previous) * min_jerk((i + 1) / n))
            advance(1, phase)
        world.set_targets(target)
        previous = target
    closed = sorted(world.hand_object_contacts())
    closed_rel = np.linalg.inv(world.palm_pose()) @ world.object_pose()
    world.set_gravity(rot @ g_obj)
    up = -rot @ (g_obj / np.linalg.norm(g_obj))
    check = max(1, _steps(DROP_CHECK_S, dt))
    drop_t = None
    n_lift, n_ramp = _steps(protocol.lift_s, dt), _steps(protocol.lift_ramp_s, dt)
    for i in range(n_lift):
        if i <= n_ramp:
            world.set_hand_offset(up * lift_offset((i + 1) * dt, protocol))
        advance(1, "lift")
        if (i + 1) % check == 0 and dropped():
            drop_t = state["t"]
            break
    if drop_t is None:
        per = _steps(protocol.disturb_period_s, dt)
        n_dist = _steps(protocol.disturb_s, dt)
        for i in range(n_dist):
            if i % per == 0:
                d = directions[min(i // per, len(directions) - 1)]
                state["force"] = protocol.disturb_force_g * mass * protocol.gravity * (rot @ d)
                world.set_object_force(state["force"])
            advance(1, "disturb")
            if (i + 1) % check == 0 and dropped():
                drop_t = state["t"]
                break
    world.set_object_force(np.zeros(3))
    end_rel = np.linalg.inv(world.palm_pose()) @ world.object_pose()
    moved, turned = pose_change(start_rel, end_rel, com)
    moved_c, turned_c = pose_change(closed_rel, end_rel, com)
    ok = drop_t is None and verdict(moved, turned, protocol)
    start_pen = max(contacts0.values(), default=0.0)
    reason = None if ok else failure_reason(start_pen, self_pen, len(closed), protocol)
    return TrialResult(axis=axis, success=bool(ok), translation_m=moved, rotation_deg=turned,
                       translation_after_close_m=moved_c, rotation_after_close_deg=turned_c, reason=reason,
                       start_penetration_m=float(start_pen), self_penetration_m=float(self_pen),
                       contact_links_start=sorted(contacts0), contact_links_closed=closed,
                       contact_links_end=sorted(world.hand_object_contacts()), dropped_at_s=drop_t,
                       simulated_s=state["t"], steps=state["steps"], wall_s=time.perf_counter() - t_wall,
                       snapshots=snaps)
