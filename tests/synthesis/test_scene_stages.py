"""The GLB scene of a grasp carries its execution stages: the grasp hand opaque under ``hand/``, the
pre-grasp and squeeze hands translucent under ``pregrasp/hand/`` and ``squeeze/hand/``; the posed links
differ between the stages; a plain scene (no stages) is unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.touch_code import from_parts
from ccfg.synthesis.execution import execution_targets
from ccfg.synthesis.pregrasp import pregrasp_q
from ccfg.synthesis.scene import GHOST_ALPHA, GraspScene, export_grasp_glb, load_glb_nodes
from ccfg.synthesis.synthesize import default_hand


def _object() -> tuple[LabelledMesh, list[int]]:
    handle = trimesh.creation.box(extents=(0.03, 0.12, 0.03))
    return LabelledMesh(handle, np.zeros(len(handle.faces), int), ["handle"]), [from_parts(["index", "palm"])]


def _glb_materials(path) -> dict[str, float]:
    """Node name -> base-colour alpha, read from the GLB's JSON chunk."""
    data = path.read_bytes()
    length = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20:20 + length])
    alpha = {}
    for node in doc["nodes"]:
        if "mesh" in node:
            prim = doc["meshes"][node["mesh"]]["primitives"][0]
            alpha[node["name"]] = doc["materials"][prim["material"]]["pbrMetallicRoughness"]["baseColorFactor"][3]
    return alpha


@pytest.fixture(scope="module")
def hand():
    return default_hand()


def test_glb_has_three_stages(hand, tmp_path):
    lm, codes = _object()
    q = pregrasp_q(hand, "hammer").double().numpy()
    ex = execution_targets(q, hand)
    pose = np.eye(4)
    pose[:3, 3] = (-0.05, 0.0, -0.09)
    stages = {s: np.asarray(getattr(ex, s).joint_positions) for s in ("pregrasp", "squeeze")}
    glb = export_grasp_glb(GraspScene(hand, q, pose, lm, codes, stages), tmp_path / "g.glb")
    nodes = load_glb_nodes(glb)
    plain = load_glb_nodes(export_grasp_glb(GraspScene(hand, q, pose, lm, codes), tmp_path / "p.glb"))
    grasp_links = [n for n in nodes if n.startswith("hand/")]
    assert grasp_links == [n for n in plain if n.startswith("hand/")] and len(grasp_links) > 15
    for prefix in ("pregrasp/", "squeeze/"):
        assert sorted(n.removeprefix(prefix) for n in nodes if n.startswith(prefix)) == grasp_links
    assert len(nodes) == len(plain) + 2 * len(grasp_links)
    alpha = _glb_materials(glb)
    assert alpha["hand/robot0:ffdistal"] == 1.0 and alpha["object/handle"] == 1.0
    assert alpha["pregrasp/hand/robot0:ffdistal"] == pytest.approx(GHOST_ALPHA, abs=1 / 255)  # stored as a byte
    loaded = trimesh.load(str(glb), force="scene")
    dumped = {name: loaded.geometry[loaded.graph[name][1]].bounds for name in loaded.graph.nodes_geometry}
    # the fingertip sits elsewhere in each stage (the palm does not move)
    tips = [dumped[f"{p}hand/robot0:ffdistal"].mean(0) for p in ("pregrasp/", "", "squeeze/")]
    assert np.linalg.norm(tips[0] - tips[1]) > 0.005 and np.linalg.norm(tips[2] - tips[1]) > 0.003
    np.testing.assert_allclose(dumped["pregrasp/hand/robot0:palm"], dumped["hand/robot0:palm"], atol=1e-9)
    with pytest.raises(ValueError, match="stage"):
        export_grasp_glb(GraspScene(hand, q, pose, lm, codes, {"lift": q}), tmp_path / "x.glb")
