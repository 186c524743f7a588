"""The grasp ontology: categories, parts with touch codes, grasp types and similarity groups.

The reviewed data lives in ``kg/ontology/ontology.yaml``; :func:`load_ontology` parses it into frozen
dataclasses and :func:`check` validates every rule of the design (counts, partitions, split, the
paper's named categories and similarity examples).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from ccfg.kg import touch_code as tc
from ccfg.kg.errors import CcfgError

__all__ = [
    "DATA_FILE",
    "SIMILARITY_KINDS",
    "EXPECTED_COUNTS",
    "OPPOSITIONS",
    "PAPER_CATEGORIES",
    "MUST_BE_UNSEEN",
    "MUST_BE_SEEN",
    "PAPER_EXAMPLES",
    "OntologyError",
    "PartTemplate",
    "FingerGroup",
    "GraspType",
    "Category",
    "MassSpec",
    "MASS_MODELS",
    "Ontology",
    "parse_ontology",
    "load_ontology",
    "default_ontology",
    "check",
]

DATA_FILE = Path(__file__).with_name("ontology.yaml")
SIMILARITY_KINDS: tuple[str, ...] = ("shape", "layout", "grasp_type")
EXPECTED_COUNTS = {"categories": 51, "shape": 12, "layout": 17, "grasp_type": 9, "seen": 36, "unseen": 15}
OPPOSITIONS = ("palm", "pad", "side")
#: How a category's mass is spread: over the volume (``solid``) or over the surface (``shell``).
MASS_MODELS = ("solid", "shell")
PAPER_CATEGORIES = (
    "hammer", "pan", "gun", "mug", "flashlight", "scratcher", "electric_teapot", "trigger_sprayer",
    "spatula", "paint_roller", "bottle", "knife", "mouse", "drill", "microphone", "electric_shaver",
    "electric_toothbrush", "axe", "detergent_bottle", "lotion_pump", "self_opening_pliers",
    "regular_pliers",
)
MUST_BE_UNSEEN = ("flashlight", "scratcher", "electric_teapot", "trigger_sprayer", "spatula", "paint_roller", "drill")
MUST_BE_SEEN = ("hammer", "pan", "gun", "mug", "bottle", "knife", "mouse")
#: The paper's similarity examples: (kind, categories that must share a group).
PAPER_EXAMPLES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("shape", ("hammer", "axe")),
    ("shape", ("hammer", "microphone")),
    ("layout", ("electric_shaver", "microphone", "electric_toothbrush", "flashlight")),
    ("grasp_type", ("detergent_bottle", "hammer")),
)


class OntologyError(CcfgError, ValueError):
    """Raised when the ontology data cannot be parsed."""


@dataclass(frozen=True)
class PartTemplate:
    """A part every (or, if optional, some) object of a category has."""

    name: str
    touch_code: int
    required: bool = True

    @property
    def touch_text(self) -> str:
        return tc.to_text(self.touch_code)


@dataclass(frozen=True)
class FingerGroup:
    fingers: tuple[str, ...]
    action: str


@dataclass(frozen=True)
class GraspType:
    """A functional grasp type, named after a representative object."""

    name: str
    opposition: str
    summary: str
    finger_groups: tuple[FingerGroup, ...]


@dataclass(frozen=True)
class Category:
    name: str
    parent: str
    split: str
    grasp_type: str
    shape: str
    layout: str
    size_m: tuple[float, float]
    parts: tuple[PartTemplate, ...]
    #: Pairs of parts a user could swap without the grasp being wrong (pliers' two handles): a prediction
    #: that swaps their codes is a mirror choice, which ``symmetric`` mIoU forgives.
    interchangeable: tuple[tuple[str, str], ...] = ()

    @property
    def seen(self) -> bool:
        return self.split == "seen"

    def group(self, kind: str) -> str:
        """The category's group of similarity ``kind`` (shape, layout or grasp_type)."""
        return {"shape": self.shape, "layout": self.layout, "grasp_type": self.grasp_type}[kind]

    def part(self, name: str) -> PartTemplate:
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"category {self.name!r} has no part {name!r}")

    @property
    def part_names(self) -> list[str]:
        return [p.name for p in self.parts]


@dataclass(frozen=True)
class MassSpec:
    """A category's typical mass (the ontology's ``masses`` section).

    Attributes:
        kg: ``(low, high)`` mass range (kg), low for the smallest ``size_m``, high for the largest.
        model: ``"solid"`` (uniform over the volume) or ``"shell"`` (hollow, thin-walled: the mass on
            the surface).
        parts: mass fractions of heavy parts (e.g. a hammer's steel head), the rest over the others.
        source: where the range comes from.
    """

    kg: tuple[float, float]
    model: str
    parts: dict[str, float]
    source: str

    def mass_for(self, size_m: tuple[float, float], extent_m: float) -> float:
        """The mass (kg) of an object whose longest extent is ``extent_m``: log-linear in the range by
        where the extent falls in ``size_m`` (clipped to the range)."""
        lo, hi = size_m
        t = min(1.0, max(0.0, (extent_m - lo) / (hi - lo)))
        return float(self.kg[0] * (self.kg[1] / self.kg[0]) ** t)


@dataclass(frozen=True)
class Ontology:
    version: int
    categories: dict[str, Category]
    grasp_types: dict[str, GraspType]
    groups: dict[str, dict[str, str]]  # kind -> group name -> description
    parents: dict[str, str]
    ycb: dict[str, dict[str, Any]] = field(default_factory=dict)
    masses: dict[str, MassSpec] = field(default_factory=dict)

    def mass_of(self, category: str, extent_m: float) -> tuple[float, MassSpec]:
        """``(kg, spec)`` of an object of ``category`` whose longest extent is ``extent_m``."""
        spec = self.masses[category]
        return spec.mass_for(self.categories[category].size_m, extent_m), spec

    def members(self, kind: str, group: str) -> list[str]:
        """Categories in ``group`` of similarity ``kind``, in data-file order."""
        return [c.name for c in self.categories.values() if c.group(kind) == group]

    def summary(self) -> dict[str, Any]:
        seen = sum(c.seen for c in self.categories.values())
        return {
            "categories": len(self.categories),
            "groups": {k: len(self.groups[k]) for k in SIMILARITY_KINDS},
            "seen_categories": seen,
            "unseen_categories": len(self.categories) - seen,
            "grasp_types": list(self.grasp_types),
            "version": self.version,
        }


def _expand_touch(names: list[str], aliases: dict[str, list[str]]) -> int:
    out: list[str] = []
    for n in names:
        out.extend(aliases.get(n, [n]))
    return tc.from_parts(out)


_ALLOWED_KEYS = {
    "finger group": {"fingers", "action"},
    "part": {"name", "touch", "required"},
    "ycb entry": {"category", "note", "mass_kg"},
    "mass entry": {"kg", "model", "parts", "source"},
}


def _check_keys(what: str, entry: dict[str, Any]) -> None:
    extra = set(entry) - _ALLOWED_KEYS[what]
    if extra:  # e.g. an unquoted comma in a flow mapping
        raise ValueError(f"{what} {entry} has unknown keys {sorted(extra)} (quote text that holds commas)")


def parse_ontology(raw: dict[str, Any]) -> Ontology:
    """Build an :class:`Ontology` from the parsed YAML mapping (raises :class:`OntologyError`)."""
    try:
        for g in raw["grasp_types"].values():
            for fg in g["finger_groups"]:
                _check_keys("finger group", fg)
        for c in raw["categories"].values():
            for p in c["parts"]:
                _check_keys("part", p)
        for entry in raw.get("ycb", {}).values():
            _check_keys("ycb entry", entry)
        for entry in raw.get("masses", {}).values():
            _check_keys("mass entry", entry)
        aliases = raw.get("touch_aliases", {})
        grasp_types = {
            name: GraspType(
                name=name,
                opposition=g["opposition"],
                summary=g["summary"],
                finger_groups=tuple(FingerGroup(tuple(fg["fingers"]), fg["action"]) for fg in g["finger_groups"]),
            )
            for name, g in raw["grasp_types"].items()
        }
        categories = {}
        for name, c in raw["categories"].items():
            parts = tuple(
                PartTemplate(p["name"], _expand_touch(p.get("touch", []), aliases), bool(p.get("required", True)))
                for p in c["parts"]
            )
            lo, hi = c["size_m"]
            categories[name] = Category(
                name=name, parent=c["parent"], split=c["split"], grasp_type=c["grasp_type"],
                shape=c["shape"], layout=c["layout"], size_m=(float(lo), float(hi)), parts=parts,
                interchangeable=tuple((str(a), str(b)) for a, b in c.get("interchangeable", ())),
            )
        groups = {
            "shape": dict(raw["shape_groups"]),
            "layout": dict(raw["layout_groups"]),
            "grasp_type": {n: g.summary for n, g in grasp_types.items()},
        }
        masses = {
            name: MassSpec((float(m["kg"][0]), float(m["kg"][1])), str(m.get("model", "solid")),
                           {str(k): float(v) for k, v in (m.get("parts") or {}).items()}, str(m.get("source", "")))
            for name, m in raw.get("masses", {}).items()
        }
        return Ontology(
            int(raw["version"]), categories, grasp_types, groups, dict(raw["parents"]), dict(raw.get("ycb", {})),
            masses,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise OntologyError(f"malformed ontology data: {type(exc).__name__}: {exc}") from exc


def load_ontology(path: str | Path | None = None) -> Ontology:
    """Load and parse the ontology data file (the packaged one by default)."""
    path = Path(path) if path else DATA_FILE
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise OntologyError(f"cannot read ontology file {path}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise OntologyError(f"ontology file {path} is not valid YAML{where}: {problem}") from exc
    if not isinstance(raw, dict):
        raise OntologyError(f"ontology file {path} must hold a mapping")
    return parse_ontology(raw)


@lru_cache
def default_ontology() -> Ontology:
    """The packaged ontology, loaded once."""
    return load_ontology()


def check(onto: Ontology) -> list[str]:
    """Every rule the ontology must satisfy; returns the violations (empty when valid)."""
    errors: list[str] = []
    cats = onto.categories
    summ = onto.summary()
    if summ["categories"] != EXPECTED_COUNTS["categories"]:
        errors.append(f"expected {EXPECTED_COUNTS['categories']} categories, found {summ['categories']}")
    for kind in SIMILARITY_KINDS:
        if len(onto.groups[kind]) != EXPECTED_COUNTS[kind]:
            errors.append(f"expected {EXPECTED_COUNTS[kind]} {kind} groups, found {len(onto.groups[kind])}")
    for key in ("seen", "unseen"):
        if summ[f"{key}_categories"] != EXPECTED_COUNTS[key]:
            errors.append(f"expected {EXPECTED_COUNTS[key]} {key} categories, found {summ[f'{key}_categories']}")
    errors += [f"paper category {n!r} is missing" for n in PAPER_CATEGORIES if n not in cats]
    errors += [f"{n!r} must be unseen" for n in MUST_BE_UNSEEN if n in cats and cats[n].seen]
    errors += [f"{n!r} must be seen" for n in MUST_BE_SEEN if n in cats and not cats[n].seen]
    for c in cats.values():
        errors += _check_category(onto, c)
    for kind in SIMILARITY_KINDS:
        for group in onto.groups[kind]:
            members = onto.members(kind, group)
            if len(members) < 2:
                errors.append(f"{kind} group {group!r} has {len(members)} categories (needs at least 2)")
            if not any(cats[m].seen for m in members):
                errors.append(f"{kind} group {group!r} has no seen category")
    for kind, names in PAPER_EXAMPLES:
        found = {cats[n].group(kind) for n in names if n in cats}
        if len(found) != 1:
            errors.append(f"paper example: {', '.join(names)} must share one {kind} group, found {sorted(found)}")
    for g in onto.grasp_types.values():
        if g.opposition not in OPPOSITIONS:
            errors.append(f"grasp type {g.name!r}: opposition {g.opposition!r} not in {OPPOSITIONS}")
        fingers = [f for fg in g.finger_groups for f in fg.fingers]
        if sorted(fingers) != sorted(tc.FINGERS):
            errors.append(f"grasp type {g.name!r}: finger groups must hold each finger once, got {fingers}")
    for fname, entry in onto.ycb.items():
        if entry.get("category") is not None and entry["category"] not in cats:
            errors.append(f"YCB {fname}: unknown category {entry['category']!r}")
        if entry.get("mass_kg") is not None and not 0 < float(entry["mass_kg"]) <= 10:
            errors.append(f"YCB {fname}: mass_kg must be in (0, 10] kg, got {entry['mass_kg']!r}")
    errors += _check_masses(onto)
    return errors


def _check_masses(onto: Ontology) -> list[str]:
    """Every category has a mass range, a known model, a source, and fractions of its own parts."""
    errors = [f"category {n!r} has no entry in masses" for n in onto.categories if n not in onto.masses]
    for name, m in onto.masses.items():
        where = f"masses[{name!r}]"
        if name not in onto.categories:
            errors.append(f"{where}: unknown category")
            continue
        if not 0 < m.kg[0] <= m.kg[1] <= 10:
            errors.append(f"{where}: kg must satisfy 0 < low <= high <= 10, got {list(m.kg)}")
        if m.model not in MASS_MODELS:
            errors.append(f"{where}: model {m.model!r} not in {MASS_MODELS}")
        if not m.source:
            errors.append(f"{where}: needs a source")
        unknown = set(m.parts) - set(onto.categories[name].part_names)
        if unknown:
            errors.append(f"{where}: unknown parts {sorted(unknown)}")
        if m.parts and not (all(v > 0 for v in m.parts.values()) and sum(m.parts.values()) < 1):
            errors.append(f"{where}: part fractions must be > 0 and sum below 1, got {m.parts}")
    return errors


def _check_category(onto: Ontology, c: Category) -> list[str]:
    errors = []
    where = f"category {c.name!r}"
    if c.split not in ("seen", "unseen"):
        errors.append(f"{where}: split must be seen or unseen, got {c.split!r}")
    if c.parent not in onto.parents:
        errors.append(f"{where}: unknown parent {c.parent!r}")
    for kind in SIMILARITY_KINDS:
        if c.group(kind) not in onto.groups[kind]:
            errors.append(f"{where}: unknown {kind} group {c.group(kind)!r}")
    names = c.part_names
    if len(set(names)) != len(names):
        errors.append(f"{where}: duplicate part names {names}")
    if not any(p.required for p in c.parts):
        errors.append(f"{where}: needs at least one required part")
    if not any(p.touch_code and p.required for p in c.parts):
        errors.append(f"{where}: no required part is touched")
    if not any(p.touch_code == 0 for p in c.parts):
        errors.append(f"{where}: every part is touched; a functional grasp leaves some part free")
    lo, hi = c.size_m
    if not 0.01 <= lo < hi <= 1.0:
        errors.append(f"{where}: size_m must satisfy 0.01 <= lo < hi <= 1.0 m, got {c.size_m}")
    for a, b in c.interchangeable:
        if a not in names or b not in names or a == b:
            errors.append(f"{where}: interchangeable parts must be two of its parts, got {a!r} and {b!r}")
        elif c.part(a).touch_code == c.part(b).touch_code:
            errors.append(f"{where}: interchangeable parts {a!r} and {b!r} have the same code: nothing to swap")
    return errors
