"""One normalisation for every object (catalog, scan, upload): PCA frame, then centre and scale.

Points in any frame and unit go to the PCA frame of :func:`ccfg.kg.mesh.frame.pca_frame` (the one
grasp synthesis uses, so the :class:`ObjectFrame` is shared), then are divided by their largest
distance from the bounding-box centre. The metric size removed by the scaling is kept as a feature
(:attr:`NormalisedCloud.size_feature`): it tells a perfume from a bottle.

PCA axes of near-symmetric objects are unstable, so training augments with the ambiguities PCA leaves
(:func:`augment`): sign flips of the axes as proper rotations, free rotations about near-degenerate
axes, a small random rotation and a small anisotropic scale jitter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from ccfg.kg.mesh.frame import ObjectFrame, pca_frame

#: ``size_feature = log(extent / SIZE_REF_M)``: 0 for a 20 cm object.
SIZE_REF_M = 0.2
#: Spread ratio below which two PCA axes count as degenerate (free rotation between them).
DEGENERATE_RATIO = 1.3


@dataclass
class NormalisedCloud:
    """Points of one object in its normalised frame.

    Attributes:
        frame: caller frame -> PCA frame (metres).
        xyz: (N, 3) float32, PCA frame, centred on the bounding-box centre, divided by ``radius_m``.
        normals: (N, 3) float32 unit normals in the PCA frame.
        radius_m: the scale removed (largest distance from the centre, metres).
        extent_m: longest bounding-box extent (metres).
        spread: (3,) variances of ``xyz`` along x, y, z (PCA frame: z largest, y smallest).
    """

    frame: ObjectFrame
    xyz: np.ndarray
    normals: np.ndarray
    radius_m: float
    extent_m: float
    spread: np.ndarray

    @property
    def size_feature(self) -> float:
        return float(math.log(self.extent_m / SIZE_REF_M))

    def points_m(self) -> np.ndarray:
        """The points in the PCA frame, metres."""
        return self.xyz.astype(np.float64) * self.radius_m


def estimate_normals(points: np.ndarray, k: int = 12) -> np.ndarray:
    """Unit normals by local PCA over ``k`` neighbours, oriented away from the centroid."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    _, idx = cKDTree(pts).query(pts, k=min(k, len(pts)))
    nb = pts[idx] - pts[idx].mean(1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, :, 0]
    flip = np.einsum("ni,ni->n", n, pts - pts.mean(0)) < 0
    n[flip] *= -1
    return n.astype(np.float32)


def normalise(points: np.ndarray, normals: np.ndarray | None = None, units: str = "m",
              frame: ObjectFrame | None = None) -> NormalisedCloud:
    """Normalise caller points (and normals; estimated when ``None``).

    Args:
        points: (N, 3) in the caller's frame and ``units``.
        normals: (N, 3) unit normals in the caller's frame, or ``None``.
        units: ``"m"`` or ``"mm"``.
        frame: use this frame instead of the PCA frame of ``points``.
    """
    fr = pca_frame(points, units) if frame is None else frame
    local = fr.to_normalised(points)
    lo, hi = local.min(0), local.max(0)
    centre = (lo + hi) / 2
    if np.abs(centre).max() > 1e-9:  # a given frame need not be centred: fold the offset into it
        fr = ObjectFrame(fr.scale, fr.rotation, fr.centre + centre @ fr.rotation)
        local = local - centre
    radius = float(np.linalg.norm(local, axis=1).max())
    if normals is None:
        n = estimate_normals(local)
    else:
        n = np.asarray(normals, dtype=np.float64) @ fr.rotation.T
        n = (n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)).astype(np.float32)
    xyz = (local / radius).astype(np.float32)
    return NormalisedCloud(fr, xyz, n, radius, float((hi - lo).max()), xyz.var(0).astype(np.float32))


def signed_permutations() -> np.ndarray:
    """``(24, 3, 3)``: the proper rotations that permute and flip the axes (the cube's rotation group), the
    identity first, then the sign flips of PCA's own axis order (:func:`augment` trains on those), then the
    axis orders PCA did not choose."""
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3))
            m[range(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    same = [m for m in out if np.array_equal(np.abs(m), np.eye(3))]
    rest = [m for m in out if not np.array_equal(np.abs(m), np.eye(3))]
    return np.stack(same + rest)


def frame_candidates(points: np.ndarray, units: str = "m") -> list[ObjectFrame]:
    """The 24 ambiguity candidates of the PCA frame of ``points``: its axes permuted and flipped as proper
    rotations (:func:`signed_permutations`; the first is the PCA frame itself). Normalising in one of them
    (``normalise(..., frame=c)``) shows the models the object as another axis order or sign would."""
    fr = pca_frame(points, units)
    return [ObjectFrame(fr.scale, s @ fr.rotation, fr.centre) for s in signed_permutations()]


def _axis_rotation(axis: int, angle: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) rotations by ``angle`` (B,) about coordinate ``axis``."""
    c, s = torch.cos(angle), torch.sin(angle)
    b = angle.shape[0]
    r = torch.zeros(b, 3, 3, dtype=angle.dtype)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[:, axis, axis] = 1
    r[:, i, i], r[:, i, j], r[:, j, i], r[:, j, j] = c, -s, s, c
    return r


#: The four proper sign flips of the PCA axes (identity and the 180-degree turns about x, y, z).
SIGN_FLIPS = torch.tensor([[1, 1, 1], [-1, -1, 1], [1, -1, -1], [-1, 1, -1]], dtype=torch.float32)


def augment(xyz: torch.Tensor, normals: torch.Tensor, spread: torch.Tensor, gen: torch.Generator,
            small_deg: float = 8.0, scale_jitter: float = 0.08) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Random PCA-ambiguity augmentation of a batch.

    Args:
        xyz: (B, N, 3) normalised points.
        normals: (B, N, 3).
        spread: (B, 3) variances along x, y, z.
        gen: random generator.
        small_deg: standard deviation of the extra small rotation (degrees).
        scale_jitter: half-width of the per-axis scale jitter.

    Returns:
        ``(xyz, normals, log_scale)``: the augmented batch and the (B,) log of the mean scale applied,
        to add to the size feature.
    """
    b = xyz.shape[0]
    flips = SIGN_FLIPS[torch.randint(0, 4, (b,), generator=gen)]
    rot = torch.diag_embed(flips)
    two_pi = 2 * math.pi
    free_z = (spread[:, 0] / spread[:, 1].clamp_min(1e-9)) < DEGENERATE_RATIO
    free_y = (spread[:, 2] / spread[:, 0].clamp_min(1e-9)) < DEGENERATE_RATIO
    az = torch.rand(b, generator=gen) * two_pi * free_z
    ay = torch.rand(b, generator=gen) * two_pi * free_y
    rot = _axis_rotation(2, az) @ _axis_rotation(1, ay) @ rot
    axis = torch.nn.functional.normalize(torch.randn(b, 3, generator=gen), dim=1)
    ang = torch.randn(b, generator=gen) * math.radians(small_deg)
    k = torch.zeros(b, 3, 3)
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(1, 2)
    small = torch.eye(3) + torch.sin(ang)[:, None, None] * k + (1 - torch.cos(ang))[:, None, None] * (k @ k)
    rot = small @ rot
    scale = 1 + (torch.rand(b, 3, generator=gen) * 2 - 1) * scale_jitter
    x = torch.einsum("bij,bnj->bni", rot, xyz) * scale[:, None, :]
    n = torch.nn.functional.normalize(torch.einsum("bij,bnj->bni", rot, normals) / scale[:, None, :], dim=-1)
    return x, n, scale.log().mean(1)
