"""A grasp even when the touch codes touch nothing: the grasp type's default touch pattern on the object's
largest graspable region.

The touch-code predictor sometimes codes every point 0 (a cup, a toothbrush, the YCB mustard bottle and
bowl: the GAT finds no part it knows). Without a touched point the optimiser has nothing to attract the
hand to, and the request used to end in "nothing to grasp" (a 422). :func:`apply_fallback` gives such an
object model instead

* **the grasp type's default code** (:func:`default_code`): the touch bits set in at least half of the
  type's *seen* categories' patterns (a category's pattern: the union of its parts' codes). This is the
  bitwise majority vote of the ontology's own answers for the type: ``hammer`` ->
  ``110,111,111,111,111,1`` (all 13 of its seen categories; the unseen pliers differ),
  ``drill`` -> ``110,100,111,111,111,1``, ``pen`` -> ``100,100,100,000,000,0``; one region carries it
  all (the object has no known parts to split it over), so every link the type uses is drawn to it;
* **on the largest graspable region** (:func:`graspable_region`): windows of the type's typical region
  length slid along the object's major principal axis (5 mm steps); a window fits the hand when its
  cross-section - the smaller and the larger extent perpendicular to the axis, 2nd-98th percentile -
  is no larger than the largest the type's training objects are grasped by (:data:`TYPE_REGIONS`). Of
  the windows that fit, the one centred nearest the object's centroid (the least torque to resist); a
  whole object shorter than the window is one window; when none fits, the narrowest (and the answer's
  detail says so).

Why not the whole object: a task-agnostic synthesiser such as DexGraspNet
(``grasp_generation/utils/initializations.py``, ``initialize_convex_hull``) starts hands anywhere round the
object's inflated convex hull and lets contacts fall anywhere; for one functional grasp of a given type the
hand needs a place its posture can close on, so the region is sized by the type's own training grasps.

The model keeps its points, normals and frame; the region's points take the default code and form one
more part, ``grasp_region``; the model's ``fallback`` names the level (``"grasp"``), the method and the
detail (code, region, sizes), and every grasp made from it carries that record (``Grasp.fallback``).

Where it applies: :func:`~ccfg.synthesis.synthesize.prepare` (so :func:`~ccfg.synthesis.synthesize.synthesize`,
``ccfg grasp MESH`` without ``--category``, and the API's mesh uploads and point clouds, whose codes are
predicted). Codes a client *writes* (the API's ``touch_codes`` item) are still refused when all are 0: that
request states that no hand part touches the object, a contradiction the client can fix (send the points
as a ``point_cloud`` to have them predicted, with this fallback behind), and the schema has said so since
the API began.

Constants (:data:`TYPE_REGIONS`) were measured on the catalog's *training* split (10 objects per seen
category, 360 objects, the ground-truth touched points of each) by :func:`measure_type_regions`; no test
object and no YCB scan was looked at.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch

from ccfg.kg import touch_code as tc

__all__ = ["FALLBACK_LEVEL", "FALLBACK_METHOD", "REGION_PART", "TYPE_REGIONS", "FallbackInfo", "Region",
           "RegionShape", "apply_fallback", "default_code", "graspable_region", "measure_type_regions"]

#: The level of this fallback (the touch-code predictor's own, later, is ``"touch_codes"``).
FALLBACK_LEVEL: Literal["grasp"] = "grasp"
#: The method named in the record.
FALLBACK_METHOD = "grasp_type_default_code_on_largest_graspable_region"
#: The name of the part the region becomes.
REGION_PART = "grasp_region"
#: Window step along the axis (m) and the fewest samples a window must hold.
WINDOW_STEP_M, MIN_REGION_POINTS = 0.005, 16
#: Percentiles of an extent (robust to a few stray samples).
EXTENT_PCT = (2.0, 98.0)


@dataclass(frozen=True)
class RegionShape:
    """A grasp type's touched region, as its training objects have it (metres).

    Attributes:
        length_m: median extent along the region's major axis (the window length).
        width_m: largest smaller perpendicular extent (the widest grip opening the type is seen with).
        depth_m: largest larger perpendicular extent.
    """

    length_m: float
    width_m: float
    depth_m: float


#: Measured by :func:`measure_type_regions` on the training split (10 objects per seen category, touched
#: points of the ground-truth codes, 2048 samples each): median length, max width, max depth (m).
TYPE_REGIONS: dict[str, RegionShape] = {
    "hammer": RegionShape(0.148, 0.088, 0.136),
    "electric_shaver": RegionShape(0.130, 0.044, 0.055),
    "drill": RegionShape(0.103, 0.043, 0.072),
    "lotion_pump": RegionShape(0.187, 0.067, 0.081),
    "mug": RegionShape(0.075, 0.021, 0.050),
    "mouse": RegionShape(0.119, 0.044, 0.066),
    "pen": RegionShape(0.068, 0.021, 0.023),
    "scissors": RegionShape(0.101, 0.013, 0.076),
    "key": RegionShape(0.028, 0.011, 0.029),
}


@dataclass(frozen=True)
class FallbackInfo:
    """Why and how a grasp was made without usable touch codes: ``{level, method, detail}``."""

    level: Literal["grasp", "touch_codes"]
    method: str
    detail: str

    def as_dict(self) -> dict[str, str]:
        return {"level": self.level, "method": self.method, "detail": self.detail}


@dataclass(frozen=True)
class Region:
    """The chosen window: ``mask [N]`` of the samples in it, its place along the axis and its sizes (m).

    Attributes:
        mask: samples in the region.
        axis: ``[3]`` the object's major axis (normalised frame).
        start_m, end_m: the window along the axis, from the object's lowest sample along it.
        span_m: the object's extent along the axis.
        width_m, depth_m: the window's smaller and larger perpendicular extents.
        fits: whether it fits the type's :class:`RegionShape`; whole: whether it is the whole object.
    """

    mask: np.ndarray
    axis: np.ndarray
    start_m: float
    end_m: float
    span_m: float
    width_m: float
    depth_m: float
    fits: bool
    whole: bool

    def describe(self) -> str:
        where = ("the whole object" if self.whole else
                 f"{self.start_m * 100:.1f}-{self.end_m * 100:.1f} cm of its {self.span_m * 100:.1f} cm along "
                 "its long axis")
        return f"{where} ({int(self.mask.sum())} samples, cross-section {self.width_m * 100:.1f} x " \
               f"{self.depth_m * 100:.1f} cm)"


def _extent(x: np.ndarray) -> float:
    lo, hi = np.percentile(x, EXTENT_PCT)
    return float(hi - lo)


def _axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(centre [3], principal axes [3, 3] as columns, major last)`` of ``points``."""
    c = points.mean(0)
    _, v = np.linalg.eigh(np.cov((points - c).T) + 1e-12 * np.eye(3))
    return c, v


def default_code(grasp_type: str, onto: Any = None) -> tuple[int, int]:
    """``(code, n)``: the bits set in at least half of the ``n`` seen categories' patterns of ``grasp_type``
    (a category's pattern: the OR of its parts' codes); a type without seen categories uses all of its own.

    Raises:
        KeyError: an unknown grasp type.
    """
    from ccfg.kg.ontology import default_ontology

    onto = onto or default_ontology()
    if grasp_type not in onto.grasp_types:
        raise KeyError(f"unknown grasp type {grasp_type!r}")
    cats = [c for c in onto.categories.values() if c.grasp_type == grasp_type]
    seen = [c for c in cats if c.split == "seen"] or cats
    patterns = [int(np.bitwise_or.reduce([p.touch_code for p in c.parts])) for c in seen]
    bits = np.array([[(p >> b) & 1 for b in range(tc.N_BITS)] for p in patterns])
    code = sum(1 << b for b in range(tc.N_BITS) if 2 * bits[:, b].sum() >= len(patterns))
    return int(code), len(patterns)


def graspable_region(points: np.ndarray, grasp_type: str) -> Region:
    """The window of ``points [N, 3]`` (normalised frame, m) the fallback grasps (see the module docstring)."""
    pts = np.asarray(points, dtype=np.float64)
    shape = TYPE_REGIONS.get(grasp_type, TYPE_REGIONS["hammer"])
    c, v = _axes(pts)
    rel = pts - c
    axis = v[:, 2]
    t, p1, p2 = rel @ axis, rel @ v[:, 1], rel @ v[:, 0]
    t0, t1 = float(t.min()), float(t.max())
    span = t1 - t0
    length = min(shape.length_m, span)
    starts = np.arange(t0, t1 - length + 1e-9, WINDOW_STEP_M) if span > length else np.array([t0])
    best: tuple[tuple[float, ...], Region] | None = None
    for a in starts:
        sel = (t >= a - 1e-9) & (t <= a + length + 1e-9)
        if sel.sum() < MIN_REGION_POINTS:
            continue
        width, depth = sorted((_extent(p1[sel]), _extent(p2[sel])))
        fits = width <= shape.width_m and depth <= shape.depth_m
        centre = a + length / 2.0
        # fitting windows by distance of their centre from the centroid (t = 0); else the narrowest
        key = (0.0, abs(centre)) if fits else (1.0, width + depth)
        region = Region(sel, axis, float(a - t0), float(a - t0 + length), span, width, depth, fits,
                        bool(sel.all()))
        if best is None or key < best[0]:
            best = (key, region)
    if best is None:  # every window too sparse (a tiny cloud): the whole object
        width, depth = sorted((_extent(p1), _extent(p2)))
        return Region(np.ones(len(pts), bool), axis, 0.0, span, span, width, depth,
                      width <= shape.width_m and depth <= shape.depth_m, True)
    return best[1]


def apply_fallback(model: Any, grasp_type: str) -> Any:
    """``model`` (an :class:`~ccfg.synthesis.object_model.ObjectModel` whose codes touch nothing) with the
    grasp type's default code on its largest graspable region, as one more part ``grasp_region``, and its
    ``fallback`` record set.

    Raises:
        ObjectModelError: an unknown grasp type.
    """
    from ccfg.synthesis.object_model import ObjectModel, ObjectModelError

    try:
        code, n_seen = default_code(grasp_type)
    except KeyError as exc:
        raise ObjectModelError(f"unknown grasp type {grasp_type!r}: no default touch pattern to grasp by") from exc
    region = graspable_region(model.points.numpy(), grasp_type)
    mask = torch.as_tensor(region.mask)
    codes = torch.where(mask, torch.tensor(code, dtype=model.codes.dtype), model.codes)
    part = torch.where(mask, torch.tensor(len(model.part_names), dtype=model.part.dtype), model.part)
    shape = TYPE_REGIONS.get(grasp_type, TYPE_REGIONS["hammer"])
    limit = f"the {grasp_type} type's grasps (at most {shape.width_m * 100:.1f} x {shape.depth_m * 100:.1f} cm)"
    fit = f"it fits {limit}" if region.fits else f"the narrowest window: none fits {limit}"
    detail = (f"the touch codes touch nothing: the {grasp_type} type's default code {tc.to_text(code)} (bits of at "
              f"least half of its {n_seen} seen categories) on {region.describe()}; {fit}")
    info = FallbackInfo(FALLBACK_LEVEL, FALLBACK_METHOD, detail)
    return ObjectModel(model.points, model.normals, codes, part, (*model.part_names, REGION_PART),
                       (*model.part_codes, code), model.frame, model.mesh, fallback=info.as_dict())


def measure_type_regions(samples: Iterable[tuple[str, np.ndarray, np.ndarray]]) -> dict[str, RegionShape]:
    """:class:`RegionShape` per grasp type from ``(grasp_type, xyz [N, 3], touch_code [N])`` of training
    objects (their ground-truth touched points), as :data:`TYPE_REGIONS` was made::

        from ccfg.kg.catalog.build import first_objects; from ccfg.kg.ontology import default_ontology
        onto = default_ontology(); cats = [c for c, v in onto.categories.items() if v.split == "seen"]
        rows = [(onto.categories[c].grasp_type, s["xyz"], s["touch_code"]) for k, c, _ in
                first_objects("train", 10, cats) for s in [np.load(f"$CCFG_HOME/catalog/samples/{k}.npz")]]
        measure_type_regions(rows)
    """
    by: dict[str, list[tuple[float, float, float]]] = {}
    for grasp_type, xyz, code in samples:
        t = np.asarray(xyz, dtype=np.float64)[np.asarray(code) != 0]
        if len(t) < MIN_REGION_POINTS:
            continue
        c, v = _axes(t)
        rel = t - c
        width, depth = sorted((_extent(rel @ v[:, 0]), _extent(rel @ v[:, 1])))
        by.setdefault(grasp_type, []).append((_extent(rel @ v[:, 2]), width, depth))
    return {g: RegionShape(float(np.median([r[0] for r in rows])), max(r[1] for r in rows), max(r[2] for r in rows))
            for g, rows in by.items()}
