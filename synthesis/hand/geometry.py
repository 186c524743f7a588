"""Collision geoms of the Shadow hand's links: surface samples, signed distances, self-collision spheres.

The MJCF's collision geoms (spheres, capsules, boxes and meshes, in their bodies' frames) are what the
hand touches with. :func:`sample_link_surface` spreads a link's surface points over the union of its
geoms (points inside another geom of the same link are dropped), and :meth:`Geom.spheres` fills
capsules and boxes with the spheres the self-collision term uses. Metres, body frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccfg.synthesis.rotation import quat_wxyz_to_matrix

#: Collision geoms smaller than this (m, largest size parameter) are placeholders and ignored.
MIN_GEOM_SIZE = 0.002
#: Default number of surface points per touch link and dense pool they are chosen from.
N_SURFACE_POINTS, N_DENSE_POINTS = 64, 4096
#: Self-collision sphere spacing along capsule axes / box faces, in sphere radii.
SPHERE_SPACING = 1.5
#: MuJoCo enum values (ints: mujoco 4 enums do not hash like ints).
GEOM_SPHERE, GEOM_CAPSULE, GEOM_BOX, GEOM_MESH = 2, 3, 6, 7


def _sample_primitive(gtype: int, size: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform points and outward normals ``[n, 3]`` on a sphere, capsule or box (geom frame)."""
    if gtype == GEOM_SPHERE:
        normal = _unit(rng.normal(size=(n, 3)))
        return size[0] * normal, normal
    if gtype == GEOM_CAPSULE:
        r, h = size[0], size[1]
        on_side = rng.random(n) < h / (h + r)  # side area 4 pi r h, caps 4 pi r^2
        normal = _unit(rng.normal(size=(n, 3)))
        normal[on_side, 2] = 0.0
        normal = _unit(normal)
        z = np.where(on_side, rng.uniform(-h, h, n), np.sign(normal[:, 2]) * h)
        return normal * r + np.stack([0 * z, 0 * z, z], -1), normal
    if gtype == GEOM_BOX:
        half = np.asarray(size[:3], dtype=np.float64)
        areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
        axis = rng.choice(3, size=n, p=areas / areas.sum())
        sign = rng.choice([-1.0, 1.0], size=n)
        points = rng.uniform(-1.0, 1.0, (n, 3)) * half
        points[np.arange(n), axis] = sign * half[axis]
        normal = np.zeros((n, 3))
        normal[np.arange(n), axis] = sign
        return points, normal
    raise NotImplementedError(f"geom type {gtype} is not sampled")


def _primitive_sdf(gtype: int, size: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed distance of points (geom frame) to a sphere, capsule or box."""
    if gtype == GEOM_SPHERE:
        return np.linalg.norm(points, axis=-1) - size[0]
    if gtype == GEOM_CAPSULE:
        axis_point = np.zeros_like(points)
        axis_point[:, 2] = np.clip(points[:, 2], -size[1], size[1])
        return np.linalg.norm(points - axis_point, axis=-1) - size[0]
    if gtype == GEOM_BOX:
        d = np.abs(points) - size[:3]
        return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(-1), 0.0)
    raise NotImplementedError(f"geom type {gtype} has no signed distance here")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` farthest-point samples, starting from the point farthest from the centroid."""
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(0), axis=-1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=-1)
    for _ in range(k - 1):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[-1]], axis=-1))
    return np.array(chosen)


@dataclass(frozen=True)
class Geom:
    """A collision geom in its body's frame."""

    gtype: int
    size: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    mesh: tuple[np.ndarray, np.ndarray] | None = None  # vertices, faces (geom frame)

    def area(self) -> float:
        s = self.size
        if self.gtype == GEOM_SPHERE:
            return 4 * np.pi * s[0] ** 2
        if self.gtype == GEOM_CAPSULE:
            return 4 * np.pi * s[0] * (s[0] + s[1])
        if self.gtype == GEOM_BOX:
            return 8 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
        import trimesh

        assert self.mesh is not None  # GEOM_MESH geoms carry their mesh
        return float(trimesh.Trimesh(*self.mesh, process=False).area)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Points and normals in the body frame."""
        if self.gtype == GEOM_MESH:
            import trimesh

            assert self.mesh is not None  # GEOM_MESH geoms carry their mesh
            mesh = trimesh.Trimesh(*self.mesh, process=False)
            points, faces = trimesh.sample.sample_surface(mesh, n, seed=rng)
            points, normal = np.asarray(points), mesh.face_normals[faces]
        else:
            points, normal = _sample_primitive(self.gtype, self.size, n, rng)
        return points @ self.rotation.T + self.position, normal @ self.rotation.T

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of body-frame points (meshes: ``+inf``, never filtered)."""
        if self.gtype == GEOM_MESH:
            return np.full(len(points), np.inf)
        return _primitive_sdf(self.gtype, self.size, (points - self.position) @ self.rotation)

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Self-collision spheres (centres in the body frame, radii) along a capsule or through a box."""
        if self.gtype == GEOM_SPHERE:
            return self.position[None], self.size[:1]
        if self.gtype == GEOM_CAPSULE:
            radius, free = self.size[0], np.array([0.0, 0.0, self.size[1]])
        elif self.gtype == GEOM_BOX:
            radius = float(self.size[:3].min())
            free = self.size[:3] - radius
        else:
            raise NotImplementedError("mesh geoms get no self-collision spheres")
        spacing = SPHERE_SPACING * radius
        counts = [1 + max(0, int(np.ceil(2 * f / spacing - 0.25))) for f in free]
        grid = np.stack(np.meshgrid(*(np.linspace(-f, f, c) for f, c in zip(free, counts)), indexing="ij"), -1)
        centres = grid.reshape(-1, 3) @ self.rotation.T + self.position
        return centres, np.full(len(centres), radius)


def collision_geoms(model, body_id: int) -> list[Geom]:
    """Collision geoms (``contype`` or ``conaffinity`` set, not placeholders) of a body."""
    out = []
    for g in np.flatnonzero(model.geom_bodyid == body_id):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        gtype, size = int(model.geom_type[g]), np.array(model.geom_size[g], dtype=np.float64)
        mesh = None
        if gtype == GEOM_MESH:
            m = int(model.geom_dataid[g])
            va, vn, fa, fn = model.mesh_vertadr[m], model.mesh_vertnum[m], model.mesh_faceadr[m], model.mesh_facenum[m]
            mesh = (np.array(model.mesh_vert[va : va + vn], np.float64), np.array(model.mesh_face[fa : fa + fn]))
        elif size.max() < MIN_GEOM_SIZE:
            continue
        out.append(Geom(gtype, size, quat_wxyz_to_matrix(model.geom_quat[g]), np.array(model.geom_pos[g]), mesh))
    return out


def sample_link_surface(
    geoms: list[Geom], n: int, seed: int, n_dense: int = N_DENSE_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` evenly spread points (and outward normals) on the union surface of a link's geoms.

    A dense area-weighted pool is drawn with a fixed seed, points on or inside another geom of the
    link are dropped, and ``n`` are kept by farthest-point sampling. Deterministic for a seed.
    """
    rng = np.random.default_rng(seed)
    areas = np.array([g.area() for g in geoms])
    counts = np.maximum(1, np.round(n_dense * areas / areas.sum()).astype(int))
    point_parts: list[np.ndarray] = []
    normal_parts: list[np.ndarray] = []
    for i, (geom, count) in enumerate(zip(geoms, counts)):
        p, nrm = geom.sample(int(count), rng)
        outside = np.all([other.sdf(p) > 1e-7 for j, other in enumerate(geoms) if j != i], axis=0)
        point_parts.append(p[outside] if len(geoms) > 1 else p)
        normal_parts.append(nrm[outside] if len(geoms) > 1 else nrm)
    points, normals = np.concatenate(point_parts), np.concatenate(normal_parts)
    keep = _farthest_points(points, n)
    return points[keep], normals[keep]
