"""Attach a query object to a training graph and to a bounded neighbourhood drawn from the store.

A query (an object nobody labelled) joins the graph as a node that *receives* messages: it is linked
to every graph node sharing one of its (given or predicted) groups of an enabled kind, found through
the graph's group index (dictionary look-ups, never a scan of the graph). :func:`store_neighbours`
adds at most ``m`` known objects per enabled kind from the store, through indexed look-ups by group:
first objects an admin linked to the query (or its category), then objects added after training
(any source but the catalog, newest first), then other catalog training objects not in the graph in
a seeded pseudo-random order. Known objects are those of the ``train`` split.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import networkx as nx
import sqlalchemy as sa
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.graph.nodes import GraphNode, LinkSet, category_groups
from ccfg.kg.graph.relations import KINDS

#: Multiplier of the seeded pseudo-random order (Knuth's multiplicative hash) and its modulus.
_HASH_MUL, _HASH_MOD = 2654435761, 1000003


@dataclass(frozen=True)
class Neighbour:
    """A known object a query receives messages from, and why.

    Attributes:
        node: the known object.
        kinds: enabled relation kinds it shares with the query (groups or admin link).
        link: whether an admin link joins them.
        in_graph: whether the node belongs to the training graph (else drawn from the store).
        similarity: the cosine of the two objects' ``z`` when the computed ``embedding`` relation (one of
            ``kinds``, never stored) joins them, else 0.
        weights: ``((kind, weight), ...)`` for kinds shared through a group the query is unsure of (its top two
            groups, weighted by probability); a kind not listed weighs 1.
    """

    node: GraphNode
    kinds: tuple[str, ...]
    link: bool
    in_graph: bool
    similarity: float = 0.0
    weights: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class StoreDraw:
    """What :func:`store_neighbours` draws from the store.

    Attributes:
        kinds: enabled relation kinds.
        m: objects per kind.
        exclude: object ids already attached (the graph's nodes): never returned.
        seed: seeds the order among catalog objects.
    """

    kinds: Sequence[str]
    m: int
    exclude: Collection[int] = ()
    seed: int = 0


def _shared(query_groups: Mapping[str, str | None], node_groups: Mapping[str, str], kinds: Sequence[str]) -> set[str]:
    return {k for k in kinds if query_groups.get(k) is not None and node_groups.get(k) == query_groups.get(k)}


def attach_to_graph(graph: nx.Graph, query_groups: Mapping[str, str | None], links: LinkSet | None = None,
                    query_category: str | None = None, query_object_id: int | None = None) -> list[Neighbour]:
    """Graph nodes the query is joined to (by shared groups of the graph's kinds, or admin links)."""
    kinds: tuple[str, ...] = graph.graph["kinds"]
    index = graph.graph["index"]
    shared: dict[int, set[str]] = {}
    for k in kinds:
        group = query_groups.get(k)
        if group is None:
            continue
        for oid in index[k].get(group, ()):
            shared.setdefault(oid, set()).add(k)
    linked: dict[int, set[str]] = {}
    if links is not None:
        if query_object_id is not None:
            for oid, ks in links.linked_objects(query_object_id).items():
                if oid in graph and ks & set(kinds):
                    linked[oid] = ks & set(kinds)
        if query_category is not None and links.categories:
            by_cat = graph.graph.setdefault("by_category", _by_category(graph))
            for cat, ks in links.linked_categories(query_category).items():
                for oid in by_cat.get(cat, ()):
                    if ks & set(kinds):
                        linked.setdefault(oid, set()).update(ks & set(kinds))
    out = []
    for oid in sorted(set(shared) | set(linked)):
        if oid == query_object_id:
            continue
        ks = shared.get(oid, set()) | linked.get(oid, set())
        out.append(Neighbour(graph.nodes[oid]["node"], tuple(k for k in kinds if k in ks), oid in linked, True))
    return out


def _by_category(graph: nx.Graph) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    for oid, data in graph.nodes(data=True):
        out.setdefault(data["node"].category, []).append(oid)
    return out


def store_neighbours(session: Session, query_groups: Mapping[str, str | None], draw: StoreDraw,
                     links: LinkSet | None = None, query_category: str | None = None,
                     query_object_id: int | None = None) -> list[Neighbour]:
    """At most ``draw.m`` known objects per enabled kind from the store (see the module docstring).

    Args:
        session: a store session.
        query_groups: the query's group per kind (``None`` for unknown).
        draw: the enabled kinds, objects per kind, the ids never returned and the order's seed.
        links: admin links (objects and categories linked to the query come first).
        query_category: the query's category, when known (for category links).
        query_object_id: the query's own id when it is a stored object (never returned).
    """
    m, exclude, seed = draw.m, draw.exclude, draw.seed
    kinds = tuple(k for k in KINDS if k in set(draw.kinds))
    if m <= 0 or not kinds:
        return []
    skip = set(exclude) | ({query_object_id} if query_object_id is not None else set())
    groups = category_groups(session)
    chosen: dict[int, tuple[set[str], bool]] = {}
    linked_obj = links.linked_objects(query_object_id) if links is not None and query_object_id is not None else {}
    linked_cat = links.linked_categories(query_category) if links is not None and query_category else {}
    for kind in kinds:
        picked: list[int] = []
        # 1. admin links of this kind, to the query itself or to its category
        ids = [oid for oid, ks in linked_obj.items() if kind in ks and oid not in skip]
        cats = [c for c, ks in linked_cat.items() if kind in ks]
        if cats:
            ids += _known_ids(session, sa.select(store.Category.id).where(store.Category.name.in_(cats)), m, seed,
                              skip)
        picked += list(dict.fromkeys(i for i in ids if i not in skip))[:m]
        for oid in picked:
            chosen.setdefault(oid, (set(), True))[0].add(kind)
        group = query_groups.get(kind)
        if group is None or len(picked) >= m:
            continue
        cats_q = (sa.select(store.Membership.category_id)
                  .join(store.SimilarityGroup, store.SimilarityGroup.id == store.Membership.group_id)
                  .where(store.Membership.kind == kind, store.SimilarityGroup.name == group))
        for oid in _known_ids(session, cats_q, m - len(picked), seed, skip | set(picked)):
            picked.append(oid)
            chosen.setdefault(oid, (set(), False))[0].add(kind)
            if len(picked) >= m:
                break
    if not chosen:
        return []
    rows = session.execute(
        sa.select(store.Object.id, store.Object.key, store.Category.name, store.Category.split,
                  store.Object.split, store.Object.source, store.Object.mesh_path)
        .join(store.Category, store.Category.id == store.Object.category_id)
        .where(store.Object.id.in_(list(chosen)))
    ).all()
    by_id = {r[0]: r for r in rows}
    out = []
    for oid in chosen:  # priority order: links, then added after training, then catalog
        _, key, cat, cat_split, split, source, mesh_path = by_id[oid]
        node = GraphNode(oid, key, cat, cat_split, groups.get(cat, {}), split, source, mesh_path)
        ks, link = chosen[oid]
        ks = ks | _shared(query_groups, node.groups, kinds)
        out.append(Neighbour(node, tuple(k for k in kinds if k in ks), link, False))
    return out


def known_ids_query(category_ids: Sequence[int], limit: int, seed: int, exclude: Collection[int] = ()
                    ) -> dict[str, sa.TextClause | sa.Select]:
    """The two store look-ups of :func:`_known_ids` (also for the query plans of ``ccfg bench scale``).

    ``newest``: per category, the newest ``limit`` known objects added after training (a backwards range
    scan of ``ix_objects_draw_newest`` that stops after ``limit`` rows), merged newest first; ``exclude``
    is applied to it by the caller. ``catalog``: the categories' catalog training objects not in ``exclude``,
    in the seeded order (``ix_objects_draw_source``: catalog rows only). Neither reads more rows than
    ``limit`` per category plus the catalog's, however large the store. The per-category part is plain
    SQL text: built as SQLAlchemy constructs, its ten-odd sub-queries cost more to compose than to run.
    """
    lim = max(int(limit), 0)
    cats = [int(c) for c in category_ids]
    out: dict[str, sa.TextClause | sa.Select] = {}
    if cats:
        parts = " UNION ALL ".join(
            f"SELECT id FROM (SELECT id FROM objects WHERE category_id = {c} AND split = 'train' "
            f"AND source != 'catalog' ORDER BY id DESC LIMIT {lim}) AS c{i}" for i, c in enumerate(cats))
        out["newest"] = sa.text(f"SELECT id FROM ({parts}) AS newest ORDER BY id DESC LIMIT {lim}")
    obj = store.Object
    # in 64-bit arithmetic: PostgreSQL's int4 overflows on id * 2654435761 (SQLite computes in 64 bits anyway)
    shuffle = (sa.cast(obj.id, sa.BigInteger) * sa.literal(_HASH_MUL, sa.BigInteger)
               + sa.literal(int(seed), sa.BigInteger)) % sa.literal(_HASH_MOD, sa.BigInteger)
    q = (sa.select(obj.id).where(obj.category_id.in_(cats), obj.split == "train", obj.source == "catalog")
         .order_by(shuffle, obj.id).limit(lim))
    out["catalog"] = q.where(obj.id.not_in(sorted(int(i) for i in exclude))) if exclude else q
    return out


def _known_ids(session: Session, category_ids: sa.Select, limit: int, seed: int,
               exclude: Collection[int] = ()) -> list[int]:
    """Ids of known (train-split) objects of the given categories, not in ``exclude``: added-after-training
    first (newest first), then catalog objects in a seeded pseudo-random order; at most ``limit``."""
    cats = list(session.scalars(category_ids))
    if not cats or limit <= 0:
        return []
    skip = set(exclude)
    ids: list[int] = []
    # excluded rows among the newest are rare (admin-linked objects): fetch past them only when they occur
    for fetch in dict.fromkeys((int(limit), int(limit) + len(skip))):
        rows = list(session.scalars(known_ids_query(cats, fetch, seed)["newest"]))
        ids = [i for i in rows if i not in skip][: int(limit)]
        if len(ids) >= limit or len(rows) < fetch:
            break
    if len(ids) < limit:
        ids += list(session.scalars(known_ids_query(cats, int(limit) - len(ids), seed, skip)["catalog"]))
    return ids[: int(limit)]
