"""The Table 1 metric.

mIoU of one object: over its N sample points (2048 in the catalog), for every touch code present in the
label or in the prediction, the intersection over union of the points carrying that code in each; the
mean over those codes. A category's mIoU is the mean over its test objects; ``seen_avg`` and
``unseen_avg`` are means over the categories of each split (each category counts once).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ccfg.kg.ontology import default_ontology

DEFINITION = (
    "mIoU per object: over its sample points, for every touch code present in the label or the prediction, "
    "|label = c and prediction = c| / |label = c or prediction = c|, averaged over those codes; averaged over "
    "the test objects of each category, then over categories (seen_avg: seen categories, unseen_avg: unseen)."
)


def object_miou(label: np.ndarray, pred: np.ndarray) -> float:
    """mIoU of one object's predicted codes against its label codes (same points)."""
    label, pred = np.asarray(label).ravel(), np.asarray(pred).ravel()
    if label.shape != pred.shape:
        raise ValueError(f"label has {label.shape} points, prediction {pred.shape}")
    ious = []
    for c in np.union1d(label, pred):
        a, b = label == c, pred == c
        ious.append(float((a & b).sum()) / float((a | b).sum()))
    return float(np.mean(ious))


def swapped_codes(category: str) -> list[tuple[int, int]]:
    """The code pairs of the category's interchangeable parts (ontology ``interchangeable``)."""
    cats = default_ontology().categories
    if category not in cats:
        return []
    c = cats[category]
    return [(c.part(x).touch_code, c.part(y).touch_code) for x, y in c.interchangeable]


def symmetric_miou(label: np.ndarray, pred: np.ndarray, category: str) -> float:
    """:func:`object_miou` up to the swap of the category's interchangeable parts: the better of the prediction
    as it is and with each pair's codes exchanged (a mirror choice is not counted as an error)."""
    best = object_miou(label, pred)
    p = np.asarray(pred).ravel()
    for a, b in swapped_codes(category):
        swapped = np.where(p == a, b, np.where(p == b, a, p))
        best = max(best, object_miou(label, swapped))
    return best


def aggregate(per_object: Iterable[tuple[str, float]]) -> dict[str, Any]:
    """``{"seen_avg", "unseen_avg", "per_category"}`` from ``(category, object mIoU)`` pairs."""
    onto = default_ontology()
    by: dict[str, list[float]] = {}
    for cat, v in per_object:
        by.setdefault(cat, []).append(float(v))
    per = {c: float(np.mean(by[c])) for c in onto.categories if c in by}
    per |= {c: float(np.mean(v)) for c, v in by.items() if c not in per}
    seen = [v for c, v in per.items() if c in onto.categories and onto.categories[c].seen]
    unseen = [v for c, v in per.items() if c in onto.categories and not onto.categories[c].seen]
    return {"seen_avg": float(np.mean(seen)) if seen else None,
            "unseen_avg": float(np.mean(unseen)) if unseen else None, "per_category": per}


def objects_by_category(per_object: Mapping[str, float], categories: Mapping[str, str]) -> dict[str, Any]:
    """:func:`aggregate` of ``{key: mIoU}`` with ``{key: category}``."""
    return aggregate((categories[k], v) for k, v in per_object.items())
