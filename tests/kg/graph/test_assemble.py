import itertools

import pytest

from ccfg.kg.graph.assemble import GraphSpec, build_graph, draw_graphs
from ccfg.kg.graph.attach import attach_to_graph
from ccfg.kg.graph.nodes import GraphNode, LinkSet, TrainingDataError, assert_seen_only
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.ontology import default_ontology

ONTO = default_ontology()


def node(i, category, split="train"):
    c = ONTO.categories[category]
    return GraphNode(i, f"{category}/{i:04d}", category, c.split, {k: c.group(k) for k in KINDS}, split)


@pytest.fixture
def nodes():
    cats = ["hammer", "axe", "wrench", "electric_shaver", "microphone", "mug", "teapot", "cup", "pen"]
    return [node(10 * j + i, c) for j, c in enumerate(cats) for i in range(3)]


@pytest.mark.parametrize("kinds", [(), ("shape",), ("layout", "grasp_type"), KINDS])
def test_edges_exactly_where_an_enabled_group_is_shared(nodes, kinds):
    g = build_graph(nodes, kinds)
    for a, b in itertools.combinations(nodes, 2):
        shared = tuple(k for k in kinds if a.groups[k] == b.groups[k])
        assert g.has_edge(a.object_id, b.object_id) == bool(shared)
        if shared:
            assert g.edges[a.object_id, b.object_id]["kinds"] == shared
            assert not g.edges[a.object_id, b.object_id]["link"]


def test_same_category_shares_all_kinds_and_example_pairs(nodes):
    g = build_graph(nodes, KINDS)
    assert g.edges[0, 1]["kinds"] == KINDS  # two hammers
    assert g.edges[0, 10]["kinds"] == KINDS  # hammer and axe: same shape, layout and grasp type
    assert g.edges[30, 40]["kinds"] == ("layout", "grasp_type")  # electric shaver and microphone
    assert not g.has_edge(0, 80)  # hammer and pen share nothing


def test_admin_links_add_edges_of_enabled_kinds_only(nodes):
    links = LinkSet()
    links.add_objects(0, 80, "shape")  # hammer/0000 - pen/0080
    links.add_categories("mug", "pen", "layout")
    g = build_graph(nodes, ("shape",), links)
    assert g.edges[0, 80] == {"kinds": ("shape",), "link": True}
    assert not g.has_edge(50, 80)  # the category link is of a disabled kind
    g = build_graph(nodes, KINDS, links)
    assert g.edges[50, 81]["kinds"] == ("layout",) and g.edges[50, 81]["link"]


def test_draw_graphs_is_seeded_and_without_repeats(nodes):
    spec = GraphSpec(n_graphs=5, n_nodes=10, seed=3)
    a, b = draw_graphs(nodes, spec), draw_graphs(nodes, spec)
    assert [[n.key for n in s] for s in a] == [[n.key for n in s] for s in b]
    assert all(len({n.key for n in s}) == 10 for s in a)
    assert draw_graphs(nodes, GraphSpec(1, 1000))[0] == nodes  # at most all nodes


def test_unseen_categories_and_test_objects_are_refused_as_training_data(nodes):
    assert_seen_only(nodes)
    with pytest.raises(TrainingDataError, match="flashlight"):
        assert_seen_only(nodes + [node(99, "flashlight")])
    with pytest.raises(TrainingDataError, match="test-split"):
        assert_seen_only(nodes + [node(98, "hammer", split="test")])


def test_attach_uses_the_group_index_and_enabled_kinds(nodes):
    g = build_graph(nodes, ("layout", "grasp_type"))
    flashlight = ONTO.categories["flashlight"]
    groups = {k: flashlight.group(k) for k in KINDS}
    nbs = {nb.node.category: nb.kinds for nb in attach_to_graph(g, groups)}
    assert nbs == {"electric_shaver": ("layout", "grasp_type"), "microphone": ("layout", "grasp_type")}
    assert all(nb.in_graph for nb in attach_to_graph(g, groups))
    assert attach_to_graph(build_graph(nodes, ()), groups) == []


def test_first_per_category_keeps_the_order_and_a_count_or_a_count_per_category(nodes):
    from ccfg.kg.graph.nodes import first_per_category

    two = first_per_category(nodes, 2)
    assert two == [n for n in nodes if n.object_id % 10 < 2] and len(two) == 18  # the first two of each, in order
    some = first_per_category(reversed(nodes), lambda c: 3 if c == "mug" else 1)
    assert [n.category for n in some].count("mug") == 3 and len(some) == 8 + 3
    assert some[0] is nodes[-1]
