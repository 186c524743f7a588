"""Choose the execution constants (squeeze past contact, pre-grasp opening) on TRAINING objects.

For the first catalog object of ``--objects`` training categories (``first_objects("train", 1)``, one
category per grasp type first, then a second per type): the best of ``k = 8`` synthesised grasps
(ground-truth touch codes, the rotation prior, seed 0, as Table 2 does), simulated at its real mass with
gravity -z in pybullet and MuJoCo under each setting below (a setting: squeeze rad for every finger,
pre-grasp opening rad, grasp phase seconds).
Writes ``reports/execution/squeeze_sweep.json``; the synthesised grasps are cached beside it
(``squeeze_sweep_grasps.jsonl``) so a rerun only simulates.

    CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/execution/squeeze_sweep.py --objects 14
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from ccfg.kg.machine import cpu_model

HERE = Path(__file__).parent
#: (label, squeeze_rad, pregrasp open_rad, grasp_s)
SETTINGS: list[tuple[str, float, float, float]] = [
    ("at_contact_squeeze_0.10", 0.1, 0.0, 0.3),  # ~ PHYSICS_VERSION 1: start at the grasp, +0.1 rad
    ("open_0.10_squeeze_0.00", 0.0, 0.1, 0.3),
    ("open_0.10_squeeze_0.10", 0.1, 0.1, 0.3),
    ("open_0.10_squeeze_0.15", 0.15, 0.1, 0.3),
    ("open_0.10_squeeze_0.20", 0.2, 0.1, 0.3),
    ("open_0.10_squeeze_0.30", 0.3, 0.1, 0.3),
    ("open_0.05_squeeze_0.15", 0.15, 0.05, 0.3),
    ("open_0.20_squeeze_0.15", 0.15, 0.2, 0.3),
    ("open_0.05_squeeze_0.00", 0.0, 0.05, 0.3),
    ("open_0.05_squeeze_0.10", 0.1, 0.05, 0.3),
    ("open_0.05_squeeze_0.20", 0.2, 0.05, 0.3),
    ("open_0.05_squeeze_0.30", 0.3, 0.05, 0.3),
]
SIMULATORS = ("pybullet", "mujoco")


def _grasps(n_objects: int, cache_path: Path) -> list[dict]:
    from ccfg.kg.catalog.build import first_objects
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions, parse_rotation_prior
    from ccfg.synthesis.synthesize import GraspTarget, synthesize

    cached = {}
    if cache_path.exists():
        for line in cache_path.read_text().splitlines():
            rec = json.loads(line)
            cached[rec["key"]] = rec
    from ccfg.kg.ontology import default_ontology

    onto = default_ontology()
    chosen: list[tuple[str, str, str]] = []
    per_type: dict[str, int] = {}
    for cap in (1, 2, 99):  # one category per grasp type first, then a second, then any
        for key, category, split in first_objects("train", 1):
            gt = onto.categories[category].grasp_type
            if len(chosen) < n_objects and key not in [c[0] for c in chosen] and per_type.get(gt, 0) < cap:
                chosen.append((key, category, split))
                per_type[gt] = per_type.get(gt, 0) + 1
    out = []
    for key, category, split in chosen:
        if key not in cached:
            gi = from_store(key)
            target = GraspTarget(obj=gi.mesh_in_metres(), touch_codes=list(gi.touch_codes), grasp_type=gi.grasp_type,
                                 frame=gi.frame, units="m")
            t0 = time.perf_counter()
            g = synthesize(target, GraspOptions(k=8, seed=0, rotation_prior=parse_rotation_prior("default")))[0]
            cached[key] = {"key": key, "category": category, "split": split, "grasp_type": gi.grasp_type,
                           "seconds": time.perf_counter() - t0, "q": g.joint_positions, "palm": g.palm_pose.matrix,
                           "success_flag": g.success}
            with cache_path.open("a") as f:
                f.write(json.dumps(cached[key]) + "\n")
        out.append(cached[key])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=12)
    ap.add_argument("--out", type=Path, default=HERE / "squeeze_sweep.json")
    ap.add_argument("--only", help="comma-separated setting labels (default: all)")
    ap.add_argument("--merge", type=Path, nargs="+", help="merge these reports (same objects) into --out and stop")
    args = ap.parse_args()
    if args.merge:
        _merge(args.merge, args.out)
        return
    settings = [s for s in SETTINGS if not args.only or s[0] in args.only.split(",")]

    from ccfg.synthesis.execution import execution_targets
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.physics.mass import real_mass_properties
    from ccfg.synthesis.physics.protocol import PROTOCOL
    from ccfg.synthesis.physics.scene import HandPose
    from ccfg.synthesis.physics.simulate import TrialSpec, object_body, simulate
    from ccfg.synthesis.synthesize import default_hand

    hand = default_hand()
    t0 = time.perf_counter()
    grasps = _grasps(args.objects, HERE / "squeeze_sweep_grasps.jsonl")
    rows = []
    for rec in grasps:
        mesh = from_store(rec["key"]).mesh_in_metres()
        props, _ = real_mass_properties(mesh.mesh, rec["category"], labelled=mesh)
        body = object_body(mesh, props=props)
        q, palm = np.asarray(rec["q"]), np.asarray(rec["palm"])
        row = {k: rec[k] for k in ("key", "category", "grasp_type", "success_flag")}
        row["mass_kg"] = props.mass
        for label, squeeze, open_rad, grasp_s in settings:
            ex = execution_targets(q, hand, squeeze_rad=squeeze, open_rad=open_rad)
            spec = TrialSpec(protocol=PROTOCOL.replace(grasp_s=grasp_s))
            for sim in SIMULATORS:
                t = simulate(HandPose(q, palm, ex), mesh, simulator=sim, trials=spec, body=body).trials[0]
                row[f"{label}/{sim}"] = {"held": t.success, "reason": t.reason,
                                         "translation_m": round(t.translation_m, 5),
                                         "rotation_deg": round(t.rotation_deg, 3)}
        rows.append(row)
        print(rec["key"], {k: v["held"] for k, v in row.items() if isinstance(v, dict)}, flush=True)
    report = {
        "what": "best-of-8 grasp per training object, real mass, gravity -z; held counts per setting",
        "n": len(rows), "summary": _summary(rows, settings), "chosen": _constants(),
        "settings": [{"label": s[0], "squeeze_rad": s[1], "pregrasp_open_rad": s[2], "grasp_s": s[3]}
                     for s in settings],
        "protocol": PROTOCOL.as_dict(), "rows": rows,
        "machine": f"{cpu_model()}, {len(os.sched_getaffinity(0))} cores",
        "wall_s": round(time.perf_counter() - t0, 1),
        "command": "CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/execution/squeeze_sweep.py "
                   f"--objects {args.objects}" + (f" --only {args.only}" if args.only else "")
                   + f" --out {args.out}",
    }
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report["summary"], indent=1))


def _constants() -> dict:
    """The constants the code uses now (chosen from this sweep)."""
    from ccfg.synthesis.execution import PREGRASP_OPEN_RAD, SQUEEZE_RAD
    from ccfg.synthesis.physics.protocol import PROTOCOL

    return {"squeeze_rad": SQUEEZE_RAD, "pregrasp_open_rad": PREGRASP_OPEN_RAD, "grasp_s": PROTOCOL.grasp_s,
            "squeeze_s": PROTOCOL.squeeze_s}


def _summary(rows: list[dict], settings: list) -> dict[str, dict[str, int]]:
    """Held counts per setting and simulator, and held in both."""
    out = {}
    for label, *_ in settings:
        out[label] = {sim: sum(bool(r[f"{label}/{sim}"]["held"]) for r in rows) for sim in SIMULATORS}
        out[label]["both"] = sum(bool(r[f"{label}/pybullet"]["held"] and r[f"{label}/mujoco"]["held"]) for r in rows)
    return out


def _merge(paths: list[Path], out: Path) -> None:
    """One report of several runs over the same objects (their settings side by side)."""
    reports = [json.loads(p.read_text()) for p in paths]
    keys = [[r["key"] for r in rep["rows"]] for rep in reports]
    if any(k != keys[0] for k in keys):
        raise SystemExit("the reports were run on different objects")
    merged = dict(reports[0])
    merged["settings"] = [s for rep in reports for s in rep["settings"]]
    merged["rows"] = [{k: v for rep in reports for k, v in rep["rows"][i].items()} for i in range(len(keys[0]))]
    labels = [(s["label"],) for s in merged["settings"]]
    merged["summary"] = _summary(merged["rows"], labels)
    merged["wall_s"] = round(sum(rep["wall_s"] for rep in reports), 1)
    merged["command"] = (" && ".join(rep["command"] for rep in reports)
                         + f" && ... --merge {' '.join(map(str, paths))} --out {out}")
    merged["chosen"] = _constants()
    out.write_text(json.dumps(merged, indent=1) + "\n")
    print(json.dumps(merged["summary"], indent=1))


if __name__ == "__main__":
    main()
