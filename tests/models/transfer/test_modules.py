import numpy as np
import pytest
import torch
from torch_geometric.data import Data

from ccfg.kg.graph.assemble import build_graph
from ccfg.kg.graph.attach import Neighbour, attach_to_graph
from ccfg.kg.graph.nodes import GraphNode
from ccfg.kg.graph.relations import EDGE_DIM, KINDS, edge_vector
from ccfg.kg.ontology import default_ontology
from ccfg.models.transfer.autoencoder import AEConfig, TouchAutoEncoder
from ccfg.models.transfer.classifiers import ClassifierConfig, GroupClassifier, group_names
from ccfg.models.transfer.engine import GraphEngine, Query
from ccfg.models.transfer.gat import CONV_EDGE_DIM, GATConfig, TransferGAT, conv_edge_attr, conv_edges
from ccfg.models.transfer.geometry.neighbours import PointIndex, build_index, fps_reorder
from ccfg.models.transfer.geometry.normalise import normalise
from ccfg.models.transfer.graph import graph_data, node_rows

ONTO = default_ontology()


def _batch(b=2, n=400):
    rng = np.random.default_rng(0)
    xs, ns, idx = [], [], []
    for i in range(b):
        c = normalise(rng.normal(size=(n, 3)) * [0.02, 0.03, 0.1 + 0.02 * i], None, "m")
        order = fps_reorder(torch.from_numpy(c.xyz))
        x, nn_ = torch.from_numpy(c.xyz)[order], torch.from_numpy(c.normals)[order]
        xs.append(x)
        ns.append(nn_)
        idx.append(build_index(x))
    return torch.stack(xs), torch.stack(ns), torch.zeros(b), PointIndex.stack(idx)


def test_autoencoder_shapes_and_split_decoder():
    torch.manual_seed(0)
    ae = TouchAutoEncoder(AEConfig(z_dim=32, code_points=100)).eval()
    xyz, nrm, size, index = _batch()
    z, feats = ae.encode_geometry(xyz, nrm, size, index)
    assert z.shape == (2, 32) and feats.shape == (2, 400, ae.config.point_dim)
    query = torch.tensor([[0, 5, 7], [1, 2, 3]])
    z_q, f_q = ae.encode_geometry(xyz, nrm, size, index, query)
    assert torch.allclose(z_q, z) and torch.allclose(f_q[1], feats[1, [1, 2, 3]], atol=1e-6)
    zp = ae.encode_codes(feats[:, :100], torch.randint(0, 2, (2, 100, 16)).float())
    assert zp.shape == (2, 32)
    logits = ae.decode(feats, zp)
    assert logits.shape == (2, 400, 16)
    assert torch.allclose(ae.decode_prepared(ae.prepare_points(feats), zp), logits)


def test_classifier_heads_on_both_backbones():
    xyz, nrm, size, index = _batch()
    for backbone in ("pointnet", "pointnet2"):
        out = GroupClassifier(ClassifierConfig(backbone=backbone)).eval()(xyz, nrm, size, index)
        assert {k: v.shape for k, v in out.items()} == {k: (2, len(group_names(k))) for k in KINDS}
    assert [len(group_names(k)) for k in KINDS] == [12, 17, 9]


def _node(i, category):
    c = ONTO.categories[category]
    return GraphNode(i, f"{category}/{i:04d}", category, c.split, {k: c.group(k) for k in KINDS})


@pytest.mark.parametrize("node_features", ["z+z'", "z"])
def test_engine_equals_a_forward_pass_over_the_graph_with_the_query_attached(node_features):
    torch.manual_seed(1)
    cats = ["hammer", "axe", "electric_shaver", "microphone", "mug"]
    nodes = [_node(10 * j + i, c) for j, c in enumerate(cats) for i in range(3)]
    extra = _node(99, "electric_shaver")  # a known object drawn from the store, not in the graph
    emb = {n.object_id: (torch.randn(16), torch.randn(16)) for n in nodes + [extra]}
    gat = TransferGAT(GATConfig(z_dim=16, hidden=32, heads=4, layers=2, node_features=node_features)).eval()
    g = build_graph(nodes, KINDS)
    groups = {k: ONTO.categories["flashlight"].group(k) for k in KINDS}
    nbs = attach_to_graph(g, groups) + [Neighbour(extra, ("layout", "grasp_type"), False, False)]
    zq = torch.randn(16)
    out = GraphEngine(gat, g, emb).run([Query(zq, nbs)], emb)[0]

    # the same by hand: graph + extra + query, the extra and the query receive only
    data = graph_data(g)
    row, n = node_rows(data), data.num_nodes
    src, dst, attr = data.edge_index[0].tolist(), data.edge_index[1].tolist(), data.edge_attr.tolist()
    for nb in attach_to_graph(g, extra.groups, query_object_id=extra.object_id):
        src.append(row[nb.node.object_id]); dst.append(n); attr.append(edge_vector(nb.kinds, nb.link))  # noqa: E702
    for nb in nbs:
        s = row[nb.node.object_id] if nb.in_graph else n
        src.append(s); dst.append(n + 1); attr.append(edge_vector(nb.kinds, nb.link))  # noqa: E702
    whole = Data(edge_index=torch.tensor([src, dst]), edge_attr=torch.tensor(attr).view(-1, EDGE_DIM), num_nodes=n + 2)
    z = torch.stack([emb[i][0] for i in row] + [emb[99][0], zq])
    zp = torch.stack([emb[i][1] for i in row] + [emb[99][1], torch.zeros(16)])
    known = torch.tensor([1.0] * (n + 1) + [0.0])
    h, _ = gat(gat.node_input(z, zp, known), whole)
    assert torch.allclose(out.z_prime, gat.readout(h[-1:], zq[None])[0], atol=1e-5)
    assert len(out.attention) == len(nbs) and abs(sum(w for _, w in out.attention) + out.self_attention - 1) < 1e-4


def test_graph_data_is_the_graph_both_ways_in_node_id_order():
    from ccfg.kg.graph.nodes import LinkSet

    cats = ["pen", "hammer", "mug", "electric_shaver"]
    nodes = [_node(10 * j + i, c) for j, c in enumerate(cats) for i in range(2)][::-1]  # added in falling id order
    links = LinkSet()
    links.add_objects(0, 10, "layout")
    g = build_graph(nodes, ("shape", "layout"), links)
    data = graph_data(g)
    ids = data.object_id.tolist()
    assert ids == sorted(g.nodes) and data.kinds == ("shape", "layout") and "pairs" not in g.graph
    e = g.number_of_edges()
    assert data.edge_index.shape == (2, 2 * e) and data.edge_attr.shape == (2 * e, EDGE_DIM)
    assert [(ids[a], ids[b]) for a, b in data.edge_index[:, :e].T.tolist()] == list(g.edges)  # networkx's order
    assert torch.equal(data.edge_index[:, e:], data.edge_index.flip(0)[:, :e])
    assert torch.equal(data.edge_attr[e:], data.edge_attr[:e])
    for (a, b), attr in zip(data.edge_index[:, :e].T.tolist(), data.edge_attr[:e].tolist()):
        assert attr == edge_vector(g.edges[ids[a], ids[b]]["kinds"], g.edges[ids[a], ids[b]]["link"])
    edges = {(ids[a], ids[b]): tuple(x) for (a, b), x in zip(data.edge_index.T.tolist(), data.edge_attr.tolist())}
    assert edges[1, 0] == (1.0, 1.0, 0.0, 0.0)  # two hammers: shape + layout (grasp type disabled)
    assert edges[0, 10] == edges[10, 0] == (0.0, 1.0, 0.0, 1.0)  # hammer - pen: layout by an admin link
    assert graph_data(build_graph(nodes[:1], KINDS)).edge_index.shape == (2, 0)


def test_the_gat_adds_flagged_self_loops_after_the_graph_edges():
    data = graph_data(build_graph([_node(i, "hammer") for i in range(3)], KINDS))
    ei, ea = conv_edges(data.edge_index, data.edge_attr, 3)
    e = data.edge_index.shape[1]
    assert torch.equal(ei[:, :e], data.edge_index) and ei[:, e:].tolist() == [[0, 1, 2], [0, 1, 2]]
    assert ea.shape == (e + 3, CONV_EDGE_DIM) and torch.equal(ea[:e, :EDGE_DIM], data.edge_attr)
    assert ea[:e, EDGE_DIM:].sum() == 0 and ea[e:].tolist() == [[0.0] * EDGE_DIM + [1.0, 0.0]] * 3
    ei, _ = conv_edges(data.edge_index, data.edge_attr, 2, src_offset=5)  # bipartite: targets 0, 1 are sources 5, 6
    assert ei[:, e:].tolist() == [[5, 6], [0, 1]]


def test_hidden_nodes_become_queries_in_gat_training():
    from ccfg.models.transfer.train.gat import attach_hidden

    nodes = [_node(10 * j + i, c) for j, c in enumerate(["hammer", "axe", "mug", "pen"]) for i in range(3)]
    g = build_graph(nodes, KINDS)
    data = graph_data(g)
    ids = data.object_id.tolist()
    groups = torch.tensor([[group_names(k).index(g.nodes[i]["node"].groups[k]) for k in KINDS] for i in ids])
    sizes = torch.tensor([len(group_names(k)) for k in KINDS])
    table = conv_edge_attr(torch.tensor([edge_vector([k for b, k in enumerate(KINDS) if m >> b & 1])
                                         for m in range(8)]))
    hidden = torch.zeros(len(ids), dtype=torch.bool)
    hidden[[0, 7]] = True
    gen = torch.Generator().manual_seed(0)
    edge_index, edge_attr = conv_edges(data.edge_index, data.edge_attr, len(ids))
    ei, ea = attach_hidden((edge_index, edge_attr), hidden, (groups, sizes), 0.0, table, gen)

    def edges(index, attr):
        return sorted(zip(index[0].tolist(), index[1].tolist(), map(tuple, attr.tolist())))

    original = [e for e in edges(edge_index, edge_attr) if not hidden[e[0]] or e[0] == e[1]]
    assert edges(ei, ea) == original  # without noise: the same edges, minus those hidden nodes sent
    ei, ea = attach_hidden((edge_index, edge_attr), hidden, (groups, sizes), 1.0, table, gen)
    into_hammer = {(s, tuple(a)) for s, d, a in edges(ei, ea) if d == 0 and s != 0}
    assert all(not hidden[s] for s, _ in into_hammer)
    assert all(a[:3] != (1.0, 1.0, 1.0) for _, a in into_hammer)  # every group is wrong now


def test_hidden_nodes_receive_from_their_nearest_known_nodes_by_the_embedding_relation():
    from ccfg.models.transfer.gat import EMBEDDING_COLUMN
    from ccfg.models.transfer.train.gat import attach_hidden

    nodes = [_node(10 * j + i, c) for j, c in enumerate(["hammer", "axe", "mug", "pen"]) for i in range(3)]
    data = graph_data(build_graph(nodes, KINDS))
    n = data.num_nodes
    groups = torch.zeros(n, 0, dtype=torch.long)  # no group relation: only the embedding joins
    table = conv_edge_attr(torch.tensor([edge_vector([])]))
    z = torch.randn(n, 8, generator=torch.Generator().manual_seed(3))
    hidden = torch.zeros(n, dtype=torch.bool)
    hidden[[0, 5]] = True
    ei, ea = attach_hidden(conv_edges(data.edge_index, data.edge_attr, n), hidden, (groups, torch.zeros(0)), 0.0,
                           table, torch.Generator().manual_seed(0), (z, 3))
    zn = torch.nn.functional.normalize(z, dim=-1)
    for h in (0, 5):
        into = {int(s): ea[e] for e, (s, d) in enumerate(ei.T.tolist()) if d == h and s != h}
        cos = (zn @ zn[h]).masked_fill(hidden, -2.0)
        assert set(into) == set(cos.topk(3).indices.tolist())  # its three nearest known nodes, no hidden one
        for s, attr in into.items():
            assert attr[:EDGE_DIM].sum() == 0 and abs(float(attr[EMBEDDING_COLUMN]) - max(float(cos[s]), 1e-3)) < 1e-6


def test_the_embedding_similarity_is_read_only_by_a_gat_with_the_relation():
    torch.manual_seed(2)
    nodes = [_node(10 * j + i, c) for j, c in enumerate(["hammer", "axe", "mug"]) for i in range(3)]
    emb = {nd.object_id: (torch.randn(16), torch.randn(16)) for nd in nodes}
    g = build_graph(nodes, KINDS)
    zq = torch.randn(16)

    def answer(gat, similarity):
        nbs = [Neighbour(nodes[0], ("shape", "embedding"), False, True, similarity),
               Neighbour(nodes[7], ("embedding",), False, True, similarity)]
        return GraphEngine(gat, g, emb).run([Query(zq, nbs)], emb)[0].z_prime

    with_relation = TransferGAT(GATConfig(z_dim=16, hidden=32, heads=4, embedding=2)).eval()
    without = TransferGAT(GATConfig(z_dim=16, hidden=32, heads=4)).eval()
    width = [m.convs[0].lin_edge.weight.shape[1] for m in (with_relation, without)]
    assert width == [CONV_EDGE_DIM, CONV_EDGE_DIM - 1]
    assert not torch.allclose(answer(with_relation, 0.9), answer(with_relation, 0.1))
    assert torch.equal(answer(without, 0.9), answer(without, 0.1))  # checkpoints from before it load as they were
