"""The human-readable grasp-success report (``reports/grasp_success.md``) from an evaluation report."""

from __future__ import annotations

from typing import Any

from ccfg.synthesis.tools.eval_figures import HEADLINE_SEEN, HEADLINE_UNSEEN, judging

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


def _rate_row(name: str, r: dict[str, Any] | None, extra: str = "") -> str:
    if not r:
        return f"| {name} | - | - | - | - |{extra}"
    return (f"| {name} | {_pct(r['seen_avg'])} | {_pct(r['unseen_avg'])} | {_pct(r['headline_seen_avg'])} | "
            f"{_pct(r['headline_unseen_avg'])} |{extra}")


def _verify_on(report: dict[str, Any]) -> list[str]:
    """Verify off and on side by side, judged by each simulator; the verify simulator's own figure marked."""
    f, j = report["figures"], judging(report)
    if not any((f.get("verify_on") or {}).values()):
        return []
    same = j["verify_simulator"]
    lines = ["## Verify on (`GraspOptions(verify=True)`)", "",
             f"Verify simulated the candidates in {same or '(no verify record)'}; the verify-on goals are judged by "
             f"**{j['verify_on_goals_judged_by']}**, the other simulator. Rows marked *same simulator* use the "
             "simulator verify itself used: shown for comparison, they meet no goal.", "",
             "| codes, variant, judged by | seen avg | unseen avg | headline seen | headline unseen | six axes "
             "(seen / unseen) | YCB six axes |", "|---|---|---|---|---|---|---|"]
    for source in ("ground_truth", "predicted"):
        for variant in ("verify_off", "verify_on"):
            block = (f if variant == "verify_off" else f["verify_on"]).get(source)
            if not block:
                continue
            for sim, down, six, ycb in (("pybullet", "pybullet", "six_axis", "avg"),
                                        ("mujoco", "mujoco", "six_axis_mujoco", "mujoco_avg")):
                mark = " (*same simulator*)" if variant == "verify_on" and sim == same else ""
                sx = block.get(six) or {}
                lines.append(_rate_row(f"{source}, {variant}, {sim}{mark}", block.get(down),
                                       f" {_pct(sx.get('seen_avg'))} / {_pct(sx.get('unseen_avg'))} | "
                                       f"{_pct((block.get('ycb') or {}).get(ycb))} |"))
                if source == "predicted":
                    fh = block.get("functional_held" if sim == "pybullet" else "functional_held_mujoco")
                    lines.append(_rate_row(f"predicted, {variant}, {sim}{mark}: functional_held", fh, " | |"))
    lines.append("")
    for source in ("ground_truth", "predicted"):
        v = (f["verify_on"].get(source) or {}).get("verified")
        if v:
            lines += [f"Verify ({source} codes): {v['n']} answers, best grasp verified held in "
                      f"{_pct(v['verified_held'])} ({v['none_held']} answers say none held); the evaluation's "
                      f"pybullet trial agrees with the verify verdict on {_pct(v['agrees_with_pybullet'])}; verify "
                      f"seconds p50 {v['seconds_p50']:.2f}, max {v['seconds_max']:.2f}.", ""]
    lines += ["`functional_held`: held and every link the ground-truth codes require within 1 cm of its "
              "ground-truth part (the predicted-code grasp measured on the ground-truth labelled mesh).", ""]
    return lines


def _grasp_types(report: dict[str, Any]) -> list[str]:
    """Held per grasp type (verify off, pybullet -z) with the failure reasons: where the failures are."""
    f = report["figures"]
    lines = ["## Per grasp type (pybullet -z, verify off; failure reasons say where)", "",
             "| grasp type | codes | n | held | rate | failure reasons |", "|---|---|---|---|---|---|"]
    have = False
    for variant, blocks in (("verify off", f), ("verify on", f.get("verify_on") or {})):
        for source in ("ground_truth", "predicted"):
            for t, v in ((blocks.get(source) or {}).get("per_grasp_type") or {}).items():
                have = True
                lines.append(f"| {t} | {source}, {variant} | {v['n']} | {v['held']} | {_pct(v['rate'])} | "
                             f"{_counts(v['failure_reasons'])} |")
    return lines + [""] if have else []


def _before(report: dict[str, Any]) -> list[str]:
    """The synthesiser before this issue under the old +0.1 rad closing and under the new execution targets."""
    before = report["figures"].get("before") or {}
    if not any(before.values()):
        return []
    lines = ["## Before (`success=\"holding\"`, no verify, on the same objects)", "",
             "| codes, protocol | seen avg | unseen avg | headline seen | headline unseen | MuJoCo seen / unseen "
             "| YCB six axes | failure reasons |", "|---|---|---|---|---|---|---|---|"]
    for source, block in before.items():
        if not block:
            continue
        for name, label in (("legacy_close", "old protocol (+0.1 rad close)"),
                            ("execution_targets", "new execution targets")):
            b = block[name]
            mj = b.get("mujoco") or {}
            lines.append(_rate_row(f"{source}, {label}", b["pybullet"],
                                   f" {_pct(mj.get('seen_avg'))} / {_pct(mj.get('unseen_avg'))} | "
                                   f"{_pct(b['ycb_six_axis'])} | {_counts(b['failure_reasons'])} |"))
    legacy = report.get("legacy_protocol") or {}
    if "legacy_close_rad" in legacy:
        text = (f"from the contact posture each closing joint stepped {legacy['legacy_close_rad']} rad further "
                f"(coupled J0 by the tendon ratio) and held {legacy['squeeze_s']} s, gravity off (grasp_s "
                f"{legacy['grasp_s']}, squeeze_s {legacy['squeeze_s']} on those targets), then the same lift and "
                "disturbances")
    else:
        text = "the protocol itself (it still closes by close_rad)" if legacy else "not available"
    lines += ["", f"Old protocol (PHYSICS_VERSION 1's +0.1 rad close, no execution targets): {text}. The synthesiser "
              "is today's with this issue's optimiser terms switched off (eval_grasps.before_tuning); where they are "
              "off by default its grasps are the verify-off grasps.", ""]
    return lines


def _protocol(report: dict[str, Any]) -> list[str]:
    p = report["protocol"]
    return ["## Protocol (fixed)", "",
            "Every constant of `synthesis/physics/protocol.py` (metres, seconds, radians; degrees where named): "
            + ", ".join(f"{k} {v}" for k, v in p.items()) + ". "
            + (f"A trial sets the synthesised joints, closes each finger {p['close_rad']} rad further, "
               if "close_rad" in p else "A trial starts at the grasp's pre-grasp joints, drives its grasp then its "
               "squeeze targets (`execution`), ")
            + "lifts against gravity and disturbs; success: "
            f"the centre of mass moved < {p['max_translation_m'] * 100:.0f} cm and the object turned < "
            f"{p['max_rotation_deg']:.0f}° relative to the palm. Failure reasons, first that applies: "
            "penetration_at_start, self_collision, missed_contact, slip; no_grasp: the pipeline gave no grasp to "
            "try, counted as a failed trial in every rate.", "",
            "Object: real masses (the `masses` section of the ontology; a YCB scan's own published mass) in every "
            f"row but the uniform-density ones (mass = {report['settings']['density_kg_m3']:.0f} kg/m³ × volume); "
            f"collision shape = V-HACD pieces {report['settings']['vhacd']}.", "",
            f"pybullet: {report['settings']['pybullet']}.", "", f"MuJoCo: {report['settings']['mujoco']}.", ""]


def _wall(report: dict[str, Any]) -> list[str]:
    w = report.get("wall") or {}
    if not w.get("runs"):
        return []
    per = ", ".join(f"shard {k}: {v / 60:.1f} min" for k, v in sorted(w["per_shard_s"].items()))
    n = max(w.get("objects") or 0, 1)
    return ["## Wall time", "",
            f"{len(w['runs'])} shard runs ({per}); from the first start to the last end {w['span_s'] / 60:.1f} min "
            f"for {w.get('objects')} objects ({w['span_s'] / n:.0f} s of wall time per object with the shards in "
            f"parallel); {report['machine']}.", ""]


def report_markdown(report: dict[str, Any], bench: dict[str, Any] | None = None,
                    notes: list[str] | None = None) -> str:
    """The Markdown page: Table 2, every category, six axes, YCB, MuJoCo agreement, reasons, settings."""
    f = report["figures"]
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
        ng = block.get("no_grasp")
        if ng:
            lines += [f"No grasp: {ng['errors']} rows without a grasp (\"nothing to grasp\": "
                      f"{', '.join(ng['nothing_to_grasp']) or 'none'}); fallback grasps (codes touching nothing): "
                      f"{', '.join(ng['fallback']) or 'none'}.", ""]
        if block.get("errors"):
            lines += ["Errors: " + "; ".join(f"{e['name']}: {e['error']}" for e in block["errors"]), ""]
    lines += _verify_on(report) + _grasp_types(report) + _before(report) + _protocol(report) + _wall(report)
    if bench:
        lines += ["## Speed (`ccfg bench simulate`)", "",
                  f"One trial (gravity -z, 10.5 s simulated) p50: pybullet {bench['pybullet']['p50_s']:.2f} s wall "
                  f"({bench['pybullet']['cpu_p50_s']:.2f} s CPU), MuJoCo {bench['mujoco']['p50_s']:.2f} s wall "
                  f"({bench['mujoco']['cpu_p50_s']:.2f} s CPU); {bench['machine']}; load average at the start "
                  f"{bench['load_average']}.", ""]
    lines += notes or []
    return "\n".join(lines) + "\n"
