"""Training graphs: random draws of known objects, an edge wherever two share a group of an enabled kind.

The paper trains on 90 graphs of 360 nodes, each node a training object drawn at random (without
replacement within a graph) from the 1096 training objects. Two nodes are joined when they share the
group of at least one enabled relation kind (same-category pairs share all three), or when an admin
linked them (object-object, or category-category for every pair of their objects) by an enabled kind.
The edge's ``kinds`` are the enabled kinds they share or were linked by; ``link`` marks an admin link.
"""

from __future__ import annotations

import itertools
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

    ``graph.graph`` holds ``kinds`` and the :func:`group_index` of its nodes.
    """
    kinds = tuple(k for k in KINDS if k in set(kinds))
    g = nx.Graph(kinds=kinds)
    by_id = {n.object_id: n for n in nodes}
    g.add_nodes_from((n.object_id, {"node": n}) for n in nodes)
    shared: dict[tuple[int, int], set[str]] = {}
    index = group_index(nodes, kinds)
    for kind in kinds:
        for members in index[kind].values():
            for a, b in itertools.combinations(sorted(members), 2):
                shared.setdefault((a, b), set()).add(kind)
    linked: dict[tuple[int, int], set[str]] = {}
    if links is not None:
        for (a, b), ks in links.objects.items():
            if a in by_id and b in by_id and ks & set(kinds):
                linked[(a, b)] = ks & set(kinds)
        if links.categories:
            by_cat: dict[str, list[int]] = {}
            for n in nodes:
                by_cat.setdefault(n.category, []).append(n.object_id)
            for (ca, cb), ks in links.categories.items():
                ks = ks & set(kinds)
                if not ks:
                    continue
                for a in by_cat.get(ca, []):
                    for b in by_cat.get(cb, []):
                        linked.setdefault((min(a, b), max(a, b)), set()).update(ks)
    for pair in set(shared) | set(linked):
        g.add_edge(*pair, kinds=tuple(k for k in kinds if k in shared.get(pair, set()) | linked.get(pair, set())),
                   link=pair in linked)
    g.graph["index"] = index
    return g
