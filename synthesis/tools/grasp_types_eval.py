"""Grasp types at real masses: each type's criterion, mesh penetration and simulated holding, before and
after the grasp-type changes, on catalog test objects and the YCB scans (``reports/grasp_types.*``).

For each grasp type ``per_type`` catalog test objects, taken in turn from its categories (so a type of
two categories, key, gets more per category), and every labelled YCB scan. Each object's best grasp
of ``k`` (ground-truth touch codes: the synthesis is judged, not the transfer) is made twice: ``after``
(``success="holding"``, the object's real mass given to the holding measure) and ``before``
(``success="contact"``: the synthesiser as it was). Each grasp is measured: every required link within
1 cm (``contact``), its type's criterion (:mod:`ccfg.synthesis.grasp_types`) as the grasp record carries it
(``Grasp.criterion``: assessed by the synthesiser where contact and penetration passed; ``criterion`` is the
fraction met of the assessed grasps, ``criterion_assessed`` how many were; the ``before`` grasps, made with
``success="contact"``, carry none), the deepest hand point inside the mesh <= 5 mm (``penetration_ok``),
and simulated in pybullet (gravity along the object's -z; six axes for the scans, whose frames are
arbitrary) at the real mass (:func:`~ccfg.synthesis.physics.mass.real_mass_properties`) and at the
uniform density of the Table 2 runs (``success_uniform``). ``flag_agrees``: the grasp's ``success`` flag
equals the real-mass verdict.

Cached in JSONL files (one per shard, ``--shard i/n`` splits the objects so two processes share the
cores; the report pass reads them all).
"""

from __future__ import annotations

import json
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ccfg.kg.machine import describe_text
from ccfg.synthesis.physics.mass import DEFAULT_DENSITY
from ccfg.synthesis.physics.protocol import DOWN, SIX_AXES
from ccfg.synthesis.physics.runner import TrialSpec
from ccfg.synthesis.tools.eval_grasps import (
    Cache,
    Column,
    Item,
    TrialContext,
    _digest,
    _mesh_penetration,
    synthesis_fingerprint,
    trial,
    trial_summary,
)

if TYPE_CHECKING:
    from ccfg.synthesis.synthesize import SuccessChoice

VARIANTS = ("after", "before")
KEYS = ("n", "contact", "criterion", "penetration_ok", "success_real_mass", "success_uniform", "flag_agrees")
PENETRATION_M = 0.005


@dataclass
class TypesConfig:
    per_type: int = 10
    k: int = 8
    seed: int = 0
    ycb: bool = True
    shard: tuple[int, int] = (0, 1)
    grasp_types: list[str] | None = None
    steps: tuple[int, int] | None = None  # optimiser steps (default the synthesiser's; tests use fewer)


class ShardCache(Cache):
    """A :class:`Cache` that reads every ``*.jsonl`` in its folder and appends to its own shard file."""

    def __init__(self, folder: Path, shard: int):
        super().__init__(Path(folder) / f"shard-{shard}.jsonl")
        for other in sorted(Path(folder).glob("*.jsonl")):
            if other != self.path:
                for line in other.read_text().splitlines():
                    try:
                        rec = json.loads(line)
                    except json.JSONDecodeError:
                        continue
                    self.data.setdefault(rec["key"], rec["value"])


def select(cfg: TypesConfig) -> list[tuple[str, str, str, str]]:
    """``(name, category, grasp type, split)``: catalog test objects per type in turn over its
    categories, then the YCB scans."""
    from ccfg.kg.catalog.build import first_objects
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.scans.ycb import labelled_names, scan_specs

    onto = default_ontology()
    types = cfg.grasp_types or list(onto.grasp_types)
    out = []
    for t in types:
        cats = [c for c, cat in onto.categories.items() if cat.grasp_type == t]
        by_cat: dict[str, list[str]] = defaultdict(list)
        for key, cat, _split in first_objects("test", cfg.per_type, cats):
            by_cat[cat].append(key)
        picked: list[tuple[str, str]] = []
        for i in range(cfg.per_type):
            picked += [(by_cat[c][i], c) for c in cats if i < len(by_cat[c])]
        out += [(key, c, t, "catalog") for key, c in picked[: cfg.per_type]]
    if cfg.ycb:
        specs = scan_specs()
        for name in labelled_names():
            cat = str(specs[name]["category"])
            if onto.categories[cat].grasp_type in types:
                out.append((name, cat, onto.categories[cat].grasp_type, "ycb"))
    return out


def _load(name: str, split: str):
    """``(LabelledMesh in metres, codes, frame)``."""
    if split == "ycb":
        from ccfg.kg.scans.ycb import labelled_scan

        scan = labelled_scan(name)
        return scan.mesh, list(scan.touch_codes), "pca"
    from ccfg.synthesis.inputs import from_store

    gi = from_store(name)
    return gi.mesh_in_metres(), list(gi.touch_codes), gi.frame


def recorded_criterion(g) -> dict[str, Any]:
    """A grasp's criterion and holding measure as its record carries them (synthesize's own assessment,
    ``Grasp.criterion`` / ``Grasp.holding``): ``criterion`` ``None`` where it was not assessed (contact or
    penetration already failed, or ``success="contact"``).

    It replaced a recomputation of the criterion on the object model (surface points from a second FK pass, then
    :func:`~ccfg.synthesis.grasp_types.assess`) after the two were compared on every candidate (k = 8, seed 0,
    real masses) of the 17 labelled YCB scans: of 136 candidates 65 were assessed, and on all 65 the recorded
    and the recomputed criterion agreed, as did the holding measure's verdict."""
    crit, hold = g.criterion, g.holding
    return {"criterion": None if crit is None else crit.met, "measures": None if crit is None else crit.measures,
            "criterion_reason": None if crit is None else crit.reason,
            "holding": None if hold is None else hold.model_dump(mode="json")}


def _simulated(grasp_json: dict, lm, item: Item, axes: tuple[str, ...], mass: str, ctx: TrialContext) -> dict:
    """The pybullet trial of a grasp (:func:`~ccfg.synthesis.tools.eval_grasps.trial`) in brief: ``success``,
    ``reason``, ``wall_s``, or ``error``."""
    s = trial_summary(trial(grasp_json, lm, item, Column("pybullet", axes, mass), ctx))
    assert s is not None  # a trial always leaves a record
    return {"error": s["error"]} if "error" in s else {k: s[k] for k in ("success", "reason", "wall_s")}


def iter_rows(cfg: TypesConfig, cache: Cache, progress: Callable[[int, int, str], None] | None = None
              ) -> Iterator[dict]:
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics.assets import mesh_key
    from ccfg.synthesis.physics.mass import real_mass_properties
    from ccfg.synthesis.synthesize import GraspTarget, synthesize

    synth_fp = synthesis_fingerprint()
    # the protocol's default disturbance seed (the grasps' ``cfg.seed`` seeds the synthesis only)
    ctx = TrialContext(cache, seed=TrialSpec().seed, density=DEFAULT_DENSITY)
    items = select(cfg)
    i, n = cfg.shard
    mine = [it for j, it in enumerate(items) if j % n == i]
    for done, (name, cat, gtype, split) in enumerate(mine):
        lm, codes, frame = _load(name, split)
        real, minfo = real_mass_properties(lm.mesh, cat, labelled=lm, scan=name if split == "ycb" else None)
        item = Item(name, cat, split, load=lambda: None)
        axes = SIX_AXES if split == "ycb" else DOWN
        for variant in VARIANTS if split == "catalog" else ("after",):
            mode: SuccessChoice = "holding" if variant == "after" else "contact"
            key = "gt-grasp:" + _digest(name, variant, codes, gtype, repr(frame), cfg.seed, cfg.k, real.mass, synth_fp,
                                        mesh_key(lm.mesh.vertices, lm.mesh.faces), cfg.steps)
            rec = cache.get(key)
            if rec is None:
                t0 = time.perf_counter()
                try:
                    target = GraspTarget(obj=lm, touch_codes=codes, grasp_type=gtype, frame=frame, units="m")
                    opts = GraspOptions(k=cfg.k, seed=cfg.seed, rotation_prior="default", success=mode,
                                        mass_kg=real.mass, steps=cfg.steps)
                    g = synthesize(target, opts)[0]
                    rec = {"grasp": g.to_dict(), "seconds": time.perf_counter() - t0}
                except Exception as exc:  # noqa: BLE001
                    rec = {"error": f"{type(exc).__name__}: {exc}"}
                cache.put(key, rec)
            row: dict[str, Any] = {"name": name, "category": cat, "grasp_type": gtype, "split": split,
                                   "variant": variant, "mass": minfo}
            if "error" in rec:
                yield row | {"error": rec["error"]}
                continue
            g = Grasp.from_dict(rec["grasp"])
            pen = _mesh_penetration(rec["grasp"], lm, cache)
            row |= {"flag": g.success, "flag_reason": g.reason, "seconds": rec["seconds"],
                    "contact": all(ld.touching for ld in g.link_distances if ld.required),
                    **recorded_criterion(g),
                    "mesh_penetration_m": pen["max_m"], "penetration_ok": pen["max_m"] <= PENETRATION_M,
                    "sim_real": _simulated(rec["grasp"], lm, item, axes, "real", ctx),
                    "sim_uniform": (_simulated(rec["grasp"], lm, item, axes, "uniform", ctx) if split == "catalog"
                                    else None)}
            yield row
        if progress:
            progress(done + 1, len(mine), name)


def _rate(rows: list[dict], f: Callable[[dict], bool | None]) -> float | None:
    vals = [v for v in (f(r) for r in rows) if v is not None]
    return round(sum(vals) / len(vals), 4) if vals else None


def _ok(sim: dict | None) -> bool | None:
    return None if sim is None or "error" in sim else bool(sim["success"])


def block(rows: list[dict]) -> dict[str, Any]:
    """The report keys of a set of rows (fractions 0-1); a row without a grasp fails every test."""
    return {"n": len(rows),
            "contact": _rate(rows, lambda r: r.get("contact", False)),
            "criterion": _rate(rows, lambda r: r.get("criterion")),
            "criterion_assessed": _rate(rows, lambda r: r.get("criterion") is not None),
            "penetration_ok": _rate(rows, lambda r: r.get("penetration_ok", False)),
            "success_real_mass": _rate(rows, lambda r: _ok(r.get("sim_real")) if "error" not in r else False),
            "success_uniform": _rate(rows, lambda r: _ok(r.get("sim_uniform")) if "error" not in r else False),
            "flag_agrees": _rate(rows, lambda r: (None if _ok(r.get("sim_real")) is None
                                                  else r["flag"] == _ok(r["sim_real"])) if "error" not in r else None)}


def summarise(rows: list[dict]) -> dict[str, Any]:
    cat = [r for r in rows if r["split"] == "catalog"]
    after = [r for r in cat if r["variant"] == "after"]
    before = [r for r in cat if r["variant"] == "before"]
    types = sorted({r["grasp_type"] for r in cat})
    ycb = [r for r in rows if r["split"] == "ycb"]
    yb = block(ycb)
    return {
        "per_type": {t: block([r for r in after if r["grasp_type"] == t]) for t in types},
        "overall": block(after),
        "before": block(before) | {"per_type": {t: block([r for r in before if r["grasp_type"] == t]) for t in types}},
        "ycb": {"criterion": yb["criterion"], "success_real_mass": yb["success_real_mass"], "n": yb["n"],
                "contact": yb["contact"], "penetration_ok": yb["penetration_ok"], "flag_agrees": yb["flag_agrees"],
                "per_scan": {r["name"]: {"grasp_type": r["grasp_type"], "criterion": r.get("criterion"),
                                         "criterion_reason": r.get("criterion_reason"),
                                         "success_real_mass": _ok(r.get("sim_real")), "mass_kg": r["mass"]["mass_kg"],
                                         "error": r.get("error")} for r in ycb}},
    }


def evaluate(cfg: TypesConfig, cache_dir: Path, progress=None, command: str = "") -> dict[str, Any]:
    cache = ShardCache(cache_dir, cfg.shard[0])
    t0 = time.perf_counter()
    rows = list(iter_rows(cfg, cache, progress))
    masses = {r["category"]: r["mass"] for r in rows if r["split"] == "catalog"}
    return {"command": command, "seed": cfg.seed, "k": cfg.k, "per_type": cfg.per_type, "machine": describe_text(),
            "codes": "ground truth (the synthesis is judged, not the transfer)",
            "simulator": "pybullet, gravity -z (catalog), six axes (YCB scans)",
            "uniform_density_kg_m3": DEFAULT_DENSITY, "seconds": round(time.perf_counter() - t0, 1),
            **summarise(rows), "masses_example": masses, "rows": rows}


def report_markdown(rep: dict[str, Any]) -> str:
    def pct(v):
        return "-" if v is None else f"{100 * v:.0f}%"

    head = "| | n | contact | criterion | penetration ≤ 5 mm | success, real mass | success, uniform | flag agrees |"
    lines = ["# Grasp types at real masses", "",
             f"Command: `{rep['command']}`; seed {rep['seed']}, best of k={rep['k']}, {rep['codes']}; "
             f"{rep['simulator']}; machine: {rep['machine']}; this run {rep['seconds']} s (rows read from the "
             "shard caches cost none: a merge of shard runs takes seconds).", "",
             "Fractions of grasps. *after*: the synthesiser with the grasp-type criteria (candidates with the "
             "handle across the palm first, `success` = contact + penetration + criterion + holding measure); "
             "*before*: as it was (`success=\"contact\"`), measured the same way in the same run. *criterion*: the "
             "fraction met among the grasps the synthesiser assessed (the grasp record's `criterion`; not assessed "
             "where contact or penetration already failed, and never for the *before* grasps: `-`).", "",
             head, "|---|---|---|---|---|---|---|---|"]

    def row(label, b):
        return (f"| {label} | {b['n']} | {pct(b['contact'])} | {pct(b['criterion'])} | {pct(b['penetration_ok'])} | "
                f"{pct(b['success_real_mass'])} | {pct(b['success_uniform'])} | {pct(b['flag_agrees'])} |")

    lines.append(row("**after, all**", rep["overall"]))
    lines.append(row("before, all", rep["before"]))
    for t, b in rep["per_type"].items():
        lines.append(row(f"{t} (after)", b))
        lines.append(row(f"{t} (before)", rep["before"]["per_type"][t]))
    y = rep["ycb"]
    lines += ["", f"YCB scans (after, six axes at the scan's own mass): n {y['n']}, criterion {pct(y['criterion'])}, "
              f"success {pct(y['success_real_mass'])}, contact {pct(y['contact'])}, "
              f"flag agrees {pct(y['flag_agrees'])}.",
              "", "| scan | type | mass (kg) | criterion | simulated | why not |", "|---|---|---|---|---|---|"]
    for name, s in y["per_scan"].items():
        lines.append(f"| {name} | {s['grasp_type']} | {s['mass_kg']:.3f} | {s['criterion']} "
                     f"| {s['success_real_mass']} | {s['error'] or s['criterion_reason'] or ''} |")
    return "\n".join(lines) + "\n"
