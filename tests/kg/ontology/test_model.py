import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from ccfg.kg import ontology as ont
from ccfg.kg.ontology.doc import render_markdown

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def onto():
    return ont.load_ontology()


@pytest.fixture(scope="module")
def raw():
    return yaml.safe_load(ont.DATA_FILE.read_text())


def test_counts(onto):
    s = onto.summary()
    assert s["categories"] == 51
    assert s["groups"] == {"shape": 12, "layout": 17, "grasp_type": 9}
    assert (s["seen_categories"], s["unseen_categories"]) == (36, 15)


def test_check_passes(onto):
    assert ont.check(onto) == []


def test_paper_categories_and_split(onto):
    for name in ont.PAPER_CATEGORIES:
        assert name in onto.categories
    for name in ont.MUST_BE_UNSEEN:
        assert onto.categories[name].split == "unseen"
    for name in ont.MUST_BE_SEEN:
        assert onto.categories[name].split == "seen"


def test_paper_similarity_examples(onto):
    c = onto.categories
    assert c["hammer"].shape == c["axe"].shape == c["microphone"].shape
    assert len({c[n].layout for n in ("electric_shaver", "microphone", "electric_toothbrush", "flashlight")}) == 1
    assert c["detergent_bottle"].grasp_type == c["hammer"].grasp_type


def test_partitions(onto):
    for kind in ont.SIMILARITY_KINDS:
        members = [m for g in onto.groups[kind] for m in onto.members(kind, g)]
        assert sorted(members) == sorted(onto.categories), kind  # every category exactly once
        for g in onto.groups[kind]:
            ms = onto.members(kind, g)
            assert len(ms) >= 2 and any(onto.categories[m].seen for m in ms), (kind, g)


def test_grasp_types_are_the_grasp_type_groups(onto):
    assert set(onto.groups["grasp_type"]) == set(onto.grasp_types)
    assert {g.opposition for g in onto.grasp_types.values()} == {"palm", "pad", "side"}
    shaver = onto.grasp_types["electric_shaver"]
    assert [fg.fingers for fg in shaver.finger_groups] == [("thumb",), ("index", "middle", "ring", "little")]
    drill, pump = onto.grasp_types["drill"], onto.grasp_types["lotion_pump"]
    assert [fg.fingers for fg in drill.finger_groups] == [fg.fingers for fg in pump.finger_groups]


def test_functional_touch_codes(onto):
    from ccfg.kg.touch_code import from_parts
    c = onto.categories
    assert c["flashlight"].part("switch").touch_code == from_parts(["thumb.distal"])
    assert c["drill"].part("trigger").touch_code == from_parts(["index.distal"])
    assert c["trigger_sprayer"].part("trigger").touch_text == "000,100,000,000,000,0"
    assert c["mouse"].part("left_button").touch_code == from_parts(["index.distal"])
    assert c["knife"].part("bolster").required is False
    assert c["hammer"].part("head").touch_code == 0


def _broken(raw, mutate):
    data = copy.deepcopy(raw)
    mutate(data)
    return ont.check(ont.parse_ontology(data))


def test_check_names_violations(raw):
    def drop_drill(d):
        del d["categories"]["drill"]
    errors = _broken(raw, drop_drill)
    assert any("expected 51 categories" in e for e in errors)
    assert any("'drill' is missing" in e for e in errors)

    def seen_flashlight(d):
        d["categories"]["flashlight"]["split"] = "seen"
    assert any("'flashlight' must be unseen" in e for e in _broken(raw, seen_flashlight))

    def move_microphone(d):
        d["categories"]["microphone"]["layout"] = "top_actuator"
    assert any("paper example" in e and "layout" in e for e in _broken(raw, move_microphone))

    def lonely_group(d):
        d["categories"]["key"]["layout"] = "upright_body"
    errors = _broken(raw, lonely_group)
    assert any("'pinched_head' has 1 categories" in e for e in errors)


def test_malformed_data_is_a_clear_error(raw, tmp_path):
    data = copy.deepcopy(raw)
    data["categories"]["hammer"]["parts"][0]["touch"] = ["pinky"]
    with pytest.raises(ont.OntologyError, match="unknown hand part"):
        ont.parse_ontology(data)
    bad = tmp_path / "bad.yaml"
    bad.write_text("categories: [1, 2")
    with pytest.raises(ont.OntologyError, match="not valid YAML"):
        ont.load_ontology(bad)


def test_doc_is_up_to_date(onto):
    page = (ROOT / "docs" / "ontology.md").read_text()
    assert page == render_markdown(onto), "run `ccfg ontology doc` to regenerate docs/ontology.md"
    assert "022_windex_bottle.ply | trigger_sprayer" in page
    assert "entirely new category" in page


def test_unknown_keys_are_refused(raw):
    data = copy.deepcopy(raw)
    data["ycb"]["025_mug.ply"] = {"category": "mug", "note": "a", "b": None}
    with pytest.raises(ont.OntologyError, match="unknown keys"):
        ont.parse_ontology(data)


def test_every_category_has_a_mass_with_a_source(onto):
    assert set(onto.masses) == set(onto.categories)
    for name, m in onto.masses.items():
        assert 0 < m.kg[0] <= m.kg[1] <= 10 and m.model in ont.MASS_MODELS and m.source, name
    # log-linear in the range by size: the smallest gets the low end, the largest the high end
    lo, hi = onto.categories["hammer"].size_m
    assert onto.mass_of("hammer", lo)[0] == pytest.approx(onto.masses["hammer"].kg[0])
    assert onto.mass_of("hammer", 2 * hi)[0] == pytest.approx(onto.masses["hammer"].kg[1])
    mid = onto.mass_of("hammer", (lo + hi) / 2)[0]
    assert mid == pytest.approx(float(np.sqrt(np.prod(onto.masses["hammer"].kg))))
    assert onto.masses["electric_teapot"].model == "shell" and onto.masses["hammer"].parts == {"head": 0.7}
    assert onto.ycb["048_hammer.ply"]["mass_kg"] == pytest.approx(0.665)


def test_mass_violations_are_named(raw):
    def bad_masses(d):
        del d["masses"]["drill"]
        d["masses"]["hammer"]["parts"] = {"claw": 0.5}
        d["masses"]["mug"]["kg"] = [0.4, 0.1]
        d["masses"]["pen"]["model"] = "foam"
        d["masses"]["key"]["source"] = ""
    errors = _broken(raw, bad_masses)
    assert any("'drill' has no entry in masses" in e for e in errors)
    assert any("masses['hammer']: unknown parts ['claw']" in e for e in errors)
    assert any("masses['mug']: kg must satisfy" in e for e in errors)
    assert any("masses['pen']: model 'foam'" in e for e in errors)
    assert any("masses['key']: needs a source" in e for e in errors)
    data = copy.deepcopy(raw)
    data["masses"]["hammer"]["density"] = 7800
    with pytest.raises(ont.OntologyError, match="unknown keys"):
        ont.parse_ontology(data)
