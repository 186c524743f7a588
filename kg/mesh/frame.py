"""Object frames: from a caller's mesh (any frame, m or mm) to the normalised frame grasps are made in.

Catalog objects already come in their canonical frame (origin at the bounding-box centre, +z up as
the object stands or is held). A mesh from elsewhere is first scaled to metres (``units``), checked
for a size a hand can grasp, then put in a PCA frame: +z along the axis of largest spread, +x along
the second, +y completing a right-handed frame, each axis signed so that the surface's third moment
along it is positive, and the origin at the bounding-box centre in that frame. The 24 candidate
rotations of the rotation prior are defined in this normalised frame; :class:`ObjectFrame` maps every
answer back to the caller's original frame (lengths in metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.labelled import UNIT_SCALE

#: Longest extent (m) of an object a Shadow hand can grasp: a 1 cm bead to a 1 m tool.
MIN_EXTENT_M, MAX_EXTENT_M = 0.01, 1.0


class ObjectFrameError(CcfgError, ValueError):
    """The mesh cannot be put in a grasp frame (bad units, impossible size, degenerate points)."""


@dataclass(frozen=True)
class ObjectFrame:
    """The map ``x_norm = R @ (scale * x_orig - centre)`` and its inverse.

    Attributes:
        scale: caller units to metres (1 for m, 1e-3 for mm).
        rotation: (3, 3) R, rows are the normalised axes expressed in the caller's frame.
        centre: (3,) origin of the normalised frame, in the caller's frame, metres.
    """

    scale: float
    rotation: np.ndarray
    centre: np.ndarray

    @classmethod
    def identity(cls) -> ObjectFrame:
        return cls(1.0, np.eye(3), np.zeros(3))

    def to_normalised(self, points: np.ndarray) -> np.ndarray:
        """Caller points (caller units) -> normalised frame (metres)."""
        return (self.scale * np.asarray(points, dtype=np.float64) - self.centre) @ self.rotation.T

    def to_original(self, points_m: np.ndarray) -> np.ndarray:
        """Normalised points (metres) -> the caller's frame, in metres."""
        return np.asarray(points_m, dtype=np.float64) @ self.rotation + self.centre

    def pose_to_original(self, pose: np.ndarray) -> np.ndarray:
        """A 4x4 pose in the normalised frame -> the same pose in the caller's frame (metres)."""
        out = np.eye(4)
        out[:3, :3] = self.rotation.T @ pose[:3, :3]
        out[:3, 3] = self.to_original(pose[:3, 3])
        return out

    def to_json(self) -> dict:
        return {"scale_to_m": self.scale, "rotation": self.rotation.tolist(), "centre_m": self.centre.tolist(),
                "convention": "x_norm = R @ (scale_to_m * x_orig - centre_m)"}


def check_extent(points_m: np.ndarray, units: str) -> float:
    """The longest extent in metres, or :class:`ObjectFrameError` for a size no hand can grasp."""
    if not np.isfinite(points_m).all():
        raise ObjectFrameError("the mesh has non-finite coordinates")
    extent = float((points_m.max(0) - points_m.min(0)).max())
    if not MIN_EXTENT_M <= extent <= MAX_EXTENT_M:
        hint = ""
        if units == "m" and extent > MAX_EXTENT_M and extent * 1e-3 >= MIN_EXTENT_M:
            hint = "; if the mesh is in millimetres, pass --units mm"
        elif units == "mm" and extent < MIN_EXTENT_M and extent * 1e3 <= MAX_EXTENT_M:
            hint = "; if the mesh is in metres, pass --units m"
        raise ObjectFrameError(
            f"the object is {extent:.4g} m across (units {units!r}): a hand grasps objects of "
            f"{MIN_EXTENT_M}-{MAX_EXTENT_M} m{hint}"
        )
    return extent


def pca_frame(points: np.ndarray, units: str = "m", weights: np.ndarray | None = None) -> ObjectFrame:
    """The normalised frame of a point set (surface samples or vertices) in caller units.

    Args:
        points: (N, 3) caller points.
        units: ``"m"`` or ``"mm"``.
        weights: optional per-point weights (e.g. surface area), default uniform.
    """
    if units not in UNIT_SCALE:
        raise ObjectFrameError(f"units must be 'm' or 'mm', got {units!r}")
    scale = UNIT_SCALE[units]
    pts = scale * np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4:
        raise ObjectFrameError(f"need at least 4 points of 3 coordinates, got shape {pts.shape}")
    check_extent(pts, units)
    w = np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    mean = w @ pts
    d = pts - mean
    cov = (d * w[:, None]).T @ d
    _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues
    z, x = vecs[:, 2], vecs[:, 1]
    axes = []
    for a in (x, z):
        skew = w @ (d @ a) ** 3
        axes.append(a if skew >= 0 else -a)
    x, z = axes
    rot = np.stack([x, np.cross(z, x), z])  # rows: normalised axes in caller coordinates
    local = d @ rot.T
    mid = (local.max(0) + local.min(0)) / 2
    return ObjectFrame(scale, rot, mean + mid @ rot)


def check_surface(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The mesh's surface area, or :class:`ObjectFrameError` when it has none to touch (no faces, non-finite
    coordinates, or every face degenerate)."""
    v, f = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    if f.ndim != 2 or f.shape[1:] != (3,) or len(f) == 0 or len(v) == 0:
        raise ObjectFrameError("the mesh has no triangles")
    if not np.isfinite(v).all():
        raise ObjectFrameError("the mesh has non-finite coordinates (NaN or infinity)")
    if f.min() < 0 or f.max() >= len(v):
        raise ObjectFrameError("a face refers to a vertex the mesh does not have")
    tri = v[f]
    area = float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    extent = float((v.max(0) - v.min(0)).max())
    if not area > 1e-12 * max(extent, 1e-300) ** 2:
        raise ObjectFrameError("every face of the mesh is degenerate (zero area): there is no surface to grasp")
    return area
