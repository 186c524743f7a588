"""Depth views: cameras that look where they are told, exact ray casting, noise like a consumer RGB-D camera,
back-projection that inverts rendering, normals towards the camera, clear errors."""

import numpy as np
import pytest
import trimesh

from ccfg.kg.mesh.views import (
    Camera,
    DepthNoise,
    ViewError,
    degrade,
    depth_to_points,
    look_at,
    render_view,
    view_cameras,
)

HALF = np.array([0.05, 0.03, 0.1])
BOX = trimesh.creation.box(2 * HALF)


def _on_box(p):
    q = np.abs(p) - HALF
    return np.abs(np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0))


def test_a_camera_looks_at_its_target_with_opencv_axes():
    eye, target = np.array([0.5, -0.3, 0.4]), np.array([0.0, 0.0, 0.05])
    pose = look_at(eye, target)
    r = pose[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    assert np.allclose(pose[:3, 2], (target - eye) / np.linalg.norm(target - eye))  # z forward
    assert pose[:3, 1] @ [0, 0, 1] < 0  # image y points down, away from world up
    cam = Camera(pose=pose)
    local = (target - cam.origin) @ r  # the target in the camera frame projects to the principal point
    assert local[0] / local[2] * cam.fx + cam.cx == pytest.approx(cam.cx)
    assert np.allclose(look_at([0, 0, 1.0], [0, 0, 0])[:3, 2], [0, 0, -1])  # straight down is fine too


def test_an_exact_view_sees_only_the_near_surface_with_its_normals():
    cam = view_cameras(BOX, 1, seed=2)[0]
    v = render_view(BOX, cam, DepthNoise.none())
    assert len(v.points) > 2000 and v.depth.shape == (cam.height, cam.width)
    assert _on_box(v.points).max() < 1e-6  # every point on the surface
    towards = cam.origin - v.points
    assert ((v.normals * towards).sum(1) > 0).all()  # normals face the camera
    face_n = BOX.face_normals[v.faces]
    assert ((face_n * towards).sum(1) > 0).all()  # only faces turned to the camera are seen
    assert np.mean((v.normals * face_n).sum(1) > 0.99) > 0.85  # estimated normals: right but for the edges
    again, _, pix = depth_to_points(v.depth, cam)
    assert np.allclose(again, v.points) and np.array_equal(pix, v.pixels)  # back-projection inverts rendering
    in_cam, _, _ = depth_to_points(v.depth, Camera(pose=np.eye(4)))  # identity pose: the camera frame
    assert np.allclose(in_cam @ cam.pose[:3, :3].T + cam.origin, v.points)
    assert in_cam[:, 2].min() > 0.4  # OpenCV: z forward


def test_depth_noise_grows_with_distance_drops_edges_and_is_seeded():
    cam = view_cameras(BOX, 1, seed=0)[0]
    exact = render_view(BOX, cam, DepthNoise.none()).depth
    noise = DepthNoise(dropout=0.0, quantum=0.0, edge_dropout=1.0)
    a = degrade(exact, noise, np.random.default_rng(0))
    assert np.array_equal(a, degrade(exact, noise, np.random.default_rng(0)))
    assert not np.array_equal(a, degrade(exact, noise, np.random.default_rng(1)))
    both = (a > 0) & (exact > 0)
    z = exact[both]
    expected = 0.0012 + 0.0019 * (z - 0.4) ** 2
    assert np.std(a[both] - z) == pytest.approx(float(np.sqrt(np.mean(expected ** 2))), rel=0.15)
    silhouette = (exact > 0) & ~(np.roll(exact > 0, 1, 0) & np.roll(exact > 0, -1, 0) & np.roll(exact > 0, 1, 1)
                                 & np.roll(exact > 0, -1, 1))
    assert silhouette.any() and not (a[silhouette] > 0).any()  # every pixel on the outline dropped
    q = degrade(exact, DepthNoise.none(), np.random.default_rng(0))
    assert np.array_equal(q, exact.astype(np.float32))


def test_bad_cameras_and_depth_images_are_clear_errors():
    with pytest.raises(ViewError, match="4x4"):
        Camera(pose=np.eye(3))
    skew = np.eye(4)
    skew[0, 1] = 0.5
    with pytest.raises(ViewError, match="orthonormal"):
        Camera(pose=skew)
    with pytest.raises(ViewError, match="positive"):
        Camera(fx=0)
    with pytest.raises(ViewError, match="pixels"):
        depth_to_points(np.ones((10, 10)), Camera())
    with pytest.raises(ViewError, match="sits on its target"):
        look_at([0, 0, 0], [0, 0, 0])
