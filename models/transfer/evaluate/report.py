"""``ccfg eval touch-codes``: every measurement, written to ``reports/touch_codes.json`` and ``.md``.

The JSON holds ``rows`` (the twelve Table 1 rows), ``ablation2`` (``test_only``, ``random_links``), ``ycb``,
``live_import``, ``bench`` and the training times, each mIoU a fraction 0-1, with the command, seed,
machine and catalog fingerprint. The Markdown shows the same with the metric's definition next to the
table, and states every goal of the issue as met or missed with its number.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.machine import describe
from ccfg.kg.progress import ProgressFn
from ccfg.kg.store.db import session_scope
from ccfg.models.transfer.checkpoint import SERVED, sidecar_path
from ccfg.models.transfer.evaluate import ycb as ycb_eval
from ccfg.models.transfer.evaluate.bench import bench
from ccfg.models.transfer.evaluate.live_import import live_import
from ccfg.models.transfer.evaluate.metrics import DEFINITION
from ccfg.models.transfer.evaluate.served import ObjectScore, measure_served
from ccfg.models.transfer.evaluate.table1 import ROWS, EvalOptions, evaluate_table1, test_nodes
from ccfg.models.transfer.evaluate.validation import run_validation
from ccfg.models.transfer.predictor import METHODS, TouchCodePredictor
from ccfg.models.transfer.train.pipeline import EMBEDDING_K, TRAINING_KEY, TRAINING_SUMMARY_TABLE1

BarFactory = Callable[[str], AbstractContextManager[ProgressFn]]
PAPER_SEEN = ("hammer", "pan", "gun", "mug")
PAPER_UNSEEN = ("flashlight", "scratcher", "electric_teapot", "trigger_sprayer", "spatula", "paint_roller")
FIGURE_CATALOG = ("hammer", "gun", "mug", "drill", "flashlight", "electric_teapot", "trigger_sprayer", "camera",
                  "wine_glass")


def _training(weights_dir: Path, variants_dir: Path) -> dict[str, Any]:
    """The training summaries found: ``{"served": ..., "table1": ...}``."""
    out: dict[str, Any] = {}
    side = sidecar_path(Path(weights_dir) / SERVED["autoencoder"])
    if side.is_file() and TRAINING_KEY in (data := json.loads(side.read_text())):
        out["served"] = data[TRAINING_KEY]
    p = Path(variants_dir) / TRAINING_SUMMARY_TABLE1
    if p.is_file():
        out["table1"] = json.loads(p.read_text())
    return out


@dataclass(frozen=True)
class ReportFiles:
    """Where :func:`run_evaluation` writes: the JSON report, its Markdown and the figure (each optional)."""

    json: Path | None = None
    md: Path | None = None
    figure: Path | None = None


def run_evaluation(engine: Engine, home: Path, opts: EvalOptions, bar: BarFactory, files: ReportFiles,
                   command: str = "") -> dict[str, Any]:
    """Measure everything (see the module docstring) and write the ``files`` that are given."""
    out_json, out_md, figure = files.json, files.md, files.figure
    live_category, bench_runs = opts.live_category, opts.bench_runs
    t0 = time.perf_counter()
    t1 = evaluate_table1(engine, home, opts, bar)
    test, graph_of = t1.pop("_test"), t1.pop("_graph_of")
    predictor = TouchCodePredictor(engine, home, opts.weights_dir)
    served = measure_served(predictor, test, graph_of, opts.seed, bar)
    served_scores = served.pop("_served")
    validation = run_validation(engine, home, opts.weights_dir, bar, opts.seed, predictor.retrieval)
    if ycb_eval.available():
        with bar("YCB scans"):
            ycb = ycb_eval.evaluate_scans(predictor, opts.seed, others=METHODS)
        served["empty_predictions"]["ycb"] = {"empty": ycb["empty"], "objects": len(ycb["per_object"])}
    else:
        ycb = {"avg": None, "per_object": {}, "note": "ccfg.kg.scans is not available here"}
    scan_results = ycb.pop("_results", {})
    row = (t1["rows"] | served["rows"])[served["served_row"]]["per_category"]
    if live_category == "auto":
        # the worst unseen category with enough test objects in the store to import some and score the rest
        # (counted over the whole test split: --per-category may have scored only a few of each)
        unseen = [c for c, v in row.items() if c in {n.category for n in test.nodes if n.category_split != "seen"}]
        every = test_nodes(engine)
        counts = {c: sum(n.category == c for n in every) for c in unseen}
        live_category = min((c for c in unseen if counts[c] >= 8), key=lambda c: row[c])
    with bar(f"live import ({live_category})"):
        live = live_import(engine, home, opts.weights_dir, live_category, seed=opts.seed)
    keys = [n.key for n in test.nodes[:: max(1, len(test.nodes) // 10)]][:10]
    with bar("bench"):
        speed = bench(predictor, keys, runs=bench_runs, seed=opts.seed)
    with session_scope(engine) as s:
        fp = store.get_meta(s, "catalog_fingerprint")
    rows = {r: t1["rows"].get(r) for r in ROWS} | {r: v for r, v in t1["rows"].items() if r not in ROWS}
    report = {
        "command": command, "seed": opts.seed, "machine": describe(), "catalog_fingerprint": fp,
        "definition": DEFINITION, "rows": rows | served["rows"],
        "served_row": served["served_row"], "rotated": served["rotated"], "symmetric": served["symmetric"],
        "empty_predictions": served["empty_predictions"], "validation": validation, "ablation2": t1["ablation2"],
        "ycb": ycb, "live_import": live, "bench": speed,
        "training": _training(opts.weights_dir, opts.variants_dir),
        "classifier_accuracy": t1["classifier_accuracy"], "decoder_check": t1["decoder_check"],
        "autoencoder_oracle": t1["autoencoder_oracle"], "ensemble_graphs": t1["ensemble_graphs"],
        "ensemble_pointnet2_groups": t1["ensemble_pointnet2_groups"], "missing_rows": t1["missing_rows"],
        "test_objects": t1["test_objects"], "models": {"autoencoder": predictor.ae_ck.sha256,
                                                       "gat": predictor.gat_ck.sha256,
                                                       "classifier": predictor.cls_ck.sha256},
        "seconds": time.perf_counter() - t0,
    }
    if out_json is not None:
        Path(out_json).parent.mkdir(parents=True, exist_ok=True)
        Path(out_json).write_text(json.dumps(report, indent=1, sort_keys=False) + "\n")
    if out_md is not None:
        Path(out_md).write_text(markdown(report))
    if figure is not None:
        with bar("figure"):
            _figure(engine, predictor, test, served_scores, scan_results, figure)
    return report


def _figure(engine: Engine, predictor: TouchCodePredictor, test: Any, served: dict[int, ObjectScore],
            scans: dict[str, Any], out: Path) -> None:
    home = predictor.home
    from ccfg.kg.catalog.build import samples_path
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.kg.mesh.sampling import load_samples
    from ccfg.kg.ontology import default_ontology
    from ccfg.models.transfer.evaluate.figure import write_figure

    onto = default_ontology()
    rows = []
    for cat in FIGURE_CATALOG:
        idx = [i for i, n in enumerate(test.nodes) if n.category == cat]
        if idx:
            rows.append(idx[0])
    with session_scope(engine) as s:
        paths = dict(s.execute(_paths_query([test.nodes[i].key for i in rows])).all())
    items = []
    for i in rows:
        n = test.nodes[i]
        category = onto.categories[n.category]
        lm = read_ply(Path(home) / paths[n.key], category.part_names)
        pts = load_samples(samples_path(home, n.key))["xyz"]
        split = "seen" if category.seen else "unseen"
        items.append((f"{n.key} ({split})", lm, [p.touch_code for p in category.parts], pts, served[i].codes,
                      served[i].miou))
    for name, (scan, _s, r) in scans.items():
        items.append((f"YCB {name}", scan.mesh, scan.touch_codes, np.asarray(r.points_m), np.asarray(r.codes),
                      _scan_miou(scan, r)))
    write_figure(items, out)


def _paths_query(keys: list[str]):
    import sqlalchemy as sa

    return sa.select(store.Object.key, store.Object.mesh_path).where(store.Object.key.in_(keys))


def _scan_miou(scan: Any, r: Any) -> float:
    from scipy.spatial import cKDTree

    from ccfg.models.transfer.evaluate.metrics import object_miou

    lm = scan.mesh
    centroids = lm.mesh.vertices[lm.mesh.faces].mean(1)
    _, face = cKDTree(centroids).query(np.asarray(r.points_m))
    label = np.asarray(scan.touch_codes)[lm.face_part[face]]
    return object_miou(label, np.asarray(r.codes))


# ------------------------------------------------------------------------------------ markdown


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.2f}"


def goals(r: dict[str, Any]) -> list[tuple[str, str, bool | None]]:
    """``(goal, measured, met)`` for every goal of the issue (``None``: not measured)."""
    rows, ab = r["rows"], r["ablation2"]

    def u(x: dict[str, Any] | None) -> float | None:
        return None if x is None else x["unseen_avg"]

    out: list[tuple[str, str, bool | None]] = []
    name = r.get("served_row", "PointNet++")
    sv = rows.get(name)
    if sv:
        out.append((f"served row ({name}) seen >= 80 %", _pct(sv["seen_avg"]), sv["seen_avg"] >= 0.80))
        out.append((f"served row ({name}) unseen >= 65 %", _pct(sv["unseen_avg"]), sv["unseen_avg"] >= 0.65))
    oc = r.get("autoencoder_oracle")
    if oc:
        out.append(("auto-encoder ceiling seen >= 88 %", _pct(oc["seen_avg"]), oc["seen_avg"] >= 0.88))
        out.append(("auto-encoder ceiling unseen >= 78 %", _pct(oc["unseen_avg"]), oc["unseen_avg"] >= 0.78))
    rot = r.get("rotated")
    if rot:
        gap = max(abs(rot["seen_avg"] - rot["canonical_seen_avg"]),
                  abs(rot["unseen_avg"] - rot["canonical_unseen_avg"]))
        out.append(("random rotations within 3 points of canonical", f"{100 * gap:.2f} points", gap <= 0.03))
    no = rows.get("No")
    if sv and no:
        d = u(sv) - u(no)  # type: ignore[operator]
        out.append((f"relations help on unseen: {name} - No >= +10 points", f"{100 * d:+.2f} points", d >= 0.10))
    y = r["ycb"].get("avg")
    out.append(("YCB scans >= 65 % mean", _pct(y), None if y is None else y >= 0.65))
    per = r["ycb"].get("per_object") or {}
    if per:
        low = min(per.values())
        out.append(("no YCB scan below 20 %", f"lowest {_pct(low)}", low >= 0.20))
    emp = r.get("empty_predictions", {})
    if emp:
        n = sum(v["empty"] for v in emp.values())
        out.append(("no empty prediction (test split and YCB scans)", str(n), n == 0))
    slg = rows.get("S+L+G")
    for k in ("test_only", "random_links"):
        if slg and ab.get(k):
            d = u(slg) - u(ab[k])  # type: ignore[operator]
            out.append((f"Ablation II {k} >= 20 points below S+L+G unseen", f"{100 * d:.2f} points below", d >= 0.20))
    li = r["live_import"]
    out.append((f"live import raises {li['category']}", f"{_pct(li['before'])} -> {_pct(li['after'])}",
                li["after"] > li["before"]))
    b = r["bench"]
    out.append(("bench p50 <= 30 ms (2048 raw points)", f"{1000 * b['p50_s']:.1f} ms", b["p50_s"] <= 0.030))
    tr = [v for v in r["training"].values() if "served_seconds" in v]
    if tr:
        s = tr[0]["served_seconds"]
        out.append(("ccfg train (served) <= 30 min", f"{s / 60:.1f} min", s <= 1800))
    return out


def markdown(r: dict[str, Any]) -> str:
    """The report page."""
    rows = r["rows"]
    lines = ["# Touch-code transfer: Table 1, ablations, real scans", "",
             f"Command: `{r['command']}`  ", f"Seed: {r['seed']}  ",
             f"Machine: {r['machine']['cpu']}, {r['machine']['cores']} cores, torch threads "
             f"{r['machine']['torch_threads']}, load average {r['machine']['load_average_1_5_15']}  ",
             f"Catalog: {json.dumps(r['catalog_fingerprint'])}  ",
             f"Test objects: {r['test_objects']}; models: AE `{r['models']['autoencoder'][:12]}`, "
             f"GAT `{r['models']['gat'][:12]}`, classifier `{r['models']['classifier'][:12]}`", "",
             "**Metric.** " + r["definition"] + " Values are percentages.", "",
             "## Goals", "", "| goal | measured | met |", "|---|---|---|"]
    for g, m, ok in goals(r):
        lines.append(f"| {g} | {m} | {'yes' if ok else ('not measured' if ok is None else '**no**')} |")
    cols = list(PAPER_SEEN) + list(PAPER_UNSEEN)
    lines += ["", "## Table 1", "",
              "| row | " + " | ".join(cols[:4]) + " | seen avg | " + " | ".join(cols[4:]) + " | unseen avg |",
              "|---" * (len(cols) + 3) + "|"]
    for name in _row_names(r):
        v = rows.get(name)
        if v is None:
            lines.append(f"| {name} | " + " | ".join(["–"] * (len(cols) + 2)) + " |")
            continue
        pc = v["per_category"]
        cells = [_pct(pc.get(c)) for c in cols[:4]] + [f"**{_pct(v['seen_avg'])}**"]
        cells += [_pct(pc.get(c)) for c in cols[4:]] + [f"**{_pct(v['unseen_avg'])}**"]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", f"**Served** (`ccfg up`, `ccfg touch-code`): `{r.get('served_row', 'PointNet++')}`. "
              "retrieval_alignment: codes voted by the 3 best-fitting known objects (any category; shortlist by z "
              "and shape signature), each aligned to it (24 axis orders, per-axis scale, ICP); fused: its votes "
              "with the served GAT's code probabilities (PointNet++ groups, embedding relation), retrieval's share "
              f"{r.get('validation', {}).get('fusion_weight', '–')}. Both through `predict`, as served.", "",
              "Rows No … S+L+G: a GAT trained and tested with that relation subset, groups from the ontology. "
              "PointNet / PointNet++: the S+L+G model with groups predicted by that classifier. z_only: S+L+G "
              "with the paper's node features (z only). embedding_attach: S+L+G with the computed embedding "
              f"relation (each query also joined to its {EMBEDDING_K} nearest known objects by the cosine of z, "
              "the similarity as its edge feature; the served GAT, which also attaches an unsure group's second "
              "choice), argmax groups by PointNet++. ensemble: "
              "S+L+G averaged over "
              f"{r['ensemble_graphs']} training graphs (with PointNet++ groups: seen "
              f"{_pct(r['ensemble_pointnet2_groups']['seen_avg'])}, unseen "
              f"{_pct(r['ensemble_pointnet2_groups']['unseen_avg'])}).", ""]
    lines += _served_sections(r)
    ab = r["ablation2"]
    lines += ["## Ablation II", "", "| variant | seen avg | unseen avg |", "|---|---|---|"]
    for k in ("test_only", "random_links"):
        lines.append(f"| {k} | {_pct(ab[k]['seen_avg'])} | {_pct(ab[k]['unseen_avg'])} |")
    lines += ["", "## Group classifiers (accuracy on test objects)", "",
              "| classifier | split | shape | layout | grasp type |", "|---|---|---|---|---|"]
    for name, d in r["classifier_accuracy"].items():
        for split, acc in d.items():
            lines.append(f"| {name} | {split} | " + " | ".join(_pct(acc[k]) for k in ("shape", "layout", "grasp_type"))
                         + " |")
    dc, oc = r["decoder_check"], r["autoencoder_oracle"]
    lines += ["", "## Decoder check", "",
              f"Auto-encoder with each object's own z' (the decoder's ceiling): seen {_pct(oc['seen_avg'])}, unseen "
              f"{_pct(oc['unseen_avg'])}. Decoding every test object with the z' of an object of another category: "
              f"mIoU {_pct(dc['swapped_z_prime_miou'])} vs {_pct(dc['own_z_prime_miou'])} with its own; "
              f"{_pct(dc['points_changed_by_swap'])} % of points change code, so the decoder reads z'.", ""]
    y = r["ycb"]
    lines += ["## YCB scans", ""]
    if y.get("avg") is None:
        lines.append(y.get("note", "not measured"))
    else:
        others = list(y.get("by_method", {}))
        lines += [f"Average mIoU {_pct(y['avg'])} over {len(y['per_object'])} labelled scans, served method "
                  f"`{y.get('method')}` (PointNet++ groups); "
                  + ", ".join(f"{m} {_pct(y['by_method'][m]['avg'])}" for m in others) + ".",
                  "", "| scan | category | mIoU | " + " | ".join(others)
                  + " | predicted groups (shape / layout / grasp type) | retrieved |",
                  "|---|---|---|" + "---|" * len(others) + "---|---|"]
        for name, v in y["per_object"].items():
            d = y["details"][name]
            g = d["groups"]
            alt = " | ".join(_pct(y["by_method"][m]["per_object"].get(name)) for m in others)
            lines.append(f"| {name} | {d['category']} | {_pct(v)} | {alt} | {g['shape']} / {g['layout']} / "
                         f"{g['grasp_type']} | {', '.join(d.get('retrieved', []))} |")
    li = r["live_import"]
    lines += ["", "## Live import", "",
              f"{len(li['imported'])} labelled test objects of the unseen category `{li['category']}` imported as "
              f"known objects into a scratch copy of the store (no retraining); mIoU on its other "
              f"{li['evaluated']} test objects as served (`{li.get('method', 'gat')}`): before "
              f"{_pct(li['before'])}, after {_pct(li['after'])}; the GAT alone (PointNet++ groups): "
              f"{_pct(li.get('gat_before'))} -> {_pct(li.get('gat_after'))}.", ""]
    b = r["bench"]
    lines += ["## Speed", "",
              f"`ccfg bench touch-code`: p50 {1000 * b['p50_s']:.1f} ms, p90 {1000 * b['p90_s']:.1f} ms for 2048 raw "
              f"points (any order, mm, random pose); in sample order p50 {1000 * b['sample_order']['p50_s']:.1f} ms. "
              "Stage medians (raw): " + ", ".join(f"{k} {1000 * v:.1f} ms" for k, v in
                                                   b["raw_points"]["stages_p50_s"].items()) + ".", ""]
    lines += ["## Training", ""]
    for where, t in r["training"].items():
        secs = ", ".join(f"{k} {v / 60:.1f} min" for k, v in t.get("seconds", {}).items())
        lines.append(f"- `{where}`: {secs}; load average at the end {t.get('machine', {}).get('load_average_1_5_15')}")
    names = _row_names(r)
    lines += ["", "## Per category (all rows)", "",
              "| category | split | " + " | ".join(names) + " | test_only | random_links |",
              "|---|---|" + "---|" * (len(names) + 2)]
    from ccfg.kg.ontology import default_ontology

    onto = default_ontology()
    cats = [c for c in onto.categories if any(rows[x] and c in rows[x]["per_category"] for x in names if rows.get(x))]
    for c in cats:
        vals = [_pct(rows[x]["per_category"].get(c)) if rows.get(x) else "–" for x in names]
        vals += [_pct(ab[k]["per_category"].get(c)) for k in ("test_only", "random_links")]
        lines.append(f"| {c} | {onto.categories[c].split} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def _row_names(r: dict[str, Any]) -> list[str]:
    """Table 1's rows, then the rows beyond the paper that the report holds."""
    return list(ROWS) + [k for k in r["rows"] if k not in ROWS]


def _served_sections(r: dict[str, Any]) -> list[str]:
    """Rotations, mirror choices, empty answers and the validation choice."""
    lines: list[str] = []
    rot, sym, emp, val = r.get("rotated"), r.get("symmetric"), r.get("empty_predictions"), r.get("validation")
    if rot:
        lines += ["## Served model under random rotations", "",
                  f"`{rot['method']}` on every test object turned by a random rotation and moved: seen "
                  f"{_pct(rot['seen_avg'])}, unseen {_pct(rot['unseen_avg'])} (canonical "
                  f"{_pct(rot['canonical_seen_avg'])} / {_pct(rot['canonical_unseen_avg'])}).", ""]
    if sym:
        lines += ["## Mirror choices (interchangeable parts)", "",
                  f"`{sym['row']}` with a swap of the ontology's interchangeable parts forgiven (pliers' handles, "
                  f"scissors' rings): seen {_pct(sym['seen_avg'])}, unseen {_pct(sym['unseen_avg'])}; per category "
                  "where it differs: " + ", ".join(
                      f"{c} {_pct(v)} (as measured {_pct(r['rows'][sym['row']]['per_category'].get(c))})"
                      for c, v in sym["per_category"].items()
                      if abs(v - r["rows"][sym["row"]]["per_category"].get(c, v)) > 1e-9) + ".", ""]
    if emp:
        lines += ["## Empty predictions", "", "| set | objects | touching nothing | made by the fallback |",
                  "|---|---|---|---|"]
        for k, v in emp.items():
            lines.append(f"| {k} | {v['objects']} | {v['empty']} | {v.get('fallback', '–')} |")
        lines.append("")
    if val:
        c = val["candidates"]
        top = sorted(c, key=lambda k: -(c[k]["mean"] or 0.0))[:12]
        lines += ["## Validation (the choice of method, on training objects)", "",
                  f"Stand-ins for unseen categories: {', '.join(val['holdout'])} ({val['queries']['unseen']} objects; "
                  f"classifier and GATs retrained without them); seen: {val['queries']['seen']} objects, one per "
                  f"other seen category. Chosen: `{val['choice']}`; served: `{val['served']}`"
                  f"{_not_choice(val)}. Among the GATs alone (the GAT of `fused`, of the never-empty fallback and "
                  f"of the explanation) the best is `{val.get('gat_choice')}`; served: `{val.get('gat_served')}`.",
                  "",
                  "| candidate | seen | unseen | mean |", "|---|---|---|---|"]
        speeds = val.get("retrieval_p50_s", {})
        fast = [k for k in c if any(k.endswith(" " + t) for t in speeds)]
        for k in dict.fromkeys([*top, *(k for k in c if k.startswith("gat")), *fast]):
            lines.append(f"| {k} | {_pct(c[k]['seen'])} | {_pct(c[k]['unseen'])} | {_pct(c[k]['mean'])} |")
        if speeds:
            lines += ["", "Retrieval time per query (p50, the same queries, one after another): " + ", ".join(
                f"{t} {1000 * v:.0f} ms" for t, v in speeds.items()) + "."]
        lines.append("")
    return lines


def _not_choice(val: dict[str, Any]) -> str:
    return "" if val["served_is_choice"] else f" (**not** the choice: {val.get('why_not_the_choice')})"
