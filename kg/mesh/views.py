"""Depth views of a mesh as a consumer RGB-D camera sees them: depth image, visible points, estimated normals.

A robot has one depth view of the object in front of it, not a watertight mesh. :func:`render_view` casts one
ray per pixel of a pinhole :class:`Camera` (OpenCV convention: x right, y down, z forward; intrinsics in
pixels; ``pose`` camera -> object frame, 4x4) at the mesh, then degrades the depth as a structured-light or
active-stereo sensor does (:class:`DepthNoise`): axial noise growing with the square of the distance (Nguyen,
Izadi and Lovell 2012, Kinect: ``sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2`` m), no return at depth
discontinuities (the shadow and flying pixels a sensor drops), random dropout, 1 mm quantisation. The visible
points are back-projected from the degraded depth (:func:`depth_to_points`, the same function a depth-image
upload goes through) and their normals estimated from neighbouring pixels and turned towards the camera, as a
user's pipeline would (PCL's integral-image normals; Open3D's ``orient_normals_towards_camera_location``).

Ray casting is Embree through trimesh (``embreex``): 2.4 MB of package and 43 MB of libraries installed, where
``open3d-cpu`` is a 105 MB wheel; 320 x 240 rays at a 10 k-face mesh take about 0.1-0.2 s on 2 AMD EPYC cores.
Everything is deterministic by seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from ccfg.kg.errors import CcfgError

#: Pixels either side that a normal is estimated from (a 5 x 5 cross: noise at one pixel's spacing swamps it).
NORMAL_RADIUS_PX = 2


class ViewError(CcfgError, ValueError):
    """A camera or depth image that cannot make a view."""


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> np.ndarray:
    """The 4x4 camera -> world pose of an OpenCV camera at ``eye`` looking at ``target`` (image up towards ``up``)."""
    eye, target = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        raise ViewError("the camera sits on its target")
    z /= np.linalg.norm(z)
    u = np.asarray(up, dtype=np.float64)
    if abs(float(z @ u)) > 0.999 * np.linalg.norm(u):  # looking along up: any other up will do
        u = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(z, u)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # image y points down
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


@dataclass(frozen=True)
class Camera:
    """A pinhole depth camera (OpenCV axes) and where it is.

    Attributes:
        width, height: image size in pixels.
        fx, fy, cx, cy: intrinsics in pixels.
        pose: (4, 4) camera -> object frame (row-major), metres.
    """

    width: int = 320
    height: int = 240
    fx: float = 300.0
    fy: float = 300.0
    cx: float = 159.5
    cy: float = 119.5
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if self.width < 2 or self.height < 2 or self.fx <= 0 or self.fy <= 0:
            raise ViewError("a camera needs at least 2 x 2 pixels and positive focal lengths")
        pose = np.asarray(self.pose, dtype=np.float64)
        if pose.shape != (4, 4) or not np.allclose(pose[3], [0, 0, 0, 1]):
            raise ViewError("camera_pose must be a 4x4 rigid transform (last row 0 0 0 1)")
        r = pose[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ViewError("camera_pose's rotation must be orthonormal and right-handed")

    @property
    def origin(self) -> np.ndarray:
        """The camera centre in the object frame (metres)."""
        return np.asarray(self.pose, dtype=np.float64)[:3, 3]

    def pixel_rays(self) -> np.ndarray:
        """(H*W, 3) unit ray directions in the camera frame, row-major pixel order (pixel centres)."""
        v, u = np.mgrid[0 : self.height, 0 : self.width].astype(np.float64)
        d = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], -1).reshape(-1, 3)
        return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass(frozen=True)
class DepthNoise:
    """How the sensor degrades depth (:func:`render_view`); ``DepthNoise.none()`` keeps the exact depth.

    Attributes:
        axial: ``(a, b, z0)``: standard deviation ``a + b (z - z0)^2`` metres at depth ``z``.
        edge_jump: depth jump (metres) between neighbouring pixels that counts as a discontinuity.
        edge_dropout: probability that a pixel beside a discontinuity gives no return.
        dropout: probability that any pixel gives no return.
        quantum: depth resolution (metres; 0: none).
    """

    axial: tuple[float, float, float] = (0.0012, 0.0019, 0.4)
    edge_jump: float = 0.01
    edge_dropout: float = 0.7
    dropout: float = 0.01
    quantum: float = 0.001

    @classmethod
    def none(cls) -> DepthNoise:
        return cls((0.0, 0.0, 0.0), 0.01, 0.0, 0.0, 0.0)


@dataclass
class DepthView:
    """One depth view of an object.

    Attributes:
        camera: the camera (its pose in the object frame).
        depth: (H, W) float32 metres along the optical axis, 0 where there is no return.
        points: (M, 3) the visible points in the object frame (metres), one per valid pixel.
        normals: (M, 3) unit normals estimated from the depth image, turned towards the camera.
        pixels: (M, 2) their pixel (row, column).
        faces: (M,) the mesh face each pixel's ray hit (-1 for points of an uploaded depth image).
    """

    camera: Camera
    depth: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    pixels: np.ndarray
    faces: np.ndarray


def _cast(mesh: trimesh.Trimesh, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Exact depth (H, W) along the optical axis (0: no hit) and the face hit per pixel (-1: none)."""
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    rays_c = camera.pixel_rays()
    pose = np.asarray(camera.pose, dtype=np.float64)
    dirs = rays_c @ pose[:3, :3].T
    origins = np.broadcast_to(pose[:3, 3], dirs.shape)
    tri, ray, loc = RayMeshIntersector(mesh).intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
    depth = np.zeros(len(dirs))
    face = np.full(len(dirs), -1, dtype=np.int64)
    depth[ray] = (loc - pose[:3, 3]) @ pose[:3, 2]  # along the optical axis, as a depth camera reports it
    face[ray] = tri
    return depth.reshape(camera.height, camera.width), face.reshape(camera.height, camera.width)


def degrade(depth: np.ndarray, noise: DepthNoise, rng: np.random.Generator) -> np.ndarray:
    """``depth`` (H, W, metres, 0 = none) as the sensor would report it (see :class:`DepthNoise`)."""
    d = depth.astype(np.float64).copy()
    valid = d > 0
    a, b, z0 = noise.axial
    d[valid] += rng.normal(size=int(valid.sum())) * (a + b * (d[valid] - z0) ** 2)
    pad = np.pad(np.where(valid, depth, np.inf), 1, constant_values=np.inf)
    centre = pad[1:-1, 1:-1]
    jump = np.zeros_like(valid)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        other = pad[dy : dy + d.shape[0], dx : dx + d.shape[1]]
        with np.errstate(invalid="ignore"):
            jump |= ~(np.abs(other - centre) <= noise.edge_jump)  # a neighbour far behind, or no return
    drop = (jump & (rng.random(d.shape) < noise.edge_dropout)) | (rng.random(d.shape) < noise.dropout)
    d[drop | ~valid | (d <= 0)] = 0.0
    if noise.quantum > 0:
        d = np.round(d / noise.quantum) * noise.quantum
    return d.astype(np.float32)


def depth_to_points(depth: np.ndarray, camera: Camera, depth_scale: float = 1.0,
                    mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Back-project a depth image: ``(points (M, 3) in the camera pose's frame, normals (M, 3), pixels (M, 2))``.

    Args:
        depth: (H, W) depth along the optical axis, 0 (or not finite) where there is no return.
        camera: its intrinsics and pose (``pose`` identity: points in the camera frame, OpenCV axes).
        depth_scale: metres per depth unit (0.001 for a 16-bit PNG in millimetres).
        mask: (H, W) bool, the object's pixels (optional).
    """
    d = np.asarray(depth, dtype=np.float64) * float(depth_scale)
    if d.shape != (camera.height, camera.width):
        raise ViewError(f"depth is {d.shape[1]} x {d.shape[0]} pixels, the camera {camera.width} x {camera.height}")
    valid = np.isfinite(d) & (d > 0)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != d.shape:
            raise ViewError("mask must have the depth image's size")
        valid &= m
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    cam = np.stack([(u - camera.cx) / camera.fx * d, (v - camera.cy) / camera.fy * d, d], -1)
    normals_c = _image_normals(cam, valid)
    pose = np.asarray(camera.pose, dtype=np.float64)
    pix = np.argwhere(valid)
    pts = cam[valid] @ pose[:3, :3].T + pose[:3, 3]
    nrm = normals_c[valid] @ pose[:3, :3].T
    return pts, nrm, pix


def _image_normals(cam: np.ndarray, valid: np.ndarray, radius: int = NORMAL_RADIUS_PX) -> np.ndarray:
    """Normals (H, W, 3) from the cross product of differences to the pixels ``radius`` away either side (where
    valid and on the same surface: no depth jump), turned towards the camera (the camera frame's origin); the
    viewing direction where a pixel has no such neighbour."""
    z = cam[..., 2]

    def diff(axis: int) -> np.ndarray:
        out = np.zeros_like(cam)
        for step in (-radius, radius):
            other = np.roll(cam, step, axis)
            ok = valid & np.roll(valid, step, axis) & (np.abs(other[..., 2] - z) < np.maximum(0.01, 0.03 * z))
            edge = [slice(None), slice(None)]
            edge[axis] = slice(0, step) if step > 0 else slice(step, None)  # np.roll wraps around: not neighbours
            ok[tuple(edge)] = False
            out += np.where(ok[..., None], (cam - other) * np.sign(step), 0.0)
        return out

    n = np.cross(diff(1), diff(0))
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    view = -cam / np.maximum(np.linalg.norm(cam, axis=-1, keepdims=True), 1e-12)  # towards the camera
    n = np.where(norm > 1e-12, n / np.maximum(norm, 1e-12), view)
    return np.where((n * view).sum(-1, keepdims=True) < 0, -n, n)


def render_view(mesh: trimesh.Trimesh, camera: Camera, noise: DepthNoise = DepthNoise(), seed: int = 0) -> DepthView:
    """The depth view of ``mesh`` (metres, object frame) from ``camera``; ``noise`` applied with ``seed``."""
    if len(mesh.faces) == 0:
        raise ViewError("the mesh has no faces")
    exact, face = _cast(mesh, camera)
    depth = degrade(exact, noise, np.random.default_rng(seed))
    pts, nrm, pix = depth_to_points(depth, camera)
    return DepthView(camera, depth, pts, nrm, pix, face[pix[:, 0], pix[:, 1]])


def view_cameras(mesh: trimesh.Trimesh, n: int = 3, seed: int = 0, distance_m: float = 0.6,
                 camera: Camera = Camera(), elevation_deg: tuple[float, float] = (15.0, 60.0)) -> list[Camera]:
    """``n`` cameras looking at the mesh's bounding-box centre from ``distance_m``, in azimuths spread around it
    (a random start, then even steps) and random elevations above the object frame's xy plane (seeded)."""
    rng = np.random.default_rng(seed)
    centre = np.asarray(mesh.bounds, dtype=np.float64).mean(0)
    start = rng.uniform(0, 2 * np.pi)
    out = []
    for i in range(n):
        az = start + 2 * np.pi * i / n
        el = np.deg2rad(rng.uniform(*elevation_deg))
        eye = centre + distance_m * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        out.append(replace(camera, pose=look_at(eye, centre)))
    return out
