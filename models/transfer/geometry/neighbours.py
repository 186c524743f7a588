"""Farthest-point sampling, ball query and 3-NN interpolation, in plain torch, and the per-object
:class:`PointIndex` that holds them.

Everything here depends only on distances, so it is invariant to the rigid motions and uniform scale of
augmentation: it is computed once per object (:func:`build_index`) and reused for every epoch. Layout
over an object's N points, whose first ``S1`` points are the farthest-point centroids of level 1 and
whose first ``S2`` those of level 2 (a prefix of a farthest-point order is itself one):

* ``sa1`` (S1, K1): ball query of the level-1 centroids among all N points;
* ``sa2`` (S2, K2): ball query of the level-2 centroids among the level-1 centroids;
* ``up1``/``w1`` (N, 3): the three nearest level-1 centroids of every point and their inverse-distance
  weights; ``up2``/``w2`` the same for level 2.

The gathers of the encoders go through ``embedding`` / ``embedding_bag`` (:func:`take`,
:func:`interpolate`), whose backward passes are far cheaper on CPU than those of advanced indexing.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch
from torch.nn import functional as F

#: Centroids per level, neighbours per ball and ball radii (in units of the object's radius).
S1, S2, K1, K2 = 128, 32, 16, 16
R1, R2 = 0.15, 0.45
_INT_FIELDS = ("sa1", "sa2", "up1", "up2")


@dataclass
class PointIndex:
    """Neighbour indices and interpolation weights of one object (or a batch, with a leading dimension)."""

    sa1: torch.Tensor
    sa2: torch.Tensor
    up1: torch.Tensor
    up2: torch.Tensor
    w1: torch.Tensor
    w2: torch.Tensor

    def as_arrays(self) -> dict[str, np.ndarray]:
        out = {k: getattr(self, k).numpy().astype(np.int16) for k in _INT_FIELDS}
        return out | {"w1": self.w1.numpy().astype(np.float32), "w2": self.w2.numpy().astype(np.float32)}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> PointIndex:
        sa1, sa2, up1, up2 = (torch.from_numpy(d[k].astype(np.int64)) for k in _INT_FIELDS)
        return cls(sa1, sa2, up1, up2, torch.from_numpy(d["w1"].astype(np.float32)),
                   torch.from_numpy(d["w2"].astype(np.float32)))

    @classmethod
    def stack(cls, items: list[PointIndex]) -> PointIndex:
        return cls(*(torch.stack([getattr(i, f.name) for i in items]) for f in fields(cls)))

    def rows(self, rows: torch.Tensor) -> PointIndex:
        """The objects ``rows`` of a batched index."""
        return PointIndex(*(getattr(self, f.name)[rows] for f in fields(self)))

    def points(self, query: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(up1, w1, up2, w2)`` of the query points ``query`` (B, Q) of a batched index."""
        b = torch.arange(query.shape[0]).view(-1, 1)
        return self.up1[b, query], self.w1[b, query], self.up2[b, query], self.w2[b, query]


def farthest_point_sample(xyz: torch.Tensor, k: int, start: int = 0) -> torch.Tensor:
    """Indices (k,) of ``k`` points of ``xyz`` (N, 3), each farthest from those picked before."""
    n = xyz.shape[0]
    if not 0 < k <= n:
        raise ValueError(f"cannot pick {k} of {n} points")
    pts = xyz.detach().to(torch.float32).T.contiguous().numpy()  # (3, N): row operations are cheapest
    dist = np.full(n, np.inf, dtype=np.float32)
    out = np.empty(k, dtype=np.int64)
    j = int(start)
    for i in range(k):
        out[i] = j
        np.minimum(dist, ((pts - pts[:, j : j + 1]) ** 2).sum(0), out=dist)
        j = int(dist.argmax())
    return torch.from_numpy(out)


def ball_query(centres: torch.Tensor, points: torch.Tensor, radius: float, k: int) -> torch.Tensor:
    """(..., S, k) indices of up to ``k`` nearest points within ``radius`` of each centre; balls with fewer
    points repeat their nearest one (every centre is itself among ``points`` when it is a prefix)."""
    d = torch.cdist(centres, points)
    k = min(k, points.shape[-2])
    dist, idx = d.topk(k, dim=-1, largest=False)
    return torch.where(dist <= radius, idx, idx[..., :1])


def three_nn(points: torch.Tensor, centres: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(idx, w)`` (..., N, 3): the three centres nearest to every point and inverse-distance weights."""
    d, idx = torch.cdist(points, centres).topk(min(3, centres.shape[-2]), dim=-1, largest=False)
    w = 1.0 / (d + 1e-8)
    return idx, w / w.sum(-1, keepdim=True)


def _index(xyz: torch.Tensor) -> tuple[torch.Tensor, ...]:
    c1, c2 = xyz[..., :S1, :], xyz[..., :S2, :]
    up1, w1 = three_nn(xyz, c1)
    up2, w2 = three_nn(xyz, c2)
    return ball_query(c1, xyz, R1, K1), ball_query(c2, c1, R2, K2), up1, up2, w1, w2


def build_index(xyz: torch.Tensor) -> PointIndex:
    """The :class:`PointIndex` of one object whose points (N, 3) are in farthest-point order."""
    return PointIndex(*_index(xyz.to(torch.float32)))


def build_index_batch(xyz: torch.Tensor) -> list[PointIndex]:
    """:func:`build_index` of a batch (B, N, 3) at once (the same indices, batched distance computations)."""
    parts = _index(xyz.to(torch.float32))
    return [PointIndex(*(p[b] for p in parts)) for b in range(xyz.shape[0])]


def fps_reorder(xyz: torch.Tensor) -> torch.Tensor:
    """A permutation of ``xyz`` (N, 3) putting :data:`S1` farthest-point centroids first (in pick order)."""
    n = xyz.shape[0]
    first = farthest_point_sample(xyz, min(S1, n))
    rest = torch.ones(n, dtype=torch.bool)
    rest[first] = False
    return torch.cat([first, torch.nonzero(rest).flatten()])


def _offsets(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    b, s = values.shape[0], values.shape[1]
    return idx + (torch.arange(b) * s).view(b, *([1] * (idx.dim() - 1)))


def take(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``values`` (B, S, C) at ``idx`` (B, ...) -> (B, ..., C)."""
    return F.embedding(_offsets(values, idx), values.reshape(-1, values.shape[-1]))


def interpolate(values: torch.Tensor, idx: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Weighted sums (B, Q, C) of ``values`` (B, S, C) over ``idx``/``w`` (B, Q, 3)."""
    b, q, k = idx.shape
    flat = F.embedding_bag(_offsets(values, idx).reshape(-1, k), values.reshape(-1, values.shape[-1]),
                           per_sample_weights=w.reshape(-1, k).to(values.dtype), mode="sum")
    return flat.view(b, q, -1)
