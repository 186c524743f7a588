import pytest

from ccfg.kg.catalog.plan import MIN_TEST, NO_TEST_CATEGORIES, catalog_plan
from ccfg.kg.ontology import default_ontology


@pytest.fixture(scope="module")
def onto():
    return default_ontology()


def _counts(plan, split):
    return {e.category: e.count for e in plan if e.split == split}


def test_full_plan_counts(onto):
    plan = catalog_plan(onto)
    train, test = _counts(plan, "train"), _counts(plan, "test")
    assert sum(train.values()) == 1096 and sum(test.values()) == 672
    assert sum(train.values()) + sum(test.values()) == 1768
    seen = {c.name for c in onto.categories.values() if c.seen}
    assert set(train) == seen  # training objects come from the 36 seen categories only
    assert len(test) == 49 and len(set(test) & seen) == 34 and len(set(test) - seen) == 15
    assert set(seen - set(test)) == set(NO_TEST_CATEGORIES)
    assert min(test.values()) >= MIN_TEST
    for name in ("hammer", "pan", "gun", "mug", "bottle", "knife", "mouse"):
        assert test[name] >= 10
    assert len(set(train.values())) > 3  # sizes differ, as in real data


def test_scaled_plan_keeps_splits(onto):
    full = catalog_plan(onto)
    small = catalog_plan(onto, scale=0.05)
    assert {(e.category, e.split) for e in small} == {(e.category, e.split) for e in full}
    for a, b in zip(full, small):
        assert b.count == max(2, round(0.05 * a.count))
    with pytest.raises(ValueError):
        catalog_plan(onto, scale=0)


def test_plan_is_deterministic(onto):
    assert catalog_plan(onto) == catalog_plan(onto)
