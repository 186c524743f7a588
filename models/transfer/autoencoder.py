"""The touch auto-encoder: xyz -> z, xyz + 16 code bits -> z', and a decoder from z' to per-point codes
at the query object's *own* points.

* ``encode_geometry``: a PointNet++ over normalised points and normals gives the object feature ``z``
  (global feature plus the metric size) and per-point geometry features at any query points (feature
  propagation).
* ``encode_codes``: a PointNet over ``[per-point geometry feature, 16 touch bits]`` of the first
  :attr:`AEConfig.code_points` points, max-pooled, gives ``z'``: what touches where.
* ``decode``: per query point, an MLP on ``[its geometry feature, z']`` gives 16 bit logits.

The decoder is queried at the input points, not asked to produce a free point cloud. Its first layer is
split into a part on the point feature (:meth:`TouchAutoEncoder.prepare_points`) and the ``z'``
conditioning (:meth:`TouchAutoEncoder.decode_prepared`), so a frozen decoder can be driven from cached
point parts while ``z'`` changes (GAT training).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import torch
from torch import nn

from ccfg.kg.touch_code import N_BITS
from ccfg.models.transfer.encoders.layers import mlp
from ccfg.models.transfer.encoders.pointnet2 import PointFeatures, PointNet2Backbone
from ccfg.models.transfer.geometry.neighbours import PointIndex


@dataclass(frozen=True)
class AEConfig:
    """Sizes of the auto-encoder."""

    z_dim: int = 128
    c1: int = 64
    c2: int = 128
    glob: int = 256
    point_dim: int = 64
    fp_hidden: int = 128
    code_hidden: int = 128
    dec_hidden: int = 128
    code_points: int = 512

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class QueryPoints(NamedTuple):
    """Points outside the encoder's input to give features at: ``xyz``/``normals`` (B, Q, 3) and their
    interpolation indices ``up = (up1, w1, up2, w2)``."""

    xyz: torch.Tensor
    normals: torch.Tensor
    up: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


class TouchAutoEncoder(nn.Module):
    """See the module docstring."""

    def __init__(self, config: AEConfig = AEConfig()) -> None:
        super().__init__()
        c = self.config = config
        self.backbone = PointNet2Backbone(c.c1, c.c2, c.glob)
        self.z_head = mlp((c.glob + 1, 256, c.z_dim), last_relu=False)
        self.points = PointFeatures(c.c1, c.c2, c.fp_hidden, c.point_dim)
        self.code_enc = mlp((c.point_dim + N_BITS, 128, c.code_hidden))
        self.zp_head = mlp((c.code_hidden, 256, c.z_dim), last_relu=False)
        self.dec_f = nn.Linear(c.point_dim, c.dec_hidden)
        self.dec_z = nn.Linear(c.z_dim, 3 * c.dec_hidden)
        self.dec_mid = nn.Linear(c.dec_hidden, c.dec_hidden)
        self.dec_out = nn.Sequential(nn.ReLU(), nn.Linear(c.dec_hidden, N_BITS))

    def encode_geometry(self, xyz: torch.Tensor, normals: torch.Tensor, size: torch.Tensor, index: PointIndex,
                        query: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """``z`` (B, z_dim) and per-point features (B, Q, point_dim) at the points ``query`` (B, Q) indexes
        (default: every point).

        Args:
            xyz, normals: (B, N, 3) normalised points.
            size: (B,) size feature.
            index: batched neighbour indices.
            query: (B, Q) point indices, or ``None`` for all N.
        """
        levels = self.backbone(xyz, normals, index)
        z = self.z_head(torch.cat([levels.glob, size.view(-1, 1)], -1))
        if query is None:
            return z, self.points(levels, xyz, normals, size, (index.up1, index.w1, index.up2, index.w2))
        b = torch.arange(xyz.shape[0]).view(-1, 1)
        return z, self.points(levels, xyz[b, query], normals[b, query], size, index.points(query))

    def encode_at(self, xyz: torch.Tensor, normals: torch.Tensor, size: torch.Tensor, index: PointIndex,
                  at: QueryPoints) -> tuple[torch.Tensor, torch.Tensor]:
        """Like :meth:`encode_geometry` but with per-point features at points outside the encoder's input
        (``at``)."""
        levels = self.backbone(xyz, normals, index)
        z = self.z_head(torch.cat([levels.glob, size.view(-1, 1)], -1))
        return z, self.points(levels, at.xyz, at.normals, size, at.up)

    def encode_codes(self, point_feats: torch.Tensor, bits: torch.Tensor) -> torch.Tensor:
        """``z'`` (B, z_dim) from per-point features (B, M, point_dim) and their bits (B, M, 16)."""
        return self.zp_head(self.code_enc(torch.cat([point_feats, bits], -1)).max(dim=1).values)

    def prepare_points(self, point_feats: torch.Tensor) -> torch.Tensor:
        """The decoder's point part (..., Q, dec_hidden) of per-point features."""
        return self.dec_f(point_feats)

    def decode_prepared(self, prepared: torch.Tensor, z_prime: torch.Tensor) -> torch.Tensor:
        """Bit logits (B, Q, 16) from prepared point parts (B, Q, H) and ``z'`` (B, z_dim).

        ``z'`` conditions the point features multiplicatively (FiLM: a scale and a shift per channel) and
        additively, so one decoder can hold a different point-to-code map per ``z'``.
        """
        shift, scale, shift2 = self.dec_z(z_prime).unsqueeze(-2).chunk(3, dim=-1)
        h = torch.relu(prepared * (1 + scale) + shift)
        return self.dec_out(self.dec_mid(h) + shift2)

    def decode(self, point_feats: torch.Tensor, z_prime: torch.Tensor) -> torch.Tensor:
        """Bit logits (B, Q, 16) at points with features (B, Q, point_dim) given ``z'`` (B, z_dim)."""
        return self.decode_prepared(self.prepare_points(point_feats), z_prime)
