"""How many catalog objects each category gets, per split.

The full catalog has 1768 objects, as the paper's: 1096 training objects over the 36 seen
categories and 672 test objects over 49 categories (34 seen + the 15 unseen). Two seen categories,
:data:`NO_TEST_CATEGORIES`, have no test objects. Category sizes differ, as in real data, by a
deterministic per-category weight; every test category gets at least :data:`MIN_TEST` objects.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

from ccfg.kg.ontology import Ontology

TOTAL_TRAIN = 1096
TOTAL_TEST = 672
MIN_TEST = 10
MIN_TRAIN = 20
#: Seen categories with training objects only (both have well-populated relatives in the test set).
NO_TEST_CATEGORIES = ("saw", "peeler")
#: Share of the test objects that belong to unseen categories.
UNSEEN_TEST_SHARE = 0.45


@dataclass(frozen=True)
class PlanEntry:
    category: str
    split: str  # "train" or "test"
    count: int


def _weight(name: str, salt: str) -> float:
    """A stable weight in [0.6, 1.4) from the category's name."""
    return 0.6 + 0.8 * (zlib.crc32(f"{salt}:{name}".encode()) % 1000) / 1000


def _allocate(names: list[str], total: int, minimum: int, salt: str) -> dict[str, int]:
    """Split ``total`` over ``names`` in proportion to their weights, each at least ``minimum``."""
    if not names:
        return {}
    spare = total - minimum * len(names)
    if spare < 0:
        raise ValueError(f"cannot give {len(names)} categories {minimum} each from {total}")
    w = {n: _weight(n, salt) for n in names}
    s = sum(w.values())
    raw = {n: spare * w[n] / s for n in names}
    out = {n: minimum + int(raw[n]) for n in names}
    left = total - sum(out.values())
    for n in sorted(names, key=lambda n: (raw[n] - int(raw[n]), n), reverse=True)[:left]:
        out[n] += 1
    return out


def catalog_plan(onto: Ontology, scale: float = 1.0) -> list[PlanEntry]:
    """Object counts per (category, split), in ontology order.

    Args:
        onto: the ontology.
        scale: ``1.0`` for the full catalog; otherwise each non-empty (category, split) gets
            ``max(2, round(scale * n))`` objects, keeping the splits.
    """
    if not scale > 0:
        raise ValueError(f"scale must be > 0, got {scale}")
    seen = [c.name for c in onto.categories.values() if c.seen]
    unseen = [c.name for c in onto.categories.values() if not c.seen]
    seen_test = [n for n in seen if n not in NO_TEST_CATEGORIES]
    n_unseen_test = round(TOTAL_TEST * UNSEEN_TEST_SHARE)
    train = _allocate(seen, TOTAL_TRAIN, MIN_TRAIN, "train")
    test = _allocate(unseen, n_unseen_test, MIN_TEST, "test") | _allocate(
        seen_test, TOTAL_TEST - n_unseen_test, MIN_TEST, "test")
    plan = []
    for name in onto.categories:
        for split, counts in (("train", train), ("test", test)):
            n = counts.get(name, 0)
            if n and scale != 1.0:
                n = max(2, round(scale * n))
            if n:
                plan.append(PlanEntry(name, split, n))
    return plan
