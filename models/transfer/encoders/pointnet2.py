"""A lean PointNet++ (Qi et al. 2017): two set-abstraction levels over precomputed indices, a global
feature, and feature propagation to any query points.

The centroids of level 1 are the first ``S1`` points of the object and those of level 2 the first
``S2`` (farthest-point order, see :mod:`ccfg.models.transfer.geometry.neighbours`), so no sampling
happens in the forward pass. Feature propagation interpolates the two levels at the query points with
the precomputed inverse-distance weights; its first linear layer is applied at the centroids *before*
interpolating (interpolation is linear, so this is the same function, and far cheaper at thousands of
query points).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from ccfg.models.transfer.encoders.layers import mlp
from ccfg.models.transfer.geometry.neighbours import R1, R2, PointIndex, interpolate, take


@dataclass
class Levels:
    """Backbone outputs: centroid coordinates and features of both levels, and the global feature."""

    xyz1: torch.Tensor
    f1: torch.Tensor
    xyz2: torch.Tensor
    f2: torch.Tensor
    glob: torch.Tensor


class PointNet2Backbone(nn.Module):
    """Two set-abstraction levels and a global max pool.

    Args:
        c1: level-1 feature size.
        c2: level-2 feature size.
        g: global feature size.
    """

    def __init__(self, c1: int = 64, c2: int = 128, g: int = 256) -> None:
        super().__init__()
        self.sa1 = mlp((6, 32, c1))
        self.sa2 = mlp((3 + c1, c2))
        self.glob = mlp((3 + c2, g))
        self.c1, self.c2, self.out_dim = c1, c2, g

    def forward(self, xyz: torch.Tensor, normals: torch.Tensor, index: PointIndex) -> Levels:
        """``xyz``/``normals`` (B, N, 3), ``index`` batched (B, ...) -> :class:`Levels`."""
        s1, s2 = index.sa1.shape[-2], index.sa2.shape[-2]
        xyz1, xyz2 = xyz[:, :s1], xyz[:, :s2]
        pn = take(torch.cat([xyz, normals], -1), index.sa1)  # (B, S1, K1, 6)
        rel = (pn[..., :3] - xyz1.unsqueeze(2)) / R1
        f1 = self.sa1(torch.cat([rel, pn[..., 3:]], -1)).amax(dim=2)
        rel2 = (take(xyz1, index.sa2) - xyz2.unsqueeze(2)) / R2
        f2 = self.sa2(torch.cat([rel2, take(f1, index.sa2)], -1)).amax(dim=2)
        glob = self.glob(torch.cat([xyz2, f2], -1)).amax(dim=1)
        return Levels(xyz1, f1, xyz2, f2, glob)


class PointFeatures(nn.Module):
    """Per-point geometry features at query points, from both levels plus an MLP of the point's own
    position, normal and the object's size (where a point lies on the object says much of its part).

    Args:
        c1, c2: level feature sizes of the backbone.
        hidden: width of the first (pre-interpolation) layer.
        out_dim: feature size per point.
    """

    def __init__(self, c1: int = 64, c2: int = 128, hidden: int = 128, out_dim: int = 64, own: int = 64) -> None:
        super().__init__()
        self.own = mlp((7, 2 * own, own))
        self.p1 = nn.Linear(c1, hidden, bias=False)
        self.p2 = nn.Linear(c2, hidden, bias=False)
        self.p0 = nn.Linear(own, hidden)
        self.out = nn.Sequential(nn.ReLU(), nn.Linear(hidden, out_dim), nn.ReLU())
        self.out_dim = out_dim

    def forward(self, levels: Levels, xyz: torch.Tensor, normals: torch.Tensor, size: torch.Tensor,
                up: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]) -> torch.Tensor:
        """Query points ``xyz``/``normals`` (B, Q, 3), ``size`` (B,), ``up = (up1, w1, up2, w2)`` (B, Q, 3)
        -> (B, Q, out_dim)."""
        up1, w1, up2, w2 = up
        a = interpolate(self.p1(levels.f1), up1, w1) + interpolate(self.p2(levels.f2), up2, w2)
        own = self.own(torch.cat([xyz, normals, size.view(-1, 1, 1).expand(-1, xyz.shape[1], 1)], -1))
        return self.out(a + self.p0(own))
