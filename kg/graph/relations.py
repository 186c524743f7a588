"""Relation kinds, relation subsets and the edge feature vector of the transfer graphs.

A relation subset is written as in the paper's Table 1: ``No`` (no relation), ``S``, ``L``, ``G``
or any ``+``-joined combination (``S+L+G``), S = shape, L = layout, G = grasp type. An edge carries
:data:`EDGE_DIM` features, named by :data:`EDGE_COLUMNS`: one column per kind of :data:`KINDS` (1 where
the two objects share that kind's group and the kind is enabled, or an admin linked them by it) and an
admin-link flag. A new kind or an edge weight is one more column here; self loops are the GAT's
(:mod:`ccfg.models.transfer.gat`), not the graph's.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from ccfg.kg.errors import CcfgError

#: The three similarity kinds, in edge-feature order.
KINDS: tuple[str, ...] = ("shape", "layout", "grasp_type")
ABBREVIATIONS: dict[str, str] = {"S": "shape", "L": "layout", "G": "grasp_type"}
#: Edge feature columns: the kinds, then the admin-link flag.
EDGE_COLUMNS: tuple[str, ...] = (*KINDS, "link")
LINK_COLUMN = EDGE_COLUMNS.index("link")
EDGE_DIM = len(EDGE_COLUMNS)


class RelationError(CcfgError, ValueError):
    """A relation subset that cannot be parsed."""


def parse_relations(text: str) -> tuple[str, ...]:
    """``"S+L"`` -> ``("shape", "layout")``; ``"No"`` -> ``()``. Kinds come back in :data:`KINDS` order."""
    t = text.strip()
    if t.lower() in ("no", "none", ""):
        return ()
    names = set()
    for part in t.split("+"):
        p = part.strip()
        kind = ABBREVIATIONS.get(p.upper(), p.lower())
        if kind not in KINDS:
            raise RelationError(f"unknown relation {part!r} in {text!r}: use S, L, G joined by '+', or 'No'")
        names.add(kind)
    return tuple(k for k in KINDS if k in names)


def relation_name(kinds: Iterable[str]) -> str:
    """Inverse of :func:`parse_relations`: ``("shape", "grasp_type")`` -> ``"S+G"``."""
    ks = set(kinds)
    unknown = ks - set(KINDS)
    if unknown:
        raise RelationError(f"unknown relation kind(s) {sorted(unknown)}")
    short = [a for a, k in ABBREVIATIONS.items() if k in ks]
    return "+".join(short) if short else "No"


def edge_vector(kinds: Iterable[str], link: bool = False, weights: Mapping[str, float] | None = None) -> list[float]:
    """The :data:`EDGE_DIM` edge features of an edge sharing ``kinds`` (admin-linked if ``link``); a kind in
    ``weights`` carries that weight instead of 1 (a query's second-likeliest group, weighted by probability)."""
    ks, w = set(kinds), weights or {}
    return [float(w.get(k, 1.0)) if k in ks else 0.0 for k in KINDS] + [float(bool(link))]
