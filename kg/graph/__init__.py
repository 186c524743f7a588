"""Knowledge graphs of objects for touch-code transfer, assembled with networkx.

:mod:`.relations` names the relation kinds and subsets (``S+L+G``) and the edge features,
:mod:`.nodes` loads known objects and admin links from the store (and refuses unseen categories in
training data), :mod:`.assemble` draws and wires the training graphs, :mod:`.attach` connects a query
object to a graph and to a bounded neighbourhood drawn from the store.
"""

from ccfg.kg.graph.assemble import GraphSpec, build_graph, draw_graphs, group_index
from ccfg.kg.graph.attach import Neighbour, attach_to_graph, store_neighbours
from ccfg.kg.graph.nodes import GraphNode, LinkSet, TrainingDataError, assert_seen_only, load_links, load_nodes
from ccfg.kg.graph.relations import EDGE_COLUMNS, EDGE_DIM, KINDS, edge_vector, parse_relations, relation_name

__all__ = [
    "EDGE_COLUMNS",
    "EDGE_DIM",
    "KINDS",
    "GraphNode",
    "GraphSpec",
    "LinkSet",
    "Neighbour",
    "TrainingDataError",
    "assert_seen_only",
    "attach_to_graph",
    "build_graph",
    "draw_graphs",
    "edge_vector",
    "group_index",
    "load_links",
    "load_nodes",
    "parse_relations",
    "relation_name",
    "store_neighbours",
]
