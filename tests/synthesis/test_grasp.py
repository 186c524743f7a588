"""The Grasp record: quaternions, pose dictionaries, exact JSON round trip, schema checks (version 2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ccfg.synthesis.grasp import SCHEMA_VERSION, Grasp, GraspSchemaError, pose_dict
from ccfg.synthesis.rotation import matrix_to_quat_wxyz


def _quat_matrix(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


@pytest.mark.parametrize("rot", [
    *Rotation.random(20, random_state=0),
    Rotation.from_rotvec([np.pi, 0, 0]), Rotation.from_rotvec([0, np.pi, 0]),
    Rotation.from_rotvec([0, 0, np.pi]), Rotation.from_rotvec([np.pi / np.sqrt(2)] * 2 + [0.0]),
    Rotation.identity(),
])
def test_matrix_to_quat_wxyz(rot):
    q = matrix_to_quat_wxyz(rot.as_matrix())
    assert q[0] >= 0 and math.isclose(np.linalg.norm(q), 1.0, abs_tol=1e-12)
    np.testing.assert_allclose(_quat_matrix(q), rot.as_matrix(), atol=1e-12)
    x, y, z, w = rot.as_quat()
    np.testing.assert_allclose(np.abs(q @ [w, x, y, z]), 1.0, atol=1e-12)  # same rotation (up to sign)


def test_pose_dict_is_consistent():
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    m[:3, 3] = [0.1, -0.2, 0.3]
    d = pose_dict(m, frame="test")
    assert d["frame"] == "test"
    np.testing.assert_allclose(np.asarray(d["matrix"]), m, atol=1e-12)
    np.testing.assert_allclose(_quat_matrix(d["quaternion_wxyz"]), m[:3, :3], atol=1e-12)
    assert d["position"] == [0.1, -0.2, 0.3]
    assert isinstance(d["matrix"][0][0], float)


def make_grasp(**over) -> Grasp:
    """A small hand-made grasp (fields as synthesize fills them, shortened lists)."""
    pose = pose_dict(np.eye(4), link="robot0:palm", units="m", frame="caller")
    data = dict(
        schema_version=SCHEMA_VERSION, grasp_type="drill", seed=3, rank=0, success=False,
        reason="required links farther than 10 mm from their parts: index.distal 14 mm",
        joint_names=["robot0:FFJ3", "robot0:FFJ2"], joint_positions=[0.1, 1 / 3],
        real_joint_names=["FFJ4", "FFJ3"], actuator_names=["robot0:A_FFJ3"], actuator_targets=[0.1],
        real_actuator_names=["FFJ4"], real_actuator_targets=[0.1], palm_pose=pose, palm_pose_normalised=pose,
        approach_pose={**pose, "offset_m": 0.06, "joint_positions": [0.0, 0.2]},
        energy={"attraction": 0.012345678901234567, "total": 0.1}, energy_terms={"attraction": 0.0123},
        energy_weights={"attraction": 1.0},
        link_distances=[{"link": "robot0:ffdistal", "hand_part": "index.distal", "bit": 3, "required": True,
                         "parts": ["trigger"], "distance_m": 0.014, "touching": False, "clearance_m": None,
                         "clear": None}],
        touch_satisfaction=0.9375, penetration_m=0.0012,
        rotation_candidate={"index": 14, "description": "approach -x, fingers -y (roll 180)",
                            "source": "heuristic", "score": 4.53},
        timings={"total": 0.61},
        execution={"pregrasp": {"joint_positions": [0.1, 0.1], "actuator_targets": [0.1]},
                   "grasp": {"joint_positions": [0.1, 1 / 3], "actuator_targets": [0.1]},
                   "squeeze": {"joint_positions": [0.1, 1 / 3 + 0.15], "actuator_targets": [0.1]},
                   "squeeze_rad": {"index": 0.15}, "units": "rad"},
        verified=None, fallback=None,
    )
    data.update(over)
    return Grasp(**data)


def test_json_round_trip_is_exact():
    g = make_grasp()
    text = g.to_json()
    assert json.loads(text)["schema_version"] == SCHEMA_VERSION
    assert Grasp.from_json(text) == g
    assert Grasp.from_json(g.to_json(indent=2)) == g
    assert Grasp.from_json(json.loads(text)) == g
    assert Grasp.from_dict(g.to_dict()) == g


def test_version_2_records_round_trip_with_verdict_and_fallback():
    verified = {"simulator": "mujoco", "axes_held": ["-z", "+x"], "axes_tried": ["-z", "+x", "-y"], "held": False,
                "drift_m": 0.031, "rotation_deg": 4.5, "seconds": 0.42, "cached": False}
    fallback = {"level": "grasp", "method": "default_touch_pattern", "detail": "codes touch nothing"}
    g = make_grasp(verified=verified, fallback=fallback)
    d = json.loads(g.to_json())
    assert SCHEMA_VERSION == 2 and d["schema_version"] == 2
    assert d["verified"] == verified and d["fallback"] == fallback
    assert Grasp.from_json(g.to_json()) == g
    plain = make_grasp().to_dict()
    assert plain["verified"] is None and plain["fallback"] is None  # present as null, like criterion
    assert Grasp.from_dict(plain).execution.squeeze_rad == {"index": 0.15}
    np.testing.assert_allclose(g.stage_q("squeeze"), [0.1, 1 / 3 + 0.15])
    np.testing.assert_array_equal(g.stage_q("grasp"), g.q())
    with pytest.raises(GraspSchemaError, match="stage"):
        g.stage_q("lift")  # type: ignore[arg-type]
    with pytest.raises(GraspSchemaError, match="level"):
        Grasp.from_dict({**plain, "fallback": {**fallback, "level": "guess"}})


def test_version_1_and_inconsistent_stages_are_refused():
    d = make_grasp().to_dict()
    old = {k: v for k, v in d.items() if k not in ("execution", "verified", "fallback")}
    with pytest.raises(GraspSchemaError, match="schema_version 1 is not 2: .*execution"):
        Grasp.from_dict({**old, "schema_version": 1})
    for stage, field, value in (("grasp", "joint_positions", [0.1, 0.5]), ("squeeze", "joint_positions", [0.1]),
                                ("pregrasp", "actuator_targets", [])):
        bad = json.loads(json.dumps(d))
        bad["execution"][stage][field] = value
        with pytest.raises(GraspSchemaError, match="execution"):
            Grasp.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["execution"]["squeeze"]["force"] = 1.0
    with pytest.raises(GraspSchemaError, match="force"):
        Grasp.from_dict(bad)


def test_schema_is_checked():
    d = make_grasp().to_dict()
    with pytest.raises(GraspSchemaError, match="schema_version"):
        Grasp.from_dict({**d, "schema_version": SCHEMA_VERSION + 1})
    with pytest.raises(GraspSchemaError, match="missing"):
        Grasp.from_dict({k: v for k, v in d.items() if k != "execution"})
    with pytest.raises(GraspSchemaError, match="unknown"):
        Grasp.from_dict({**d, "extra": 1})
    d.pop("energy")
    with pytest.raises(GraspSchemaError, match="missing"):
        Grasp.from_dict(d)
    with pytest.raises(ValueError):  # no NaN in the JSON (it would break equality)
        make_grasp(penetration_m=float("nan")).to_json()


def test_accessors():
    g = make_grasp()
    np.testing.assert_array_equal(g.palm_matrix(), np.eye(4))
    np.testing.assert_array_equal(g.approach_matrix(), np.eye(4))
    np.testing.assert_allclose(g.q(), [0.1, 1 / 3])
