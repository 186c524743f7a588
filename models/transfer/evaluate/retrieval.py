"""Retrieval and alignment on encoded objects (the validation split's candidates): codes voted by aligned known
objects (:mod:`ccfg.models.transfer.retrieval`), alone or fused with the GAT's per-point code probabilities,
decoded, smoothed and segmented exactly as :meth:`~ccfg.models.transfer.predictor.TouchCodePredictor.predict`
does for ``method="retrieval"`` and ``method="fused"``. (The report's rows of those methods go through
``predict`` itself: :mod:`.served`.)"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from ccfg.models.transfer.codebook import segment
from ccfg.models.transfer.evaluate.metrics import object_miou
from ccfg.models.transfer.evaluate.testset import TestSet
from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.models.transfer.retrieval import KnownLibrary, RetrievalConfig, Retrieved, retrieve


@torch.no_grad()
def code_probabilities(predictor: TouchCodePredictor, test: TestSet, i: int, z_primes: Sequence[torch.Tensor]
                       ) -> np.ndarray:
    """The GAT's per-point codebook probabilities (N, C) of object ``i`` from its ``z'`` (one or an ensemble)."""
    return predictor.code_probabilities(predictor.decode(test.feats[i], z_primes))


def retrieve_row(test: TestSet, i: int, library: KnownLibrary, config: RetrievalConfig,
                 allowed: np.ndarray | None = None) -> Retrieved:
    """Retrieval for object ``i`` (its points are stored in farthest-point order), from the ``allowed`` rows."""
    cloud = test.batch.geometry[i].cloud
    return retrieve(library, test.batch.xyz[i].numpy(), test.z[i].numpy(), cloud.extent_m, config, allowed=allowed)


def score_probabilities(predictor: TouchCodePredictor, test: TestSet, i: int, probs: np.ndarray
                        ) -> tuple[np.ndarray, float]:
    """Decode per-point probabilities of object ``i`` as the predictor does; the codes and their mIoU."""
    codes = predictor.decode_probabilities(probs, test.knn[i])
    codes, _, _ = segment(codes, test.knn[i])
    return codes, object_miou(test.batch.codes[i].numpy(), codes)
