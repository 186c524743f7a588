"""The retrieval-and-alignment rows on encoded objects: codes voted by aligned known objects
(:mod:`ccfg.models.transfer.retrieval`), alone and fused with the GAT's per-point code probabilities, decoded,
smoothed and segmented exactly as :meth:`~ccfg.models.transfer.predictor.TouchCodePredictor.predict` does
for ``method="retrieval"`` and ``method="fused"``."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from sqlalchemy.orm import Session

from ccfg.kg.progress import ProgressFn
from ccfg.models.transfer.codebook import segment
from ccfg.models.transfer.evaluate.metrics import object_miou
from ccfg.models.transfer.evaluate.testset import QueryPlan, TestSet, transfer_rows
from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.models.transfer.retrieval import KnownLibrary, RetrievalConfig, Retrieved, fuse, retrieve

#: ``library_of(row)``: the known objects row ``row`` may retrieve from.
LibraryOf = Callable[[int], KnownLibrary]


@torch.no_grad()
def code_probabilities(predictor: TouchCodePredictor, test: TestSet, i: int, z_primes: Sequence[torch.Tensor]
                       ) -> np.ndarray:
    """The GAT's per-point codebook probabilities (N, C) of object ``i`` from its ``z'`` (one or an ensemble)."""
    logits = predictor.decode(test.feats[i], z_primes)
    return torch.softmax(predictor.codebook.scores(logits), -1).numpy()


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


def fused_rows(predictor: TouchCodePredictor, session: Session, test: TestSet, rows: Sequence[int], plan: QueryPlan,
               library_of: LibraryOf, weights: Mapping[str, float], config: RetrievalConfig,
               progress: ProgressFn | None = None) -> dict[str, dict[int, tuple[np.ndarray, float]]]:
    """``{name: {row: (codes, mIoU)}}`` for each retrieval share in ``weights`` (1: retrieval alone, 0: the
    GAT's probabilities decoded without retrieval)."""
    zps = transfer_rows(predictor, session, test, rows, plan)
    out: dict[str, dict[int, tuple[np.ndarray, float]]] = {name: {} for name in weights}
    for done, i in enumerate(rows):
        probs = code_probabilities(predictor, test, i, zps[i])
        found = retrieve_row(test, i, library_of(i), config)
        for name, w in weights.items():
            out[name][i] = score_probabilities(predictor, test, i, fuse(probs, found.votes, w))
        if progress:
            progress(done + 1, len(rows), test.nodes[i].key)
    return out


def retrieved_categories(found: Retrieved, library: KnownLibrary) -> list[str]:
    """Categories of the voting objects, best fit first."""
    return [library.categories[a.row] for a in found.alignments]


def summary(rows: Mapping[int, tuple[np.ndarray, float]], test: TestSet) -> dict[str, Any]:
    """Mean mIoU over the given rows (objects, not categories) and their count."""
    v = [m for _, m in rows.values()]
    return {"avg": float(np.mean(v)) if v else None, "objects": len(v)}
