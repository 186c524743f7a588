"""Relation kinds, relation subsets and the edge feature vector of the transfer graphs.

A relation subset is written as in the paper's Table 1: ``No`` (no relation), ``S``, ``L``, ``G``
or any ``+``-joined combination (``S+L+G``), S = shape, L = layout, G = grasp type. An edge carries
:data:`EDGE_DIM` features: one bit per kind the two objects share (of the enabled kinds), a bit for an
explicit admin link, and a bit marking a node's self-loop.
"""

from __future__ import annotations

from collections.abc import Iterable

from ccfg.kg.errors import CcfgError

#: The three similarity kinds, in edge-feature order.
KINDS: tuple[str, ...] = ("shape", "layout", "grasp_type")
ABBREVIATIONS: dict[str, str] = {"S": "shape", "L": "layout", "G": "grasp_type"}
LINK_BIT = len(KINDS)
SELF_BIT = LINK_BIT + 1
EDGE_DIM = SELF_BIT + 1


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


def edge_vector(kinds: Iterable[str], link: bool = False, self_loop: bool = False) -> list[float]:
    """The :data:`EDGE_DIM` edge features of an edge sharing ``kinds``."""
    ks = set(kinds)
    return [1.0 if k in ks else 0.0 for k in KINDS] + [float(bool(link)), float(bool(self_loop))]
