"""Table 2: simulated success of the best synthesised grasp per object, catalog test split and YCB scans.

For every selected catalog test object (``per_category`` per category, all 49 test categories) the best
of ``k`` grasps (:func:`~ccfg.synthesis.synthesize.synthesize`, ``rotation_prior="default"``) is simulated
under the protocol (:mod:`ccfg.synthesis.physics.protocol`): gravity along the object's -z in pybullet (the
Table 2 row) and in MuJoCo, at the real mass and at a uniform density, and, for the first
``six_axis_per_category`` objects of the categories chosen by ``six_axis``, gravity along each of the six
axes in both (the stricter row). YCB scans (arbitrary frames) get the six-axis row in both simulators.
Touch codes come from the ontology's part labels (``ground_truth``, the upper bound) or from the touch-code
predictor (``predicted``, the full pipeline: :func:`predicted_input`); a predicted-code grasp is also
measured against the ground-truth labels (:func:`functional`: is it a grasp of the right part?).

Each object is evaluated in up to three variants (``EvalConfig.variants``): ``verify_off`` (the default
answer), ``verify_on`` (``GraspOptions(verify=True)``: candidates simulated with the verify trial before
the answer; the best grasp is rank 0) and ``before`` (``success="holding"`` without verify: the synthesiser
before this issue, simulated under the new execution targets and under the old +0.1 rad closing,
:func:`legacy_protocol`). The figures are :mod:`ccfg.synthesis.tools.eval_figures`'.

Everything is cached in one JSONL file keyed by content (object mesh, codes, synthesis sources and options,
grasp, protocol, simulator settings), so an interrupted run resumes where it stopped and a changed input is
recomputed. ``shard=(i, n)`` takes every n-th category (disjoint categories; two processes append to the
same cache under a file lock); each finished row is cached too, so :func:`evaluate` with ``merge=True``
builds the whole report from the cache alone.

Over 500 lines because the Table 2 evaluation (selection, sharding, the resumable cache, both simulators,
the variants and the functional check) is one tool run end to end; the figures live in
:mod:`~ccfg.synthesis.tools.eval_figures`, the simulation in :mod:`ccfg.synthesis.physics`.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import importlib
import inspect
import json
import os
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ccfg.kg.errors import CcfgError
from ccfg.kg.machine import describe_text
from ccfg.synthesis.physics.mass import DEFAULT_DENSITY
from ccfg.synthesis.physics.protocol import DOWN, PROTOCOL, SIX_AXES, Protocol
from ccfg.synthesis.physics.simulate import BodyCache
from ccfg.synthesis.tools.eval_figures import (  # noqa: F401 - re-exported: the figures of this evaluation
    HEADLINE_SEEN,
    HEADLINE_UNSEEN,
    SOURCES,
    VARIANTS,
    figures,
    headline,
    summarise,
    top_level,
)

if TYPE_CHECKING:
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics.simulate import Simulator
    from ccfg.synthesis.synthesize import Tuning

#: Modules whose source decides the synthesised grasps (their hash, with the rotation prior's weights,
#: keys the grasp cache). The verify step and the execution targets count where they exist.
SYNTHESIS_MODULES = ("synthesis.synthesize", "synthesis.optimizer", "synthesis.losses", "synthesis.object_model",
                     "synthesis.pregrasp", "synthesis.inputs", "synthesis.grasp", "synthesis.rotation",
                     "synthesis.grasp_types", "synthesis.grasp_quality", "synthesis.options",
                     "synthesis.hand.shadow_hand", "synthesis.hand.kinematics", "models.rotation_prior.model",
                     "kg.mesh.frame", "kg.mesh.labelled")
OPTIONAL_SYNTHESIS_MODULES = ("synthesis.execution", "synthesis.physics.verify", "synthesis.fallback")
#: What the ``uniform`` setting runs the uniform-density columns for.
UNIFORM_CHOICES = ("verify_off", "all", "none")
#: The distance (m) within which a link counts as touching its part (the synthesiser's contact test).
FUNCTIONAL_M = 0.01


class EvalError(CcfgError):
    """An evaluation that cannot run as configured (unknown variant, a shard out of range, missing rows)."""


@dataclass
class EvalConfig:
    """What to evaluate (see the module docstring); the defaults are issue 20's measurement."""

    per_category: int = 10
    seed: int = 0
    k: int = 8
    rotation_prior: str = "default"
    six_axis: str = "all"  # "headline", "all" or "none"
    six_axis_per_category: int | None = 3  # the six-axis row on the first n objects of a category (None: all)
    mujoco: str = "all"  # MuJoCo for "all", "headline" (Table 2 categories and scans) or "none"
    ycb: bool = True
    catalog: bool = True
    sources: tuple[str, ...] = SOURCES
    density: float = DEFAULT_DENSITY
    categories: list[str] | None = None  # also restricts the YCB scans to these categories
    mass: str = "real"  # "real": the ontology's masses (and a uniform-density row beside); "uniform"
    variants: tuple[str, ...] = VARIANTS
    uniform: str = "verify_off"  # the variants with uniform-density columns: "verify_off", "all" or "none"
    verify_budget_s: float | None = None  # GraspOptions.verify_budget_s of the verify-on grasps
    steps: tuple[int, int] | None = None  # optimiser steps (default the synthesiser's; tests use fewer)
    shard: tuple[int, int] = (0, 1)

    def __post_init__(self) -> None:
        bad = [v for v in self.variants if v not in VARIANTS]
        if bad:
            raise EvalError(f"unknown variants {bad}; use {', '.join(VARIANTS)}")
        if self.uniform not in UNIFORM_CHOICES:
            raise EvalError(f"uniform must be one of {', '.join(UNIFORM_CHOICES)}, got {self.uniform!r}")
        i, n = self.shard
        if not 0 <= i < n:
            raise EvalError(f"shard must be i/n with 0 <= i < n, got {i}/{n}")

    def mujoco_for(self, category: str, split: str) -> bool:
        if self.mujoco == "all" or (self.mujoco == "headline" and split == "ycb"):
            return True
        return self.mujoco == "headline" and category in HEADLINE_SEEN + HEADLINE_UNSEEN

    def six_axis_categories(self, all_categories: list[str]) -> set[str]:
        if self.six_axis == "all":
            return set(all_categories)
        if self.six_axis == "headline":
            return set(HEADLINE_SEEN + HEADLINE_UNSEEN)
        return set()

    def uniform_for(self, variant: str) -> bool:
        return self.mass == "real" and (self.uniform == "all" or (self.uniform == variant == "verify_off"))

    def digest(self) -> str:
        """What decides the rows (not which part of them this process takes): keys the row records."""
        d = asdict(self)
        for k in ("shard", "categories", "ycb", "catalog", "sources", "variants"):
            d.pop(k)
        return _digest(d)


# ------------------------------------------------------------------------------ cache
class Cache:
    """An append-only JSONL file of ``{"key": ..., "value": ...}`` records (last one wins). Appends take an
    exclusive lock and write each record in one call, so that processes can share one file."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.data: dict[str, Any] = {}
        self.reload()

    def reload(self) -> None:
        """Read the file again (the records other processes appended since)."""
        if not self.path.exists():
            return
        with open(self.path, "rb") as f:
            for line in f.read().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:  # a line cut by a crash
                    continue
                self.data[rec["key"]] = rec["value"]

    def get(self, key: str) -> Any:
        return self.data.get(key)

    def put(self, key: str, value: Any) -> Any:
        self.data[key] = value
        line = (json.dumps({"key": key, "value": value}) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            view = memoryview(line)
            while view:
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)  # releases the lock
        return value

    def keys(self, prefix: str) -> list[str]:
        return [k for k in self.data if k.startswith(prefix)]


def _digest(*parts: Any) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode() if not isinstance(p, bytes) else p)
    return h.hexdigest()[:24]


def synthesis_fingerprint() -> str:
    """Hash of the source of the modules that decide grasps (a change recomputes cached grasps)."""
    from ccfg.models.weights import weight_path

    src = [inspect.getsource(importlib.import_module(f"ccfg.{m}")) for m in SYNTHESIS_MODULES]
    for m in OPTIONAL_SYNTHESIS_MODULES:
        try:
            src.append(inspect.getsource(importlib.import_module(f"ccfg.{m}")))
        except ImportError:
            src.append(f"no {m}")
    prior = weight_path("rotation_prior.pt")
    return _digest(*src, prior.read_bytes() if prior.is_file() else b"no prior")


#: The protocol before execution targets (``PHYSICS_VERSION`` 1): from the contact posture each closing joint
#: stepped this much further (rad) and held for ``LEGACY_CLOSE_S`` (s), gravity off.
LEGACY_CLOSE_RAD, LEGACY_CLOSE_S = 0.1, 0.5


def _executes_targets() -> bool:
    """Whether the protocol executes the grasps' execution targets (else it still closes by ``close_rad``)."""
    return "close_rad" not in {f.name for f in dataclasses.fields(Protocol)}


def legacy_protocol() -> Protocol:
    """The protocol of the ``before`` row's old column: today's constants with no grasp phase and a squeeze
    phase of :data:`LEGACY_CLOSE_S` (the old closing phase), run on :func:`legacy_pose`'s targets; while the
    protocol itself still closes by ``close_rad``, that protocol."""
    if not _executes_targets():
        return PROTOCOL
    return PROTOCOL.replace(grasp_s=0.0, squeeze_s=LEGACY_CLOSE_S)


def legacy_pose(grasp_json: dict) -> Any:
    """The grasp as the old protocol ran it: a :class:`~ccfg.synthesis.physics.scene.HandPose` (palm pose in the
    caller's frame, metres) starting at the contact posture ``q`` whose targets step at once to the old closing
    targets (each closing joint :data:`LEGACY_CLOSE_RAD` further, coupled J0 by the tendon ratio, clipped:
    :func:`~ccfg.synthesis.execution.execution_targets` with that squeeze and no opening) and stay there."""
    import numpy as np

    from ccfg.synthesis.execution import execution_targets
    from ccfg.synthesis.physics.scene import HandPose
    from ccfg.synthesis.synthesize import default_hand

    q = np.asarray(grasp_json["joint_positions"], dtype=np.float64)
    rec = execution_targets(q, default_hand(), squeeze_rad=LEGACY_CLOSE_RAD, open_rad=0.0)
    closed = rec.model_copy(update={"grasp": rec.squeeze})  # stepped, not ramped: the grasp phase is 0 s long
    return HandPose(q, np.asarray(grasp_json["palm_pose"]["matrix"], dtype=np.float64), closed)


def protocol_of(name: str) -> Protocol:
    """``"current"``: :data:`PROTOCOL`; ``"legacy"``: :func:`legacy_protocol`."""
    return PROTOCOL if name == "current" else legacy_protocol()


def simulation_fingerprint(simulator: str, protocol: str = "current") -> str:
    """Hash of what decides a verdict besides the grasp and the object: the physics version, the protocol,
    the simulator's settings and the decomposition parameters (a change recomputes cached trials)."""
    from ccfg.synthesis.physics.assets import VHACD_PARAMS, refine_params
    from ccfg.synthesis.physics.simulate import PHYSICS_VERSION, simulator_settings

    legacy = protocol == "legacy" and _executes_targets()
    return _digest(PHYSICS_VERSION, simulator, protocol_of(protocol).as_dict(), simulator_settings(simulator),
                   VHACD_PARAMS, refine_params(), [LEGACY_CLOSE_RAD, inspect.getsource(legacy_pose)] if legacy else [])


# ------------------------------------------------------------------------------ items
@dataclass
class Item:
    """One object to grasp: a catalog test object or a YCB scan."""

    name: str
    category: str
    split: str  # "seen", "unseen" (category split) or "ycb"
    load: Callable[[], Any] = field(repr=False)  # -> (LabelledMesh in metres, codes, grasp_type, frame)


def catalog_items(cfg: EvalConfig) -> list[Item]:
    from ccfg.kg.catalog.build import first_objects
    from ccfg.synthesis.inputs import from_store

    def loader(key: str):
        def load():
            gi = from_store(key)
            return gi.mesh_in_metres(), list(gi.touch_codes), gi.grasp_type, gi.frame
        return load

    return [Item(key, cat, split, loader(key)) for key, cat, split in
            first_objects("test", cfg.per_category, cfg.categories)]


def ycb_items(categories: list[str] | None = None) -> list[Item]:
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.scans.ycb import labelled_names, labelled_scan

    onto = default_ontology()

    def loader(name: str):
        def load():
            scan = labelled_scan(name)
            return scan.mesh, list(scan.touch_codes), onto.categories[scan.category].grasp_type, "pca"
        return load

    items = [Item(name, _scan_category(name), "ycb", loader(name)) for name in labelled_names()]
    return [i for i in items if categories is None or i.category in categories]


def _scan_category(name: str) -> str:
    from ccfg.kg.scans.ycb import scan_specs

    return str(scan_specs()[name]["category"])


def select(cfg: EvalConfig) -> list[Item]:
    """Every item of the run (all shards), in order: the Table 2 categories first, then the scans, then the
    other categories (a partial run has the headline)."""
    items = catalog_items(cfg) if cfg.catalog else []
    scans = ycb_items(cfg.categories) if cfg.ycb else []
    first = [i for i in items if i.category in HEADLINE_SEEN + HEADLINE_UNSEEN]
    return first + scans + [i for i in items if i not in first]


#: The cost of a YCB scan's rows relative to a catalog object's (six axes in every column), for balancing shards.
SCAN_WEIGHT = 2.0


def shard_categories(items: list[Item], n: int) -> list[list[str]]:
    """The categories of each of ``n`` shards: disjoint, together all of them, balanced by their items' cost
    (a catalog object 1, a scan :data:`SCAN_WEIGHT`): heaviest first, each to the lightest shard so far
    (ties by name: the same on every process)."""
    weight: dict[str, float] = {}
    for it in items:
        weight[it.category] = weight.get(it.category, 0.0) + (SCAN_WEIGHT if it.split == "ycb" else 1.0)
    shards: list[list[str]] = [[] for _ in range(n)]
    load = [0.0] * n
    for cat in sorted(weight, key=lambda c: (-weight[c], c)):
        i = min(range(n), key=lambda j: (load[j], j))
        shards[i].append(cat)
        load[i] += weight[cat]
    return [sorted(s) for s in shards]


def shard_items(items: list[Item], shard: tuple[int, int]) -> list[Item]:
    """The items of shard ``i`` of ``n`` (all items of a category, catalog and scans, in one shard)."""
    i, n = shard
    mine = set(shard_categories(items, n)[i])
    return [it for it in items if it.category in mine]


_PREDICTOR: list = []


def predictor():
    """The touch-code predictor (``ccfg.models.transfer``), loaded once. One that cannot be loaded (no store, stale
    checkpoints) stops the evaluation: its rows would otherwise all count as failed grasps."""
    if not _PREDICTOR:
        from ccfg.models.transfer.predictor import TouchCodePredictor

        _PREDICTOR.append(TouchCodePredictor.from_settings())
    return _PREDICTOR[0]


def predicted_input(mesh, seed: int):
    """The full pipeline's synthesis input for ``mesh`` (LabelledMesh, metres): the predictor's per-point
    codes and grasp type, nothing from the labels (groups predicted, no category given).

    Returns:
        ``(PointSet, ObjectFrame, grasp_type, {"codes": ..., "model": ...})``.
    """
    from ccfg.synthesis.synthesize import PointSet

    res = predictor().predict(mesh=mesh, units="m", seed=seed)
    pts, nrm, codes, frame = res.synthesis_inputs()
    return PointSet(pts, nrm, codes), frame, res.grasp_type, {"codes": [int(c) for c in codes], "model": res.model}


# ------------------------------------------------------------------------------ work
@dataclass
class Loaded:
    """An item's object, read once for all its rows: the labelled mesh (metres), the ground-truth codes, grasp
    type and frame, and each code source's synthesis input (memoised)."""

    item: Item
    mesh: Any
    codes: list
    grasp_type: str
    frame: Any
    seed: int
    inputs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, item: Item, seed: int) -> Loaded:
        mesh, codes, grasp_type, frame = item.load()
        return cls(item, mesh, codes, grasp_type, frame, seed)

    def input(self, source: str) -> tuple[Any, Any, str, dict] | dict:
        """``(object, frame, grasp_type, identity)`` of a code source, or ``{"error"}`` (a failed prediction)."""
        if source not in self.inputs:
            if source == "ground_truth":
                self.inputs[source] = (self.mesh, self.frame, self.grasp_type, {"codes": self.codes})
            else:
                predictor()  # loaded outside the try: a predictor that cannot load is no failed prediction
                try:
                    self.inputs[source] = predicted_input(self.mesh, self.seed)
                except Exception as exc:  # noqa: BLE001 - a failed prediction is a failed pipeline, reported
                    self.inputs[source] = {"error": f"prediction: {type(exc).__name__}: {exc}"}
        return self.inputs[source]


def grasp_options(cfg: EvalConfig, variant: str) -> GraspOptions:
    """The synthesis options of a variant: the service's defaults at ``k``; ``verify_on`` with
    ``verify=True``; ``before`` with ``success="holding"`` and no verify."""
    from ccfg.synthesis.options import GraspOptions, parse_rotation_prior

    base: dict[str, Any] = {"k": cfg.k, "seed": cfg.seed, "rotation_prior": parse_rotation_prior(cfg.rotation_prior),
                            "steps": cfg.steps}
    if variant == "verify_on":
        base |= {"verify": True, "verify_budget_s": cfg.verify_budget_s}
    elif variant == "before":
        base |= {"success": "holding"}
    try:
        return GraspOptions(**base)
    except TypeError as exc:
        raise EvalError(f"the {variant} variant needs GraspOptions({', '.join(base)}): {exc}") from None


#: The optimiser settings issue 20 added, at the values that switch them off: the ``before`` synthesiser
#: (the wrench and pinch terms unweighted, no staged contact offset); settings the optimiser lacks are skipped.
BEFORE_WEIGHTS: dict[str, float] = {"wrench": 0.0, "pinch": 0.0}
BEFORE_CONFIG: dict[str, float] = {"contact_offset_m": 0.0, "contact_offset_final_m": 0.0}


def before_tuning() -> Tuning | None:
    """The :class:`~ccfg.synthesis.synthesize.Tuning` of the ``before`` synthesiser: the optimiser's defaults
    with :data:`BEFORE_WEIGHTS` and :data:`BEFORE_CONFIG`; ``None`` while those are the defaults (its grasps are
    then the verify-off grasps, simulated once)."""
    from ccfg.synthesis.optimizer import OptimizerConfig
    from ccfg.synthesis.synthesize import Tuning

    cfg = OptimizerConfig()
    weight_kw: dict[str, Any] = {k: v for k, v in BEFORE_WEIGHTS.items() if hasattr(cfg.weights, k)}
    config_kw: dict[str, Any] = {k: v for k, v in BEFORE_CONFIG.items() if hasattr(cfg, k)}
    off = dataclasses.replace(cfg, weights=dataclasses.replace(cfg.weights, **weight_kw), **config_kw)
    return None if off == cfg else Tuning(config=off)


def _grasp(loaded: Loaded, source: str, opts: GraspOptions, cache: Cache, synth_fp: str,
           tuning: Tuning | None = None) -> dict:
    """The best grasp of a code source under ``opts`` (and ``tuning``): ``{"grasp", "seconds", "grasp_type"}``
    or ``{"error"}``."""
    from ccfg.synthesis.physics.assets import mesh_key
    from ccfg.synthesis.synthesize import GraspTarget, synthesize

    inp = loaded.input(source)
    if isinstance(inp, dict):
        return inp
    obj, frame, grasp_type, ident = inp
    mesh = loaded.mesh
    key = "grasp:" + _digest(loaded.item.name, source, ident, grasp_type, repr(frame), repr(opts), synth_fp,
                             mesh_key(mesh.mesh.vertices, mesh.mesh.faces),
                             "mesh given", *([] if tuning is None else [repr(tuning.config)]))
    rec = cache.get(key)
    if rec is None:
        t0 = time.perf_counter()
        try:
            # the mesh beside the predicted point set, as the service's mesh upload gives it (verify simulates it)
            target = GraspTarget(obj=obj, touch_codes=loaded.codes if source == "ground_truth" else None,
                                 grasp_type=grasp_type, frame=frame, units="m", mesh=mesh)
            g = synthesize(target, opts, tuning)[0]
            rec = {"grasp": g.to_dict(), "seconds": time.perf_counter() - t0, "grasp_type": grasp_type}
        except Exception as exc:  # noqa: BLE001 - recorded and reported, never hidden
            rec = {"error": f"{type(exc).__name__}: {exc}"}
        cache.put(key, rec)
    return rec


def _body(mesh, item: Item, mass: str, density: float):
    """The object's rigid body at its real mass (the ontology's, a scan's own) or at the uniform density."""
    from ccfg.synthesis.physics.mass import real_mass_properties
    from ccfg.synthesis.physics.simulate import object_body

    if mass == "uniform":
        return object_body(mesh, density=density)
    props, _ = real_mass_properties(mesh.mesh, item.category, labelled=mesh,
                                    scan=item.name if item.split == "ycb" else None)
    return object_body(mesh, props=props)


@dataclass(frozen=True)
class Column:
    """One simulated column of a row: the simulator, the gravity axes, the mass (``"real"``: the ontology's,
    a scan's own; ``"uniform"``: the context's density) and the protocol (``"current"`` or ``"legacy"``)."""

    simulator: Simulator
    axes: tuple[str, ...]
    mass: str = "real"
    protocol: str = "current"


@dataclass(frozen=True)
class TrialContext:
    """What every trial of one evaluation shares: the result cache, the disturbance seed, the uniform density
    and the last few rigid bodies (keyed by mesh and mass: an object's real-mass and uniform bodies both kept)."""

    cache: Cache
    seed: int = 0
    density: float = DEFAULT_DENSITY
    bodies: BodyCache = field(default_factory=BodyCache)


def trial(grasp_json: dict, mesh, item: Item, column: Column, ctx: TrialContext) -> dict:
    """Simulate one grasp of ``item`` under the protocol (``column``'s simulator, axes, mass and protocol),
    cached by content: :meth:`~ccfg.synthesis.physics.simulate.SimResult.as_dict`, or ``{"error",
    "traceback"}`` (summarise with :func:`trial_summary`)."""
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.physics.assets import mesh_key
    from ccfg.synthesis.physics.simulate import TrialSpec, simulate

    simulator, axes, mass, cache, body_cache = column.simulator, column.axes, column.mass, ctx.cache, ctx.bodies
    mk = mesh_key(mesh.mesh.vertices, mesh.mesh.faces)
    g = Grasp.from_dict(grasp_json)
    # the uniform-density key is the one the Table 2 runs before real masses used
    tag = ctx.density if mass == "uniform" else f"real:{item.category}:{item.name if item.split == 'ycb' else ''}"
    parts: list[Any] = [g.joint_positions, g.palm_pose.matrix, mk, simulator, axes, ctx.seed, tag,
                        simulation_fingerprint(simulator, column.protocol)]
    legacy = column.protocol == "legacy" and _executes_targets()
    if grasp_json.get("execution") is not None and not legacy:  # the targets the trial executes
        parts.append(grasp_json["execution"])
    key = "trial:" + _digest(*parts)
    rec = cache.get(key)
    if rec is None:
        body = body_cache.get((mk, mass), lambda: _body(mesh, item, mass, ctx.density))
        try:
            spec = TrialSpec(gravity_axes=axes, seed=ctx.seed, protocol=protocol_of(column.protocol))
            rec = simulate(legacy_pose(grasp_json) if legacy else g, mesh, simulator=simulator, trials=spec,
                           body=body).as_dict()
        except Exception as exc:  # noqa: BLE001
            rec = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()[-2000:]}
        cache.put(key, rec)
    return rec


def _mesh_penetration(grasp_json: dict, mesh, cache: Cache) -> dict:
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.physics.assets import mesh_key
    from ccfg.synthesis.physics.penetration import HAND_POINTS_PER_LINK, hand_penetration

    g = Grasp.from_dict(grasp_json)
    key = "penetration:" + _digest(g.joint_positions, g.palm_pose.matrix,
                                   mesh_key(mesh.mesh.vertices, mesh.mesh.faces), HAND_POINTS_PER_LINK)
    rec = cache.get(key)
    if rec is None:
        depth = hand_penetration(g.q(), g.palm_matrix(), mesh.mesh)
        rec = cache.put(key, {"max_m": float(depth.max()), "per_link_m": [float(d) for d in depth]})
    return rec


def ground_truth_link_distances(grasp_json: dict, mesh, codes, frame) -> dict[str, Any]:
    """The links a grasp's ground-truth codes require and how far each is from its ground-truth part.

    The grasp (palm pose in the mesh's frame, metres) is measured on the object model the synthesiser builds
    from the labelled ``mesh`` and its ground-truth ``codes`` (:func:`~ccfg.synthesis.synthesize.object_model`)
    by the optimiser's own evaluation (:meth:`~ccfg.synthesis.optimizer.GraspOptimizer.evaluate`: nearest
    distance of each link's surface points to its required region), as a ground-truth grasp's
    ``link_distances`` are. Returns ``{"required": [link], "distance_m": {link: m}, "functional": bool}``.
    """
    import numpy as np
    import torch

    from ccfg.synthesis.hand.shadow_hand import TOUCH_LINKS
    from ccfg.synthesis.optimizer import GraspOptimizer, OptimizerConfig
    from ccfg.synthesis.synthesize import default_hand, object_model

    model = object_model(mesh, codes, frame=frame, units="m")
    fr = model.frame
    pose = np.asarray(grasp_json["palm_pose"]["matrix"], dtype=np.float64)  # caller frame (the mesh's), metres
    rot_n = fr.rotation @ pose[:3, :3]
    trans_n = fr.to_normalised(pose[:3, 3][None])[0]
    q = np.asarray(grasp_json["joint_positions"], dtype=np.float64)
    opt = GraspOptimizer(default_hand(), model, OptimizerConfig(), None)
    ev = opt.evaluate(torch.tensor(q[None], dtype=torch.float32), torch.tensor(rot_n[None], dtype=torch.float32),
                      torch.tensor(trans_n[None], dtype=torch.float32))
    required = [int(lk) for lk in np.flatnonzero(model.required.numpy())]
    dist = {TOUCH_LINKS[lk]: float(ev.link_distance[0, lk]) for lk in required}
    return {"required": [TOUCH_LINKS[lk] for lk in required], "distance_m": dist,
            "functional": bool(required) and all(d <= FUNCTIONAL_M for d in dist.values())}


def functional(grasp_json: dict, loaded: Loaded, cache: Cache) -> dict[str, Any]:
    """:func:`ground_truth_link_distances` of a grasp on ``loaded``'s ground truth, cached by content."""
    from ccfg.synthesis.physics.assets import mesh_key

    mesh = loaded.mesh
    key = "functional:" + _digest(grasp_json["joint_positions"], grasp_json["palm_pose"]["matrix"], loaded.codes,
                                  repr(loaded.frame), mesh_key(mesh.mesh.vertices, mesh.mesh.faces), FUNCTIONAL_M,
                                  inspect.getsource(ground_truth_link_distances))
    rec = cache.get(key)
    if rec is None:
        try:
            rec = ground_truth_link_distances(grasp_json, mesh, loaded.codes, loaded.frame)
        except Exception as exc:  # noqa: BLE001 - recorded; the row's functional is then unknown
            rec = {"error": f"{type(exc).__name__}: {exc}"}
        cache.put(key, rec)
    return rec


def trial_summary(rec: dict | None) -> dict | None:
    """A :func:`trial` record in brief: verdict, reason, mass, pieces, wall time and each axis's motion."""
    if rec is None:
        return None
    if "error" in rec:
        return {"error": rec["error"]}
    keep = ("success", "reason", "translation_m", "rotation_deg", "translation_after_close_m",
            "rotation_after_close_deg", "start_penetration_m", "self_penetration_m", "dropped_at_s", "wall_s")
    return {"success": rec["success"], "reason": rec["reason"], "mass_kg": rec["mass"]["mass_kg"],
            "volume_source": rec["mass"]["volume_source"], "pieces": rec["pieces"],
            "wall_s": rec["timings"]["total"],
            "trials": {t["axis"]: {k: t.get(k) for k in keep}
                       | {"links_closed": len(t.get("contact_links_closed") or ())} for t in rec["trials"]}}


# ------------------------------------------------------------------------------ rows
def columns_for(item: Item, variant: str, cfg: EvalConfig, six_here: bool) -> dict[str, Column]:
    """The simulated columns of one row, by field name (see :mod:`~ccfg.synthesis.tools.eval_figures`)."""
    mj = cfg.mujoco_for(item.category, item.split)
    sims: list[tuple[str, Simulator]] = [("pybullet", "pybullet")]
    if mj:
        sims.append(("mujoco", "mujoco"))
    cols: dict[str, Column] = {}
    if item.split == "ycb":
        cols["six_axis"] = Column("pybullet", SIX_AXES)
        if mj:
            cols["six_axis_mujoco"] = Column("mujoco", SIX_AXES)
        if variant == "before":
            cols["six_axis_legacy"] = Column("pybullet", SIX_AXES, protocol="legacy")
        return cols
    for name, sim in sims:
        cols[name] = Column(sim, DOWN, cfg.mass)
    if variant == "before":
        for name, sim in sims:
            cols[f"{name}_legacy"] = Column(sim, DOWN, cfg.mass, "legacy")
        return cols
    if cfg.uniform_for(variant):
        for name, sim in sims:
            cols[f"{name}_uniform"] = Column(sim, DOWN, "uniform")
    if six_here:
        cols["six_axis"] = Column("pybullet", SIX_AXES, cfg.mass)
        if mj:
            cols["six_axis_mujoco"] = Column("mujoco", SIX_AXES, cfg.mass)
    return cols


@dataclass(frozen=True)
class RowPlan:
    """One row to evaluate: an item, a code source, a variant and its columns."""

    item: Item
    source: str
    variant: str
    columns: dict[str, Column]

    def key(self, cfg_digest: str) -> str:
        """The row record's key: the configuration and the row (the code that made it is in the row's
        ``fingerprint``: a shard recomputes a row of other code, the merge takes rows of one code)."""
        cols = {k: asdict(c) for k, c in sorted(self.columns.items())}
        return "row:" + _digest(cfg_digest, self.item.name, self.item.split, self.source, self.variant, cols)


def plan(cfg: EvalConfig, items: list[Item]) -> list[RowPlan]:
    """Every row of ``items`` (per item: each source, each variant)."""
    from collections import defaultdict

    six = cfg.six_axis_categories(sorted({i.category for i in items if i.split != "ycb"}))
    rank: dict[str, int] = defaultdict(int)
    out = []
    for item in items:
        if item.split != "ycb":
            rank[item.category] += 1
        six_here = item.split != "ycb" and item.category in six and (
            cfg.six_axis_per_category is None or rank[item.category] <= cfg.six_axis_per_category)
        out += [RowPlan(item, source, variant, columns_for(item, variant, cfg, six_here))
                for source in cfg.sources for variant in cfg.variants]
    return out


def run_fingerprint(cfg: EvalConfig) -> str:
    """What decides every row: the configuration, the synthesis sources, each simulator's settings under both
    protocols, the catalog (its fingerprint) and this tool's own source."""
    import sys

    sims = {f"{s}:{p}": simulation_fingerprint(s, p) for s in ("pybullet", "mujoco") for p in ("current", "legacy")}
    return _digest(cfg.digest(), synthesis_fingerprint(), sims, catalog_fingerprint(),
                   inspect.getsource(sys.modules[__name__]))


def _verified(grasp_json: dict) -> dict | None:
    v = grasp_json.get("verified")
    if not v:
        return None
    return {k: v.get(k) for k in ("simulator", "held", "axes_held", "axes_tried", "drift_m", "rotation_deg",
                                  "seconds", "cached")}


def evaluate_row(p: RowPlan, loaded: Loaded, cfg: EvalConfig, ctx: TrialContext, synth_fp: str) -> dict:
    """One row: the variant's best grasp of the source's codes, simulated in each column."""
    from ccfg.kg.ontology import default_ontology

    item, cache = p.item, ctx.cache
    row: dict[str, Any] = {"name": item.name, "category": item.category, "split": item.split,
                           "grasp_type": default_ontology().categories[item.category].grasp_type,
                           "source": p.source, "variant": p.variant}
    grec = _grasp(loaded, p.source, grasp_options(cfg, p.variant), cache, synth_fp,
                  before_tuning() if p.variant == "before" else None)
    if "error" in grec:  # no grasp (say, predicted codes that touch nothing): a failure of every trial
        return row | {"error": grec["error"], "no_grasp_for": sorted(p.columns),
                      **({"functional": None} if p.source == "predicted" else {})}
    g = grec["grasp"]
    pen = _mesh_penetration(g, loaded.mesh, cache)
    row["grasp"] = {"synth_success": g["success"], "synth_reason": g["reason"],
                    "synth_penetration_m": g["penetration_m"], "mesh_penetration_m": pen["max_m"],
                    "touch_satisfaction": g["touch_satisfaction"], "seconds": grec.get("seconds"),
                    "rank": g.get("rank"), "grasp_type": grec.get("grasp_type"),
                    "fallback": g.get("fallback")}
    if p.variant == "verify_on":
        row["verified"] = _verified(g)
    if p.source == "predicted":
        fn = functional(g, loaded, cache)
        row["functional"] = fn.get("functional")
        row["functional_detail"] = fn
    for name, column in p.columns.items():
        row[name] = trial_summary(trial(g, loaded.mesh, item, column, ctx))
    return row


def iter_rows(cfg: EvalConfig, cache: Cache, progress: Callable[[int, int, str], None] | None = None,
              run_fp: str | None = None) -> Iterator[dict]:
    """Evaluate this shard's items (catalog headline categories first, then the scans, the others) and yield
    one row per (item, code source, variant); finished rows are cached (``row:`` records, stamped with
    ``run_fp``, default :func:`run_fingerprint`)."""
    synth_fp, run_fp = synthesis_fingerprint(), run_fp or run_fingerprint(cfg)
    items = shard_items(select(cfg), cfg.shard)
    plans = plan(cfg, items)
    ctx = TrialContext(cache, cfg.seed, cfg.density)
    by_item: dict[str, list[RowPlan]] = {}
    for p in plans:
        by_item.setdefault(p.item.name, []).append(p)
    for n, item in enumerate(items):
        loaded: Loaded | None = None
        for p in by_item[item.name]:
            key = p.key(cfg.digest())
            row = cache.get(key)
            if row is None or row.get("fingerprint") != run_fp:
                t0 = time.perf_counter()
                loaded = loaded or Loaded.of(item, cfg.seed)
                row = evaluate_row(p, loaded, cfg, ctx, synth_fp)
                row["seconds"] = time.perf_counter() - t0
                row["fingerprint"] = run_fp
                cache.put(key, row)
            yield row
        if progress:
            progress(n + 1, len(items), item.name)


def merge_rows(cfg: EvalConfig, cache: Cache) -> tuple[list[dict], list[str]]:
    """Every shard's rows from the cache alone: ``(rows, missing)`` (``missing``: ``name source variant`` of the
    rows no shard has finished). The rows must come from one code version (:func:`run_fingerprint`), not
    necessarily today's: the working tree may change after the shards ran."""
    rows, missing = [], []
    for p in plan(cfg, select(cfg)):
        row = cache.get(p.key(cfg.digest()))
        if row is None:
            missing.append(f"{p.item.name} {p.source} {p.variant}")
        else:
            rows.append(row)
    versions = {r.get("fingerprint") for r in rows}
    if len(versions) > 1:
        raise EvalError(f"the cached rows come from {len(versions)} code versions: run the shards again on one")
    return rows, missing


def shard_runs(cfg: EvalConfig, cache: Cache, fingerprint: str | None = None) -> dict[str, Any]:
    """The wall time of the shard runs of this configuration and code version (``run:`` records): per shard the
    runs and their seconds, and the span from the first start to the last end (what earlier runs of other code
    left in the cache, and saved these runs, is not counted)."""
    runs = [r for r in (cache.get(k) for k in cache.keys(f"run:{cfg.digest()}:"))
            if fingerprint is None or r.get("fingerprint") == fingerprint]
    if not runs:
        return {"runs": [], "span_s": None}
    runs.sort(key=lambda r: r["started"])
    start = min(datetime.fromisoformat(r["started"]) for r in runs)
    end = max(datetime.fromisoformat(r["finished"]) for r in runs)
    per: dict[str, float] = {}
    for r in runs:
        per[r["shard"]] = per.get(r["shard"], 0.0) + r["seconds"]
    return {"runs": runs, "per_shard_s": per, "span_s": (end - start).total_seconds(),
            "objects": sum(r["items"] for r in runs if r.get("complete"))}


def catalog_fingerprint() -> dict[str, Any] | None:
    from ccfg.kg import store
    from ccfg.kg.catalog.build import FINGERPRINT_META
    from ccfg.kg.store.db import make_engine, session_scope

    engine = make_engine()
    try:
        with session_scope(engine) as s:
            return store.get_meta(s, FINGERPRINT_META)
    finally:
        engine.dispose()


def evaluate(cfg: EvalConfig, cache_path: Path, progress: Callable[[int, int, str], None] | None = None,
             command: str = "", merge: bool = False) -> dict[str, Any]:
    """Run (or resume) this shard of the evaluation, or with ``merge`` build the report of every shard from the
    cache alone (:class:`EvalError` if a row is missing); returns the full report (figures, settings, rows,
    the shards' wall time)."""
    from ccfg.kg.settings import get_settings
    from ccfg.synthesis.physics.assets import VHACD_PARAMS
    from ccfg.synthesis.physics.simulate import simulator_settings

    t0 = time.perf_counter()
    cache = Cache(cache_path)
    if merge:
        rows, missing = merge_rows(cfg, cache)
        if missing:
            raise EvalError(f"{len(missing)} rows not in the cache yet (run the shards first), e.g. {missing[0]}")
    else:
        started, run_fp = datetime.now(UTC).isoformat(), run_fingerprint(cfg)
        rows = list(iter_rows(cfg, cache, progress, run_fp))
        names = {r["name"] for r in rows}
        cache.put(f"run:{cfg.digest()}:{cfg.shard[0]}/{cfg.shard[1]}:{started}",
                  {"shard": f"{cfg.shard[0]}/{cfg.shard[1]}", "started": started,
                   "finished": datetime.now(UTC).isoformat(), "seconds": time.perf_counter() - t0,
                   "items": len(names), "rows": len(rows), "complete": True, "command": command,
                   "machine": describe_text(), "fingerprint": run_fp})
    legacy = legacy_protocol()
    wall = shard_runs(cfg, cache, rows[0].get("fingerprint") if rows else None)
    return {
        "command": command, "seed": cfg.seed, "config": asdict(cfg), "machine": describe_text(),
        "ccfg_home": str(get_settings().home), "catalog_fingerprint": catalog_fingerprint(),
        "simulator": "pybullet (Table 2 rows), mujoco (cross-check)",
        "protocol": PROTOCOL.as_dict(),
        "legacy_protocol": legacy.as_dict() | ({"legacy_close_rad": LEGACY_CLOSE_RAD} if _executes_targets() else {}),
        "settings": {"pybullet": simulator_settings("pybullet"), "mujoco": simulator_settings("mujoco"),
                     "vhacd": VHACD_PARAMS, "density_kg_m3": cfg.density},
        "figures": figures(rows), "rows": rows, "seconds": time.perf_counter() - t0, "wall": wall,
        "merged": merge, "code_fingerprint": rows[0].get("fingerprint") if rows else None,
        "code_changed_since": bool(rows) and rows[0].get("fingerprint") != run_fingerprint(cfg),
    }
