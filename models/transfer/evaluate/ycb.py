"""Touch codes of the real YCB scans, scored against their geometry-only part labels.

The labels come from :mod:`ccfg.kg.scans` (reviewed cut rules per scan, never from a prediction). Each
labelled scan is sampled (2048 area-uniform points in its own, arbitrary frame, metres) and predicted with
the served model and PointNet++ groups exactly as ``ccfg touch-code`` predicts a mesh from elsewhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ccfg.kg.mesh.sampling import sample_surface
from ccfg.models.transfer.evaluate.metrics import object_miou
from ccfg.models.transfer.predictor import PredictOptions, TouchCodePredictor


def available() -> bool:
    """Whether the labelled scans (``ccfg.kg.scans``) can be loaded here."""
    try:
        from ccfg.kg.scans import labelled_scans  # noqa: F401
    except ImportError:
        return False
    return True


def evaluate_scans(predictor: TouchCodePredictor, seed: int = 0, others: Sequence[str] = ()) -> dict[str, Any]:
    """``{"avg", "per_object": {name: mIoU}, "details": {...}, "method", "empty", "by_method"}`` over the labelled
    scans, predicted with the predictor's own method; ``by_method``: ``{"avg", "per_object", "empty"}`` of each
    method in ``others`` on the same samples."""
    from ccfg.kg.scans import labelled_scans

    methods = [predictor.method, *(m for m in others if m != predictor.method)]
    per: dict[str, dict[str, float]] = {m: {} for m in methods}
    empty = {m: 0 for m in methods}
    details, results = {}, {}
    for scan in labelled_scans():
        s = sample_surface(scan.mesh, scan.touch_codes, n=2048, seed=seed)
        for m in methods:
            r = predictor.predict(points=s["xyz"].astype(np.float64), normals=s["normal"].astype(np.float64),
                                  units="m", seed=seed, options=PredictOptions(ordered=True, method=m))
            per[m][scan.name] = object_miou(s["touch_code"].astype(np.int64), np.asarray(r.codes))
            empty[m] += not any(r.codes)
            if m == predictor.method:
                details[scan.name] = {"category": scan.category, "groups": {k: g.group for k, g in r.groups.items()},
                                      "true_groups": _true_groups(scan.category), "parts": len(r.parts),
                                      "empty": not any(r.codes), "fallback": r.fallback is not None,
                                      "retrieved": [o.category for o in r.retrieved]}
                results[scan.name] = (scan, s, r)

    def avg(m: str) -> float | None:
        return float(np.mean(list(per[m].values()))) if per[m] else None

    served = predictor.method
    return {"avg": avg(served), "per_object": per[served], "details": details, "method": served,
            "empty": empty[served],
            "by_method": {m: {"avg": avg(m), "per_object": per[m], "empty": empty[m]} for m in methods[1:]},
            "_results": results}


def _true_groups(category: str) -> dict[str, str]:
    from ccfg.kg.graph.relations import KINDS
    from ccfg.kg.ontology import default_ontology

    c = default_ontology().categories[category]
    return {k: c.group(k) for k in KINDS}
