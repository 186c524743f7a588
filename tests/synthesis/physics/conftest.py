"""Shared test objects: a thin-walled cup (watertight and with a hole) and a standing cylinder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

#: The standing cylinder and a known-good grasp of it (``joint_positions``, ``palm_matrix``).
CYLINDER_GRASP = json.loads((Path(__file__).parent / "data" / "cylinder_grasp.json").read_text())
#: The cup: outer radius, wall thickness, height, bottom thickness (m).
CUP_R, CUP_WALL, CUP_H, CUP_BOTTOM = 0.04, 0.0025, 0.1, 0.003


def thin_cup() -> trimesh.Trimesh:
    """A watertight open-topped cup with a 2.5 mm wall, standing on z = -0.05 (m)."""
    outer = trimesh.creation.cylinder(radius=CUP_R, height=CUP_H, sections=96)
    cavity = trimesh.creation.cylinder(radius=CUP_R - CUP_WALL, height=CUP_H, sections=96)
    cavity.apply_translation([0, 0, CUP_BOTTOM])
    cup = trimesh.boolean.difference([outer, cavity], engine="manifold")
    assert cup.is_watertight
    return cup


@pytest.fixture(scope="session")
def cup() -> trimesh.Trimesh:
    return thin_cup()


@pytest.fixture(scope="session")
def holed_cup(cup) -> trimesh.Trimesh:
    """The cup with the faces of its floor's underside removed: open, like a scan."""
    keep = ~((cup.triangles_center[:, 2] < -CUP_H / 2 + 1e-6) & (np.abs(cup.face_normals[:, 2] + 1) < 1e-6))
    open_cup = trimesh.Trimesh(cup.vertices, cup.faces[keep], process=False)
    assert not open_cup.is_watertight
    return open_cup


@pytest.fixture(scope="session")
def cylinder() -> trimesh.Trimesh:
    """The standing cylinder of :data:`CYLINDER_GRASP`."""
    o = CYLINDER_GRASP["object"]
    return trimesh.creation.cylinder(radius=o["radius_m"], height=o["height_m"], sections=o["sections"])
