"""Training of the touch auto-encoder on the training objects (seen categories only).

Each step takes a batch of objects under PCA-ambiguity augmentation, permutes the touch codes of about
half of them (:func:`~ccfg.models.transfer.train.augment.permute_codes`), encodes ``z'`` from the first
:attr:`AEConfig.code_points` points with their codes, and asks the decoder for the bits at
``decode_points`` random points of the object's own surface (binary cross-entropy).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from ccfg.kg.graph.nodes import assert_seen_only
from ccfg.kg.progress import ProgressFn
from ccfg.models.training import optimiser_step
from ccfg.models.transfer.autoencoder import AEConfig, TouchAutoEncoder
from ccfg.models.transfer.data import ObjectBatch, code_bits
from ccfg.models.transfer.train.augment import augmented, permute_codes


@dataclass(frozen=True)
class AETrainConfig:
    """Auto-encoder training settings."""

    epochs: int = 60
    batch: int = 16
    lr: float = 2e-3
    weight_decay: float = 1e-5
    decode_points: int = 512
    permute_p: float = 0.25
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def ae_step_loss(model: TouchAutoEncoder, data: ObjectBatch, rows: torch.Tensor, cfg: AETrainConfig,
                 codebook: np.ndarray, rngs: tuple[torch.Generator, np.random.Generator]) -> torch.Tensor:
    """The loss of one training step on ``rows`` of ``data``; ``rngs`` = (torch generator: augmentation and
    decoded points, numpy generator: code permutation)."""
    gen, rng = rngs
    xyz, normals, size = augmented(data, rows, gen)
    codes = permute_codes(data.codes[rows], cfg.permute_p, codebook, rng)
    n = xyz.shape[1]
    m = min(model.config.code_points, n)
    dec = torch.randint(0, n, (len(rows), cfg.decode_points), generator=gen)
    query = torch.cat([torch.arange(m).expand(len(rows), m), dec], 1)
    index = data.index.rows(rows)
    _, feats = model.encode_geometry(xyz, normals, size, index, query)
    bits = code_bits(codes)
    b = torch.arange(len(rows)).view(-1, 1)
    zp = model.encode_codes(feats[:, :m], bits[:, :m])
    logits = model.decode(feats[:, m:], zp)
    weight = part_balance(codes)[b, dec].unsqueeze(-1)
    return F.binary_cross_entropy_with_logits(logits, bits[b, dec], weight=weight) + 1e-4 * zp.pow(2).mean()


def part_balance(codes: torch.Tensor, power: float = 0.5) -> torch.Tensor:
    """Per-point loss weights (B, N) ``(share of the object's points with this code) ** -power``, mean 1 per
    object: mIoU weighs every code of an object alike, so small parts (a switch, a trigger) must count."""
    share = (codes.unsqueeze(-1) == codes.unsqueeze(-2)).float().mean(-1) if codes.shape[1] <= 1024 else _share(codes)
    w = share.pow(-power)
    return w / w.mean(1, keepdim=True)


def _share(codes: torch.Tensor) -> torch.Tensor:
    out = torch.empty(codes.shape, dtype=torch.float32)
    for i in range(codes.shape[0]):
        _, inv, counts = torch.unique(codes[i], return_inverse=True, return_counts=True)
        out[i] = counts[inv].float() / codes.shape[1]
    return out


def train_autoencoder(data: ObjectBatch, codebook: np.ndarray, cfg: AETrainConfig = AETrainConfig(),
                      config: AEConfig | None = None, progress: ProgressFn | None = None
                      ) -> tuple[TouchAutoEncoder, dict[str, Any]]:
    """Train a :class:`TouchAutoEncoder` on ``data`` (training objects of seen categories only).

    Returns the model (in eval mode) and metrics (loss per epoch, seconds).
    """
    assert_seen_only(data.nodes, "auto-encoder training data")
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    model = TouchAutoEncoder(config or AEConfig())
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = max(1, len(data) // cfg.batch)
    total = cfg.epochs * steps_per_epoch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=total, pct_start=0.1)
    losses: list[float] = []
    t0 = time.perf_counter()
    step = 0
    model.train()
    for epoch in range(cfg.epochs):
        perm = torch.randperm(len(data), generator=gen)
        run = 0.0
        for s in range(steps_per_epoch):
            rows = perm[s * cfg.batch : (s + 1) * cfg.batch]
            run += optimiser_step(opt, ae_step_loss(model, data, rows, cfg, codebook, (gen, rng)), sched)
            step += 1
            if progress:
                progress(step, total, f"epoch {epoch + 1} loss {run / (s + 1):.4f}")
        losses.append(run / steps_per_epoch)
    model.eval()
    return model, {"loss_per_epoch": losses, "seconds": time.perf_counter() - t0, "objects": len(data)}
