"""Training-time randomisation shared by the trainers: geometric augmentation of a batch and the
touch-code permutation that keeps the decoder reading z'."""

from __future__ import annotations

import numpy as np
import torch

from ccfg.kg.touch_code import N_BITS
from ccfg.models.transfer.data import ObjectBatch
from ccfg.models.transfer.geometry.normalise import augment

#: Half-width of the jitter added to the size feature (log scale).
SIZE_JITTER = 0.1


def augmented(batch: ObjectBatch, rows: torch.Tensor, gen: torch.Generator
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(xyz, normals, size)`` of ``rows`` of ``batch`` under :func:`augment` and a size jitter."""
    xyz, normals, log_scale = augment(batch.xyz[rows], batch.normals[rows], batch.spread[rows], gen)
    size = batch.size[rows] + log_scale + (torch.rand(len(rows), generator=gen) * 2 - 1) * SIZE_JITTER
    return xyz, normals, size


def permute_codes(codes: torch.Tensor, p: float, codebook: np.ndarray, rng: np.random.Generator,
                  random_share: float = 0.0) -> torch.Tensor:
    """With probability ``p`` per object, map its distinct codes one-to-one onto other codes: codes of
    ``codebook`` (the codes known objects carry), or with probability ``random_share`` random 16-bit patterns.

    The geometry alone then cannot tell the codes, so the decoder has to read them from z'.
    """
    out = codes.clone()
    for b in range(codes.shape[0]):
        if rng.random() >= p:
            continue
        present = torch.unique(codes[b]).numpy()
        if rng.random() >= random_share and len(codebook) >= len(present):
            new = rng.choice(codebook, size=len(present), replace=False)
        else:
            new = np.unique((rng.random((4 * len(present), N_BITS)) < 0.3) @ (1 << np.arange(N_BITS)))
            rng.shuffle(new)
            if len(new) < len(present):
                continue
            new = new[: len(present)]
        pos = np.searchsorted(present, codes[b].numpy())
        out[b] = torch.from_numpy(np.asarray(new, dtype=np.int64)[pos])
    return out
