"""Clean codes from bit logits: the codebook of known codes, smoothing over the surface, and parts.

The decoder gives 16 independent bit logits per point. A point's code is the codebook code of highest
likelihood, ``argmax_c sum_b [c_b log p_b + (1 - c_b) log(1 - p_b)]``, which is ``argmax_c logits . c``
(the rest does not depend on ``c``). The codebook holds the codes known objects carry (the store's object
parts). Scores are averaged over each point's k nearest neighbours before the argmax (a surface filter),
and the parts are the connected regions of equal code in the k-NN graph, regions under ``min_points``
merged into their most common neighbouring code.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import sqlalchemy as sa
import torch
from sqlalchemy.orm import Session

from ccfg.models.transfer.data import code_bits

KNN = 8
MIN_PART_POINTS = 12


@dataclass
class Codebook:
    """The codes a prediction may use.

    Attributes:
        codes: (K,) int64, sorted.
        bits: (K, 16) float.
    """

    codes: np.ndarray
    bits: torch.Tensor

    @classmethod
    def from_codes(cls, codes: Iterable[int]) -> Codebook:
        c = np.unique(np.asarray(sorted({int(x) for x in codes} | {0}), dtype=np.int64))
        return cls(c, code_bits(torch.from_numpy(c)))

    @classmethod
    def from_store(cls, session: Session) -> Codebook:
        """Codes carried by known (train-split) objects, plus 0.

        A loose index scan: the distinct codes are walked through ``ix_object_parts_touch_code`` (one
        ``MIN(code) > previous`` probe each), and each is kept if a train object carries it (an ``EXISTS``
        probe), so the cost follows the number of distinct codes (about a hundred), not of stored parts
        (``ccfg bench scale``: 0.28 s for ``SELECT DISTINCT`` over 100 000 objects' parts on SQLite).
        """
        rows = session.execute(sa.text(
            "WITH RECURSIVE codes(c) AS (SELECT MIN(touch_code) FROM object_parts UNION ALL "
            "SELECT (SELECT MIN(p.touch_code) FROM object_parts p WHERE p.touch_code > codes.c) FROM codes "
            "WHERE codes.c IS NOT NULL) "
            "SELECT c FROM codes WHERE c IS NOT NULL AND EXISTS (SELECT 1 FROM object_parts q "
            "JOIN objects o ON o.id = q.object_id WHERE q.touch_code = codes.c AND o.split = 'train')")).scalars()
        return cls.from_codes(rows)

    def scores(self, logits: torch.Tensor) -> torch.Tensor:
        """Log-likelihood scores (..., K) of every code (up to a per-point constant)."""
        return logits @ self.bits.T

    def decode(self, logits: torch.Tensor) -> np.ndarray:
        """The most likely code per point, without smoothing."""
        return self.codes[self.scores(logits).argmax(-1).numpy()]


def knn_graph(points: np.ndarray, k: int = KNN) -> np.ndarray:
    """(N, k) indices of each point's ``k`` nearest points (itself first)."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    return cKDTree(pts).query(pts, k=min(k, len(pts)))[1].reshape(len(pts), -1)


def smooth_decode(codebook: Codebook, logits: torch.Tensor, knn: np.ndarray) -> np.ndarray:
    """Codes (N,) from bit logits (N, 16), scores averaged over the k-NN neighbourhoods."""
    s = codebook.scores(logits)
    s = s[torch.from_numpy(knn)].mean(1)
    return codebook.codes[s.argmax(-1).numpy()]


def segment(codes: np.ndarray, knn: np.ndarray, min_points: int = MIN_PART_POINTS
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parts of a coded point set: ``(code per point after merging (N,), part id per point (N,), code per
    part (P,))``.

    Connected regions of equal code over the k-NN graph; a region smaller than ``min_points`` takes the
    most common code among its neighbours and merges with them. Parts are numbered by size, largest first.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    codes = np.asarray(codes, dtype=np.int64).copy()
    n = len(codes)
    rows = np.repeat(np.arange(n), knn.shape[1])
    cols = knn.reshape(-1)
    for _ in range(3):
        same = codes[rows] == codes[cols]
        graph = coo_matrix((np.ones(int(same.sum())), (rows[same], cols[same])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        sizes = np.bincount(label)
        small = sizes[label] < min_points
        if not small.any() or small.all():
            break
        changed = False
        for comp in np.unique(label[small]):
            members = np.nonzero(label == comp)[0]
            nb = knn[members].reshape(-1)
            nb = nb[label[nb] != comp]
            if len(nb):
                vals, counts = np.unique(codes[nb], return_counts=True)
                codes[members] = vals[counts.argmax()]
                changed = True
        if not changed:
            break
    same = codes[rows] == codes[cols]
    graph = coo_matrix((np.ones(int(same.sum())), (rows[same], cols[same])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    order = np.argsort(-np.bincount(label), kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    part = rank[label]
    first = np.full(part.max() + 1, -1)
    first[part[::-1]] = np.arange(n)[::-1]
    return codes, part, codes[first]
