"""Choose the verify budget on TRAINING objects: how long verify_grasps takes to find a held candidate.

For the objects of ``agreement.py`` (the second training object of each chosen category), the ``k = 8``
candidates (ground-truth codes, seed 0, the ones ``agreement.py`` cached) are verified with
:func:`~ccfg.synthesis.physics.verify.verify_grasps` and an unlimited budget (60 s), in a fresh physics
cache, recording when each trial ended. From that: for a budget B, an object gets a held candidate
first if the first held one was found within B; a check that runs out still answers, unverified. Writes
``budget.json`` (per object: the trials' end times, the rank held first; per budget: the rate of objects
answered with a held grasp, and the wall time spent).

    CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/verify/budget.py --objects 12
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent
BUDGETS = (0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=12)
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--out", type=Path, default=HERE / "budget.json")
    args = ap.parse_args()

    import importlib.util

    from ccfg.kg.machine import describe_text
    from ccfg.synthesis.grasp import SCHEMA_VERSION, Grasp
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.physics import verify as v
    from ccfg.synthesis.tools.eval_grasps import Cache

    spec = importlib.util.spec_from_file_location("agreement", HERE / "agreement.py")
    assert spec is not None and spec.loader is not None
    agreement = importlib.util.module_from_spec(spec)
    import sys

    sys.modules["agreement"] = agreement  # its dataclasses look their module up
    spec.loader.exec_module(agreement)
    cache = Cache(HERE / "agreement_cache.jsonl")
    rows: list[dict[str, Any]] = []
    body_of = v.verify_body
    body_s: list[float] = []

    def real_home_body(mesh, mass_kg, home=None, **kw):  # shapes from $CCFG_HOME, verdicts from the fresh cache
        t = time.perf_counter()
        out = body_of(mesh, mass_kg, None, **kw)
        body_s.append(time.perf_counter() - t)
        return out

    v.verify_body = real_home_body  # type: ignore[assignment]
    with tempfile.TemporaryDirectory() as fresh:  # a cold verdict cache: every trial simulated
        for key, cat, _ in agreement._objects(args.objects):
            rec = cache.get(f"grasps:{key}:{args.k}:{SCHEMA_VERSION}")
            if rec is None:
                print(f"{key}: no cached grasps (run agreement.py first)")
                continue
            grasps = [Grasp.from_dict(d) for d in rec["grasps"]]
            gi = from_store(key)
            mesh, mass = gi.mesh_in_metres(), gi.target().mass_kg
            ends: list[dict[str, Any]] = []
            t0 = time.perf_counter()

            def timed(g, m, body, axis, seed, ends=ends, t0=t0):
                out = v.verify_trial(g, m, body, axis, seed)
                ends.append({"rank": g.rank, "axis": axis, "held": out.held, "end_s": time.perf_counter() - t0})
                return out

            ranks = {id(g): g.rank for g in grasps}
            out = v.verify_grasps(grasps, mesh, mass_kg=mass, budget_s=60.0, home=Path(fresh), trial=timed)
            first = out[0] if out[0].verified is not None and out[0].verified.held else None
            row = {"object": key, "category": cat, "trials": ends, "seconds": time.perf_counter() - t0,
                   "held_rank": None if first is None else ranks[id(first)],
                   "held_at_s": None if first is None else max(e["end_s"] for e in ends),
                   "body_s": body_s[-1] if body_s else None}
            rows.append(row)
            print(key, row["held_rank"], round(row["seconds"], 2), flush=True)
    per_budget = {}
    for b in BUDGETS:
        got = [r for r in rows if r["held_at_s"] is not None and r["held_at_s"] <= b]
        spent = [min(r["seconds"], b + max((e["end_s"] - p["end_s"] for p, e in zip(r["trials"], r["trials"][1:],
                                                                                       strict=False)), default=0.0))
                 for r in rows]
        per_budget[str(b)] = {"held_first_rate": len(got) / len(rows), "wall_p50_s": statistics.median(spent),
                              "wall_max_s": max(spent)}
    found = [r for r in rows if r["held_at_s"] is not None]
    out_doc = {
        "command": f"CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/verify/budget.py --objects {args.objects}",
        "machine": describe_text(), "verify_settings": v.settings(), "n_objects": len(rows),
        "held_any_rate": len(found) / len(rows) if rows else None,
        "held_at_s": {"p50": statistics.median(r["held_at_s"] for r in found) if found else None,
                      "max": max(r["held_at_s"] for r in found) if found else None},
        "all_candidates_s": {"p50": statistics.median(r["seconds"] for r in rows if r["held_at_s"] is None)
                             if len(found) < len(rows) else None},
        "per_budget": per_budget, "rows": rows,
        "note": "wall_p50_s: the check's time with that budget (the run's own time, or the budget plus at most one "
                "trial that started before it ran out); the body's pieces come from $CCFG_HOME's physics cache "
                "(body_s: building it there, included in the times)",
    }
    args.out.write_text(json.dumps(out_doc, indent=1) + "\n")
    print(json.dumps({k: out_doc[k] for k in ("held_any_rate", "held_at_s", "per_budget")}, indent=1))


if __name__ == "__main__":
    main()
