"""Group classifiers: shape (12), layout (17) and grasp type (9), three heads on one backbone.

The backbone is a :class:`~ccfg.models.transfer.encoders.pointnet.PointNetEncoder` over the first
:attr:`ClassifierConfig.pointnet_points` points (a farthest-point prefix) or the
:class:`~ccfg.models.transfer.encoders.pointnet2.PointNet2Backbone`; each head is an MLP on the
global feature and the size feature. Trained on training objects of seen categories only, so their
accuracy on unseen categories is what the PointNet / PointNet++ rows of Table 1 measure.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

from ccfg.kg.graph.relations import KINDS
from ccfg.kg.ontology import default_ontology
from ccfg.models.transfer.encoders.pointnet import PointNetEncoder
from ccfg.models.transfer.encoders.pointnet2 import PointNet2Backbone
from ccfg.models.transfer.geometry.neighbours import PointIndex

BACKBONES = ("pointnet", "pointnet2")


def group_names(kind: str) -> list[str]:
    """The groups of similarity ``kind`` in ontology order (the classifier's class order)."""
    return list(default_ontology().groups[kind])


@dataclass(frozen=True)
class ClassifierConfig:
    """Backbone and head sizes."""

    backbone: str = "pointnet2"
    hidden: int = 128
    dropout: float = 0.3
    pointnet_points: int = 512

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone must be one of {BACKBONES}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class GroupClassifier(nn.Module):
    """See the module docstring."""

    def __init__(self, config: ClassifierConfig = ClassifierConfig()) -> None:
        super().__init__()
        self.config = config
        self.pointnet: PointNetEncoder | None = None
        self.pointnet2: PointNet2Backbone | None = None
        if config.backbone == "pointnet":
            self.pointnet = PointNetEncoder(6, (64, 128, 256))
            width = self.pointnet.out_dim
        else:
            self.pointnet2 = PointNet2Backbone(64, 128, 256)
            width = self.pointnet2.out_dim
        self.heads = nn.ModuleDict({
            k: nn.Sequential(nn.Linear(width + 1, config.hidden), nn.ReLU(), nn.Dropout(config.dropout),
                             nn.Linear(config.hidden, len(group_names(k))))
            for k in KINDS
        })

    def forward(self, xyz: torch.Tensor, normals: torch.Tensor, size: torch.Tensor,
                index: PointIndex) -> dict[str, torch.Tensor]:
        """Logits per kind, ``{kind: (B, n_groups)}``."""
        if self.pointnet is not None:
            m = self.config.pointnet_points
            g = self.pointnet(xyz[:, :m], normals[:, :m])
        else:
            assert self.pointnet2 is not None
            g = self.pointnet2(xyz, normals, index).glob
        f = torch.cat([g, size.view(-1, 1)], -1)
        return {k: head(f) for k, head in self.heads.items()}

    @torch.no_grad()
    def probabilities(self, xyz: torch.Tensor, normals: torch.Tensor, size: torch.Tensor,
                      index: PointIndex) -> dict[str, torch.Tensor]:
        """Softmax probabilities per kind (eval mode)."""
        return {k: v.softmax(-1) for k, v in self(xyz, normals, size, index).items()}
