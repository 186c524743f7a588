"""Every synthesised grasp carries its execution targets (schema version 2): the grasp stage is the contact
posture, the squeeze goes past it on the closing joints, the pre-grasp opens them; the record round-trips."""

from __future__ import annotations

import numpy as np

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.execution import SQUEEZE_RAD
from ccfg.synthesis.grasp import SCHEMA_VERSION, Grasp
from ccfg.synthesis.options import GraspOptions
from ccfg.synthesis.physics.protocol import CLOSING_SIGN
from ccfg.synthesis.synthesize import GraspTarget, synthesize


def test_synthesised_grasps_carry_execution_targets():
    lm = generate("hammer", 0).mesh
    cat = default_ontology().categories["hammer"]
    target = GraspTarget(obj=lm, touch_codes=[cat.part(n).touch_code for n in lm.part_names],
                         grasp_type=cat.grasp_type, frame="canonical")
    grasps = synthesize(target, GraspOptions(k=2, steps=(10, 10), rotation_prior="none"))
    sign = np.array([CLOSING_SIGN.get(n, 0.0) for n in grasps[0].joint_names])
    for g in grasps:
        assert g.schema_version == SCHEMA_VERSION == 2 and g.verified is None and g.fallback is None
        assert g.execution.grasp.joint_positions == g.joint_positions
        assert g.execution.grasp.actuator_targets == g.actuator_targets
        pre, q, sq = (g.stage_q(s) for s in ("pregrasp", "grasp", "squeeze"))
        assert (sign * (sq - q) >= 0).all() and (sign * (sq - q)).max() > 0.9 * min(SQUEEZE_RAD.values())
        assert (sign * (pre - q) <= 0).all() and (sign * (pre - q)).min() < 0
        assert len(g.execution.squeeze.actuator_targets) == len(g.actuator_names) == 20
        assert Grasp.from_json(g.to_json()) == g
