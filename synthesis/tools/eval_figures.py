"""Table 2's figures from the evaluation rows of :mod:`ccfg.synthesis.tools.eval_grasps`.

A row is one (object, code source, variant): ``variant`` ``"verify_off"`` (the synthesiser as the service
answers by default), ``"verify_on"`` (``GraspOptions(verify=True)``: the candidates simulated before the
answer) or ``"before"`` (the synthesiser without this issue's additions, under the new execution targets and
under the old +0.1 rad closing); a row without ``variant`` is ``"verify_off"`` (the runs before variants).
Its simulated columns are named by field: ``pybullet`` / ``mujoco`` (gravity -z, real mass),
``pybullet_uniform`` / ``mujoco_uniform`` (the uniform density), ``six_axis`` / ``six_axis_mujoco``,
``pybullet_legacy`` / ``mujoco_legacy`` / ``six_axis_legacy`` (the old protocol, ``before`` rows). A
predicted-code row also carries ``functional``: every link the ground-truth codes require is within 1 cm of
its ground-truth part (``None`` when the pipeline gave no grasp).

Rates are fractions 0-1; ``seen_avg`` / ``unseen_avg`` are means of per-category rates (the paper's per-
category table), ``*_objects`` rates are over objects.
"""

from __future__ import annotations

import statistics
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ccfg.synthesis.physics.mass import DEFAULT_DENSITY
from ccfg.synthesis.physics.protocol import PROTOCOL

#: The categories of the paper's Table 2.
HEADLINE_SEEN = ("bottle", "knife", "mouse", "gun")
HEADLINE_UNSEEN = ("drill", "electric_teapot", "trigger_sprayer", "flashlight")
SOURCES = ("ground_truth", "predicted")
VARIANTS = ("verify_off", "verify_on", "before")
#: The keys of a figure block judged by each simulator: gravity -z, uniform density, six axes.
JUDGED_BY: dict[str, dict[str, str]] = {
    "pybullet": {"down": "pybullet", "uniform": "uniform_density", "six_axis": "six_axis"},
    "mujoco": {"down": "mujoco", "uniform": "mujoco_uniform", "six_axis": "six_axis_mujoco"},
}

Verdict = Callable[[dict], "bool | None"]


def variant_of(row: dict) -> str:
    return str(row.get("variant", "verify_off"))


def _ok(summary: dict | None) -> bool | None:
    if summary is None or "error" in summary:
        return None
    return bool(summary["success"])


def _verdict(row: dict, field_: str) -> bool | None:
    """A row's verdict for ``field_``: the trial's, ``False`` where the pipeline gave no grasp to try."""
    if field_ in row.get("no_grasp_for", ()):
        return False
    return _ok(row.get(field_))


def held(field_: str) -> Verdict:
    """The verdict of one simulated column."""
    return lambda row: _verdict(row, field_)


def functional_held(field_: str) -> Verdict:
    """Held (``field_``) and functional: every link the ground-truth codes require within 1 cm of its part."""
    def verdict(row: dict) -> bool | None:
        ok = _verdict(row, field_)
        if ok is None:
            return None
        return bool(ok and row.get("functional"))
    return verdict


def rates(rows: list[dict], verdict: Verdict | str) -> dict[str, Any] | None:
    """Per-category success (``verdict`` of each row, or a field name) and the seen / unseen means."""
    judge = held(verdict) if isinstance(verdict, str) else verdict
    by_cat: dict[str, list[bool]] = defaultdict(list)
    split: dict[str, str] = {}
    for r in rows:
        ok = judge(r)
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
    for name, headline_ in (("headline_seen", HEADLINE_SEEN), ("headline_unseen", HEADLINE_UNSEEN)):
        have = [c for c in headline_ if c in per]
        out[f"{name}_avg"] = statistics.fmean(per[c] for c in have) if have else None
    return out


def reasons(rows: list[dict], field_: str) -> dict[str, int]:
    """Why the ``field_`` trials failed, most common first (``no_grasp``: the pipeline gave none)."""
    c: Counter = Counter()
    for r in rows:
        if field_ in r.get("no_grasp_for", ()):
            c["no_grasp"] += 1
        s = r.get(field_)
        if s and "error" not in s and not s["success"]:
            c[s["reason"]] += 1
    return dict(c.most_common())


def per_grasp_type(rows: list[dict], field_: str) -> dict[str, dict[str, Any]]:
    """``{type: {n, held, rate, failure_reasons}}`` of the ``field_`` verdicts (a row without a grasp counts,
    failed, as ``no_grasp``)."""
    by_type: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        if _verdict(r, field_) is not None:
            by_type[str(r.get("grasp_type"))].append(r)
    out = {}
    for t, rs in sorted(by_type.items()):
        ok = [bool(_verdict(r, field_)) for r in rs]
        out[t] = {"n": len(ok), "held": sum(ok), "rate": sum(ok) / len(ok), "failure_reasons": reasons(rs, field_)}
    return out


def agreement(rows: list[dict], a_field: str = "pybullet", b_field: str = "mujoco") -> dict[str, Any] | None:
    """How often pybullet and MuJoCo give the same verdict on the same grasp."""
    pairs = [(_ok(r.get(a_field)), _ok(r.get(b_field))) for r in rows]
    known = [(a, b) for a, b in pairs if a is not None and b is not None]
    if not known:
        return None
    table = Counter(f"pybullet_{'ok' if a else 'fail'}/mujoco_{'ok' if b else 'fail'}" for a, b in known)
    return {"rate": sum(a == b for a, b in known) / len(known), "n": len(known), "table": dict(table),
            "mujoco_rate": sum(b for _, b in known) / len(known)}


def flag_agreement(rows: list[dict], field_: str = "pybullet") -> dict[str, Any] | None:
    """How often the grasp's own ``success`` flag equals the simulator's verdict."""
    known = [(r["grasp"]["synth_success"], _ok(r.get(field_))) for r in rows if "grasp" in r]
    known = [(a, b) for a, b in known if b is not None]
    if not known:
        return None
    return {"rate": sum(a == b for a, b in known) / len(known), "n": len(known)}


def _brief(summary: dict, axis: str = "-z") -> dict[str, Any]:
    t = summary["trials"][axis]
    return {"success": t["success"], "reason": t["reason"], "translation_mm": round(1000 * t["translation_m"], 1),
            "rotation_deg": round(t["rotation_deg"], 1),
            "start_penetration_mm": round(1000 * (t.get("start_penetration_m") or 0.0), 1),
            "dropped_at_s": t.get("dropped_at_s")}


def disagreements(rows: list[dict]) -> dict[str, Any]:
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


def penetration(rows: list[dict]) -> dict[str, Any] | None:
    g = [r["grasp"] for r in rows if "grasp" in r]
    if not g:
        return None
    mesh = np.array([x["mesh_penetration_m"] for x in g])
    est = np.array([x["synth_penetration_m"] for x in g])
    return {"n": len(g), "mesh_median_mm": float(np.median(mesh) * 1000), "mesh_max_mm": float(mesh.max() * 1000),
            "mesh_le_5mm": float(np.mean(mesh <= 0.005)), "estimate_le_5mm": float(np.mean(est <= 0.005)),
            "estimate_ok_mesh_over_5mm": int(np.sum((est <= 0.005) & (mesh > 0.005))),
            "synth_success_rate": float(np.mean([x["synth_success"] for x in g]))}


def closed_reference(rows: list[dict], field_: str = "pybullet", axis: str = "-z") -> float | None:
    """Success rate if the motion were measured from the end of closing (diagnostic; ``None`` when the trial
    records do not carry it)."""
    ok = []
    for r in rows:
        s = r.get(field_)
        if s and "error" not in s:
            t = s["trials"][axis]
            if t.get("translation_after_close_m") is None or t.get("rotation_after_close_deg") is None:
                continue
            ok.append(t["dropped_at_s"] is None and t["translation_after_close_m"] < PROTOCOL.max_translation_m
                      and t["rotation_after_close_deg"] < PROTOCOL.max_rotation_deg)
    return sum(ok) / len(ok) if ok else None


def verified(rows: list[dict]) -> dict[str, Any] | None:
    """The verify step in brief (verify-on rows): which simulator, how often the best grasp was verified held,
    how often the evaluation's pybullet -z (or six-axis) trial agrees with that verdict, the verify seconds."""
    vs = [(r, r["verified"]) for r in rows if r.get("verified")]
    if not vs:
        return None
    sims = Counter(v["simulator"] for _, v in vs)
    agree = [(v["held"], _ok(r.get("pybullet") or r.get("six_axis"))) for r, v in vs]
    agree = [(a, b) for a, b in agree if b is not None]
    secs = [v["seconds"] for _, v in vs if v.get("seconds") is not None]
    return {"n": len(vs), "simulator": sims.most_common(1)[0][0], "simulators": dict(sims),
            "verified_held": sum(v["held"] for _, v in vs) / len(vs),
            "none_held": sum(not v["held"] for _, v in vs),
            "agrees_with_pybullet": sum(a == b for a, b in agree) / len(agree) if agree else None,
            "seconds_p50": float(np.median(secs)) if secs else None,
            "seconds_max": float(max(secs)) if secs else None}


def no_grasp(rows: list[dict]) -> dict[str, Any]:
    """The goal "zero nothing to grasp": rows the pipeline gave no grasp (``errors``, by name) and rows whose grasp
    came from the fallback (``fallback``: the touch codes touched nothing)."""
    return {"errors": sum("error" in r for r in rows),
            "nothing_to_grasp": sorted(r["name"] for r in rows if "nothing to grasp" in str(r.get("error", ""))),
            "fallback": sorted(r["name"] for r in rows if (r.get("grasp") or {}).get("fallback"))}


def _ycb(ycb: list[dict]) -> dict[str, Any]:
    def per(field_: str) -> dict[str, bool | None]:
        return {r["name"]: _verdict(r, field_) for r in ycb if "grasp" in r or "no_grasp_for" in r}

    per_obj, per_obj_mj = per("six_axis"), per("six_axis_mujoco")
    vals = [v for v in per_obj.values() if v is not None]
    vals_mj = [v for v in per_obj_mj.values() if v is not None]
    return {"avg": sum(vals) / len(vals) if vals else None, "per_object": per_obj,
            "mujoco_avg": sum(vals_mj) / len(vals_mj) if vals_mj else None,
            "mujoco_per_object": per_obj_mj, "failure_reasons": reasons(ycb, "six_axis"),
            "failure_reasons_mujoco": reasons(ycb, "six_axis_mujoco"), "penetration": penetration(ycb),
            "errors": [{"name": r["name"], "error": r["error"]} for r in ycb if "error" in r]}


def _by_source(rows: list[dict], variant: str) -> Iterator[tuple[str, list[dict], list[dict]]]:
    """``(source, catalog rows, scan rows)`` of one variant, for each code source that has rows."""
    mine = [r for r in rows if variant_of(r) == variant]
    for source in SOURCES:
        rs = [r for r in mine if r["source"] == source and r["split"] != "ycb"]
        ycb = [r for r in mine if r["source"] == source and r["split"] == "ycb"]
        if rs or ycb:
            yield source, rs, ycb


def summarise(rows: list[dict], variant: str = "verify_off") -> dict[str, Any]:
    """The figures of one variant's rows, per code source (``None`` for a source not measured)."""
    out: dict[str, Any] = dict.fromkeys(SOURCES)
    for source, rs, ycb in _by_source(rows, variant):
        block: dict[str, Any] = {"pybullet": rates(rs, "pybullet"), "mujoco": rates(rs, "mujoco"),
                                 "uniform_density": rates(rs, "pybullet_uniform"),
                                 "mujoco_uniform": rates(rs, "mujoco_uniform"),
                                 "six_axis": rates(rs, "six_axis"), "six_axis_mujoco": rates(rs, "six_axis_mujoco"),
                                 "agreement_mujoco": agreement(rs),
                                 "flag_agrees": flag_agreement(rs),
                                 "per_grasp_type": per_grasp_type(rs, "pybullet"),
                                 "per_grasp_type_mujoco": per_grasp_type(rs, "mujoco"),
                                 "failure_reasons": reasons(rs, "pybullet"),
                                 "failure_reasons_mujoco": reasons(rs, "mujoco"),
                                 "failure_reasons_six_axis": reasons(rs, "six_axis"),
                                 "penetration": penetration(rs), "success_from_closed": closed_reference(rs),
                                 "disagreements": disagreements(rs), "verified": verified(rs + ycb),
                                 "no_grasp": no_grasp(rs + ycb),
                                 "errors": [{"name": r["name"], "error": r["error"]} for r in rs if "error" in r]}
        if source == "predicted":
            block["functional_held"] = rates(rs, functional_held("pybullet"))
            block["functional_held_mujoco"] = rates(rs, functional_held("mujoco"))
            known = [r["functional"] for r in rs if r.get("functional") is not None]
            block["functional"] = {"n": len(known), "rate": sum(known) / len(known) if known else None}
        block["ycb"] = _ycb(ycb)
        out[source] = block
    return out


def summarise_before(rows: list[dict]) -> dict[str, Any]:
    """The ``before`` rows: the synthesiser without this issue's additions, under the new execution targets
    (``execution_targets``) and under the old +0.1 rad closing (``legacy_close``), per code source."""
    out: dict[str, Any] = dict.fromkeys(SOURCES)
    for source, rs, ycb in _by_source(rows, "before"):
        block: dict[str, Any] = {}
        for name, (down, six) in (("execution_targets", ("pybullet", "six_axis")),
                                  ("legacy_close", ("pybullet_legacy", "six_axis_legacy"))):
            vals = [v for v in (_verdict(r, six) for r in ycb) if v is not None]
            block[name] = {"pybullet": rates(rs, down), "mujoco": rates(rs, down.replace("pybullet", "mujoco")),
                           "failure_reasons": reasons(rs, down),
                           "ycb_six_axis": sum(vals) / len(vals) if vals else None}
        block["errors"] = [{"name": r["name"], "error": r["error"]} for r in rs + ycb if "error" in r]
        out[source] = block
    return out


def figures(rows: list[dict]) -> dict[str, Any]:
    """Every figure of a run: the verify-off blocks per source at the top (``ground_truth``, ``predicted``:
    the Table 2 rows), ``verify_on`` the same per source, ``before`` (:func:`summarise_before`)."""
    return summarise(rows) | {"verify_on": summarise(rows, "verify_on"), "before": summarise_before(rows)}


# ------------------------------------------------------------------------------ the headline
def _row_of(r: dict | None) -> dict[str, Any] | None:
    if not r:
        return None
    return {"seen_avg": r["seen_avg"], "unseen_avg": r["unseen_avg"], "per_category": r["per_category"],
            "headline_seen_avg": r["headline_seen_avg"], "headline_unseen_avg": r["headline_unseen_avg"],
            "seen_objects": r.get("seen_objects"), "unseen_objects": r.get("unseen_objects")}


def headline(report: dict[str, Any], variant: str = "verify_off", simulator: str = "pybullet") -> dict[str, Any]:
    """Table 2 in brief: ``predicted``, ``ground_truth``, ``uniform_density``, ``masses``, ``six_axis``, ``ycb``,
    ``agreement_mujoco`` of one ``variant`` (``"verify_off"``: the top-level figures; ``"verify_on"``) as judged
    by one ``simulator``. The predicted row also has ``functional_held`` (held and every link the ground-truth
    codes require within 1 cm of its part). ``six_axis`` and ``ycb`` are the predicted codes' where measured,
    else the ground truth's."""
    f = report["figures"]
    blocks = f if variant == "verify_off" else (f.get(variant) or {})
    keys = JUDGED_BY[simulator]

    def row(source: str) -> dict[str, Any] | None:
        block = blocks.get(source) or {}
        out = _row_of(block.get(keys["down"]))
        if out is not None and source == "predicted":
            fh = block.get("functional_held" if simulator == "pybullet" else "functional_held_mujoco")
            out["functional_held"] = _row_of(fh)
        return out

    def uniform(source: str) -> dict[str, Any] | None:
        r = (blocks.get(source) or {}).get(keys["uniform"])
        return None if not r else {k: r[k] for k in ("seen_avg", "unseen_avg", "headline_seen_avg",
                                                     "headline_unseen_avg", "per_category")}

    best = blocks.get("predicted") or blocks.get("ground_truth") or {}
    src = "predicted" if blocks.get("predicted") else "ground_truth"
    six = best.get(keys["six_axis"]) or {}
    ycb = best.get("ycb") or {}
    agree = best.get("agreement_mujoco") or {}
    density = report.get("settings", {}).get("density_kg_m3", DEFAULT_DENSITY)
    return {"predicted": row("predicted"), "ground_truth": row("ground_truth"),
            "uniform_density": {"predicted": uniform("predicted"), "ground_truth": uniform("ground_truth")},
            "masses": "predicted and ground_truth rows: real masses (the ontology's masses section; a YCB scan's "
                      f"own); uniform_density: the same grasps at {density:.0f} kg/m^3",
            "six_axis": {"seen_avg": six.get("seen_avg"), "unseen_avg": six.get("unseen_avg"), "codes": src,
                         "per_category": six.get("per_category")},
            "ycb": {"avg": ycb.get("avg" if simulator == "pybullet" else "mujoco_avg"),
                    "per_object": ycb.get("per_object" if simulator == "pybullet" else "mujoco_per_object"),
                    "codes": src},
            "agreement_mujoco": agree.get("rate"), "judged_by": simulator}


def grasp_type_headline(report: dict[str, Any], source: str = "ground_truth") -> dict[str, Any]:
    """``{type: {n, held, rate, failure_reasons}}``: verify off, ``source`` codes, pybullet -z."""
    return ((report["figures"].get(source) or {}).get("per_grasp_type")) or {}


def verify_simulator(report: dict[str, Any]) -> str | None:
    """The simulator the verify step used, read off the verify-on grasps' ``verified`` records."""
    for source in SOURCES:
        v = ((report["figures"].get("verify_on") or {}).get(source) or {}).get("verified")
        if v:
            return str(v["simulator"])
    return None


def judging(report: dict[str, Any]) -> dict[str, Any]:
    """Which simulator judges the verify-on goals: the one verify did not use (the same-simulator figure is
    shown beside, marked, and meets no goal)."""
    sim = verify_simulator(report)
    other = {"mujoco": "pybullet", "pybullet": "mujoco"}.get(sim or "", "pybullet")
    where = {"pybullet": "verify_on", "mujoco": "mujoco.verify_on"}
    return {"verify_simulator": sim, "verify_on_goals_judged_by": other, "goal_figure": where[other],
            "same_simulator_figure": where.get(sim or ""),
            "note": f"verify used {sim or 'no simulator (no verify-on rows)'}; the verify-on goals are judged by "
                    f"{other} (`{where[other]}`); the same-simulator figure is shown beside, marked, and meets no "
                    "goal"}


def top_level(report: dict[str, Any]) -> dict[str, Any]:
    """What ``reports/grasp_success.json`` carries above its ``report``: today's keys (verify off, pybullet),
    ``per_grasp_type``, ``verify_on`` (the same keys), ``mujoco: {verify_off, verify_on}`` (the same keys judged
    by MuJoCo), ``before``, ``judging`` and ``wall``."""
    out = headline(report)
    out.pop("judged_by")
    return out | {
        "per_grasp_type": grasp_type_headline(report),
        "verify_on": headline(report, "verify_on"),
        "mujoco": {"verify_off": headline(report, "verify_off", "mujoco"),
                   "verify_on": headline(report, "verify_on", "mujoco")},
        "before": {s: None if b is None else {k: _row_of(v["pybullet"]) for k, v in b.items() if k != "errors"}
                   for s, b in (report["figures"].get("before") or {}).items()},
        "judging": judging(report), "wall": report.get("wall")}
