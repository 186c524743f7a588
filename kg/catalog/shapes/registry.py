"""Registry of per-category shape generators and the deterministic :func:`generate` entry point.

A generator is ``fn(rng: np.random.Generator) -> Generated`` registered with ``@generator("category")``
(see :mod:`ccfg.kg.catalog.shapes.blocks` for how to write one). Every module of the ``ccfg.kg.catalog.shapes`` package
is imported on first use, so a new generator module only has to exist in the package folder.

:func:`generate` derives the rng from (category, seed), runs the generator, recentres the mesh at its
bounding-box centre and checks the result: watertight, labels valid, every required part present with
at least :data:`MIN_PART_AREA` of the surface, longest extent inside the category's ``size_m``.
"""

from __future__ import annotations

import importlib
import pkgutil
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import trimesh

from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.ontology import default_ontology

#: Bump whenever any generator (or a block it uses) changes its output for some seed.
#: 2: numerics pinned (:mod:`~ccfg.kg.catalog.shapes.exact`) and one size fit (:func:`finish`).
GENERATOR_VERSION = 2
#: Least surface-area fraction of every required part (and of an optional part that is present).
MIN_PART_AREA = 0.02
#: Tolerance on the size range (the recentring and boolean rounding never move extents by more).
SIZE_TOL = 1e-6
#: :func:`fit_size` pulls an object outside its size range this fraction of the range inside the nearer bound.
FIT_MARGIN = 0.002

ParamValue = float | int | str | bool
GeneratorFn = Callable[[np.random.Generator], "Generated"]

_GENERATORS: dict[str, GeneratorFn] = {}
_NOT_GENERATORS = {"blocks", "exact", "registry"}
_loaded = False


class GenerationError(RuntimeError):
    """Raised when a generator's output breaks a catalog rule."""


@dataclass
class Generated:
    """A generated object: the labelled mesh and every sampled parameter (JSON scalars)."""

    mesh: LabelledMesh
    params: dict[str, ParamValue] = field(default_factory=dict)
    category: str = ""
    seed: int = -1
    version: int = GENERATOR_VERSION


class Params:
    """Draws parameters from an rng and records them by name (``values`` goes into ``Generated.params``)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.values: dict[str, ParamValue] = {}

    def _put(self, name: str, value: ParamValue) -> Any:
        if name in self.values:
            raise KeyError(f"parameter {name!r} drawn twice")
        self.values[name] = value
        return value

    def uniform(self, name: str, lo: float, hi: float) -> float:
        return self._put(name, float(self.rng.uniform(lo, hi)))

    def normal(self, name: str, mean: float, sd: float, lo: float | None = None, hi: float | None = None) -> float:
        v = float(self.rng.normal(mean, sd))
        return self._put(name, float(np.clip(v, -np.inf if lo is None else lo, np.inf if hi is None else hi)))

    def integer(self, name: str, lo: int, hi: int) -> int:
        """Integer in [lo, hi] inclusive."""
        return self._put(name, int(self.rng.integers(lo, hi + 1)))

    def bool(self, name: str, p_true: float = 0.5) -> bool:
        return self._put(name, bool(self.rng.random() < p_true))

    def choice(self, name: str, options: Sequence[str], weights: Sequence[float] | None = None) -> str:
        w = None if weights is None else np.asarray(weights, float) / np.sum(weights)
        return self._put(name, str(options[int(self.rng.choice(len(options), p=w))]))

    def set(self, name: str, value: ParamValue) -> ParamValue:
        """Record a derived value (e.g. the resulting total length)."""
        if isinstance(value, (np.floating, np.integer, np.bool_)):
            value = value.item()
        return self._put(name, value)


def fit_size(lm: LabelledMesh, size_range: tuple[float, float] | None,
             longest: float | None = None) -> tuple[LabelledMesh, float]:
    """Scale ``lm`` uniformly about the origin to fit a size; returns (mesh, factor).

    With ``longest``, its longest bounding-box extent becomes exactly ``longest`` metres. Otherwise a mesh
    whose longest extent falls outside ``size_range`` (lo, hi) is scaled to :data:`FIT_MARGIN` of the
    range inside the nearer bound, and one inside it is returned as it is (factor 1.0). A safety net:
    generators sample their sizes so that factors stay rare and close to 1."""
    v = np.asarray(lm.mesh.vertices, dtype=np.float64)
    ext = float((v.max(axis=0) - v.min(axis=0)).max()) if len(v) else 0.0
    target = longest
    if target is None and size_range is not None:
        lo, hi = size_range
        if ext < lo:
            target = lo + FIT_MARGIN * (hi - lo)
        elif ext > hi:
            target = hi - FIT_MARGIN * (hi - lo)
    if target is None or ext <= 0:
        return lm, 1.0
    k = float(target / ext)
    mesh = trimesh.Trimesh(v * k, np.asarray(lm.mesh.faces, dtype=np.int64), process=False)
    return LabelledMesh(mesh, lm.face_part, lm.part_names), k


def finish(asm: Any, p: Params, longest: float | None = None) -> Generated:
    """How every generator ends: build the :class:`~ccfg.kg.catalog.shapes.blocks.Assembly`, fit it to its
    category's ``size_m`` (or to ``longest``) with :func:`fit_size`, record the factor as ``fit_scale``
    (1.0 when none) and wrap the mesh with the recorded parameters."""
    lm, k = fit_size(asm.build(), asm.size_range, longest)
    p.set("fit_scale", k)
    return Generated(lm, p.values)


def generator(category: str) -> Callable[[GeneratorFn], GeneratorFn]:
    """Register ``fn`` as the generator of ``category`` (must be an ontology category, once)."""

    def deco(fn: GeneratorFn) -> GeneratorFn:
        if category not in default_ontology().categories:
            raise KeyError(f"no ontology category {category!r}")
        if category in _GENERATORS and _GENERATORS[category] is not fn:
            raise KeyError(f"category {category!r} already has a generator ({_GENERATORS[category].__module__})")
        _GENERATORS[category] = fn
        return fn

    return deco


def load_generators() -> None:
    """Import every generator module of the package (idempotent)."""
    global _loaded
    if _loaded:
        return
    pkg = importlib.import_module("ccfg.kg.catalog.shapes")
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name not in _NOT_GENERATORS and not info.name.startswith("_"):
            importlib.import_module(f"ccfg.kg.catalog.shapes.{info.name}")
    _loaded = True


def registered() -> list[str]:
    """Categories with a generator, in ontology order."""
    load_generators()
    return [c for c in default_ontology().categories if c in _GENERATORS]


def rng_for(category: str, seed: int) -> np.random.Generator:
    """The deterministic rng of (category, seed)."""
    return np.random.default_rng([zlib.crc32(category.encode("utf-8")), int(seed)])


def part_areas(lm: LabelledMesh) -> np.ndarray:
    """Surface-area fraction of every part (index = part index)."""
    area = lm.mesh.area_faces
    tot = area.sum()
    return np.bincount(lm.face_part, weights=area, minlength=len(lm.part_names)) / (tot if tot > 0 else 1.0)


def generate(category: str, seed: int, check: bool = True) -> Generated:
    """Generate object ``seed`` of ``category``: deterministic, recentred, checked (``GenerationError``)."""
    load_generators()
    if category not in _GENERATORS:
        raise KeyError(f"no generator for category {category!r}")
    out = _GENERATORS[category](rng_for(category, seed))
    lm = out.mesh
    cat = default_ontology().categories[category]
    if lm.part_names != cat.part_names:
        raise GenerationError(f"{category}: part names {lm.part_names} differ from the ontology's {cat.part_names}")
    v = np.asarray(lm.mesh.vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = (lo + hi) / 2
    mesh = trimesh.Trimesh(v - centre, np.asarray(lm.mesh.faces, dtype=np.int64), process=False)
    lm = LabelledMesh(mesh, lm.face_part, lm.part_names)
    out = replace(out, mesh=lm, category=category, seed=int(seed), params=_jsonable(out.params))
    if check:
        problems = check_generated(out)
        if problems:
            raise GenerationError(f"{category} seed {seed}: " + "; ".join(problems))
    return out


def check_generated(g: Generated) -> list[str]:
    """Every catalog rule a generated object breaks (empty when it is fine)."""
    cat = default_ontology().categories[g.category]
    lm = g.mesh
    problems = []
    if not lm.mesh.is_watertight:
        problems.append("mesh is not watertight")
    if len(lm.mesh.faces) == 0:
        return problems + ["mesh is empty"]
    ext = lm.mesh.vertices.max(axis=0) - lm.mesh.vertices.min(axis=0)
    lo, hi = cat.size_m
    if not lo - SIZE_TOL <= ext.max() <= hi + SIZE_TOL:
        problems.append(f"longest extent {ext.max():.4f} m outside size_m [{lo}, {hi}]")
    frac = part_areas(lm)
    for i, p in enumerate(cat.parts):
        if p.required and frac[i] < MIN_PART_AREA:
            problems.append(f"required part {p.name!r} has {frac[i]:.1%} of the area (< {MIN_PART_AREA:.0%})")
        if not p.required and 0 < frac[i] < MIN_PART_AREA:
            problems.append(f"optional part {p.name!r} is present with only {frac[i]:.1%} of the area")
    return problems


def _jsonable(params: dict[str, Any]) -> dict[str, ParamValue]:
    out: dict[str, ParamValue] = {}
    for k, v in params.items():
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        if not isinstance(v, (float, int, str, bool)):
            raise GenerationError(f"parameter {k!r} = {v!r} is not a JSON scalar")
        out[str(k)] = v
    return out
