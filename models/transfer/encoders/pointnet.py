"""PointNet: a shared per-point MLP and a max pool (Qi et al. 2017), on normalised points and normals."""

from __future__ import annotations

import torch
from torch import nn

from ccfg.models.transfer.encoders.layers import mlp


class PointNetEncoder(nn.Module):
    """Global feature of a point cloud.

    Args:
        in_dim: per-point input channels (xyz + normal = 6).
        widths: the shared MLP; the last width is the feature size.
    """

    def __init__(self, in_dim: int = 6, widths: tuple[int, ...] = (64, 128, 256)) -> None:
        super().__init__()
        self.shared = mlp((in_dim, *widths))
        self.out_dim = widths[-1]

    def forward(self, xyz: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) points and normals -> (B, out_dim)."""
        return self.shared(torch.cat([xyz, normals], -1)).max(dim=1).values
