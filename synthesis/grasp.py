"""The synthesised grasp: a JSON-ready record of one optimised Shadow-hand grasp.

Every field is plain JSON data (str, int, float, bool, None, lists, dicts), so
``Grasp.from_json(g.to_json()) == g`` holds exactly (Python's float repr round-trips). Lengths are
metres, angles radians, quaternions ``(w, x, y, z)``, matrices 4x4 row-major.

Poses are of the ``robot0:palm`` body frame (fingers +z, palm normal -y, thumb +x). ``palm_pose`` is
in the caller's *original* object frame (the frame of the mesh or points passed in, with lengths
converted to metres); ``palm_pose_normalised`` in the normalised frame the optimiser worked in;
``object_frame`` gives the map between the two (``x_norm = R @ (scale_to_m * x_orig - centre_m)``).

Schema version 2 (:data:`SCHEMA_VERSION`) added ``execution`` (the pre-grasp, grasp and squeeze targets a
position-controlled hand executes, :mod:`ccfg.synthesis.execution`), ``verified`` (the physics check's
verdict, or ``None``) and ``fallback`` (how a grasp was found when the touch codes touch nothing, or
``None``). Version-1 records are refused: they lack the execution targets.
"""

from __future__ import annotations

import json
from typing import Any, Literal, TypeAlias

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
    model_validator,
)

from ccfg.synthesis.rotation import matrix_to_quat_wxyz

SCHEMA_VERSION = 2

#: The execution stages, in the order a robot (and the physics protocol) executes them.
Stage: TypeAlias = Literal["pregrasp", "grasp", "squeeze"]
STAGES: tuple[str, ...] = ("pregrasp", "grasp", "squeeze")


class GraspSchemaError(ValueError):
    """A grasp JSON document of another schema version or with missing / unknown fields."""


class _Record(BaseModel):
    """Strict JSON records: unknown fields refused, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class _OmitNone(_Record):
    """A record whose optional fields are left out of the JSON when unset (``None``)."""

    @model_serializer(mode="wrap")
    def _omit_none(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}


class ObjectFrameRecord(_Record):
    # two adjacent literals: one docstring, the same text as before (it is the JSON-schema description)
    """The map ``x_norm = rotation @ (scale_to_m * x_orig - centre_m)`` """ \
        """(see :class:`~ccfg.kg.mesh.frame.ObjectFrame`)."""

    scale_to_m: float
    rotation: list[list[float]]
    centre_m: list[float]
    convention: str | None = None


class Pose(_OmitNone):
    """A pose of ``link``: position (m), unit quaternion ``(w, x, y, z)``, 4x4 row-major matrix.

    ``object_frame`` is given for poses in the caller's frame; an approach pose adds ``offset_m`` (how
    far it is backed off along the palm normal) and the ``joint_positions`` it starts from (rad).
    """

    position: list[float]
    quaternion_wxyz: list[float]
    matrix: list[list[float]]
    link: str | None = None
    units: str | None = None
    frame: str | None = None
    object_frame: ObjectFrameRecord | None = None
    offset_m: float | None = None
    joint_positions: list[float] | None = None


class LinkDistance(_Record):
    """How one of the 16 touch links (bit order) ends up relative to the object's parts."""

    link: str
    hand_part: str
    bit: int
    required: bool
    parts: list[str]
    distance_m: float | None
    touching: bool | None
    clearance_m: float | None
    clear: bool | None


class RotationCandidate(_Record):
    """Which of the 24 candidate palm rotations the grasp started from, and who ranked it."""

    index: int
    description: str
    source: str
    score: float


def pose_dict(matrix: np.ndarray, **extra: Any) -> dict[str, Any]:
    """``{"position", "quaternion_wxyz", "matrix", **extra}`` of a 4x4 pose (rotation re-orthonormalised)."""
    m = np.asarray(matrix, dtype=np.float64)
    u, _, vt = np.linalg.svd(m[:3, :3])
    rot = u @ vt
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, m[:3, 3]
    return {"position": [float(v) for v in m[:3, 3]],
            "quaternion_wxyz": [float(v) for v in matrix_to_quat_wxyz(rot)],
            "matrix": [[float(v) for v in row] for row in out], **extra}


class CriterionRecord(_Record):
    """The grasp type's geometric criterion (:mod:`ccfg.synthesis.grasp_types`): ``met``, its
    ``measures`` (degrees, counts) and why not."""

    grasp_type: str
    met: bool
    measures: dict[str, float]
    reason: str | None


class HoldingRecord(_Record):
    """The holding measure (:mod:`ccfg.synthesis.grasp_quality`): ``margin`` (N resisted per N of
    squeeze, worst direction), touching ``contacts``, ``squeeze_n``, ``load_n`` (2 m g), ``mass_kg``, ``mu``."""

    holds: bool
    margin: float
    contacts: int
    squeeze_n: float
    load_n: float
    mass_kg: float
    reason: str | None
    mu: float
    units: str


class StageTargets(_Record):
    """One execution stage: the 22 joint angles (rad, ``Grasp.joint_names`` order) and the 20 MJCF actuator
    position targets they make (``Grasp.actuator_names`` order; a coupled actuator drives its ``J1``)."""

    joint_positions: list[float]
    actuator_targets: list[float]


class ExecutionRecord(_Record):
    """What a position-controlled hand executes, in order, with the palm held at ``palm_pose``
    (:func:`ccfg.synthesis.execution.execution_targets`).

    Attributes:
        pregrasp: where the fingers start: the grasp with its closing joints opened (away from contact).
        grasp: the contact posture (``joint_positions`` equal the grasp's own).
        squeeze: each closing joint driven ``squeeze_rad[finger]`` past contact (clipped to its limits),
            so the position control presses on the object.
        squeeze_rad: per finger (``thumb``, ``index``, ``middle``, ``ring``, ``little``): how far past
            contact its closing joints are driven (rad; a coupled J0 by the tendon ratio times its J1's).
        units: the units and orders, in words.
    """

    pregrasp: StageTargets
    grasp: StageTargets
    squeeze: StageTargets
    squeeze_rad: dict[str, float]
    units: str


class VerifiedRecord(_Record):
    """The physics check of a candidate (``ccfg.synthesis.physics.verify``): ``simulator``, the gravity axes
    held and tried, ``held`` (all tried held), the worst ``drift_m`` (m) and ``rotation_deg`` over the axes
    tried, the wall ``seconds`` it took and whether the verdict came from the physics cache."""

    simulator: str
    axes_held: list[str]
    axes_tried: list[str]
    held: bool
    drift_m: float
    rotation_deg: float
    seconds: float
    cached: bool


class FallbackRecord(_Record):
    """How a grasp was found when the normal path had nothing to grasp: ``level`` (``"grasp"``: the grasp
    type's default touch pattern; ``"touch_codes"``: the touch-code predictor's fallback), ``method`` and a
    ``detail`` in words."""

    level: Literal["grasp", "touch_codes"]
    method: str
    detail: str


class Grasp(_Record):
    """One synthesised grasp (see the module docstring for frames and units).

    Attributes:
        schema_version: :data:`SCHEMA_VERSION`.
        grasp_type, seed: the request.
        rank: 0 for the best of its batch (successes first, then criterion met, holding, energy).
        success: the grasp holds: every required link within 1 cm of its part, penetration <= 5 mm,
            the grasp type's criterion met and the holding measure passed (``criterion``,
            ``holding``); with ``success="contact"`` the first two only. ``reason`` says why not
            (``None`` on success).
        joint_names, joint_positions: the 22 MJCF finger joints (``robot0:FFJ3`` ...), radians.
        real_joint_names: the same joints under the real hand's names (``FFJ4`` ...: MJCF + 1).
        actuator_names, actuator_targets: the 20 MJCF actuators and their position targets.
        real_actuator_names, real_actuator_targets: the real hand's 20 (coupled ``J1 + J2`` as ``J0``).
        palm_pose: pose of ``robot0:palm`` in the caller's original frame (m): ``position``,
            ``quaternion_wxyz``, ``matrix``, ``link``, ``frame``, ``units``, ``object_frame``.
        palm_pose_normalised: the same in the normalised frame.
        approach_pose: the pre-grasp before closing, backed off along the palm normal: pose in the
            caller's frame plus ``offset_m``, ``joint_positions``.
        energy: weighted final terms and ``total``; energy_terms: unweighted; energy_weights.
        link_distances: per touch link (bit order): ``link``, ``hand_part``, ``bit``, ``required``,
            ``parts`` (object parts carrying the bit), ``distance_m`` to them (``None`` if not
            required), ``touching``, ``clearance_m`` to its repulsion set, ``clear``.
        touch_satisfaction: fraction of required links touching and of links required nowhere clear.
        penetration_m: deepest hand point (or self-collision sphere) inside the object.
        rotation_candidate: ``index`` (0..23), ``description``, ``source`` (``"rotation_prior"``,
            ``"heuristic"``, ``"given"``), ``score``.
        criterion: the grasp type's criterion (``None`` when not assessed: contact or penetration
            already failed, or ``success="contact"``); holding: the holding measure (likewise).
        timings: seconds (``total``, ``object``, ``rank``, ``stage1``, ``stage2``, ``evaluate``).
        execution: the pre-grasp, grasp and squeeze targets (:class:`ExecutionRecord`).
        verified: the physics check's verdict (:class:`VerifiedRecord`), ``None`` when not verified.
        fallback: how the grasp was found when the touch codes touch nothing (:class:`FallbackRecord`),
            ``None`` normally.
    """

    schema_version: int
    grasp_type: str
    seed: int
    rank: int
    success: bool
    reason: str | None
    joint_names: list[str]
    joint_positions: list[float]
    real_joint_names: list[str]
    actuator_names: list[str]
    actuator_targets: list[float]
    real_actuator_names: list[str]
    real_actuator_targets: list[float]
    palm_pose: Pose
    palm_pose_normalised: Pose
    approach_pose: Pose
    energy: dict[str, float]
    energy_terms: dict[str, float]
    energy_weights: dict[str, float]
    link_distances: list[LinkDistance]
    touch_satisfaction: float
    penetration_m: float
    rotation_candidate: RotationCandidate
    timings: dict[str, float]
    execution: ExecutionRecord
    criterion: CriterionRecord | None = None
    holding: HoldingRecord | None = None
    verified: VerifiedRecord | None = None
    fallback: FallbackRecord | None = None

    @model_validator(mode="after")
    def _stages_fit(self) -> Grasp:
        """Every stage has one angle per joint and one target per actuator; the grasp stage is the grasp."""
        for stage in STAGES:
            t = getattr(self.execution, stage)
            if len(t.joint_positions) != len(self.joint_names) or len(t.actuator_targets) != len(self.actuator_names):
                raise ValueError(f"execution.{stage}: {len(t.joint_positions)} joints / {len(t.actuator_targets)} "
                                 f"actuators, not {len(self.joint_names)} / {len(self.actuator_names)}")
        if self.execution.grasp.joint_positions != self.joint_positions:
            raise ValueError("execution.grasp.joint_positions differ from joint_positions")
        return self

    # ------------------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The grasp as plain JSON data (the one serialisation: CLI, API and files use it)."""
        return self.model_dump(mode="json")

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Grasp:
        """The grasp of a version-2 JSON document; other versions and missing or unknown fields are refused."""
        version = data.get("schema_version")
        if version == 1:
            raise GraspSchemaError(f"grasp schema_version 1 is not {SCHEMA_VERSION}: version-1 records have no "
                                   "execution targets (pre-grasp, grasp, squeeze); synthesise the grasp again")
        if version != SCHEMA_VERSION:
            raise GraspSchemaError(f"grasp schema_version {version!r} is not {SCHEMA_VERSION}")
        names = set(cls.model_fields)
        missing, unknown = names - set(data), set(data) - names
        if missing or unknown:
            raise GraspSchemaError(f"grasp JSON: missing {sorted(missing)}, unknown {sorted(unknown)}")
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise GraspSchemaError(f"grasp JSON: {exc.error_count()} invalid field(s): "
                                   + "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                                               for e in exc.errors()[:5])) from None

    @classmethod
    def from_json(cls, text: str | bytes | dict[str, Any]) -> Grasp:
        return cls.from_dict(text if isinstance(text, dict) else json.loads(text))

    # ------------------------------------------------------------------------- accessors
    def q(self) -> np.ndarray:
        """``[22]`` joint angles (rad) in ``joint_names`` order."""
        return np.asarray(self.joint_positions, dtype=np.float64)

    def stage_q(self, stage: Stage) -> np.ndarray:
        """``[22]`` joint angles (rad, ``joint_names`` order) of one execution stage."""
        if stage not in STAGES:
            raise GraspSchemaError(f"unknown execution stage {stage!r}; use one of {', '.join(STAGES)}")
        return np.asarray(getattr(self.execution, stage).joint_positions, dtype=np.float64)

    def palm_matrix(self, normalised: bool = False) -> np.ndarray:
        """4x4 palm pose in the caller's frame (or the normalised one)."""
        return np.asarray((self.palm_pose_normalised if normalised else self.palm_pose).matrix)

    def approach_matrix(self) -> np.ndarray:
        """4x4 approach palm pose in the caller's frame."""
        return np.asarray(self.approach_pose.matrix)
