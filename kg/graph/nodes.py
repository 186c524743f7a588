"""Known objects and admin links, read from the store, as graph nodes.

A :class:`GraphNode` is what the graph needs of a stored object: its id and key, its category and
that category's group of every similarity kind (from the store's memberships), its split and source.
Training data of every stage must hold seen categories only: :func:`assert_seen_only` raises
:class:`TrainingDataError` otherwise, and the trainers call it on everything they train on.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import sqlalchemy as sa
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.errors import CcfgError


class TrainingDataError(CcfgError, ValueError):
    """Training data that holds objects of an unseen category (or of the test split)."""


@dataclass(frozen=True)
class GraphNode:
    """A stored object as a node of a transfer graph.

    Attributes:
        object_id: ``objects.id``.
        key: the object key, e.g. ``hammer/0007``.
        category: category name.
        category_split: ``seen`` or ``unseen``.
        groups: ``{kind: group name}`` for shape, layout and grasp_type.
        split: the object's split (``train`` objects are the known ones).
        source: ``catalog``, ``import``, ``upload`` or ``scan``.
        mesh_path: its mesh file relative to ``$CCFG_HOME`` (``""``: not read), so that a reader can skip an
            object whose files are gone (:mod:`ccfg.models.transfer.files`).
    """

    object_id: int
    key: str
    category: str
    category_split: str
    groups: Mapping[str, str] = field(hash=False)
    split: str = "train"
    source: str = "catalog"
    mesh_path: str = ""


def category_groups(session: Session) -> dict[str, dict[str, str]]:
    """``{category: {kind: group}}`` from the store's memberships."""
    rows = session.execute(
        sa.select(store.Category.name, store.Membership.kind, store.SimilarityGroup.name)
        .join(store.Membership, store.Membership.category_id == store.Category.id)
        .join(store.SimilarityGroup, store.SimilarityGroup.id == store.Membership.group_id)
    ).all()
    out: dict[str, dict[str, str]] = {}
    for cat, kind, group in rows:
        out.setdefault(cat, {})[kind] = group
    return out


def load_nodes(session: Session, split: str | None = "train", sources: Sequence[str] | None = None,
               categories: Sequence[str] | None = None, keys: Sequence[str] | None = None,
               ids: Sequence[int] | None = None) -> list[GraphNode]:
    """Stored objects as nodes, in key order.

    Args:
        session: a store session.
        split: object split to keep (``None``: both).
        sources: object sources to keep (``None``: all).
        categories: category names to keep (``None``: all).
        keys: object keys to keep (``None``: all).
        ids: object ids to keep (``None``: all).
    """
    groups = category_groups(session)
    q = (sa.select(store.Object.id, store.Object.key, store.Category.name, store.Category.split,
                   store.Object.split, store.Object.source, store.Object.mesh_path)
         .join(store.Category, store.Category.id == store.Object.category_id).order_by(store.Object.key))
    if split is not None:
        q = q.where(store.Object.split == split)
    if sources is not None:
        q = q.where(store.Object.source.in_(list(sources)))
    if categories is not None:
        q = q.where(store.Category.name.in_(list(categories)))
    if keys is not None:
        q = q.where(store.Object.key.in_(list(keys)))
    if ids is not None:
        q = q.where(store.Object.id.in_(list(ids)))
    return [GraphNode(i, k, c, cs, groups.get(c, {}), sp, src, mesh)
            for i, k, c, cs, sp, src, mesh in session.execute(q)]


def first_per_category(nodes: Iterable[GraphNode], limit: int | Callable[[str], int]) -> list[GraphNode]:
    """The first ``limit`` nodes of each category, in the given order (``limit``: a count, or one per category)."""
    count: dict[str, int] = {}
    keep = []
    for n in nodes:
        cap = limit(n.category) if callable(limit) else limit
        if count.get(n.category, 0) < cap:
            count[n.category] = count.get(n.category, 0) + 1
            keep.append(n)
    return keep


def assert_seen_only(nodes: Iterable[GraphNode], what: str = "training data") -> None:
    """Raise :class:`TrainingDataError` if any node is of an unseen category or of the test split."""
    bad = sorted({n.category for n in nodes if n.category_split != "seen"})
    if bad:
        raise TrainingDataError(f"{what} holds objects of unseen categories: {', '.join(bad)}")
    test = sorted(n.key for n in nodes if n.split != "train")
    if test:
        raise TrainingDataError(f"{what} holds test-split objects: {', '.join(test[:3])}…")


@dataclass
class LinkSet:
    """Explicit admin similarity links: ``{(a, b): kinds}`` with ``a < b`` by object id or category name."""

    objects: dict[tuple[int, int], set[str]] = field(default_factory=dict)
    categories: dict[tuple[str, str], set[str]] = field(default_factory=dict)

    def add_objects(self, a: int, b: int, kind: str) -> None:
        self.objects.setdefault((min(a, b), max(a, b)), set()).add(kind)

    def add_categories(self, a: str, b: str, kind: str) -> None:
        self.categories.setdefault((min(a, b), max(a, b)), set()).add(kind)

    def between(self, a: GraphNode, b: GraphNode) -> set[str]:
        """Kinds an admin linked ``a`` and ``b`` by (directly or through their categories)."""
        out = set(self.objects.get((min(a.object_id, b.object_id), max(a.object_id, b.object_id)), ()))
        if a.category != b.category:
            out |= self.categories.get((min(a.category, b.category), max(a.category, b.category)), set())
        return out

    def linked_categories(self, category: str) -> dict[str, set[str]]:
        """``{other category: kinds}`` linked to ``category``."""
        out: dict[str, set[str]] = {}
        for (a, b), kinds in self.categories.items():
            if category in (a, b):
                out.setdefault(b if a == category else a, set()).update(kinds)
        return out

    def linked_objects(self, object_id: int) -> dict[int, set[str]]:
        """``{other object id: kinds}`` linked to ``object_id``."""
        out: dict[int, set[str]] = {}
        for (a, b), kinds in self.objects.items():
            if object_id in (a, b):
                out.setdefault(b if a == object_id else a, set()).update(kinds)
        return out


def load_links(session: Session) -> LinkSet:
    """Every admin link of the store."""
    cat = sa.orm.aliased(store.Category)
    cat_b = sa.orm.aliased(store.Category)
    links = LinkSet()
    for kind, a, b in session.execute(
        sa.select(store.SimilarityLink.kind, store.SimilarityLink.object_a_id, store.SimilarityLink.object_b_id)
        .where(store.SimilarityLink.object_a_id.is_not(None))
    ):
        assert a is not None and b is not None  # the one_pair check constraint
        links.add_objects(a, b, kind)
    for kind, cat_a_name, cat_b_name in session.execute(
        sa.select(store.SimilarityLink.kind, cat.name, cat_b.name)
        .join(cat, cat.id == store.SimilarityLink.category_a_id)
        .join(cat_b, cat_b.id == store.SimilarityLink.category_b_id)
    ):
        links.add_categories(cat_a_name, cat_b_name, kind)
    return links
