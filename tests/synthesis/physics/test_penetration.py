"""Mesh penetration: winding numbers and depths on a thin-walled cup, from both sides, closed and open."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ccfg.synthesis.physics.penetration import (
    MeshQuery,
    hand_penetration,
    penetration_depth,
    point_triangle_distance,
    solid_angles,
)
from tests.synthesis.physics.conftest import CUP_H, CUP_R, CUP_WALL


def _ring(r: float, z: float = 0.0, n: int = 12) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(n, z)], 1)


def test_solid_angle_signs_and_sphere():
    sphere = trimesh.creation.icosphere(3, 0.05)
    inside = solid_angles(np.zeros((1, 3)), sphere.triangles).sum() / (4 * np.pi)
    outside = solid_angles(np.array([[0.2, 0, 0]]), sphere.triangles).sum() / (4 * np.pi)
    assert inside == pytest.approx(1.0, abs=1e-9) and outside == pytest.approx(0.0, abs=1e-9)


def test_fast_winding_number_matches_exact(cup):
    rng = np.random.default_rng(0)
    pts = rng.uniform(cup.bounds[0] - 0.01, cup.bounds[1] + 0.01, (400, 3))
    exact = solid_angles(pts, cup.triangles).sum(1) / (4 * np.pi)
    fast = MeshQuery.from_trimesh(cup).winding_number(pts)
    assert np.abs(fast - exact).max() < 0.1
    assert ((fast >= 0.5) == (exact >= 0.5)).all()


def test_point_triangle_distance_regions():
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    pts = np.array([[0.2, 0.2, 0.5], [-1, -1, 0], [2, 0, 0], [0.5, 0.5, 0], [0.5, -1, 0], [1, 1, 0]])
    want = [0.5, np.sqrt(2), 1.0, 0.0, 1.0, np.sqrt(2) / 2]
    np.testing.assert_allclose(point_triangle_distance(pts, np.repeat(tri[None], len(pts), 0)), want, atol=1e-12)


@pytest.mark.parametrize("which", ["cup", "holed_cup"])
def test_thin_wall_from_both_sides(which, request):
    mesh = request.getfixturevalue(which)
    inner = CUP_R - CUP_WALL
    cases = [  # (radius, expected depth): outside, 1 mm into the outer face, mid-wall,
        (CUP_R + 0.002, 0.0), (CUP_R - 0.001, 0.001), (CUP_R - CUP_WALL / 2, CUP_WALL / 2),
        (inner + 0.0005, 0.0005), (inner - 0.0005, 0.0), (inner - 0.01, 0.0), (0.0, 0.0),
    ]  # 0.5 mm into the inner face from the cavity, in the cavity near the wall, deep in the cavity, axis
    for r, want in cases:
        pts = _ring(r, z=0.02) if r > 0 else np.array([[0.0, 0.0, 0.02]])
        depth = penetration_depth(mesh, pts)
        np.testing.assert_allclose(depth, want, atol=2e-4, err_msg=f"{which}: r = {r * 1000:.2f} mm")


def test_depth_is_distance_to_nearest_face(cup):
    q = MeshQuery.from_trimesh(cup)
    pts = np.array([[0.0, 0.0, -CUP_H / 2 + 0.001]])  # 1 mm into the 3 mm floor from below
    assert q.penetration_depth(pts)[0] == pytest.approx(0.001, abs=2e-4)
    rim = np.hypot(0.3 - CUP_H / 2, CUP_R - CUP_WALL)  # the open top: the nearest point is the inner rim
    assert q.distance(np.array([[0.0, 0.0, 0.3]]))[0] == pytest.approx(rim, rel=1e-3)


def test_hand_penetration_finds_the_link_inside():
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    q = np.zeros(22)
    far = np.eye(4)
    far[:3, 3] = [0.0, 0.5, 0.0]
    assert hand_penetration(q, far, box).max() == 0.0
    into = np.eye(4)
    into[:3, 3] = [-0.033, 0.0, -0.185]  # the index fingertip (x 0.033, z ~0.19) 1.5 cm inside the box
    depth = hand_penetration(q, into, box)
    assert depth[3] > 0.01 and depth[0] == 0.0  # index distal yes, thumb distal no


def test_judge_by_mesh_fails_a_deep_success_and_reranks():
    """The estimate's best success, 1.5 cm inside a box by the mesh measure, loses its flag and its rank to
    the next success, which the mesh measure passes; failures are left unmeasured."""
    from ccfg.synthesis.physics.penetration import judge_by_mesh
    from tests.synthesis.test_grasp import make_grasp

    box = trimesh.creation.box((0.04, 0.04, 0.04))
    names = [f"j{i}" for i in range(22)]

    def grasp(z_index: float, y: float, energy: float, success: bool = True):
        pose = np.eye(4)
        pose[:3, 3] = [-0.033, y, z_index]
        from ccfg.synthesis.grasp import pose_dict

        d = pose_dict(pose, link="robot0:palm", units="m", frame="caller")
        stage = {"joint_positions": [0.0] * 22, "actuator_targets": [0.1]}
        return make_grasp(success=success, reason=None if success else "far", joint_names=names,
                          joint_positions=[0.0] * 22, palm_pose=d, palm_pose_normalised=d,
                          energy={"total": energy},
                          execution={"pregrasp": stage, "grasp": stage, "squeeze": stage,
                                     "squeeze_rad": {"index": 0.1}, "units": "rad"})

    deep, clear, failed = grasp(-0.185, 0.0, 0.1), grasp(-0.185, 0.5, 0.2), grasp(-0.185, 0.0, 0.05, False)
    out = judge_by_mesh([deep, clear, failed], box)
    assert [g.energy["total"] for g in out] == [0.2, 0.05, 0.1] and [g.rank for g in out] == [0, 1, 2]
    assert out[0].success and "mesh_penetration_check" in out[0].timings
    assert not out[2].success and out[2].reason.startswith("mesh penetration 1") and "> 5 mm" in out[2].reason
    assert "mesh_penetration_check" not in out[1].timings  # a failure is not measured
    assert deep.success  # the inputs are left as they were
