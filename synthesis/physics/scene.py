"""What a simulated trial is made of, independent of the simulator: the hand's pose and the object body.

Both simulators build the same scene in the same world frame: the palm (``robot0:palm``) at the world
origin with identity rotation at the start, the object placed by the grasp (its frame at
``inverse(palm pose in the object frame)``), and the object body's own frame at its centre of mass
along its principal axes (:meth:`MassProperties.inertial_frame`), carrying the convex pieces.

Frames and units: metres, radians, kilograms; 4x4 homogeneous matrices; joints in the 22-joint MJCF
order of :attr:`ccfg.synthesis.hand.shadow_hand.ShadowHand.joint_names`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING
from typing import Protocol as TypingProtocol

import numpy as np

from ccfg.synthesis.physics.mass import MassProperties
from ccfg.synthesis.physics.protocol import ProtocolError

if TYPE_CHECKING:
    from ccfg.synthesis.execution import StageJoints
    from ccfg.synthesis.grasp import ExecutionRecord
    from ccfg.synthesis.hand.shadow_hand import ShadowHand

N_JOINTS = 22


@dataclass(frozen=True)
class HandPose:
    """A grasp as the simulator needs it.

    Attributes:
        q: ``[22]`` finger joint angles of the grasp (the contact posture; rad), MJCF order.
        palm: 4x4 pose of ``robot0:palm`` in the object frame (m).
        execution: the pre-grasp, grasp and squeeze targets the trial executes
            (:class:`~ccfg.synthesis.grasp.ExecutionRecord`); ``None``: made from ``q`` by
            :func:`~ccfg.synthesis.execution.execution_targets` (:meth:`with_execution`).
    """

    q: np.ndarray
    palm: np.ndarray
    execution: ExecutionRecord | None = None

    def __post_init__(self) -> None:
        q, palm = np.asarray(self.q, dtype=np.float64), np.asarray(self.palm, dtype=np.float64)
        if q.shape != (N_JOINTS,) or not np.isfinite(q).all():
            raise ProtocolError(f"a grasp needs {N_JOINTS} finite joint angles, got shape {q.shape}")
        if palm.shape != (4, 4) or not np.isfinite(palm).all():
            raise ProtocolError("the palm pose must be a finite 4x4 matrix")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "palm", palm)

    @classmethod
    def from_grasp(cls, grasp) -> HandPose:
        """From a :class:`~ccfg.synthesis.grasp.Grasp` (its caller-frame palm pose and its execution)."""
        return cls(grasp.q(), grasp.palm_matrix(), grasp.execution)

    def opened(self) -> HandPose:
        """The same palm pose with every joint at 0: the MJCF's open hand (fingers straight, thumb flat);
        its execution is made afresh from that posture."""
        return HandPose(np.zeros(N_JOINTS), self.palm)

    def with_execution(self, hand: ShadowHand) -> HandPose:
        """This pose with its execution targets filled (kept if already given)."""
        if self.execution is not None:
            return self
        from ccfg.synthesis.execution import execution_targets

        return replace(self, execution=execution_targets(self.q, hand))

    def stages(self) -> StageJoints:
        """The three stages' joints ``[22]`` each (rad); needs :attr:`execution` (see :meth:`with_execution`)."""
        from ccfg.synthesis.execution import record_stages

        if self.execution is None:
            raise ProtocolError("this hand pose has no execution targets yet: use with_execution(hand)")
        return record_stages(self.execution)

    def at_start(self) -> HandPose:
        """The pose a world is built and reset at: the palm, joints at the pre-grasp stage."""
        return replace(self, q=self.stages().pregrasp)


@dataclass(frozen=True)
class ObjectBody:
    """The object as a rigid body.

    Attributes:
        pieces: convex pieces, each ``[V, 3]`` vertices in the object frame (m).
        source: an OBJ file of the same pieces (one ``o`` object each), for simulators that read files.
        mass: mass properties in the object frame.
    """

    pieces: list[np.ndarray]
    source: Path
    mass: MassProperties

    @property
    def body_in_object(self) -> np.ndarray:
        """4x4 pose of the body frame (centre of mass, principal axes) in the object frame."""
        return self.mass.inertial_frame()

    def pieces_in_body(self) -> list[np.ndarray]:
        """The convex pieces in the body frame."""
        inv = np.linalg.inv(self.body_in_object)
        return [v @ inv[:3, :3].T + inv[:3, 3] for v in self.pieces]

    @property
    def inertia_diagonal(self) -> np.ndarray:
        """Principal moments ``[3]`` (kg m^2), the body frame's axes."""
        return self.mass.principal()[0]


class World(TypingProtocol):
    """What :func:`ccfg.synthesis.physics.runner.run_trial` needs from a simulator (world frame, SI units)."""

    dt: float

    def reset(self) -> None:
        """Back to the start: joints and targets at the world's pose (:meth:`HandPose.at_start`: the
        pre-grasp), object at rest, no gravity or force."""

    def set_gravity(self, g: np.ndarray) -> None: ...

    def set_targets(self, q: np.ndarray) -> None:
        """Position-control targets ``[22]`` (rad)."""

    def set_hand_offset(self, offset: np.ndarray) -> None:
        """Move the constraint holding the palm to ``start + offset`` (m)."""

    def set_object_force(self, force: np.ndarray) -> None:
        """A force (N) on the object's centre of mass, held until changed."""

    def step(self, n: int = 1) -> None: ...

    def palm_pose(self) -> np.ndarray: ...

    def object_pose(self) -> np.ndarray:
        """4x4 world pose of the object frame."""

    def joint_positions(self) -> np.ndarray: ...

    def hand_object_contacts(self, detect: bool = False) -> dict[str, float]:
        """``{hand link: deepest penetration (m, >= 0)}`` of the links touching the object."""

    def self_penetration(self, detect: bool = False) -> float:
        """Deepest penetration (m, >= 0) between two hand links."""

    def close(self) -> None: ...
