"""Choose and check the verify trial on TRAINING objects: its verdict against the full protocol's, its speed.

For the second training object of each of ``--objects`` training categories (``first_objects("train", 2)``,
one category per grasp type first, then a second per type), all ``k = 8`` synthesised candidates
(ground-truth touch codes from ``ccfg.synthesis.inputs.GraspInput``, seed 0, as ``eval_grasps`` makes them)
are simulated with gravity -z:

* under the full protocol (``PROTOCOL``, seed 0, the object's real mass as Table 2 weighs it:
  ``real_mass_properties``) in pybullet (the Table 2 row) and in MuJoCo;
* under each verify-trial setting of :data:`VARIANTS` (MuJoCo, the request's mass as verify has it:
  the stored object's category mass, a uniform solid; the verify seed), the chosen one
  (:mod:`ccfg.synthesis.physics.verify`'s constants) first.

Agreement is the fraction of grasps whose verdict (held or not) equals the full protocol's. Every trial
is cached in ``agreement_cache.jsonl`` beside this script (keyed by the grasp, the mesh, the setting and
the physics fingerprint), so a rerun only simulates what changed. Writes ``agreement.json``.

    CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/verify/agreement.py --objects 12
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent


@dataclass(frozen=True)
class Variant:
    """One verify-trial setting: time step (s), protocol changes, convex-piece caps (``None``: the full
    decomposition), disturbance seed."""

    name: str
    dt: float
    protocol: dict[str, float]
    pieces: tuple[int, int] | None
    seed: int
    shape: str = "coarse"
    oversample: int = 1


def variants() -> list[Variant]:
    from ccfg.synthesis.physics import verify as v
    from ccfg.synthesis.physics.protocol import PROTOCOL

    base = PROTOCOL.as_dict()
    chosen = {k: x for k, x in v.VERIFY_PROTOCOL.as_dict().items() if x != base[k]}
    full: dict[str, float] = {}
    caps = (v.MAX_PIECES, v.MAX_VERTICES)
    return [
        Variant("verify", v.TIME_STEP_S, chosen, caps, v.VERIFY_SEED, v.SHAPE),
        Variant("verify_2cm_20deg", v.TIME_STEP_S, {**chosen, "max_translation_m": PROTOCOL.max_translation_m,
                                                    "max_rotation_deg": PROTOCOL.max_rotation_deg}, caps,
                v.VERIFY_SEED, v.SHAPE),
        Variant("verify_coarse_8", v.TIME_STEP_S, chosen, (8, 32), v.VERIFY_SEED, "coarse"),
        Variant("verify_full_pieces", v.TIME_STEP_S, chosen, None, v.VERIFY_SEED),
        Variant("verify_dt_2ms", 0.002, chosen, caps, v.VERIFY_SEED, v.SHAPE),
        Variant("verify_seed_0", v.TIME_STEP_S, chosen, caps, 0, v.SHAPE),
        Variant("verify_longer", v.TIME_STEP_S, {**chosen, "lift_s": 1.2, "disturb_s": 2.0}, caps, v.VERIFY_SEED,
                v.SHAPE),
        Variant("verify_stronger_push", v.TIME_STEP_S, {**chosen, "disturb_force_g": 2.0}, caps, v.VERIFY_SEED,
                v.SHAPE),
        Variant("full_protocol_dt_4ms", 0.004, full, None, v.VERIFY_SEED),
    ]


def _objects(n: int) -> list[tuple[str, str, str]]:
    from ccfg.kg.catalog.build import first_objects
    from ccfg.kg.ontology import default_ontology

    onto = default_ontology()
    second: dict[str, tuple[str, str, str]] = {}
    for key, cat, split in first_objects("train", 2):
        second[cat] = (key, cat, split)  # the later of the two
    chosen: list[tuple[str, str, str]] = []
    per_type: Counter = Counter()
    for cap in (1, 2, 99):
        for key, cat, split in second.values():
            gt = onto.categories[cat].grasp_type
            if len(chosen) < n and key not in [c[0] for c in chosen] and per_type[gt] < cap:
                chosen.append((key, cat, split))
                per_type[gt] += 1
    return chosen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=12)
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--out", type=Path, default=HERE / "agreement.json")
    ap.add_argument("--only", nargs="*", default=None, help="variant names to run (default: all)")
    args = ap.parse_args()

    from ccfg.kg.machine import describe_text
    from ccfg.synthesis.grasp import SCHEMA_VERSION, Grasp
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics import verify as v
    from ccfg.synthesis.physics.mass import mass_properties, real_mass_properties
    from ccfg.synthesis.physics.protocol import DOWN, PROTOCOL
    from ccfg.synthesis.physics.simulate import TrialSpec, object_body, simulate
    from ccfg.synthesis.synthesize import synthesize
    from ccfg.synthesis.tools.eval_grasps import Cache, _digest, simulation_fingerprint

    t_start = time.perf_counter()
    cache = Cache(HERE / "agreement_cache.jsonl")
    fp = {s: simulation_fingerprint(s) for s in ("pybullet", "mujoco")}
    chosen_variants = [x for x in variants() if args.only is None or x.name in args.only]
    rows: list[dict[str, Any]] = []
    for key, cat, _split in _objects(args.objects):
        gi = from_store(key)
        mesh = gi.mesh_in_metres()
        target = gi.target()
        gkey = f"grasps:{key}:{args.k}:{SCHEMA_VERSION}"
        rec = cache.get(gkey)
        grasps = None
        if rec is not None:
            try:
                grasps = [Grasp.from_dict(d) for d in rec["grasps"]]
            except Exception:  # noqa: BLE001 - an older schema: synthesise again
                grasps = None
        if grasps is None:
            t0 = time.perf_counter()
            grasps = synthesize(target, GraspOptions(k=args.k, seed=0, rotation_prior="default"))
            cache.put(gkey, {"grasps": [g.to_dict() for g in grasps], "seconds": time.perf_counter() - t0})
        real, _ = real_mass_properties(mesh.mesh, cat, labelled=mesh)
        full_body = object_body(mesh, props=real)
        verify_mass = target.mass_kg
        bodies: dict[Any, Any] = {}
        warm: set[Any] = set()
        mk = v.mesh_digest(mesh)
        for g in grasps:
            gd = v.grasp_digest(g)
            row: dict[str, Any] = {"object": key, "category": cat, "grasp_type": gi.grasp_type, "rank": g.rank,
                                   "success_flag": g.success, "real_mass_kg": real.mass, "verify_mass_kg": verify_mass}
            for sim in ("pybullet", "mujoco"):
                tkey = "full:" + _digest(gd, mk, sim, "real", fp[sim])
                r = cache.get(tkey)
                if r is None:
                    res = simulate(g, mesh, simulator=sim, body=full_body, trials=TrialSpec(gravity_axes=DOWN, seed=0))
                    t = res.trials[0]
                    r = cache.put(tkey, {"held": t.success, "reason": t.reason, "drift_m": t.translation_m,
                                         "rotation_deg": t.rotation_deg, "wall_s": res.timings["total"]})
                row[f"full_{sim}"] = r
            for var in chosen_variants:
                vkey = "variant:" + _digest(gd, mk, var.dt, var.protocol, var.pieces, var.seed, var.shape, verify_mass,
                                            fp["mujoco"], *([var.oversample] if var.oversample != 1 else []))
                r = cache.get(vkey)
                if r is None:
                    bkey = (var.pieces, var.shape, var.oversample)
                    if bkey not in bodies:
                        if var.pieces is None:
                            props = mass_properties(mesh.mesh, mass=verify_mass)
                            bodies[bkey] = object_body(mesh, props=props)
                        else:
                            bodies[bkey] = v.verify_body(mesh, verify_mass, max_pieces=var.pieces[0],
                                                         max_vertices=var.pieces[1], shape=var.shape,
                                                         oversample=var.oversample)
                    body = bodies[bkey]
                    if (bkey, var.dt) not in warm:  # compile the model first: the timing is a trial's
                        warm.add((bkey, var.dt))
                        v.verify_trial(g, mesh, body, "-z", var.seed, protocol=PROTOCOL.replace(**var.protocol),
                                       dt=var.dt)
                    c0 = time.process_time()
                    res = v.verify_trial(g, mesh, body, "-z", var.seed, protocol=PROTOCOL.replace(**var.protocol),
                                         dt=var.dt)
                    r = cache.put(vkey, {"held": res.held, "reason": res.reason, "drift_m": res.drift_m,
                                         "rotation_deg": res.rotation_deg, "wall_s": res.wall_s,
                                         "cpu_s": time.process_time() - c0, "pieces": len(body.pieces)})
                row[var.name] = r
            rows.append(row)
            print(key, g.rank, {k: row[k]["held"] for k in row if isinstance(row[k], dict)}, flush=True)

    def agreement(a: str, b: str) -> dict[str, Any]:
        pairs = [(r[a]["held"], r[b]["held"]) for r in rows]
        table = Counter(f"{a}_{'held' if x else 'failed'}/{b}_{'held' if y else 'failed'}" for x, y in pairs)
        return {"rate": sum(x == y for x, y in pairs) / len(pairs), "n": len(pairs), "table": dict(table)}

    summary: dict[str, Any] = {"full_pybullet_vs_full_mujoco": agreement("full_pybullet", "full_mujoco"),
                               "held_rate": {}, "wall_p50_s": {}, "cpu_p50_s": {}}
    for name in ["full_pybullet", "full_mujoco"] + [x.name for x in chosen_variants]:
        summary["held_rate"][name] = sum(r[name]["held"] for r in rows) / len(rows)
        summary["wall_p50_s"][name] = statistics.median(r[name]["wall_s"] for r in rows)
        if all("cpu_s" in r[name] for r in rows):
            summary["cpu_p50_s"][name] = statistics.median(r[name]["cpu_s"] for r in rows)
    for var in chosen_variants:
        summary[f"{var.name}_vs_full_pybullet"] = agreement(var.name, "full_pybullet")
        summary[f"{var.name}_vs_full_mujoco"] = agreement(var.name, "full_mujoco")
    grid = []
    for t_m in (0.0075, 0.01, 0.0125, 0.015, 0.02):
        for r_deg in (10.0, 15.0, 20.0):
            held = [r["verify"]["drift_m"] < t_m and r["verify"]["rotation_deg"] < r_deg for r in rows]

            def rate(full: str, held: list[bool] = held) -> float:
                return sum(h == r[full]["held"] for h, r in zip(held, rows, strict=True)) / len(rows)

            grid.append({"max_translation_m": t_m, "max_rotation_deg": r_deg, "held": sum(held),
                         "vs_full_pybullet": rate("full_pybullet"), "vs_full_mujoco": rate("full_mujoco")})
    if any(x.name == "verify" for x in chosen_variants):
        summary["verify_threshold_grid"] = grid
    out = {
        "command": "CCFG_HOME=/work/home nice -n 5 .venv/bin/python reports/verify/agreement.py "
                   f"--objects {args.objects} --k {args.k}",
        "machine": describe_text(), "objects": sorted({r["object"] for r in rows}), "n_grasps": len(rows),
        "split": "train (second training object of each chosen category; one category per grasp type first)",
        "gravity_axes": ["-z"], "full_protocol": PROTOCOL.as_dict(), "verify_settings": v.settings(),
        "variants": [x.__dict__ for x in chosen_variants],
        "masses": "full protocol: real masses (real_mass_properties, as Table 2); verify variants: the request's "
                  "mass (the stored object's category mass by its size), a uniform solid, as verify_grasps has it",
        "wall_s": "wall seconds of one simulate() call (world on a cached compiled model for the variants), "
                  "niced, on a 2-core machine shared with other jobs",
        "summary": summary, "rows": rows, "seconds": time.perf_counter() - t_start,
    }
    args.out.write_text(json.dumps(out, indent=1, default=str) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
