"""Grasp-synthesis quality on catalog test objects with their ground-truth touch codes.

For each selected test object, :func:`~ccfg.synthesis.synthesize.synthesize` makes ``k`` candidates
and the best is judged: every required link within 1 cm of its part (contact), penetration at most
5 mm, every joint inside its limits and the tendon band. Penetration is judged by the mesh itself
(:func:`~ccfg.synthesis.physics.penetration.hand_penetration`: the deepest of 256 collision-surface points
per touch link inside the object by generalised winding number, at its exact surface distance); the
optimiser's oriented-sample estimate, which takes the wrong side of walls thinner than its grid cell, is
reported beside it. Figures are reported overall, per grasp
type and per seen / unseen category, with the failures named.
"""

from __future__ import annotations

import json
import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from ccfg.kg.catalog.build import first_objects
from ccfg.synthesis.inputs import from_store
from ccfg.synthesis.options import GraspOptions
from ccfg.synthesis.synthesize import RotationPriorChoice, synthesize

CONTACT_M = 0.01
PENETRATION_M = 0.005


def judge(grasp: Any, mesh: Any) -> dict[str, Any]:
    """The quality criteria of one grasp (the best of its batch) on ``mesh`` (trimesh, metres, the
    grasp's frame)."""
    import numpy as np

    from ccfg.synthesis.physics.penetration import hand_penetration
    from ccfg.synthesis.synthesize import default_hand

    hand = default_hand()
    q = torch.as_tensor(grasp.q(), dtype=torch.float64)
    lower, upper = hand.lower.double(), hand.upper.double()
    within = bool(((q >= lower - 1e-6) & (q <= upper + 1e-6)).all())
    coupling = float(hand.coupling_violation(q[None].to(hand.lower.dtype)).abs().max())
    required = [d for d in grasp.link_distances if d.required]
    far = [d.link for d in required if d.distance_m > CONTACT_M]
    mesh_pen = float(hand_penetration(np.asarray(grasp.q()), np.asarray(grasp.palm_pose.matrix), mesh).max())
    return {
        "contact": not far, "links_far": far,
        "max_required_distance_m": max(d.distance_m for d in required),
        "penetration_m": mesh_pen, "penetration_ok": mesh_pen <= PENETRATION_M,
        "estimated_penetration_m": grasp.penetration_m,
        "joints_within_limits": within, "coupling_violation_rad": coupling,
        "touch_satisfaction": grasp.touch_satisfaction, "success": grasp.success,
        "criterion": bool(grasp.criterion is not None and grasp.criterion.met),
        "criterion_reason": None if grasp.criterion is None else grasp.criterion.reason,
    }


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    return {
        "objects": n,
        "contact_rate": sum(r["contact"] for r in rows) / n,
        "penetration_ok_rate": sum(r["penetration_ok"] for r in rows) / n,
        "joints_within_limits_rate": sum(r["joints_within_limits"] for r in rows) / n,
        "all_criteria_rate": sum(r["contact"] and r["penetration_ok"] and r["joints_within_limits"] for r in rows) / n,
        "grasp_type_criterion_rate": sum(r.get("criterion", False) for r in rows) / n,
        "success_flag_rate": sum(r["success"] for r in rows) / n,
        "median_penetration_mm": 1000 * statistics.median(r["penetration_m"] for r in rows),
        "max_penetration_mm": 1000 * max(r["penetration_m"] for r in rows),
        "median_estimated_penetration_mm": 1000 * statistics.median(r["estimated_penetration_m"] for r in rows),
        "max_estimated_penetration_mm": 1000 * max(r["estimated_penetration_m"] for r in rows),
        "median_touch_satisfaction": statistics.median(r["touch_satisfaction"] for r in rows),
        "median_seconds": statistics.median(r["seconds"] for r in rows),
    }


def evaluate(per_category: int = 2, k: int = 8, seed: int = 0, categories: list[str] | None = None,
             rotation_prior: RotationPriorChoice = "default",
             progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Run the evaluation; returns the report (overall, per grasp type, per split, per object)."""
    keys = first_objects("test", per_category, categories)
    rows = []
    for i, (key, cat, split) in enumerate(keys):
        gi = from_store(key)
        t0 = time.perf_counter()
        best = synthesize(gi.target(), GraspOptions(k=k, seed=seed, rotation_prior=rotation_prior))[0]
        row = {"key": key, "category": cat, "split": split, "grasp_type": gi.grasp_type,
               "seconds": time.perf_counter() - t0, **judge(best, gi.mesh_in_metres().mesh)}
        rows.append(row)
        if progress:
            progress(i + 1, len(keys), key)
    by_type: dict[str, list] = defaultdict(list)
    by_split: dict[str, list] = defaultdict(list)
    for r in rows:
        by_type[r["grasp_type"]].append(r)
        by_split[r["split"]].append(r)
    return {
        "criteria": {"contact_m": CONTACT_M, "penetration_m": PENETRATION_M,
                     "penetration": "mesh: winding-number inside test, exact surface distance (hand_penetration)",
                     "judged": "the best of k candidates per object, ground-truth touch codes"},
        "settings": {"per_category": per_category, "k": k, "seed": seed, "rotation_prior": rotation_prior},
        "overall": _summary(rows),
        "per_grasp_type": {t: _summary(v) for t, v in sorted(by_type.items())},
        "per_split": {s: _summary(v) for s, v in sorted(by_split.items())},
        "failures": [{k_: r[k_] for k_ in ("key", "grasp_type", "links_far", "penetration_m")}
                     for r in rows if not (r["contact"] and r["penetration_ok"] and r["joints_within_limits"])],
        "objects": rows,
    }


def report_markdown(report: dict[str, Any], bench: dict[str, Any] | None = None) -> str:
    """The human-readable report (reports/grasp_synthesis.md)."""
    o = report["overall"]
    lines = [
        "# Grasp synthesis: contact, penetration, limits and speed", "",
        f"Best of k={report['settings']['k']} candidates per object, {o['objects']} catalog test objects "
        f"({report['settings']['per_category']} per category), ground-truth touch codes; "
        f"contact = every required link within {CONTACT_M * 100:.0f} cm of its part; grasp-type criterion: "
        "`synthesis/grasp_types.py` (assessed where contact and penetration hold); `success` flag: contact, "
        "penetration, criterion and the holding measure at the object's category mass "
        "(`reports/grasp_types.md` measures it against the simulator).", "",
        "| group | objects | contact | penetration ≤ 5 mm | joints in limits | all three | grasp-type criterion "
        "| `success` flag | median pen. (mm) | max pen. (mm) | max estimate (mm) | median s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def row(name: str, s: dict[str, Any]) -> str:
        return (f"| {name} | {s['objects']} | {s['contact_rate']:.1%} | {s['penetration_ok_rate']:.1%} | "
                f"{s['joints_within_limits_rate']:.1%} | {s['all_criteria_rate']:.1%} | "
                f"{s.get('grasp_type_criterion_rate', float('nan')):.1%} | "
                f"{s.get('success_flag_rate', float('nan')):.1%} | "
                f"{s['median_penetration_mm']:.1f} | {s['max_penetration_mm']:.1f} | "
                f"{s['max_estimated_penetration_mm']:.1f} | {s['median_seconds']:.2f} |")

    lines.append(row("**all**", o))
    for name, s in report["per_split"].items():
        lines.append(row(f"{name} categories", s))
    for name, s in report["per_grasp_type"].items():
        lines.append(row(f"grasp type {name}", s))
    if report["failures"]:
        lines += ["", "Failures (links farther than 1 cm from their part, or penetration):", ""]
        for f in report["failures"]:
            lines.append(f"- {f['key']} ({f['grasp_type']}): {', '.join(f['links_far']) or 'contact ok'}; "
                         f"penetration {1000 * f['penetration_m']:.1f} mm")
    lines += ["", "## Against the goals", "",
              "| goal | measured |", "|---|---|",
              f"| every required link within 1 cm in >= 90 % of grasps | {o['contact_rate']:.1%} |",
              f"| penetration <= 5 mm | {o['penetration_ok_rate']:.1%} of grasps "
              f"(median {o['median_penetration_mm']:.1f} mm, "
              f"max {o['max_penetration_mm']:.1f} mm) |",
              f"| no joint beyond its limits | {o['joints_within_limits_rate']:.0%} of grasps |"]
    if bench:
        lines += [f"| one grasp p50 <= 0.3 s (2 CPU cores; paper 0.65 s on a GPU) | {bench['single']['p50_s']:.3f} s |",
                  f"| batch of 8 p50 <= 0.6 s | {bench['batch8']['p50_s']:.3f} s |"]
    lines += ["", "Penetration is measured on the mesh: the deepest of 256 collision-surface points per touch "
              "link inside the object by generalised winding number (robust on thin walls and open scans), at "
              "its exact distance to the surface. 'max estimate' is the optimiser's own oriented-sample estimate "
              "(the deepest hand point behind the nearest sample's tangent plane), which on walls thinner than "
              "its grid cell (cups, glasses) takes the wrong side; the grasps' `penetration_m` field still "
              "carries that estimate. Made by `ccfg eval synthesis --per-category 3 --out "
              "reports/grasp_synthesis.json --bench reports/grasp_bench.json` on the seed-0 catalog."]
    if bench:
        lines += ["", "## Speed (`ccfg bench grasp`)", "",
                  f"p50 one grasp: {bench['single']['p50_s']:.3f} s; batch of 8: {bench['batch8']['p50_s']:.3f} s "
                  f"(preprocessing per object, reported apart: p50 {bench['preprocess']['p50_s']:.3f} s); "
                  f"{bench['machine']}; {bench['settings']['runs_per_object']} runs per object after "
                  f"{bench['settings']['warmup_runs']} warm-up, 10 objects, rotation prior "
                  f"{bench['settings']['rotation_prior']}. Made by `ccfg bench grasp --runs "
                  f"{bench['settings']['runs_per_object']} --out reports/grasp_bench.json`."]
        if "contact" in bench:
            c = bench["contact"]
            lines += ["", f"The synthesiser before grasp types (`success=\"contact\"`), timed side by side in the same "
                      f"run: one grasp {c['single']['p50_s']:.3f} s, batch of 8 {c['batch8']['p50_s']:.3f} s; "
                      f"with grasp types / before: {c['ratio_single']:.3f} and {c['ratio_batch8']:.3f} "
                      "(goal: within 1.10)."]
    return "\n".join(lines) + "\n"



def write_report(out: Path, report: dict[str, Any], bench: dict[str, Any] | None = None) -> None:
    """Write ``report`` (plus ``bench`` when given) as JSON to ``out`` and as Markdown beside it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report | ({"bench": bench} if bench else {}), indent=2))
    out.with_suffix(".md").write_text(report_markdown(report, bench))
