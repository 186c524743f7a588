import numpy as np
import pytest

from ccfg.models.transfer.evaluate.metrics import aggregate, object_miou


def test_object_miou_over_codes_in_label_or_prediction():
    label = np.array([0, 0, 0, 8, 8, 8])
    assert object_miou(label, label) == 1.0
    pred = np.array([0, 0, 8, 8, 8, 8])
    assert object_miou(label, pred) == pytest.approx((2 / 3 + 3 / 4) / 2)
    pred = np.array([0, 0, 0, 8, 8, 5])  # a code only the prediction has counts, with IoU 0
    assert object_miou(label, pred) == pytest.approx((1 + 2 / 3 + 0) / 3)
    with pytest.raises(ValueError):
        object_miou(label, pred[:3])


def test_aggregate_averages_objects_then_categories():
    r = aggregate([("hammer", 1.0), ("hammer", 0.5), ("mug", 0.25), ("flashlight", 0.4)])
    assert r["per_category"] == {"hammer": 0.75, "mug": 0.25, "flashlight": 0.4}
    assert r["seen_avg"] == pytest.approx(0.5) and r["unseen_avg"] == pytest.approx(0.4)


def test_symmetric_miou_forgives_a_swap_of_interchangeable_parts_only():
    from ccfg.kg.ontology import default_ontology
    from ccfg.models.transfer.evaluate.metrics import swapped_codes, symmetric_miou

    pliers = default_ontology().categories["regular_pliers"]
    a, b = pliers.part("handle_a").touch_code, pliers.part("handle_b").touch_code
    assert swapped_codes("regular_pliers") == [(a, b)] and swapped_codes("hammer") == []
    label = np.array([0, 0, a, a, b, b])
    mirror = np.array([0, 0, b, b, a, a])
    assert object_miou(label, mirror) == pytest.approx(1 / 3)
    assert symmetric_miou(label, mirror, "regular_pliers") == pytest.approx(1.0)
    assert symmetric_miou(label, mirror, "hammer") == pytest.approx(1 / 3)  # no declared swap: as today
    wrong = np.array([a, a, 0, 0, b, b])
    assert symmetric_miou(label, wrong, "regular_pliers") == pytest.approx(object_miou(label, wrong))
