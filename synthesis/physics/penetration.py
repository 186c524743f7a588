"""How deep points are inside a mesh: a generalised winding number and the exact surface distance.

:func:`penetration_depth` says, for each query point, how far it is inside the object: its distance to
the mesh surface if the point is inside, else 0. *Inside* is a generalised winding number of at least
one half (Jacobson et al. 2013): the solid angle the surface subtends at the point over 4 pi, 1 inside
a closed surface and 0 outside, and degrading gracefully on meshes with holes and cracks (scans), where
an inside-outside test by ray parity or by the nearest sample's normal fails. Unlike the optimiser's
oriented-sample estimate it never takes the wrong side of a thin wall: a point in a cup's cavity has
winding number 0 however close it is to the wall, a point inside the wall has 1.

The winding number is evaluated exactly (Van Oosterom and Strackee's solid angle per triangle) for
triangles near the point and with a dipole far-field approximation for clusters of triangles farther
than :data:`FAR_FIELD_RATIO` cluster radii (Barill et al. 2018, first order, over a bounding-volume
hierarchy of :data:`LEAF_SIZE`-triangle leaves); the surface distance is the
exact point-triangle distance to candidate triangles found with a k-d tree.

Units: the mesh's (metres everywhere in ccfg); depths are non-negative, in the same unit.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

#: Triangles per leaf cluster of the far-field approximation.
LEAF_SIZE = 8
#: A cluster is approximated by its dipole beyond this many cluster radii from the query point.
FAR_FIELD_RATIO = 2.0
#: Points with a winding number of at least this are inside.
INSIDE_THRESHOLD = 0.5
#: Nearest centroids whose triangles give the first upper bound on the surface distance.
K_NEAREST = 8
_CHUNK = 4096


def solid_angles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed solid angles ``[N, T]`` (sr) subtended by triangles ``[T, 3, 3]`` at points ``[N, 3]``.

    Positive when the point is on the side the triangle's normal (counter-clockwise winding) faces
    away from, i.e. inside an outward-oriented surface.
    """
    return _solid_angle(triangles[None, :, :, :] - points[:, None, None, :])


def _solid_angle(rel: np.ndarray) -> np.ndarray:
    """Solid angles ``[...]`` of triangles given by their corners relative to the point ``[..., 3, 3]``."""
    ax, ay, az = rel[..., 0, 0], rel[..., 0, 1], rel[..., 0, 2]
    bx, by, bz = rel[..., 1, 0], rel[..., 1, 1], rel[..., 1, 2]
    cx, cy, cz = rel[..., 2, 0], rel[..., 2, 1], rel[..., 2, 2]
    la = np.sqrt(ax * ax + ay * ay + az * az)
    lb = np.sqrt(bx * bx + by * by + bz * bz)
    lc = np.sqrt(cx * cx + cy * cy + cz * cz)
    num = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (bx * cx + by * cy + bz * cz) * la
           + (cx * ax + cy * ay + cz * az) * lb)
    return 2.0 * np.arctan2(num, den)


@dataclass(frozen=True)
class _Tree:
    """A bounding-volume hierarchy over triangles (reordered so each node's triangles are contiguous)."""

    order: np.ndarray  # triangle index per slot
    start: np.ndarray  # [M] first slot of each node
    stop: np.ndarray  # [M] one past the last slot
    left: np.ndarray  # [M] child node ids, -1 for a leaf
    right: np.ndarray
    centre: np.ndarray  # [M, 3] area-weighted centroid
    radius: np.ndarray  # [M] bounding radius about centre
    dipole: np.ndarray  # [M, 3] sum of area vectors
    leaf_index: np.ndarray  # [M] row of a leaf in the padded leaf arrays, -1 for inner nodes


def _build_tree(triangles: np.ndarray, leaf: int) -> _Tree:
    """Median splits along the longest axis of the centroids until at most ``leaf`` triangles a node."""
    centroids = triangles.mean(1)
    area_vec = 0.5 * np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    area = np.linalg.norm(area_vec, axis=1) + 1e-30
    order = np.arange(len(triangles))
    nodes: list[list] = []  # [start, stop, left, right]
    stack = [(0, len(order), -1, 0)]  # (start, stop, parent, side)
    while stack:
        lo, hi, parent, side = stack.pop()
        nid = len(nodes)
        nodes.append([lo, hi, -1, -1])
        if parent >= 0:
            nodes[parent][2 + side] = nid
        if hi - lo <= leaf:
            continue
        seg = order[lo:hi]
        c = centroids[seg]
        axis = int(np.argmax(c.max(0) - c.min(0)))
        order[lo:hi] = seg[np.argsort(c[:, axis], kind="stable")]
        mid = (lo + hi) // 2
        stack += [(mid, hi, nid, 1), (lo, mid, nid, 0)]
    arr = np.asarray(nodes, dtype=np.int64)
    centre = np.empty((len(arr), 3))
    radius = np.empty(len(arr))
    dipole = np.empty((len(arr), 3))
    for k, (lo, hi, _, _) in enumerate(arr):
        seg = order[lo:hi]
        centre[k] = np.average(centroids[seg], axis=0, weights=area[seg])
        radius[k] = np.linalg.norm(triangles[seg].reshape(-1, 3) - centre[k], axis=1).max()
        dipole[k] = area_vec[seg].sum(0)
    leaf_index = np.where(arr[:, 2] < 0, np.cumsum(arr[:, 2] < 0) - 1, -1)
    return _Tree(order, arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], centre, radius, dipole, leaf_index)


def point_triangle_distance(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Exact distances ``[N]`` from points ``[N, 3]`` to triangles ``[N, 3, 3]`` (one triangle per point).

    Ericson's closest-point-on-triangle regions, vectorised.
    """
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, ac, ap = b - a, c - a, points - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = points - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = points - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        closest = a + v_in[:, None] * ab + w_in[:, None] * ac  # interior
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [  # later entries win
        (vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[:, None] * ab,
        (vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[:, None] * ac,
        (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + t_bc[:, None] * (c - b),
        (d1 <= 0) & (d2 <= 0), a, (d3 >= 0) & (d4 <= d3), b, (d6 >= 0) & (d5 <= d6), c,
    ]
    for mask, point in zip(regions[::2], regions[1::2]):
        closest = np.where(mask[:, None], point, closest)
    closest = np.where(np.isfinite(closest), closest, a)  # degenerate triangles: a vertex
    return np.linalg.norm(points - closest, axis=1)


class MeshQuery:
    """Winding numbers and surface distances of query points against one triangle mesh.

    Build once per mesh (k-d tree, clusters), query many times.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, far_field_ratio: float = FAR_FIELD_RATIO):
        """Precompute the hierarchy and the k-d trees.

        Args:
            vertices, faces: the mesh (any length unit; depths come back in it).
            far_field_ratio: a cluster is approximated by its dipole beyond this many cluster radii
                (2: max error ~0.08 of the winding number on catalog meshes; 1.5: half the time, ~0.15).
        """
        from scipy.spatial import cKDTree

        self.far_field_ratio = float(far_field_ratio)
        self.triangles = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
        if len(self.triangles) == 0:
            raise ValueError("the mesh has no faces")
        tri = self.triangles
        self.centroids = tri.mean(1)
        self.radius = np.linalg.norm(tri - self.centroids[:, None], axis=-1).max(1)
        self.lo, self.hi = tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0)
        self._bvh = t = _build_tree(tri, LEAF_SIZE)
        leaves = np.flatnonzero(t.left < 0)
        # leaf triangles padded to LEAF_SIZE with degenerate ones (solid angle 0)
        self._leaf_tris = np.repeat(tri[t.order[t.start[leaves]]][:, None, 0:1, :], LEAF_SIZE, 1).repeat(3, 2)
        for row, node in enumerate(leaves):
            seg = t.order[t.start[node] : t.stop[node]]
            self._leaf_tris[row, : len(seg)] = tri[seg]
        small = self.radius <= 4.0 * np.median(self.radius)
        self._small, self._big = np.flatnonzero(small), np.flatnonzero(~small)
        self._small_radius = float(self.radius[self._small].max()) if len(self._small) else 0.0
        self._tree = cKDTree(self.centroids[self._small]) if len(self._small) else None
        self._all_tree = cKDTree(self.centroids)

    @classmethod
    def from_trimesh(cls, mesh, **kwargs) -> MeshQuery:
        return cls(mesh.vertices, mesh.faces, **kwargs)

    # ------------------------------------------------------------------ winding number
    def winding_number(self, points: np.ndarray) -> np.ndarray:
        """Generalised winding numbers ``[N]`` (0 outside, 1 inside a closed outward-wound surface)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(pts))
        pad = 1e-9 + 1e-6 * float(np.linalg.norm(self.hi - self.lo))
        boxed = np.flatnonzero(np.all((pts >= self.lo - pad) & (pts <= self.hi + pad), axis=1))
        for s in range(0, len(boxed), _CHUNK):
            idx = boxed[s : s + _CHUNK]
            out[idx] = self._winding(pts[idx])
        return out

    def _winding(self, pts: np.ndarray) -> np.ndarray:
        """Level by level over (point, node) pairs: far pairs take the node's dipole, near leaves are exact."""
        t = self._bvh
        total = np.zeros(len(pts))
        pi, ni = np.arange(len(pts)), np.zeros(len(pts), dtype=np.int64)
        leaf_p, leaf_n = [], []
        while len(pi):
            rel = t.centre[ni] - pts[pi]
            dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
            far = dist > self.far_field_ratio * t.radius[ni]
            np.add.at(total, pi[far], np.einsum("ij,ij->i", rel[far], t.dipole[ni[far]]) / dist[far] ** 3)
            pi, ni = pi[~far], ni[~far]
            leaf = t.left[ni] < 0
            leaf_p.append(pi[leaf])
            leaf_n.append(ni[leaf])
            pi, ni = np.repeat(pi[~leaf], 2), np.stack([t.left[ni[~leaf]], t.right[ni[~leaf]]], 1).ravel()
        total /= 4.0 * np.pi
        lp, ln = np.concatenate(leaf_p), t.leaf_index[np.concatenate(leaf_n)]
        step = max(1, _CHUNK * 4 // LEAF_SIZE)
        for s in range(0, len(lp), step):
            p, n = lp[s : s + step], ln[s : s + step]
            omega = _solid_angle(self._leaf_tris[n] - pts[p][:, None, None, :]).sum(1)
            np.add.at(total, p, omega / (4.0 * np.pi))
        return total

    def inside(self, points: np.ndarray) -> np.ndarray:
        """``[N]`` bool: winding number at least :data:`INSIDE_THRESHOLD`."""
        return self.winding_number(points) >= INSIDE_THRESHOLD

    # ------------------------------------------------------------------ distance
    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact unsigned distances ``[N]`` from points to the surface."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not len(pts):
            return np.zeros(0)
        k = min(K_NEAREST, len(self.triangles))
        _, near = self._all_tree.query(pts, k=k)
        near = near.reshape(len(pts), k)
        d = np.stack([point_triangle_distance(pts, self.triangles[near[:, j]]) for j in range(k)], 1).min(1)
        # refine: every triangle whose bounding sphere comes closer than the bound
        pi_parts, ti_parts = [], []
        if self._tree is not None:
            balls = self._tree.query_ball_point(pts, d + self._small_radius)
            sizes = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(balls))
            pi_parts.append(np.repeat(np.arange(len(pts)), sizes))
            ti_parts.append(self._small[np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])])
        if len(self._big):
            pi_parts.append(np.repeat(np.arange(len(pts)), len(self._big)))
            ti_parts.append(np.tile(self._big, len(pts)))
        pi, ti = np.concatenate(pi_parts), np.concatenate(ti_parts)
        keep = np.linalg.norm(self.centroids[ti] - pts[pi], axis=1) - self.radius[ti] <= d[pi]
        pi, ti = pi[keep], ti[keep]
        for s in range(0, len(pi), 16 * _CHUNK):
            sl = slice(s, s + 16 * _CHUNK)
            np.minimum.at(d, pi[sl], point_triangle_distance(pts[pi[sl]], self.triangles[ti[sl]]))
        return d

    def penetration_depth(self, points: np.ndarray) -> np.ndarray:
        """``[N]`` distance to the surface for points inside, 0 for points outside."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        depth = np.zeros(len(pts))
        ins = np.flatnonzero(self.inside(pts))
        if len(ins):
            depth[ins] = self.distance(pts[ins])
        return depth


def penetration_depth(mesh, points: np.ndarray) -> np.ndarray:
    """How deep each point ``[N, 3]`` is inside ``mesh`` (a ``trimesh.Trimesh``), 0 outside (mesh units).

    Fit for meshes that are not watertight (scans): inside means a generalised winding number >= 0.5.
    For many queries against one mesh build a :class:`MeshQuery` once.
    """
    return MeshQuery.from_trimesh(mesh).penetration_depth(points)


#: Surface points per touch link for :func:`hand_penetration` (the optimiser uses 64).
HAND_POINTS_PER_LINK = 256


@functools.lru_cache(maxsize=1)
def _dense_hand():
    """The hand model with :data:`HAND_POINTS_PER_LINK` surface points per link (float64), built once."""
    import torch

    from ccfg.synthesis.hand.shadow_hand import ShadowHand

    return ShadowHand(n_surface_points=HAND_POINTS_PER_LINK, dtype=torch.float64)


def hand_points(q: np.ndarray, palm: np.ndarray) -> np.ndarray:
    """``[16, P, 3]`` collision-surface points of the 16 touch links (bit order) for joints ``q`` (rad)
    and a 4x4 palm pose ``palm``, in the palm pose's frame (m)."""
    import torch

    hand = _dense_hand()
    palm = np.asarray(palm, dtype=np.float64)
    with torch.no_grad():
        pts = hand.surface_points(torch.as_tensor(np.asarray(q, dtype=np.float64))[None],
                                  torch.as_tensor(palm[:3, 3])[None], torch.as_tensor(palm[:3, :3])[None])
    return pts[0].numpy()


def hand_penetration(q: np.ndarray, palm: np.ndarray, mesh, query: MeshQuery | None = None) -> np.ndarray:
    """Deepest penetration ``[16]`` (m) of each touch link's collision surface into ``mesh``.

    Args:
        q: ``[22]`` joint angles (rad), MJCF order.
        palm: 4x4 palm pose in the mesh's frame (m).
        mesh: the object (trimesh, metres); ignored when ``query`` is given.
        query: a prebuilt :class:`MeshQuery` of the object.
    """
    query = query or MeshQuery.from_trimesh(mesh)
    pts = hand_points(q, palm)
    return query.penetration_depth(pts.reshape(-1, 3)).reshape(pts.shape[:2]).max(1)


def judge_by_mesh(grasps: list, mesh, limit_m: float | None = None) -> list:
    """Ranked grasps with the ``success`` flag judged by the mesh measure as well as the optimiser's estimate.

    In rank order, each grasp the estimate passes is measured (:func:`hand_penetration`, the deepest touch
    link) until one passes: a success deeper than ``limit_m`` (default the estimate's own 5 mm) becomes a
    failure whose ``reason`` names the depth, and the grasps are re-ranked as synthesis ranks them
(:func:`~ccfg.synthesis.synthesize.rank_grasps`),
    so the best grasp is one the mesh measure passes whenever any measured one does. Each measured grasp
    gets ``timings["mesh_penetration_check"]`` (s). It costs 0.06-0.65 s per measured grasp on catalog
    meshes (2-core AMD EPYC), which is why :func:`~ccfg.synthesis.synthesize.synthesize` does not do it by
    default: on 969 best grasps of Table 2 the estimate passed 2 that the mesh measure puts deeper than
    5 mm (5.6 and 5.7 mm; ``reports/grasp_success.md``).

    Args:
        grasps: :class:`~ccfg.synthesis.grasp.Grasp` objects of one request, best first.
        mesh: the object in the grasps' frame, in metres (a trimesh or a LabelledMesh).
        limit_m: the depth beyond which a grasp fails.
    """
    import time

    from ccfg.synthesis.optimizer import PENETRATION_TOL_M
    from ccfg.synthesis.synthesize import rank_grasps

    limit = PENETRATION_TOL_M if limit_m is None else float(limit_m)
    tri = getattr(mesh, "mesh", mesh)
    query: MeshQuery | None = None
    out = [g.model_copy(deep=True) for g in grasps]
    for g in out:
        if not g.success:
            continue
        t0 = time.perf_counter()
        query = query or MeshQuery.from_trimesh(tri)
        depth = float(hand_penetration(g.q(), g.palm_matrix(), tri, query).max())
        g.timings = {**g.timings, "mesh_penetration_check": time.perf_counter() - t0}
        if depth <= limit:
            break
        g.success = False
        g.reason = f"mesh penetration {depth * 1000:.1f} mm > {limit * 1000:.0f} mm"
    return rank_grasps(out)
