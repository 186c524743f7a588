import pytest

from ccfg.kg.graph.relations import (
    EDGE_COLUMNS,
    EDGE_DIM,
    KINDS,
    RelationError,
    edge_vector,
    parse_relations,
    relation_name,
)


@pytest.mark.parametrize("text, kinds", [
    ("No", ()), ("S", ("shape",)), ("L+G", ("layout", "grasp_type")), ("G+S", ("shape", "grasp_type")),
    ("S+L+G", KINDS), ("shape+layout", ("shape", "layout")),
])
def test_parse_and_name_round_trip(text, kinds):
    assert parse_relations(text) == kinds
    assert parse_relations(relation_name(kinds)) == kinds


def test_unknown_relation_is_a_user_error():
    with pytest.raises(RelationError, match="unknown relation 'X'"):
        parse_relations("S+X")


def test_edge_vector_has_a_column_per_kind_and_the_link_flag():
    assert EDGE_COLUMNS == (*KINDS, "link") and len(edge_vector(())) == EDGE_DIM
    assert edge_vector(("layout",), link=True) == [0.0, 1.0, 0.0, 1.0]
    assert edge_vector(("grasp_type", "shape")) == [1.0, 0.0, 1.0, 0.0]
