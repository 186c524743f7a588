"""The public simulation API: :func:`simulate` one grasp of one object under the success protocol.

::

    from ccfg.synthesis.physics.simulate import TrialSpec, simulate
    res = simulate(grasp, mesh, trials=TrialSpec(gravity_axes=("-z",)))   # grasp: a Grasp or a HandPose
    res.success, res.trials[0].translation_m, res.trials[0].reason

``mesh`` is a ``trimesh.Trimesh`` or a :class:`~ccfg.kg.mesh.labelled.LabelledMesh` in the grasp's
caller frame, in metres (``GraspInput.mesh_in_metres()``). The object's rigid body is
:func:`object_body`'s: the mass is ``density`` times its volume (:mod:`ccfg.synthesis.physics.mass`)
unless ``mass`` is given (pass ``body=object_body(mesh, mass=...)``), the collision shape the cached
convex decomposition (:mod:`ccfg.synthesis.physics.assets`). The trials (gravity axes, seed, protocol,
snapshots) are one :class:`~ccfg.synthesis.physics.runner.TrialSpec`. One world is built per call and
reset between the gravity axes; the same inputs give the same result.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TypeAlias

from ccfg.synthesis.physics.mass import DEFAULT_DENSITY, MassProperties, VolumeModel, mass_properties
from ccfg.synthesis.physics.protocol import AXES, PROTOCOL, Protocol, ProtocolError
from ccfg.synthesis.physics.runner import HandJoints, TrialResult, TrialSpec, run_trial
from ccfg.synthesis.physics.scene import HandPose, ObjectBody

#: Bumped whenever the simulation's behaviour changes (worlds, runner, assets): keys cached verdicts.
PHYSICS_VERSION = 2  # 2: the execution targets (pre-grasp, grasp, squeeze) replace the +0.1 rad close
Simulator: TypeAlias = Literal["pybullet", "mujoco"]
SIMULATORS: tuple[str, ...] = ("pybullet", "mujoco")


def frame_times(protocol: Protocol = PROTOCOL) -> tuple[float, ...]:
    """Snapshot times (s) for frames: start (pre-grasp), grasp reached, squeezed, lift done, lift phase over,
    mid-disturbance, end."""
    c = protocol.closed_s
    lift = c + protocol.lift_s
    times = (0.0, protocol.grasp_s, c, c + protocol.lift_ramp_s, lift, lift + protocol.disturb_s / 2,
             protocol.duration_s)
    return tuple(sorted({round(min(t, protocol.duration_s), 6) for t in times}))


@dataclass
class SimResult:
    """The outcome of :func:`simulate`.

    Attributes:
        simulator: ``"pybullet"`` or ``"mujoco"``.
        success: every trial succeeded.
        trials: one :class:`~ccfg.synthesis.physics.runner.TrialResult` per gravity axis, in order.
        mass: the object's mass properties (object frame, SI).
        pieces: number of convex pieces of the collision shape.
        seed: disturbance seed.
        protocol: the protocol constants used.
        settings: the simulator's fixed settings.
        timings: wall seconds: ``build`` (shapes, world), ``trials`` (all trials), ``total``.
        frames: PNG paths written (``frames_dir``).
    """

    simulator: str
    success: bool
    trials: list[TrialResult]
    mass: MassProperties
    pieces: int
    seed: int
    protocol: Protocol
    settings: dict[str, Any]
    timings: dict[str, float]
    frames: list[str] = field(default_factory=list)

    @property
    def reason(self) -> str | None:
        """The first failed trial's reason (``None`` on success)."""
        return next((t.reason for t in self.trials if not t.success), None)

    def as_dict(self, snapshots: bool = False) -> dict[str, Any]:
        return {"simulator": self.simulator, "success": self.success, "reason": self.reason, "seed": self.seed,
                "trials": [t.as_dict(snapshots) for t in self.trials], "mass": self.mass.as_dict(),
                "pieces": self.pieces, "protocol": self.protocol.as_dict(), "settings": self.settings,
                "timings": self.timings, "frames": self.frames,
                "units": "metres, seconds, degrees for rotation_deg; poses in the object frame"}


def simulator_settings(simulator: str) -> dict[str, Any]:
    """The fixed settings of a simulator (for reports)."""
    if simulator == "pybullet":
        from ccfg.synthesis.physics import bullet_world as bw

        return {"time_step_s": bw.TIME_STEP, "solver_iterations": bw.SOLVER_ITERATIONS,
                "position_gain": bw.POSITION_GAIN, "velocity_gain": bw.VELOCITY_GAIN, "hold_force_n": bw.HOLD_FORCE,
                "friction_anchor": bw.FRICTION_ANCHOR, "spinning_rolling_friction": 0.0,
                "joint_force_limits": "MJCF actuator forcerange (J0 takes its J1's)"}
    from ccfg.synthesis.physics import mujoco_world as mw

    return mw.settings()


def make_world(simulator: str, pose: HandPose, body: ObjectBody, joint_names: tuple[str, ...], *,
               friction: float, with_hand: bool = True):
    """A :class:`~ccfg.synthesis.physics.scene.World` of the named simulator, built (and reset) at the
    pose's start: its palm, the joints at its pre-grasp stage (the pose carries its execution targets:
    :meth:`~ccfg.synthesis.physics.scene.HandPose.with_execution`)."""
    pose = pose.at_start()
    if simulator == "pybullet":
        from ccfg.synthesis.physics.bullet_world import BulletWorld

        return BulletWorld(pose, body, joint_names, friction=friction, with_hand=with_hand)
    if simulator == "mujoco":
        from ccfg.synthesis.physics.mujoco_world import MujocoWorld

        return MujocoWorld(pose, body, joint_names, friction=friction, with_hand=with_hand)
    raise ProtocolError(f"unknown simulator {simulator!r}; use pybullet or mujoco")


def object_body(mesh, *, density: float | None = DEFAULT_DENSITY, mass: float | None = None,
                volume_model: VolumeModel = "auto", home: Path | None = None,
                props: MassProperties | None = None) -> ObjectBody:
    """The object's rigid body: cached convex pieces and mass properties (object frame, SI); ``props``
    (say, :func:`~ccfg.synthesis.physics.mass.real_mass_properties`) overrides density and mass."""
    from ccfg.synthesis.physics.assets import as_trimesh, convex_decomposition_file, read_pieces

    tm = as_trimesh(mesh)
    props = props or mass_properties(tm, density=density, mass=mass, model=volume_model)
    path = convex_decomposition_file(tm, home)
    return ObjectBody(read_pieces(path), path, props)


class BodyCache:
    """The last few rigid bodies built (:func:`object_body`), least recently used dropped first.

    Keyed by the caller (say, ``(mesh key, mass)``): an evaluation that tries one object at its real mass
    and at a uniform density, in both simulators, builds each body once. ``built`` counts the bodies made.
    """

    def __init__(self, size: int = 4):
        self.size, self.built = size, 0
        self._bodies: OrderedDict[Hashable, ObjectBody] = OrderedDict()

    def get(self, key: Hashable, build: Callable[[], ObjectBody]) -> ObjectBody:
        """The body under ``key``, made by ``build()`` on a miss."""
        if key in self._bodies:
            self._bodies.move_to_end(key)
            return self._bodies[key]
        body = self._bodies[key] = build()
        self.built += 1
        while len(self._bodies) > self.size:
            self._bodies.popitem(last=False)
        return body


def simulate(grasp, mesh, *, simulator: Simulator = "pybullet", trials: TrialSpec | None = None,
             body: ObjectBody | None = None, frames_dir: str | Path | None = None) -> SimResult:
    """Run the success protocol on one grasp (see the module docstring).

    Args:
        grasp: a :class:`~ccfg.synthesis.grasp.Grasp` (its ``execution`` is executed) or a
            :class:`HandPose` (object frame, metres; without execution targets they are made from its ``q``
            by :func:`~ccfg.synthesis.execution.execution_targets`).
        mesh: the object (trimesh or LabelledMesh) in the grasp's frame, metres.
        simulator: ``"pybullet"`` or ``"mujoco"``.
        trials: gravity axes (one trial each), disturbance seed, protocol, snapshot times and the
            no-hand control (default :class:`~ccfg.synthesis.physics.runner.TrialSpec`: ``DOWN``, seed
            0, :data:`~ccfg.synthesis.physics.protocol.PROTOCOL`). Snapshots are recorded in the first
            trial only; ``frames_dir`` records :func:`frame_times` by itself.
        body: the object's rigid body, :func:`object_body` (default: ``object_body(mesh)``, the
            default density); a prebuilt one also saves the decomposition lookup for repeated calls.
        frames_dir: write a PNG per snapshot of the first trial here.
    """
    from ccfg.synthesis.synthesize import default_hand

    spec = TrialSpec() if trials is None else trials
    gravity_axes, protocol, snapshot_times = spec.gravity_axes, spec.protocol, spec.snapshot_times
    t0 = time.perf_counter()
    if simulator not in SIMULATORS:
        raise ProtocolError(f"unknown simulator {simulator!r}; use pybullet or mujoco")
    bad = [a for a in gravity_axes if a not in AXES]
    if bad or not gravity_axes:
        raise ProtocolError(f"gravity axes must be among {', '.join(AXES)}, got {list(gravity_axes)}")
    pose = grasp if isinstance(grasp, HandPose) else HandPose.from_grasp(grasp)
    hand = default_hand()
    pose = pose.with_execution(hand)
    joints = HandJoints(tuple(hand.joint_names), hand.lower.double().numpy(), hand.upper.double().numpy())
    body = body or object_body(mesh)
    world = make_world(simulator, pose, body, joints.names, friction=protocol.friction, with_hand=spec.with_hand)
    t1 = time.perf_counter()
    results = []
    try:
        for k, axis in enumerate(gravity_axes):
            times = (snapshot_times or frame_times(protocol)) if (frames_dir or snapshot_times) and k == 0 else ()
            results.append(run_trial(world, pose.stages(), joints, body.mass, axis,
                                     replace(spec, snapshot_times=times)))
    finally:
        world.close()
    t2 = time.perf_counter()
    frames: list[str] = []
    if frames_dir:
        from ccfg.synthesis.physics.assets import as_trimesh
        from ccfg.synthesis.physics.frames import write_frames

        frames = [str(f) for f in write_frames(results[0], as_trimesh(mesh), Path(frames_dir), hand, simulator,
                                                body.mass)]
    return SimResult(simulator=simulator, success=all(t.success for t in results), trials=results, mass=body.mass,
                     pieces=len(body.pieces), seed=spec.seed, protocol=protocol,
                     settings=simulator_settings(simulator),
                     timings={"build": t1 - t0, "trials": t2 - t1, "total": time.perf_counter() - t0}, frames=frames)
