"""The human-readable grasp-success report (``reports/grasp_success.md``) from an evaluation report."""

from __future__ import annotations

from typing import Any

from ccfg.synthesis.tools.eval_grasps import HEADLINE_SEEN, HEADLINE_UNSEEN

PAPER = {"bottle": 0.679, "knife": 0.818, "mouse": 0.700, "gun": 0.632, "drill": 0.857, "electric_teapot": 0.667,
         "trigger_sprayer": 0.706, "flashlight": 0.833}


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _counts(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "none"


def _table2(block: dict[str, Any], title: str) -> list[str]:
    cats = list(HEADLINE_SEEN + HEADLINE_UNSEEN)
    lines = [f"| {title} | " + " | ".join(cats) + " | seen avg (all) | unseen avg (all) |",
             "|---|" + "---|" * (len(cats) + 2)]
    for name, key in (("pybullet, gravity -z", "pybullet"), ("pybullet, -z, uniform density", "uniform_density"),
                      ("MuJoCo, gravity -z", "mujoco"), ("pybullet, six axes", "six_axis")):
        r = block.get(key)
        if not r:
            continue
        per = r["per_category"]
        lines.append(f"| {name} | " + " | ".join(_pct(per.get(c)) for c in cats)
                     + f" | {_pct(r['seen_avg'])} | {_pct(r['unseen_avg'])} |")
    lines.append("| paper (Isaac Gym, predicted codes) | " + " | ".join(_pct(PAPER[c]) for c in cats) + " | | |")
    return lines


def _per_category(block: dict[str, Any]) -> list[str]:
    pb, mj, six = block.get("pybullet") or {}, block.get("mujoco") or {}, block.get("six_axis") or {}
    n = pb.get("objects_per_category", {})
    lines = ["| category | split | objects | pybullet -z | MuJoCo -z | pybullet six axes |",
             "|---|---|---|---|---|---|"]
    split = block.get("_split", {})
    for c in sorted(n):
        mjc, sixc = (mj.get("per_category") or {}).get(c), (six.get("per_category") or {}).get(c)
        lines.append(f"| {c} | {split.get(c, '')} | {n[c]} | {_pct(pb['per_category'].get(c))} | {_pct(mjc)} | "
                     f"{_pct(sixc)} |")
    return lines


def report_markdown(report: dict[str, Any], bench: dict[str, Any] | None = None,
                    notes: list[str] | None = None) -> str:
    """The Markdown page: Table 2, every category, six axes, YCB, MuJoCo agreement, reasons, settings."""
    f = report["figures"]
    p = report["protocol"]
    fp = str((report.get("catalog_fingerprint") or {}).get("sha256", ""))[:16]
    lines = ["# Simulated grasp success (Table 2)", "",
             f"Made by `{report['command']}` (seed {report['seed']}) on {report['machine']}; catalog at "
             f"`{report['ccfg_home']}` (fingerprint {fp}…). Simulators: {report['simulator']}. Rates are "
             f"fractions of objects whose best-of-{report['config']['k']} grasp holds; an average is the mean of "
             "per-category rates.", ""]
    for source, title in (("predicted", "Predicted touch codes (full pipeline)"),
                          ("ground_truth", "Ground-truth touch codes (upper bound)")):
        block = f.get(source)
        lines += [f"## {title}", ""]
        if not block:
            lines += [f"Not measured: `EvalConfig.sources` left `{source}` out.", ""]
            continue
        split = {r["category"]: r["split"] for r in report["rows"] if r["source"] == source and r["split"] != "ycb"}
        block = {**block, "_split": split}
        lines += _table2(block, "success") + [""]
        pb = block.get("pybullet") or {}
        lines += [f"Objects: seen {pb.get('seen_objects', {}).get('n')} (rate over objects "
                  f"{_pct(pb.get('seen_objects', {}).get('rate'))}), unseen {pb.get('unseen_objects', {}).get('n')} "
                  f"({_pct(pb.get('unseen_objects', {}).get('rate'))}).", ""]
        ag = block.get("agreement_mujoco")
        if ag:
            lines += [f"**MuJoCo agreement** (same grasp, gravity -z, same verdict): {_pct(ag['rate'])} of "
                      f"{ag['n']} grasps; " + ", ".join(f"{k}: {v}" for k, v in sorted(ag["table"].items())) + ".", ""]
        lines += ["Failure reasons: pybullet -z " + _counts(block["failure_reasons"]) + "; MuJoCo -z "
                  + _counts(block["failure_reasons_mujoco"]) + "; six axes "
                  + _counts(block["failure_reasons_six_axis"]) + ".", ""]
        if block.get("success_from_closed") is not None:
            lines += [f"Diagnostic: measured from the end of the closing phase instead of the start, the pybullet -z "
                      f"rate would be {_pct(block['success_from_closed'])}.", ""]
        pen = block.get("penetration")
        if pen:
            lines += [f"Penetration of the best grasps, mesh measure (winding number + exact distance, 256 points per "
                      f"link): median {pen['mesh_median_mm']:.1f} mm, max {pen['mesh_max_mm']:.1f} mm, "
                      f"{_pct(pen['mesh_le_5mm'])} within 5 mm (the optimiser's estimate says "
                      f"{_pct(pen['estimate_le_5mm'])}; {pen['estimate_ok_mesh_over_5mm']} grasps it passes are deeper "
                      f"than 5 mm by the mesh measure); synthesis success flag {_pct(pen['synth_success_rate'])}.", ""]
        lines += ["### Every test category", ""] + _per_category(block) + [""]
        y = block.get("ycb") or {}
        if y.get("per_object"):
            lines += ["### YCB scans (six axes; arbitrary frames, PCA frame for synthesis)", "",
                      f"pybullet: {_pct(y['avg'])} of {len(y['per_object'])} scans hold on all six axes; "
                      f"MuJoCo: {_pct(y.get('mujoco_avg'))}.", "", "| scan | pybullet | MuJoCo |", "|---|---|---|"]
            for name, ok in y["per_object"].items():
                mj = y["mujoco_per_object"].get(name)
                lines.append(f"| {name} | {'held' if ok else 'failed' if ok is not None else '-'} | "
                             f"{'held' if mj else 'failed' if mj is not None else '-'} |")
            lines += ["", "YCB failure reasons (pybullet): " + _counts(y["failure_reasons"]) + ".", ""]
        if block.get("errors"):
            lines += ["Errors: " + "; ".join(f"{e['name']}: {e['error']}" for e in block["errors"]), ""]
    lines += ["## Protocol (fixed)", "",
              f"Set the synthesised joints, palm held by a fixed constraint at the synthesised pose; close each finger "
              f"{p['close_rad']} rad further under position control for {p['close_s']} s (no gravity); gravity on "
              f"({p['gravity']} m/s²) and lift {p['lift_m']} m against it over {p['lift_ramp_s']} s (minimum jerk), "
              f"{p['lift_s']} s in all; then {p['disturb_s']} s of a force of {p['disturb_force_g']} × m·g on the "
              f"centre of mass, direction redrawn uniformly every {p['disturb_period_s']} s (seeded by seed and axis); "
              f"friction {p['friction']}. Success: the centre of mass moved < {p['max_translation_m'] * 100:.0f} cm "
              f"and the object turned < {p['max_rotation_deg']:.0f}° relative to the palm, from the start. A trial "
              f"stops as dropped when the object is {p['drop_m']} m away and untouched. Failure reasons, first that "
              f"applies: penetration_at_start (simulator shapes > {p['start_penetration_m'] * 1000:.0f} mm), "
              f"self_collision (> {p['self_collision_m'] * 1000:.0f} mm), missed_contact "
              f"(< {p['min_contact_links']} links touching after closing), slip; no_grasp: the pipeline gave no "
              "grasp to try (say, predicted codes that touch nothing), counted as a failed trial in every rate.", "",
              "Object: real masses (the `masses` section of the ontology: the category's range read off by the "
              "object's size, solid or thin-walled shell, heavy parts such as a hammer's head by their fraction; "
              "a YCB scan's own published mass) in every row but the uniform-density one, which is mass = "
              f"{report['settings']['density_kg_m3']:.0f} kg/m³ × volume (mesh volume if watertight, "
              "else convex hull), uniform; collision shape = pybullet V-HACD pieces (cached by mesh sha256) "
              f"{report['settings']['vhacd']}.", "",
              f"pybullet: {report['settings']['pybullet']}.", "", f"MuJoCo: {report['settings']['mujoco']}.", ""]
    if bench:
        lines += ["## Speed (`ccfg bench simulate`)", "",
                  f"One trial (gravity -z, 10.5 s simulated) p50: pybullet {bench['pybullet']['p50_s']:.2f} s wall "
                  f"({bench['pybullet']['cpu_p50_s']:.2f} s CPU), MuJoCo {bench['mujoco']['p50_s']:.2f} s wall "
                  f"({bench['mujoco']['cpu_p50_s']:.2f} s CPU); {bench['machine']}; load average at the start "
                  f"{bench['load_average']}.", ""]
    lines += notes or []
    return "\n".join(lines) + "\n"
