"""The knowledge graph as the GAT reads it: one PyG ``Data`` per assembled networkx graph.

:func:`graph_data` is the one conversion from a graph of :func:`ccfg.kg.graph.assemble.build_graph`
(built again on every knowledge-graph version change). It keeps PyG's conventions
(``torch_geometric.utils.from_networkx``: an undirected edge is stored both ways, the edge features are
stacked into ``edge_attr``), but reads networkx's adjacency dictionaries in C-level passes instead of
copying the graph to a directed one and filling ``edge_index`` element by element as ``from_networkx``
does. Measured on an AMD EPYC VM (2 shared cores, one torch thread), with the GAT's
:func:`~ccfg.models.transfer.gat.conv_edges`: a served training graph (360 nodes, 14 k edges) converts in
5 ms, the whole 1768-object catalog (344 k edges) in 120 ms. The arrays ``build_graph`` used to leave
beside the graph took 1.3 / 31 ms, the old edge-by-edge fallback ~14 / ~900 ms, ``from_networkx`` 0.5 s
for 22 k edges without features; ``build_graph`` itself takes 35-65 ms / 0.9-1.1 s.
"""

from __future__ import annotations

from itertools import chain, compress
from operator import itemgetter

import networkx as nx
import numpy as np
import torch
from torch_geometric.data import Data

from ccfg.kg.graph.relations import EDGE_DIM, KINDS, edge_vector


class _Codes(dict[tuple[str, ...], int]):
    """``{kinds: code}``, a new code for every new tuple of kinds."""

    def __missing__(self, key: tuple[str, ...]) -> int:
        self[key] = len(self)
        return self[key]


def _rows(ids: np.ndarray, of: np.ndarray) -> np.ndarray:
    """Rows in sorted ``ids`` of the ids ``of`` (a look-up table when ids are small, as object ids are)."""
    if len(ids) and 0 <= ids[0] and ids[-1] < 16 * len(ids) + 65536:
        lookup = np.empty(int(ids[-1]) + 1, dtype=np.int64)
        lookup[ids] = np.arange(len(ids))
        return lookup[of]
    return np.searchsorted(ids, of)


def graph_data(g: nx.Graph) -> Data:
    """The PyG ``Data`` of ``g`` (nodes: object ids; edges: ``kinds`` tuple and ``link`` flag).

    Returns:
        ``Data`` with ``object_id`` (N,): the nodes in ascending object id, the row order of every node
        tensor; ``edge_index`` (2, 2E): each edge of ``g`` in networkx's order (``g.edges``) as ``u -> v``,
        ``u`` the end added first, then all of them ``v -> u``; no self loops (the GAT adds its own);
        ``edge_attr`` (2E, :data:`~ccfg.kg.graph.relations.EDGE_DIM`): one column per relation kind and the
        admin-link flag (:func:`~ccfg.kg.graph.relations.edge_vector`); ``kinds``: the graph's enabled kinds.
    """
    if nx.number_of_selfloops(g):
        raise ValueError("a knowledge graph has no self loops")
    ids = np.array(sorted(g.nodes), dtype=np.int64)
    n = len(ids)
    adj = g._adj  # dict of dicts: read in C-level passes (the public views iterate in Python)
    deg = np.fromiter(map(len, adj.values()), dtype=np.int64, count=n)
    m = int(deg.sum())
    nbr = _rows(ids, np.fromiter(chain.from_iterable(adj.values()), dtype=np.int64, count=m))
    row = _rows(ids, np.fromiter(adj, dtype=np.int64, count=n))
    src = np.repeat(row, deg)
    rank = np.empty(n, dtype=np.int64)
    rank[row] = np.arange(n)  # the order nodes were added in
    first = rank[nbr] > rank[src]  # each edge once, from the end added first: networkx's g.edges order
    e = int(first.sum())
    attrs = list(compress(chain.from_iterable(map(dict.values, adj.values())), first.tolist()))
    kinds = _Codes()
    code = np.fromiter(map(kinds.__getitem__, map(itemgetter("kinds"), attrs)), dtype=np.int64, count=e)
    link = np.fromiter(map(itemgetter("link"), attrs), dtype=bool, count=e)
    table = torch.tensor([edge_vector(ks, lk) for lk in (False, True) for ks in kinds], dtype=torch.float32)
    k = torch.from_numpy(code + len(kinds) * link)
    s, d = torch.from_numpy(src[first]), torch.from_numpy(nbr[first])
    table = table.view(-1, EDGE_DIM)
    return Data(edge_index=torch.stack([torch.cat([s, d]), torch.cat([d, s])]), edge_attr=table[torch.cat([k, k])],
                num_nodes=n, object_id=torch.from_numpy(ids), kinds=tuple(g.graph.get("kinds", KINDS)))


def node_rows(data: Data) -> dict[int, int]:
    """``{object id: row}`` of a :func:`graph_data` graph."""
    return {oid: i for i, oid in enumerate(data.object_id.tolist())}
