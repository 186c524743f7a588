"""Choosing the wrench-aware optimisation's weights on training objects, variants side by side.

One training object per category (:data:`CATEGORIES`: every grasp type, precision types twice) from the
catalog store (``CCFG_HOME``), ground-truth touch codes, K = 8, seed 0; for every variant of
:data:`VARIANTS` the best-ranked grasp is

* simulated once in MuJoCo under the project's protocol (gravity -z, real mass:
  :func:`~ccfg.synthesis.physics.mass.real_mass_properties`) - ``held``;
* measured: the holding measure's margin (``grasp.holding``), contact (every required link within 1 cm),
  the grasp-type criterion, ``success``, the deepest hand point inside the *mesh*
  (:func:`~ccfg.synthesis.physics.penetration.hand_penetration`), the optimiser's stage-2 seconds.

The pinch rows (precision types) are given to the optimiser by wrapping :meth:`GraspOptimizer.run` here,
until ``synthesize._optimise`` passes ``pinch=pinch_rows(...)`` itself. Results are appended to
``runs_<TAG>.jsonl`` beside this file (resumable: a (variant, object) already there is not redone) and
summarised in ``weights.json``.

Run: ``CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/wrench/weights.py TAG [VARIANT ...]``
(run1: base wrench0.05 wrench0.2 wrench1 wrench0.2+pinch0.5 wrench0.2+pinch0.5+offset2mm; run2: base wrench1
wrench3 wrench10 wrench1+pinch1 wrench3+pinch1 wrench3+clear1mm; run3: base clear1mm wrench1+clear1mm
wrench1+clear0.5mm wrench1mu0+clear1mm wrench1+pinch5+clear1mm; run4, ``WRENCH_PER_CATEGORY=2``: base wrench1
wrench10 wrench1+clear1mm wrench10+clear1mm wrench10+pinch5+clear1mm; run5, ``WRENCH_PER_CATEGORY=3``: base wrench1
wrench10+clear1mm wrench1+clear0.5mm). The simulator code changed under the
runs (other work in the same tree): compare variants within one run only.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
import traceback
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ccfg.synthesis.losses import EnergyWeights
from ccfg.synthesis.optimizer import GraspOptimizer, OptimizerConfig, OptimRows, pinch_rows

HERE = Path(__file__).resolve().parent
#: One training object per category: every grasp type, the precision ones (pen, key, scissors) twice.
CATEGORIES = ("hammer", "knife", "bottle", "cup", "scissors", "regular_pliers", "glue_gun", "gun",
              "electric_shaver", "remote_control", "key", "usb_drive", "mug", "pen", "spoon", "spray_can",
              "mouse", "stapler")
#: The weights before the wrench term (its default is 1.0 since these runs chose it).
_NO_WRENCH = EnergyWeights(wrench=0.0)
#: name -> (optimiser config, pinch rows given).
VARIANTS: dict[str, tuple[OptimizerConfig, bool]] = {
    "base": (OptimizerConfig(weights=_NO_WRENCH), False),
    "wrench0.05": (OptimizerConfig(weights=EnergyWeights(wrench=0.05)), False),
    "wrench0.2": (OptimizerConfig(weights=EnergyWeights(wrench=0.2)), False),
    "wrench1": (OptimizerConfig(weights=EnergyWeights(wrench=1.0)), False),
    "wrench0.2+pinch0.5": (OptimizerConfig(weights=EnergyWeights(wrench=0.2, pinch=0.5)), True),
    "pinch0.5": (OptimizerConfig(weights=EnergyWeights(wrench=0.0, pinch=0.5)), True),
    "wrench0.2+pinch0.5+offset2mm": (OptimizerConfig(weights=EnergyWeights(wrench=0.2, pinch=0.5),
                                                     contact_offset_m=0.002), True),
    "offset2mm": (OptimizerConfig(weights=_NO_WRENCH, contact_offset_m=0.002), False),
    "wrench3": (OptimizerConfig(weights=EnergyWeights(wrench=3.0)), False),
    "wrench10": (OptimizerConfig(weights=EnergyWeights(wrench=10.0)), False),
    "wrench1+pinch1": (OptimizerConfig(weights=EnergyWeights(wrench=1.0, pinch=1.0)), True),
    "wrench3+pinch1": (OptimizerConfig(weights=EnergyWeights(wrench=3.0, pinch=1.0)), True),
    "wrench3+clear1mm": (OptimizerConfig(weights=EnergyWeights(wrench=3.0), contact_offset_m=0.001,
                                         contact_offset_final_m=0.001), False),
    "clear1mm": (OptimizerConfig(weights=_NO_WRENCH, contact_offset_m=0.001, contact_offset_final_m=0.001),
                 False),
    "wrench1+clear1mm": (OptimizerConfig(weights=EnergyWeights(wrench=1.0), contact_offset_m=0.001,
                                         contact_offset_final_m=0.001), False),
    "wrench1+clear0.5mm": (OptimizerConfig(weights=EnergyWeights(wrench=1.0), contact_offset_m=0.0005,
                                           contact_offset_final_m=0.0005), False),
    "wrench1mu0+clear1mm": (OptimizerConfig(weights=EnergyWeights(wrench=1.0, wrench_mu=0.0), contact_offset_m=0.001,
                                            contact_offset_final_m=0.001), False),
    "wrench1+pinch5+clear1mm": (OptimizerConfig(weights=EnergyWeights(wrench=1.0, pinch=5.0), contact_offset_m=0.001,
                                                contact_offset_final_m=0.001), True),
    "wrench10+clear1mm": (OptimizerConfig(weights=EnergyWeights(wrench=10.0), contact_offset_m=0.001,
                                          contact_offset_final_m=0.001), False),
    "wrench10+pinch5+clear1mm": (OptimizerConfig(weights=EnergyWeights(wrench=10.0, pinch=5.0), contact_offset_m=0.001,
                                                 contact_offset_final_m=0.001), True),
}
#: Training objects per category (``WRENCH_PER_CATEGORY``; run1-run3: 1, run4: 2, run5: 3).
PER_CATEGORY = int(os.environ.get("WRENCH_PER_CATEGORY", "1"))

_CURRENT: dict[str, Any] = {"type": "", "pinch": False}
_RUN = GraspOptimizer.run


def _run(self: GraspOptimizer, rows: OptimRows, seed: Any = 0, record: bool = False):  # type: ignore[no-untyped-def]
    pinch = pinch_rows([_CURRENT["type"]] * len(rows.candidates)) if _CURRENT["pinch"] else None
    return _RUN(self, replace(rows, pinch=pinch), seed, record)


GraspOptimizer.run = _run  # type: ignore[method-assign]


def one(key: str, category: str, variant: str) -> dict[str, Any]:
    """The record of one (object, variant)."""
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics.mass import real_mass_properties
    from ccfg.synthesis.physics.penetration import hand_penetration
    from ccfg.synthesis.physics.simulate import object_body, simulate
    from ccfg.synthesis.synthesize import Tuning, synthesize

    cfg, pinch = VARIANTS[variant]
    gi = from_store(key)
    mesh = gi.mesh_in_metres()
    _CURRENT.update(type=gi.grasp_type, pinch=pinch)
    t0 = time.perf_counter()
    g = synthesize(gi.target(), GraspOptions(k=8, seed=0), Tuning(config=cfg))[0]
    t_synth = time.perf_counter() - t0
    props, _ = real_mass_properties(mesh.mesh, category, labelled=mesh)
    t1 = time.perf_counter()
    sim = simulate(g, mesh, simulator="mujoco", body=object_body(mesh, props=props))
    t_sim = time.perf_counter() - t1
    pen = float(hand_penetration(g.q(), g.palm_matrix(), mesh.mesh).max())
    touching = [bool(ld.touching) for ld in g.link_distances if ld.required]
    return {
        "variant": variant, "key": key, "category": category, "grasp_type": gi.grasp_type,
        "held": bool(sim.success), "success": bool(g.success), "contact_ok": all(touching),
        "criterion_met": None if g.criterion is None else bool(g.criterion.met),
        "margin": None if g.holding is None else float(g.holding.margin),
        "holds_measure": None if g.holding is None else bool(g.holding.holds),
        "penetration_mesh_m": pen, "penetration_m": float(g.penetration_m),
        "stage2_s": float(g.timings.get("stage2", float("nan"))), "synth_s": t_synth, "sim_s": t_sim,
        "wrench_term": float(g.energy_terms.get("wrench", 0.0)), "pinch_term": float(g.energy_terms.get("pinch", 0.0)),
        "reason": g.reason,
        "sim_trials": [{"success": bool(t.success), "translation_m": float(t.translation_m),
                        "rotation_deg": float(t.rotation_deg), "reason": getattr(t, "reason", None)}
                       for t in sim.trials],
    }


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for v in VARIANTS:
        rs = [r for r in records if r["variant"] == v and "error" not in r]
        if not rs:
            continue
        prec = [r for r in rs if r["grasp_type"] in ("pen", "key", "scissors")]
        out[v] = {
            "n": len(rs),
            "held": sum(r["held"] for r in rs), "held_rate": float(np.mean([r["held"] for r in rs])),
            "held_precision": f"{sum(r['held'] for r in prec)}/{len(prec)}",
            "success_rate": float(np.mean([r["success"] for r in rs])),
            "contact_rate": float(np.mean([r["contact_ok"] for r in rs])),
            "criterion_rate": float(np.mean([bool(r["criterion_met"]) for r in rs])),
            "margin_mean": float(np.mean([r["margin"] or 0.0 for r in rs])),
            "penetration_mesh_p50_mm": 1000 * statistics.median(r["penetration_mesh_m"] for r in rs),
            "penetration_mesh_max_mm": 1000 * max(r["penetration_mesh_m"] for r in rs),
            "penetration_mesh_le_1mm": float(np.mean([r["penetration_mesh_m"] <= 0.001 for r in rs])),
            "stage2_p50_s": statistics.median(r["stage2_s"] for r in rs),
            "held_by_object": {r["category"]: r["held"] for r in rs},
        }
    return out


def main(tag: str, variants: list[str]) -> None:
    """Run ``variants`` on the objects into ``runs_<tag>.jsonl`` and rewrite ``weights.json`` (every run)."""
    from ccfg.kg.catalog.build import first_objects

    runs = HERE / f"runs_{tag}.jsonl"
    done = set()
    records: list[dict[str, Any]] = []
    if runs.exists():
        for line in runs.read_text().splitlines():
            r = json.loads(line)
            records.append(r)
            done.add((r["variant"], r["key"]))
    items = first_objects("train", PER_CATEGORY, list(CATEGORIES))
    for key, cat, _ in items:
        for v in variants:
            if (v, key) in done:
                continue
            try:
                rec = one(key, cat, v)
            except Exception as exc:  # noqa: BLE001 - recorded, reported
                rec = {"variant": v, "key": key, "category": cat, "error": f"{type(exc).__name__}: {exc}",
                       "traceback": traceback.format_exc()[-1500:]}
            records.append(rec)
            with open(runs, "a") as f:
                f.write(json.dumps(rec) + "\n")
            print(json.dumps({k: rec.get(k) for k in ("variant", "category", "held", "success", "margin",
                                                         "penetration_mesh_m", "stage2_s", "error")}), flush=True)
    out = HERE / "weights.json"
    summary = json.loads(out.read_text()) if out.exists() else {}
    summary.update({"machine": "AMD EPYC, 2 shared cores (other jobs running)", "objects": [k for k, _, _ in items],
                    "command": "CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/wrench/weights.py TAG VARIANT",
                    "variants": {v: {"weights": VARIANTS[v][0].weights.as_dict(), "pinch_rows": VARIANTS[v][1],
                                     "contact_offset_m": VARIANTS[v][0].contact_offset_m,
                                     "contact_offset_final_m": VARIANTS[v][0].contact_offset_final_m}
                                 for v in VARIANTS}})
    summary.setdefault("runs", {})[tag] = summarise(records)
    out.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    # "TAG summary": only re-summarise the run's records
    main(sys.argv[1], [] if sys.argv[2:] == ["summary"] else sys.argv[2:] or list(VARIANTS))
