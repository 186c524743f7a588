"""Running the GAT at inference: a training graph's known nodes are computed once, queries only receive.

A query never sends messages (in training as at inference: hidden nodes are receivers), so the states
of a graph's known nodes do not depend on any query. :class:`GraphEngine` computes them once per graph
and checkpoint; answering a batch of queries then runs each layer for the new nodes alone: the known
objects drawn from the store for them (which receive from the graph by their own groups) and the
queries (which receive from their graph neighbours and their store neighbours). This is the same
function as a forward pass over the whole graph with the queries attached, at the cost of the queries'
neighbourhoods. Queries are independent, so many are answered in one batch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
import torch

from ccfg.kg.graph.attach import Neighbour, attach_to_graph
from ccfg.kg.graph.relations import EDGE_DIM, edge_vector
from ccfg.models.transfer.gat import TransferGAT

Embeddings = Mapping[int, tuple[torch.Tensor, torch.Tensor]]
_SELF = edge_vector((), False, True)


@dataclass
class GraphTensors:
    """A graph as tensors: node ``ids`` (row order), edges both ways plus self loops, edge features."""

    ids: list[int]
    row: dict[int, int]
    edge_index: torch.Tensor
    edge_attr: torch.Tensor


def graph_tensors(g: nx.Graph) -> GraphTensors:
    """:class:`GraphTensors` of a graph from :func:`ccfg.kg.graph.assemble.build_graph`."""
    ids = sorted(g.nodes)
    row = {oid: i for i, oid in enumerate(ids)}
    pairs = g.graph.get("pairs")
    if pairs is not None and len(pairs[0]) == g.number_of_edges():  # the arrays build_graph left
        kinds = g.graph["kinds"]
        lookup = np.full(max(ids) + 1, -1, dtype=np.int64)
        lookup[ids] = np.arange(len(ids))
        s, d = torch.from_numpy(lookup[pairs[0]]), torch.from_numpy(lookup[pairs[1]])
        mask = torch.from_numpy(np.asarray(pairs[2], dtype=np.int64))
        table = torch.tensor([edge_vector([k for b, k in enumerate(kinds) if m >> b & 1], lk)
                              for lk in (False, True) for m in range(1 << len(kinds))], dtype=torch.float32)
        k = mask + (1 << len(kinds)) * torch.from_numpy(np.asarray(pairs[3], dtype=np.int64))
    else:
        vectors: dict[tuple[tuple[str, ...], bool], int] = {}
        src, dst, kind = [], [], []
        for u, v, data in g.edges(data=True):
            key = (tuple(data["kinds"]), bool(data.get("link", False)))
            src.append(row[u])
            dst.append(row[v])
            kind.append(vectors.setdefault(key, len(vectors)))
        table = torch.tensor([edge_vector(*key) for key in vectors] or [_SELF], dtype=torch.float32)
        s, d, k = torch.tensor(src, dtype=torch.long), torch.tensor(dst, dtype=torch.long), torch.tensor(kind)
    table = table.view(-1, EDGE_DIM)
    n = len(ids)
    loop = torch.arange(n)
    edge_index = torch.stack([torch.cat([s, d, loop]), torch.cat([d, s, loop])])
    attr = torch.cat([table[k], table[k], torch.tensor([_SELF], dtype=torch.float32).expand(n, EDGE_DIM)])
    return GraphTensors(ids, row, edge_index, attr)


@dataclass
class Query:
    """A query node: its geometry feature and the known objects it receives from."""

    z: torch.Tensor
    neighbours: Sequence[Neighbour]


@dataclass
class QueryOutput:
    """The predicted ``z'`` and the last layer's attention on each neighbour (mean over heads), largest first;
    ``self_attention`` is the weight of the query's own self loop."""

    z_prime: torch.Tensor
    attention: list[tuple[Neighbour, float]]
    self_attention: float


class GraphEngine:
    """One training graph prepared for queries (see the module docstring).

    Args:
        gat: the trained GAT.
        graph: the graph (its nodes' objects must all be in ``embeddings``).
        embeddings: ``{object id: (z, z')}``.
    """

    def __init__(self, gat: TransferGAT, graph: nx.Graph, embeddings: Embeddings) -> None:
        self.gat, self.graph = gat, graph
        self.tensors = graph_tensors(graph)
        ids = self.tensors.ids
        z = torch.stack([embeddings[i][0] for i in ids])
        zp = torch.stack([embeddings[i][1] for i in ids])
        with torch.no_grad():
            x0 = gat.node_input(z, zp, torch.ones(len(ids)))
            _, self.states = gat(x0, self.tensors.edge_index, self.tensors.edge_attr)

    @torch.no_grad()
    def run(self, queries: Sequence[Query], embeddings: Embeddings) -> list[QueryOutput]:
        """Answer ``queries``; ``embeddings`` must hold every store-drawn neighbour's ``(z, z')``."""
        gat, n = self.gat, len(self.tensors.ids)
        extras: dict[int, Neighbour] = {}
        for q in queries:
            for nb in q.neighbours:
                if not nb.in_graph:
                    extras.setdefault(nb.node.object_id, nb)
        extra_ids = list(extras)
        e_pos = {oid: i for i, oid in enumerate(extra_ids)}
        m_e = len(extra_ids)
        src: list[int] = []
        dst: list[int] = []
        attr: list[list[float]] = []
        for i, oid in enumerate(extra_ids):  # store-drawn known objects receive from the graph by their groups
            for nb in attach_to_graph(self.graph, extras[oid].node.groups, query_object_id=oid):
                src.append(self.tensors.row[nb.node.object_id])
                dst.append(i)
                attr.append(edge_vector(nb.kinds, nb.link))
        edge_of: list[list[tuple[int, Neighbour]]] = []
        for qi, q in enumerate(queries):
            d = m_e + qi
            mine = []
            for nb in q.neighbours:
                oid = nb.node.object_id
                s = self.tensors.row[oid] if nb.in_graph else n + e_pos[oid]
                mine.append((len(src), nb))
                src.append(s)
                dst.append(d)
                attr.append(edge_vector(nb.kinds, nb.link))
            edge_of.append(mine)
        self_edge = []
        for d in range(m_e + len(queries)):
            self_edge.append(len(src))
            src.append(n + d)
            dst.append(d)
            attr.append(_SELF)
        ei = torch.tensor([src, dst], dtype=torch.long)
        ea = torch.tensor(attr, dtype=torch.float32).view(-1, EDGE_DIM)
        zq = torch.stack([q.z for q in queries]) if queries else torch.zeros(0, gat.config.z_dim)
        parts = [gat.node_input(zq, None, torch.zeros(len(queries)))]
        if m_e:
            ze = torch.stack([embeddings[i][0] for i in extra_ids])
            zpe = torch.stack([embeddings[i][1] for i in extra_ids])
            parts.insert(0, gat.node_input(ze, zpe, torch.ones(m_e)))
        new = torch.cat(parts)
        alpha = None
        for layer in range(gat.config.layers):
            last = layer == gat.config.layers - 1
            new, alpha = gat.layer(layer, torch.cat([self.states[layer], new]), new, ei, ea, attention=last)
        z_prime = gat.readout(new[m_e:], zq)
        assert alpha is not None
        w = alpha.mean(1)
        return [QueryOutput(z_prime[qi], sorted(((nb, float(w[e])) for e, nb in edge_of[qi]), key=lambda t: -t[1]),
                            float(w[self_edge[m_e + qi]])) for qi in range(len(queries))]


@torch.no_grad()
def run_full(gat: TransferGAT, z: torch.Tensor, z_prime: torch.Tensor | None, known: torch.Tensor,
             tensors: GraphTensors) -> torch.Tensor:
    """``z'`` of every node of a graph in one forward pass where every node sends (Ablation II, test graph)."""
    h, _ = gat(gat.node_input(z, z_prime, known), tensors.edge_index, tensors.edge_attr)
    return gat.readout(h, z)
