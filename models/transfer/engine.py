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
import torch
from torch_geometric.data import Data

from ccfg.kg.graph.attach import Neighbour, attach_to_graph
from ccfg.kg.graph.relations import EDGE_DIM, edge_vector
from ccfg.models.transfer.gat import EMBEDDING_COLUMN, TransferGAT, conv_edges
from ccfg.models.transfer.graph import graph_data, node_rows

Embeddings = Mapping[int, tuple[torch.Tensor, torch.Tensor]]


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
        self.data = graph_data(graph)
        self.row = node_rows(self.data)
        ids = list(self.row)
        z = torch.stack([embeddings[i][0] for i in ids])
        zp = torch.stack([embeddings[i][1] for i in ids])
        with torch.no_grad():
            x0 = gat.node_input(z, zp, torch.ones(len(ids)))
            _, self.states = gat(x0, self.data)

    @torch.no_grad()
    def run(self, queries: Sequence[Query], embeddings: Embeddings) -> list[QueryOutput]:
        """Answer ``queries``; ``embeddings`` must hold every store-drawn neighbour's ``(z, z')``."""
        gat, n = self.gat, len(self.row)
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
        sim: list[float] = []
        for i, oid in enumerate(extra_ids):  # store-drawn known objects receive from the graph by their groups
            for nb in attach_to_graph(self.graph, extras[oid].node.groups, query_object_id=oid):
                src.append(self.row[nb.node.object_id])
                dst.append(i)
                attr.append(edge_vector(nb.kinds, nb.link))
                sim.append(0.0)
        edge_of: list[list[tuple[int, Neighbour]]] = []
        for qi, q in enumerate(queries):
            d = m_e + qi
            mine = []
            for nb in q.neighbours:
                oid = nb.node.object_id
                s = self.row[oid] if nb.in_graph else n + e_pos[oid]
                mine.append((len(src), nb))
                src.append(s)
                dst.append(d)
                attr.append(edge_vector(nb.kinds, nb.link, dict(nb.weights)))
                sim.append(nb.similarity)
            edge_of.append(mine)
        n_edges = len(src)  # then each new node's self loop, in node order
        ei, ea = conv_edges(torch.tensor([src, dst], dtype=torch.long).view(2, -1),
                            torch.tensor(attr, dtype=torch.float32).view(-1, EDGE_DIM), m_e + len(queries), n)
        ea[:n_edges, EMBEDDING_COLUMN] = torch.tensor(sim, dtype=torch.float32)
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
                            float(w[n_edges + m_e + qi])) for qi in range(len(queries))]


@torch.no_grad()
def run_full(gat: TransferGAT, z: torch.Tensor, z_prime: torch.Tensor | None, known: torch.Tensor,
             data: Data) -> torch.Tensor:
    """``z'`` of every node of a graph in one forward pass where every node sends (Ablation II, test graph);
    rows of ``z``, ``z_prime`` and ``known`` as ``data.object_id``."""
    h, _ = gat(gat.node_input(z, z_prime, known), data)
    return gat.readout(h, z)
