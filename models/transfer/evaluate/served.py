"""The predictor as a user meets it: every test object through :meth:`TouchCodePredictor.predict`.

The Table 1 rows are batched for speed (:mod:`.testset`); the rows of the methods beyond the paper
(``retrieval_alignment``, ``fused``), the ``rotated`` guard, the swap-invariant ``symmetric`` figure and the count
of empty predictions are measured through ``predict`` itself, one object at a time, exactly as ``ccfg touch-code``
and the API answer (never-empty fallback included). Each object is attached to the training graph Table 1 drew
for it; its points are its stored samples (metres, catalog frame) or, for ``rotated``, those turned by a random
rotation (scipy ``Rotation.random``, seeded per object) and moved away from the origin.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.progress import ProgressFn
from ccfg.models.transfer.evaluate.metrics import aggregate, object_miou, symmetric_miou
from ccfg.models.transfer.evaluate.testset import TestSet
from ccfg.models.transfer.predictor import PredictOptions, TouchCodePredictor


@dataclass(frozen=True)
class ObjectScore:
    """One object's prediction: its codes, mIoU, swap-invariant mIoU, and whether it touched nothing or was
    made by the never-empty fallback."""

    codes: np.ndarray
    miou: float
    symmetric: float
    empty: bool
    fallback: bool


def predict_objects(predictor: TouchCodePredictor, test: TestSet, rows: Sequence[int], graph_of: np.ndarray,
                    method: str, rotation_seed: int | None = None, progress: ProgressFn | None = None
                    ) -> dict[int, ObjectScore]:
    """``{row: ObjectScore}`` of test objects ``rows`` predicted with ``method`` (see the module docstring)."""
    out = {}
    for done, i in enumerate(rows):
        node = test.nodes[i]
        s = load_samples(samples_path(predictor.home, node.key))
        pts, nrm = s["xyz"].astype(np.float64), s["normal"].astype(np.float64)
        if rotation_seed is not None:
            rot = Rotation.random(random_state=np.random.default_rng([rotation_seed, i])).as_matrix()
            pts, nrm = pts @ rot.T + np.array([0.3, -0.2, 0.5]), nrm @ rot.T
        r = predictor.predict(points=pts, normals=nrm, units="m",
                              options=PredictOptions(ordered=True, graphs=(int(graph_of[i]),), method=method))
        codes = np.asarray(r.codes, dtype=np.int64)
        label = test.batch.codes[i].numpy()
        out[i] = ObjectScore(codes, object_miou(label, codes), symmetric_miou(label, codes, node.category),
                             not codes.any(), r.fallback is not None)
        if progress:
            progress(done + 1, len(rows), node.key)
    return out


def row(test: TestSet, scores: dict[int, ObjectScore], field: str = "miou") -> dict[str, Any]:
    """:func:`~.metrics.aggregate` of one field of the scores (``miou`` or ``symmetric``)."""
    return aggregate((test.nodes[i].category, getattr(s, field)) for i, s in scores.items())


def empties(test: TestSet, scores: dict[int, ObjectScore]) -> dict[str, Any]:
    """How many predictions touched nothing, and how many the never-empty fallback made (with their keys)."""
    return {"empty": sum(s.empty for s in scores.values()), "fallback": sum(s.fallback for s in scores.values()),
            "objects": len(scores), "empty_keys": [test.nodes[i].key for i, s in scores.items() if s.empty],
            "fallback_keys": [test.nodes[i].key for i, s in scores.items() if s.fallback]}


#: The Table 1 row each method's predictions fill.
ROW_OF_METHOD = {"gat": "PointNet++", "retrieval": "retrieval_alignment", "fused": "fused"}


def measure_served(predictor: TouchCodePredictor, test: TestSet, graph_of: np.ndarray, seed: int,
                   bar: Any) -> dict[str, Any]:
    """The rows beyond the paper and the served model's guards (see the module docstring):
    ``{"rows": {"retrieval_alignment", "fused"}, "served_row", "rotated", "symmetric", "empty_predictions",
    "_served": {row: ObjectScore}}``."""
    rows_all = list(range(len(test.nodes)))
    scores: dict[str, dict[int, ObjectScore]] = {}
    for method in ("retrieval", "fused"):
        with bar(f"row {ROW_OF_METHOD[method]}") as p:
            scores[method] = predict_objects(predictor, test, rows_all, graph_of, method, progress=p)
    served = predictor.method
    if served not in scores:
        with bar("served row (gat)") as p:
            scores[served] = predict_objects(predictor, test, rows_all, graph_of, served, progress=p)
    with bar("rotated") as p:
        rotated = predict_objects(predictor, test, rows_all, graph_of, served, rotation_seed=seed, progress=p)
    canon = row(test, scores[served])
    rot = row(test, rotated)
    return {
        "rows": {ROW_OF_METHOD[m]: row(test, scores[m]) for m in ("retrieval", "fused")},
        "served_row": ROW_OF_METHOD[served],
        "rotated": rot | {"canonical_seen_avg": canon["seen_avg"], "canonical_unseen_avg": canon["unseen_avg"],
                          "method": served, "rotation": "scipy Rotation.random per object, seeded, then moved"},
        "symmetric": row(test, scores[served], "symmetric") | {"row": ROW_OF_METHOD[served]},
        "empty_predictions": {"test": empties(test, scores[served])},
        "_served": scores[served],
    }
