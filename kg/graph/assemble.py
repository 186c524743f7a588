"""Training graphs: random draws of known objects, an edge wherever two share a group of an enabled kind.

The paper trains on 90 graphs of 360 nodes, each node a training object drawn at random (without
replacement within a graph) from the 1096 training objects. Two nodes are joined when they share the
group of at least one enabled relation kind (same-category pairs share all three), or when an admin
linked them (object-object, or category-category for every pair of their objects) by an enabled kind.
The edge's ``kinds`` are the enabled kinds they share or were linked by; ``link`` marks an admin link.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from ccfg.kg.graph.nodes import GraphNode, LinkSet
from ccfg.kg.graph.relations import KINDS

#: ``{kind: {group: [object ids]}}``: how a query finds its neighbours without scanning the graph.
GroupIndex = dict[str, dict[str, list[int]]]


@dataclass(frozen=True)
class GraphSpec:
    """How training graphs are drawn: ``n_graphs`` graphs of ``n_nodes`` nodes, seeded."""

    n_graphs: int = 90
    n_nodes: int = 360
    seed: int = 0


def draw_graphs(nodes: Sequence[GraphNode], spec: GraphSpec = GraphSpec()) -> list[list[GraphNode]]:
    """``spec.n_graphs`` random node sets of ``min(spec.n_nodes, len(nodes))`` nodes each."""
    if not nodes:
        raise ValueError("no nodes to draw graphs from")
    rng = np.random.default_rng(spec.seed)
    n = min(spec.n_nodes, len(nodes))
    return [[nodes[i] for i in sorted(rng.choice(len(nodes), size=n, replace=False))] for _ in range(spec.n_graphs)]


def group_index(nodes: Iterable[GraphNode], kinds: Sequence[str] = KINDS) -> GroupIndex:
    """``{kind: {group: [object ids]}}`` over ``nodes`` for the enabled ``kinds``."""
    index: GroupIndex = {k: {} for k in kinds}
    for n in nodes:
        for k in kinds:
            index[k].setdefault(n.groups[k], []).append(n.object_id)
    return index


def build_graph(nodes: Sequence[GraphNode], kinds: Sequence[str], links: LinkSet | None = None) -> nx.Graph:
    """The graph over ``nodes`` for relation ``kinds`` (node key: object id; attribute ``node``).

    ``graph.graph`` holds ``kinds`` and the :func:`group_index` of its nodes; every edge ``kinds`` and
    ``link``, added in node order (``u`` before ``v`` in ``nodes``). Shared groups are compared for all pairs
    at once (one boolean matrix per kind). The GAT reads the graph through one conversion to a PyG ``Data``
    (:func:`ccfg.models.transfer.graph.graph_data`).
    """
    kinds = tuple(k for k in KINDS if k in set(kinds))
    g = nx.Graph(kinds=kinds)
    g.add_nodes_from((n.object_id, {"node": n}) for n in nodes)
    g.graph["index"] = group_index(nodes, kinds)
    n = len(nodes)
    if n < 2:
        return g
    ids = np.array([x.object_id for x in nodes])
    bits = np.zeros((n, n), dtype=np.int64)
    for b, k in enumerate(kinds):
        _, group = np.unique([x.groups[k] for x in nodes], return_inverse=True)
        bits |= (group[:, None] == group[None, :]).astype(np.int64) << b
    link = np.zeros((n, n), dtype=bool)
    if links is not None and (links.objects or links.categories):
        row = {oid: i for i, oid in enumerate(ids.tolist())}
        bit_of = {k: 1 << b for b, k in enumerate(kinds)}
        for (a, c), ks in links.objects.items():
            kb = sum(bit_of[k] for k in ks if k in bit_of)
            if a in row and c in row and kb:
                i, j = row[a], row[c]
                bits[i, j] |= kb
                bits[j, i] |= kb
                link[i, j] = link[j, i] = True
        cats = np.array([x.category for x in nodes])
        for (ca, cb), ks in links.categories.items():
            kb = sum(bit_of[k] for k in ks if k in bit_of)
            if not kb:
                continue
            pair = (cats[:, None] == ca) & (cats[None, :] == cb)
            pair |= pair.T
            bits[pair] |= kb
            link |= pair
    iu, ju = np.triu_indices(n, 1)
    keep = (bits[iu, ju] > 0) | link[iu, ju]
    names = {m: tuple(k for b, k in enumerate(kinds) if m >> b & 1) for m in range(1 << len(kinds))}
    g.add_edges_from((int(ids[i]), int(ids[j]), {"kinds": names[int(bits[i, j])], "link": bool(link[i, j])})
                     for i, j in zip(iu[keep], ju[keep]))
    return g
