"""Table 2: simulated success of the best synthesised grasp per object, catalog test split and YCB scans.

For every selected catalog test object (``per_category`` per category, all 49 test categories) the best
of ``k`` grasps (:meth:`~ccfg.synthesis.inputs.GraspInput.synthesize`, ``rotation_prior="default"``) is
simulated under :data:`~ccfg.synthesis.physics.protocol.PROTOCOL`: gravity along the object's -z in
pybullet (the Table 2 row), the same trial in MuJoCo (the cross-check), and, for the categories chosen
by ``six_axis``, gravity along each of the six axes in pybullet (the stricter row). YCB scans (arbitrary
frames) get the six-axis row in both simulators. Touch codes come from the ontology's part labels
(``ground_truth``, the upper bound) or from the touch-code predictor (``predicted``, the full pipeline:
:func:`predicted_input`: ``ccfg.models.transfer.TouchCodePredictor``, groups predicted, no category given).

Everything is cached in a JSONL file keyed by content (object mesh, codes, synthesis sources, grasp,
protocol, simulator settings), so an interrupted run resumes where it stopped and a changed input is
recomputed. Rates are fractions 0-1; a row's ``seen_avg`` / ``unseen_avg`` is the mean of its
per-category rates (the paper's per-category table), ``objects`` rates are over objects.

Over 500 lines because the Table 2 evaluation (selection, the resumable cache, both simulators, the six-
axis and YCB rows and the report) is one tool run end to end; the simulation itself lives in
:mod:`ccfg.synthesis.physics`.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import statistics
import time
import traceback
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ccfg.kg.machine import describe_text
from ccfg.synthesis.physics.mass import DEFAULT_DENSITY
from ccfg.synthesis.physics.protocol import DOWN, PROTOCOL, SIX_AXES
from ccfg.synthesis.physics.simulate import BodyCache

if TYPE_CHECKING:
    from ccfg.synthesis.physics.simulate import Simulator

#: The categories of the paper's Table 2.
HEADLINE_SEEN = ("bottle", "knife", "mouse", "gun")
HEADLINE_UNSEEN = ("drill", "electric_teapot", "trigger_sprayer", "flashlight")
SOURCES = ("ground_truth", "predicted")
#: Modules whose source decides the synthesised grasps (their hash, with the rotation prior's weights,
#: keys the grasp cache).
SYNTHESIS_MODULES = ("synthesis.synthesize", "synthesis.optimizer", "synthesis.losses", "synthesis.object_model",
                     "synthesis.pregrasp", "synthesis.inputs", "synthesis.grasp", "synthesis.rotation",
                     "synthesis.grasp_types", "synthesis.grasp_quality", "synthesis.options",
                     "synthesis.hand.shadow_hand", "synthesis.hand.kinematics", "models.rotation_prior.model",
                     "kg.mesh.frame", "kg.mesh.labelled")


@dataclass
class EvalConfig:
    """What to evaluate (see the module docstring)."""

    per_category: int = 10
    seed: int = 0
    k: int = 8
    rotation_prior: str = "default"
    six_axis: str = "headline"  # "headline", "all" or "none"
    six_axis_per_category: int | None = None  # the six-axis row on the first n objects of a category (None: all)
    mujoco: str = "all"  # MuJoCo cross-check for "all", "headline" (Table 2 categories and scans) or "none"
    ycb: bool = True
    catalog: bool = True
    sources: tuple[str, ...] = SOURCES
    density: float = DEFAULT_DENSITY
    categories: list[str] | None = None
    mass: str = "real"  # "real": the ontology's masses (and a uniform-density pybullet row beside); "uniform"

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


# ------------------------------------------------------------------------------ cache
class Cache:
    """An append-only JSONL file of ``{"key": ..., "value": ...}`` records (last one wins)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.data: dict[str, Any] = {}
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:  # a line cut by a crash
                    continue
                self.data[rec["key"]] = rec["value"]

    def get(self, key: str) -> Any:
        return self.data.get(key)

    def put(self, key: str, value: Any) -> Any:
        self.data[key] = value
        with open(self.path, "a") as f:
            f.write(json.dumps({"key": key, "value": value}) + "\n")
        return value


def _digest(*parts: Any) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode() if not isinstance(p, bytes) else p)
    return h.hexdigest()[:24]


def synthesis_fingerprint() -> str:
    """Hash of the source of the modules that decide grasps (a change recomputes cached grasps)."""
    import importlib

    from ccfg.models.weights import weight_path

    src = [inspect.getsource(importlib.import_module(f"ccfg.{m}")) for m in SYNTHESIS_MODULES]
    prior = weight_path("rotation_prior.pt")
    return _digest(*src, prior.read_bytes() if prior.is_file() else b"no prior")


def simulation_fingerprint(simulator: str) -> str:
    """Hash of what decides a verdict besides the grasp and the object: the physics version, the protocol,
    the simulator's settings and the decomposition parameters (a change recomputes cached trials)."""
    from ccfg.synthesis.physics.assets import VHACD_PARAMS, refine_params
    from ccfg.synthesis.physics.simulate import PHYSICS_VERSION, simulator_settings

    return _digest(PHYSICS_VERSION, simulator, PROTOCOL.as_dict(), simulator_settings(simulator), VHACD_PARAMS,
                   refine_params())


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


def ycb_items() -> list[Item]:
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.scans.ycb import labelled_names, labelled_scan

    onto = default_ontology()

    def loader(name: str):
        def load():
            scan = labelled_scan(name)
            return scan.mesh, list(scan.touch_codes), onto.categories[scan.category].grasp_type, "pca"
        return load

    items = []
    for name in labelled_names():
        cat = _scan_category(name)
        items.append(Item(name, cat, "ycb", loader(name)))
    return items


def _scan_category(name: str) -> str:
    from ccfg.kg.scans.ycb import scan_specs

    return str(scan_specs()[name]["category"])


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
def _grasp(item: Item, source: str, cfg: EvalConfig, cache: Cache, synth_fp: str):
    """``(grasp record, mesh)``; the record holds the grasp JSON or an error."""
    from ccfg.synthesis.options import GraspOptions, parse_rotation_prior
    from ccfg.synthesis.physics.assets import mesh_key
    from ccfg.synthesis.synthesize import GraspTarget, synthesize

    mesh, codes, grasp_type, frame = item.load()
    obj, ident = mesh, {"codes": codes}
    if source == "predicted":
        predictor()  # loaded outside the try: a predictor that cannot load is no failed prediction
        try:
            obj, frame, grasp_type, ident = predicted_input(mesh, cfg.seed)
        except Exception as exc:  # noqa: BLE001 - a failed prediction is a failed pipeline, reported
            return {"error": f"prediction: {type(exc).__name__}: {exc}"}, mesh
    key = "grasp:" + _digest(item.name, source, ident, grasp_type, repr(frame), cfg.seed, cfg.k, cfg.rotation_prior,
                             synth_fp, mesh_key(mesh.mesh.vertices, mesh.mesh.faces))
    rec = cache.get(key)
    if rec is None:
        t0 = time.perf_counter()
        try:
            target = GraspTarget(obj=obj, touch_codes=codes if source == "ground_truth" else None,
                                 grasp_type=grasp_type, frame=frame, units="m")
            opts = GraspOptions(k=cfg.k, seed=cfg.seed, rotation_prior=parse_rotation_prior(cfg.rotation_prior))
            g = synthesize(target, opts)[0]
            rec = {"grasp": g.to_dict(), "seconds": time.perf_counter() - t0, "grasp_type": grasp_type}
        except Exception as exc:  # noqa: BLE001 - recorded and reported, never hidden
            rec = {"error": f"{type(exc).__name__}: {exc}"}
        cache.put(key, rec)
    return rec, mesh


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
    """One simulated column of a row: the simulator, the gravity axes and the mass (``"real"``: the ontology's,
    a scan's own; ``"uniform"``: the context's density)."""

    simulator: Simulator
    axes: tuple[str, ...]
    mass: str = "real"


@dataclass(frozen=True)
class TrialContext:
    """What every trial of one evaluation shares: the result cache, the disturbance seed, the uniform density
    and the last few rigid bodies (keyed by mesh and mass: an object's real-mass and uniform bodies both kept)."""

    cache: Cache
    seed: int = 0
    density: float = DEFAULT_DENSITY
    bodies: BodyCache = field(default_factory=BodyCache)


def trial(grasp_json: dict, mesh, item: Item, column: Column, ctx: TrialContext) -> dict:
    """Simulate one grasp of ``item`` under the protocol (``column``'s simulator, axes and mass), cached by
    content: :meth:`~ccfg.synthesis.physics.simulate.SimResult.as_dict`, or ``{"error", "traceback"}``
    (summarise with :func:`trial_summary`)."""
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.physics.assets import mesh_key
    from ccfg.synthesis.physics.simulate import TrialSpec, simulate

    simulator, axes, mass, cache, body_cache = column.simulator, column.axes, column.mass, ctx.cache, ctx.bodies
    mk = mesh_key(mesh.mesh.vertices, mesh.mesh.faces)
    g = Grasp.from_dict(grasp_json)
    # the uniform-density key is the one the Table 2 runs before real masses used
    tag = ctx.density if mass == "uniform" else f"real:{item.category}:{item.name if item.split == 'ycb' else ''}"
    key = "trial:" + _digest(g.joint_positions, g.palm_pose.matrix, mk, simulator, axes, ctx.seed, tag,
                             simulation_fingerprint(simulator))
    rec = cache.get(key)
    if rec is None:
        body = body_cache.get((mk, mass), lambda: _body(mesh, item, mass, ctx.density))
        try:
            rec = simulate(g, mesh, simulator=simulator, trials=TrialSpec(gravity_axes=axes, seed=ctx.seed),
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


def trial_summary(rec: dict | None) -> dict | None:
    """A :func:`trial` record in brief: verdict, reason, mass, pieces, wall time and each axis's motion."""
    if rec is None:
        return None
    if "error" in rec:
        return {"error": rec["error"]}
    trials = rec["trials"]
    return {"success": rec["success"], "reason": rec["reason"], "mass_kg": rec["mass"]["mass_kg"],
            "volume_source": rec["mass"]["volume_source"], "pieces": rec["pieces"],
            "wall_s": rec["timings"]["total"],
            "trials": {t["axis"]: {k: t[k] for k in (
                "success", "reason", "translation_m", "rotation_deg", "translation_after_close_m",
                "rotation_after_close_deg", "start_penetration_m", "self_penetration_m", "dropped_at_s", "wall_s")}
                | {"links_closed": len(t["contact_links_closed"])} for t in trials}}


def iter_rows(cfg: EvalConfig, cache: Cache, progress: Callable[[int, int, str], None] | None = None
              ) -> Iterator[dict]:
    """Evaluate every item (catalog first, then YCB) and yield one row per (item, code source)."""
    from ccfg.kg.ontology import default_ontology

    synth_fp = synthesis_fingerprint()
    items = catalog_items(cfg) if cfg.catalog else []
    cats = sorted({i.category for i in items})
    six = cfg.six_axis_categories(cats)
    scans = ycb_items() if cfg.ycb else []
    # the Table 2 categories first, then the scans, then the other categories: a partial run has the headline
    first = [i for i in items if i.category in HEADLINE_SEEN + HEADLINE_UNSEEN]
    all_items = first + scans + [i for i in items if i not in first]
    ctx = TrialContext(cache, cfg.seed, cfg.density)
    grasp_types = {c: cat.grasp_type for c, cat in default_ontology().categories.items()}
    rank: dict[str, int] = defaultdict(int)
    for n, item in enumerate(all_items):
        rank[item.category] += 1
        six_here = item.category in six and (cfg.six_axis_per_category is None
                                             or rank[item.category] <= cfg.six_axis_per_category)
        for source in cfg.sources:
            row: dict[str, Any] = {"name": item.name, "category": item.category, "split": item.split,
                                   "grasp_type": grasp_types.get(item.category), "source": source}
            grec, mesh = _grasp(item, source, cfg, cache, synth_fp)
            if "error" in grec:  # no grasp (say, predicted codes that touch nothing): a failure of every trial
                row["error"] = grec["error"]
                mj = cfg.mujoco_for(item.category, item.split)
                row["no_grasp_for"] = (["six_axis"] + (["six_axis_mujoco"] if mj else []) if item.split == "ycb"
                                       else ["pybullet"] + (["mujoco"] if mj else []) + (["six_axis"] if six_here
                                                                                          else [])
                                       + (["pybullet_uniform"] if cfg.mass == "real" else []))
                yield row
                continue
            g = grec["grasp"]
            pen = _mesh_penetration(g, mesh, cache)
            row["grasp"] = {"synth_success": g["success"], "synth_reason": g["reason"],
                            "synth_penetration_m": g["penetration_m"], "mesh_penetration_m": pen["max_m"],
                            "touch_satisfaction": g["touch_satisfaction"], "seconds": grec.get("seconds")}
            mujoco = cfg.mujoco_for(item.category, item.split)
            def trial_of(simulator, axes, mass=None, g=g, mesh=mesh, item=item):
                return trial_summary(trial(g, mesh, item, Column(simulator, axes, mass or cfg.mass), ctx))

            if item.split == "ycb":
                row["six_axis"] = trial_of("pybullet", SIX_AXES)
                if mujoco:
                    row["six_axis_mujoco"] = trial_of("mujoco", SIX_AXES)
            else:
                row["pybullet"] = trial_of("pybullet", DOWN)
                if cfg.mass == "real":
                    row["pybullet_uniform"] = trial_of("pybullet", DOWN, "uniform")
                if mujoco:
                    row["mujoco"] = trial_of("mujoco", DOWN)
                if six_here:
                    row["six_axis"] = trial_of("pybullet", SIX_AXES)
            yield row
        if progress:
            progress(n + 1, len(all_items), item.name)


# ------------------------------------------------------------------------------ summaries
def _ok(summary: dict | None) -> bool | None:
    if summary is None or "error" in summary:
        return None
    return bool(summary["success"])


def _verdict(row: dict, field_: str) -> bool | None:
    """A row's verdict for ``field_``: the trial's, ``False`` where the pipeline gave no grasp to try."""
    if field_ in row.get("no_grasp_for", ()):
        return False
    return _ok(row.get(field_))


def _rates(rows: list[dict], field_: str) -> dict[str, Any] | None:
    """Per-category success of ``field_`` (pybullet / mujoco / six_axis) and the seen / unseen means."""
    by_cat: dict[str, list[bool]] = defaultdict(list)
    split: dict[str, str] = {}
    for r in rows:
        ok = _verdict(r, field_)
        if ok is not None:
            by_cat[r["category"]].append(ok)
            split[r["category"]] = r["split"]
    if not by_cat:
        return None
    per = {c: sum(v) / len(v) for c, v in sorted(by_cat.items())}
    out: dict[str, Any] = {"per_category": per, "objects_per_category": {c: len(v) for c, v in sorted(by_cat.items())}}
    for s in ("seen", "unseen"):
        cs = [c for c in per if split[c] == s]
        out[f"{s}_avg"] = statistics.fmean(per[c] for c in cs) if cs else None
        flat = [x for c in cs for x in by_cat[c]]
        out[f"{s}_objects"] = {"n": len(flat), "rate": sum(flat) / len(flat) if flat else None}
    for name, headline in (("headline_seen", HEADLINE_SEEN), ("headline_unseen", HEADLINE_UNSEEN)):
        have = [c for c in headline if c in per]
        out[f"{name}_avg"] = statistics.fmean(per[c] for c in have) if have else None
    return out


def _reasons(rows: list[dict], field_: str) -> dict[str, int]:
    c: Counter = Counter()
    for r in rows:
        if field_ in r.get("no_grasp_for", ()):
            c["no_grasp"] += 1
        s = r.get(field_)
        if s and "error" not in s and not s["success"]:
            c[s["reason"]] += 1
    return dict(c.most_common())


def _agreement(rows: list[dict]) -> dict[str, Any] | None:
    pairs = [(_ok(r.get("pybullet")), _ok(r.get("mujoco"))) for r in rows]
    known = [(a, b) for a, b in pairs if a is not None and b is not None]
    if not known:
        return None
    table = Counter(f"pybullet_{'ok' if a else 'fail'}/mujoco_{'ok' if b else 'fail'}" for a, b in known)
    return {"rate": sum(a == b for a, b in known) / len(known), "n": len(known), "table": dict(table),
            "mujoco_rate": sum(b for _, b in known) / len(known)}


def _brief(summary: dict, axis: str = "-z") -> dict[str, Any]:
    t = summary["trials"][axis]
    return {"success": t["success"], "reason": t["reason"], "translation_mm": round(1000 * t["translation_m"], 1),
            "rotation_deg": round(t["rotation_deg"], 1),
            "start_penetration_mm": round(1000 * t["start_penetration_m"], 1), "dropped_at_s": t["dropped_at_s"]}


def _disagreements(rows: list[dict]) -> dict[str, Any]:
    """The grasps on which pybullet and MuJoCo disagree, and how many are near the thresholds.

    A disagreement is *borderline* when the failing simulator kept the object (not dropped) within 1.5x
    the translation and rotation limits: a small difference of physics flips the verdict.
    """
    out = []
    for r in rows:
        pb, mj = r.get("pybullet"), r.get("mujoco")
        if _ok(pb) is None or _ok(mj) is None or _ok(pb) == _ok(mj):
            continue
        assert pb is not None and mj is not None  # _ok(None) is None
        a, b = _brief(pb), _brief(mj)
        failed = a if not a["success"] else b
        borderline = (failed["dropped_at_s"] is None and failed["translation_mm"] < 1500 * PROTOCOL.max_translation_m
                      and failed["rotation_deg"] < 1.5 * PROTOCOL.max_rotation_deg)
        out.append({"name": r["name"], "category": r["category"], "pybullet": a, "mujoco": b,
                    "borderline": borderline})
    return {"n": len(out), "borderline": sum(d["borderline"] for d in out),
            "pybullet_only_fails": sum(not d["pybullet"]["success"] for d in out), "cases": out}


def _penetration(rows: list[dict]) -> dict[str, Any] | None:
    g = [r["grasp"] for r in rows if "grasp" in r]
    if not g:
        return None
    mesh = np.array([x["mesh_penetration_m"] for x in g])
    est = np.array([x["synth_penetration_m"] for x in g])
    return {"n": len(g), "mesh_median_mm": float(np.median(mesh) * 1000), "mesh_max_mm": float(mesh.max() * 1000),
            "mesh_le_5mm": float(np.mean(mesh <= 0.005)), "estimate_le_5mm": float(np.mean(est <= 0.005)),
            "estimate_ok_mesh_over_5mm": int(np.sum((est <= 0.005) & (mesh > 0.005))),
            "synth_success_rate": float(np.mean([x["synth_success"] for x in g]))}


def _closed_reference(rows: list[dict], field_: str = "pybullet", axis: str = "-z") -> float | None:
    """Success rate if the motion were measured from the end of closing (diagnostic)."""
    ok = []
    for r in rows:
        s = r.get(field_)
        if s and "error" not in s:
            t = s["trials"][axis]
            ok.append(t["dropped_at_s"] is None and t["translation_after_close_m"] < PROTOCOL.max_translation_m
                      and t["rotation_after_close_deg"] < PROTOCOL.max_rotation_deg)
    return sum(ok) / len(ok) if ok else None


def summarise(rows: list[dict]) -> dict[str, Any]:
    """The report's figures from the rows (see the module docstring)."""
    out: dict[str, Any] = {}
    for source in SOURCES:
        rs = [r for r in rows if r["source"] == source and r["split"] != "ycb"]
        ycb = [r for r in rows if r["source"] == source and r["split"] == "ycb"]
        if not rs and not ycb:
            out[source] = None
            continue
        block: dict[str, Any] = {"pybullet": _rates(rs, "pybullet"), "mujoco": _rates(rs, "mujoco"),
                                 "uniform_density": _rates(rs, "pybullet_uniform"),
                                 "six_axis": _rates(rs, "six_axis"), "agreement_mujoco": _agreement(rs),
                                 "failure_reasons": _reasons(rs, "pybullet"),
                                 "failure_reasons_mujoco": _reasons(rs, "mujoco"),
                                 "failure_reasons_six_axis": _reasons(rs, "six_axis"),
                                 "penetration": _penetration(rs), "success_from_closed": _closed_reference(rs),
                                 "disagreements": _disagreements(rs),
                                 "errors": [{"name": r["name"], "error": r["error"]} for r in rs if "error" in r]}
        per_obj = {r["name"]: _verdict(r, "six_axis") for r in ycb if "grasp" in r or "no_grasp_for" in r}
        per_obj_mj = {r["name"]: _verdict(r, "six_axis_mujoco") for r in ycb if "grasp" in r or "no_grasp_for" in r}
        vals = [v for v in per_obj.values() if v is not None]
        vals_mj = [v for v in per_obj_mj.values() if v is not None]
        block["ycb"] = {"avg": sum(vals) / len(vals) if vals else None, "per_object": per_obj,
                        "mujoco_avg": sum(vals_mj) / len(vals_mj) if vals_mj else None,
                        "mujoco_per_object": per_obj_mj, "failure_reasons": _reasons(ycb, "six_axis"),
                        "penetration": _penetration(ycb),
                        "errors": [{"name": r["name"], "error": r["error"]} for r in ycb if "error" in r]}
        out[source] = block
    return out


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
             command: str = "") -> dict[str, Any]:
    """Run (or resume) the evaluation; returns the full report (figures, settings, rows)."""
    from ccfg.kg.settings import get_settings
    from ccfg.synthesis.physics.assets import VHACD_PARAMS
    from ccfg.synthesis.physics.simulate import simulator_settings

    t0 = time.perf_counter()
    cache = Cache(cache_path)
    rows = list(iter_rows(cfg, cache, progress))
    figures = summarise(rows)
    return {
        "command": command, "seed": cfg.seed, "config": asdict(cfg), "machine": describe_text(),
        "ccfg_home": str(get_settings().home), "catalog_fingerprint": catalog_fingerprint(),
        "simulator": "pybullet (Table 2 rows), mujoco (cross-check)",
        "protocol": PROTOCOL.as_dict(), "settings": {"pybullet": simulator_settings("pybullet"),
                                                     "mujoco": simulator_settings("mujoco"),
                                                     "vhacd": VHACD_PARAMS, "density_kg_m3": cfg.density},
        "figures": figures, "rows": rows, "seconds": time.perf_counter() - t0,
    }


def headline(report: dict[str, Any]) -> dict[str, Any]:
    """What `ccfg eval grasps` prints: ``predicted``, ``ground_truth``, ``six_axis``, ``ycb``, ``agreement_mujoco``."""
    f = report["figures"]

    def row(block):
        if not block or not block.get("pybullet"):
            return None
        r = block["pybullet"]
        return {"seen_avg": r["seen_avg"], "unseen_avg": r["unseen_avg"], "per_category": r["per_category"],
                "headline_seen_avg": r["headline_seen_avg"], "headline_unseen_avg": r["headline_unseen_avg"]}

    best = f.get("predicted") or f.get("ground_truth") or {}
    src = "predicted" if f.get("predicted") else "ground_truth"
    six = (best.get("six_axis") or {})
    ycb = best.get("ycb") or {}
    agree = best.get("agreement_mujoco") or {}
    def uniform(block):
        r = (block or {}).get("uniform_density")
        return None if not r else {k: r[k] for k in ("seen_avg", "unseen_avg", "headline_seen_avg",
                                                     "headline_unseen_avg", "per_category")}

    return {"predicted": row(f.get("predicted")), "ground_truth": row(f.get("ground_truth")),
            "uniform_density": {"predicted": uniform(f.get("predicted")),
                                "ground_truth": uniform(f.get("ground_truth"))},
            "masses": "predicted and ground_truth rows: real masses (the ontology's masses section; a YCB scan's "
                      f"own); uniform_density: the same grasps at "
                      f"{report.get('settings', {}).get('density_kg_m3', DEFAULT_DENSITY):.0f} kg/m^3",
            "six_axis": {"seen_avg": six.get("seen_avg"), "unseen_avg": six.get("unseen_avg"), "codes": src,
                         "per_category": six.get("per_category")},
            "ycb": {"avg": ycb.get("avg"), "per_object": ycb.get("per_object"), "codes": src},
            "agreement_mujoco": agree.get("rate")}
