"""Training of the group classifiers (shape, layout, grasp type) on training objects of seen categories."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any, cast

import torch
from torch.nn import functional as F

from ccfg.kg.graph.nodes import assert_seen_only
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.progress import ProgressFn
from ccfg.models.training import optimiser_step
from ccfg.models.transfer.classifiers import ClassifierConfig, GroupClassifier, group_names
from ccfg.models.transfer.data import ObjectBatch
from ccfg.models.transfer.train.augment import augmented


@dataclass(frozen=True)
class ClassifierTrainConfig:
    """Classifier training settings."""

    epochs: int = 20
    batch: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-4
    label_smoothing: float = 0.1
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def group_labels(data: ObjectBatch) -> dict[str, torch.Tensor]:
    """``{kind: (B,) class index}`` of the objects' groups."""
    return {k: torch.tensor([group_names(k).index(n.groups[k]) for n in data.nodes]) for k in KINDS}


def train_classifier(data: ObjectBatch, config: ClassifierConfig, cfg: ClassifierTrainConfig = ClassifierTrainConfig(),
                     progress: ProgressFn | None = None, backbone_init: dict[str, torch.Tensor] | None = None
                     ) -> tuple[GroupClassifier, dict[str, Any]]:
    """Train a :class:`GroupClassifier` on ``data``; returns it (eval mode) and metrics.

    ``backbone_init``: a PointNet++ backbone ``state_dict`` to start from (the auto-encoder's, trained on
    the same objects), fine-tuned with the heads.
    """
    assert_seen_only(data.nodes, "classifier training data")
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = GroupClassifier(config)
    if backbone_init is not None:
        if model.pointnet2 is None:
            raise ValueError("backbone_init needs the pointnet2 backbone")
        model.pointnet2.load_state_dict(backbone_init)
    labels = group_labels(data)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = max(1, len(data) // cfg.batch)
    total = cfg.epochs * steps
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=total, pct_start=0.1)
    losses, t0, step = [], time.perf_counter(), 0
    model.train()
    for epoch in range(cfg.epochs):
        perm = torch.randperm(len(data), generator=gen)
        run = 0.0
        for s in range(steps):
            rows = perm[s * cfg.batch : (s + 1) * cfg.batch]
            xyz, normals, size = augmented(data, rows, gen)
            out = model(xyz, normals, size, data.index.rows(rows))
            loss = cast(torch.Tensor, sum(F.cross_entropy(out[k], labels[k][rows], label_smoothing=cfg.label_smoothing)
                                          for k in KINDS))
            run += optimiser_step(opt, loss, sched)
            step += 1
            if progress:
                progress(step, total, f"epoch {epoch + 1} loss {run / (s + 1):.3f}")
        losses.append(run / steps)
    model.eval()
    return model, {"loss_per_epoch": losses, "seconds": time.perf_counter() - t0, "objects": len(data)}
