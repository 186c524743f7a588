"""The neighbours of a stored object in the knowledge graph: known objects it shares a group or a link with.

The same rule the touch-code transfer attaches objects by (``ccfg.kg.graph``): a *known* object
(``train`` split) is a neighbour for relation kind K when its category shares the object's group of
kind K, or when an admin link of kind K joins the two objects, or their two categories. Admin links
come first, then objects added after the catalog (uploads, imports), then catalog objects, by key.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import sqlalchemy as sa
from sqlalchemy.orm import Session

from ccfg.kg import store


@dataclass
class Neighbour:
    """A known object joined to the query object, by which kinds, and whether a link does it."""

    key: str
    category: str
    source: str
    kinds: set[str] = field(default_factory=set)
    link: bool = False


def neighbours(session: Session, key: str, kinds: Sequence[str] = store.SIMILARITY_KINDS) -> list[Neighbour] | None:
    """Every neighbour of the object ``key`` for the relation ``kinds`` (``None`` when there is no such object)."""
    row = session.execute(sa.select(store.Object.id, store.Object.category_id).where(store.Object.key == key)).first()
    if row is None:
        return None
    oid, cid = row
    kinds = [k for k in store.SIMILARITY_KINDS if k in set(kinds)]
    found: dict[int, tuple[set[str], bool]] = {}

    def add(ids: Sequence[int], kind: str, link: bool) -> None:
        for i in ids:
            if i == oid:
                continue
            ks, was = found.get(i, (set(), False))
            found[i] = (ks | {kind}, was or link)

    known = sa.select(store.Object.id).where(store.Object.split == "train")
    m, other = store.Membership, sa.orm.aliased(store.Membership)
    link = store.SimilarityLink
    for kind in kinds:
        cats = (sa.select(other.category_id).join(m, sa.and_(m.group_id == other.group_id, m.kind == other.kind))
                .where(m.category_id == cid, m.kind == kind))
        add(list(session.scalars(known.where(store.Object.category_id.in_(cats)))), kind, False)
        ends = session.execute(sa.select(link.object_a_id, link.object_b_id).where(
            link.kind == kind, sa.or_(link.object_a_id == oid, link.object_b_id == oid))).all()
        linked = [b if a == oid else a for a, b in ends]
        add(list(session.scalars(known.where(store.Object.id.in_(linked)))), kind, True)
        cat_ends = session.execute(sa.select(link.category_a_id, link.category_b_id).where(
            link.kind == kind, sa.or_(link.category_a_id == cid, link.category_b_id == cid))).all()
        linked_cats = [b if a == cid else a for a, b in cat_ends]
        add(list(session.scalars(known.where(store.Object.category_id.in_(linked_cats)))), kind, True)
    if not found:
        return []
    rows = session.execute(sa.select(store.Object.id, store.Object.key, store.Category.name, store.Object.source)
                           .join(store.Category).where(store.Object.id.in_(list(found)))).all()
    out = [Neighbour(k, c, src, found[i][0], found[i][1]) for i, k, c, src in rows]
    return sorted(out, key=lambda n: (not n.link, n.source == "catalog", n.key))
