"""``reports/benchmarks.{json,md}``, ``docs/latency.png`` and ``docs/scale.png`` from the three benchmarks.

The JSON keeps each benchmark's headline figures at the top of its block (``pipeline``: the worse of
catalog and YCB per stage; ``scale``: the worse of SQLite and PostgreSQL) and the full results under
``detail``; every figure is in seconds unless its key says otherwise.
"""

from __future__ import annotations

import json
from pathlib import Path

from ccfg.service.types import JsonObject

STAGE_NAMES = {"data": "data (mesh → points)", "transfer": "touch-code transfer", "grasp": "grasp generation",
               "end_to_end": "end to end (HTTP)"}


def assemble(pipeline: JsonObject, load: JsonObject, scale: JsonObject) -> JsonObject:
    """The report JSON (see the module docstring)."""
    stages = ("data_s", "transfer_s", "grasp_s", "end_to_end_s")
    pipe = {k: pipeline[k] for k in stages if k in pipeline} | {"paper_config_ratio": pipeline["paper_config_ratio"]}
    for g in ("catalog", "ycb"):
        if g in pipeline:
            pipe[g] = {k: pipeline[g][k] for k in (*stages, "paper_config", "paper_config_ratio", "k8",
                                                   "in_process_sum_s") if k in pipeline[g]}
    pipe |= {"paper_s": pipeline["paper_s"], "goals_s": pipeline["goals_s"], "k": pipeline["k"],
             "k_beside": pipeline["k_beside"], "objects": pipeline["objects"], "command": pipeline.get("command")}
    ld: JsonObject = {k: load[k] for k in ("throughput_rps", "p50_s", "p99_s", "errors", "clients", "seconds",
                                               "command") if k in load}
    for mode in ("batching_on", "batching_off"):
        if mode in load:
            ld[mode] = {k: v for k, v in load[mode].items()}
    sc: JsonObject = {k: scale[k] for k in ("latency_ratio_100k", "add_object_s", "sizes", "command") if k in scale}
    for db in ("sqlite", "postgresql"):
        if db in scale:
            sc[db] = scale[db]
    return {"pipeline": pipe, "load": ld, "scale": sc,
            "machine": {name: part.get("machine") for name, part in
                        (("pipeline", pipeline), ("load", load), ("scale", scale))}}


def _machine(m: JsonObject | None) -> str:
    from ccfg.kg.machine import describe_text

    return describe_text(m) if m else "an unnamed machine"


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{1000 * x:.0f} ms"


def markdown(report: JsonObject) -> str:
    """The report as Markdown."""
    p, ld, sc, m = report["pipeline"], report["load"], report["scale"], report["machine"]
    out = ["# Benchmarks: pipeline latency, load, knowledge-graph scale", "",
           "Figures are medians (p50) and 90th / 99th percentiles of wall-clock seconds. Each benchmark names its "
           "machine; compare figures only within one benchmark (one run, same machine).", "",
           "## Pipeline (one request, K = 1)", "", f"`{p.get('command')}` on {_machine(m['pipeline'])}.", "",
           "| stage | goal | ours catalog p50 / p90 | ours YCB p50 / p90 | paper config here (p50, worse group) "
           "| ours / paper config | paper (RTX 2080 Ti) |", "|---|---|---|---|---|---|---|"]
    for s, name in STAGE_NAMES.items():
        key = f"{s}_s"
        cells = []
        for g in ("catalog", "ycb"):
            q = p.get(g, {}).get(key)
            cells.append(f"{_ms(q['p50'])} / {_ms(q['p90'])}" if q else "-")
        paper_here = [v for g in ("catalog", "ycb") if g in p
                      and (v := p[g].get("paper_config", {}).get(key, {}).get("p50")) is not None]
        ratio = p["paper_config_ratio"].get(s)
        out.append(f"| {name} | ≤ {_ms(p['goals_s'][s])} | {cells[0]} | {cells[1]} | "
                   f"{_ms(max(paper_here)) if paper_here else '-'} | {'-' if ratio is None else f'{ratio:.2f}'} | "
                   f"{_ms(p['paper_s'][s])} |")
    out += ["", "The paper configuration (same machine, same objects): transfer over one 360-node graph with the "
            "whole graph's GAT pass per query and no store neighbours; 100 + 200 optimiser steps. Its end-to-end "
            "ratio compares in-process sums (data + transfer + grasp).", ""]
    for g in ("catalog", "ycb"):
        if g in p and "k8" in p[g]:
            k8 = p[g]["k8"]
            e2e = k8.get("end_to_end_s")
            out.append(f"- K = {p['k_beside']} ({g}): grasp p50 {_ms(k8['grasp_s']['p50'])}"
                       + (f", end to end p50 {_ms(e2e['p50'])}" if e2e else "") + ".")
    objs = p["objects"]
    out += ["", f"Objects: {', '.join(objs.get('catalog', []))}; YCB: {', '.join(objs.get('ycb', []))}.",
            "", "## Load (8 concurrent clients, stored objects, K = 1)", "",
            f"`{ld.get('command')}` on {_machine(m['load'])}.", "",
            "| micro-batching | grasps/s | p50 | p99 | errors | batches (largest) |", "|---|---|---|---|---|---|"]
    for mode in ("batching_on", "batching_off"):
        r = ld.get(mode)
        if r:
            st = r.get("worker_stats") or {}
            out.append(f"| {mode.split('_')[1]} | {r['throughput_rps']:.2f} | {r['p50_s']:.2f} s | {r['p99_s']:.2f} s "
                       f"| {r['errors']} | {st.get('batches', '-')} ({st.get('largest_batch', '-')}) |")
    out += ["", "Goal: ≥ 4 grasps/s with 0 errors.", "", "## Knowledge-graph scale", "",
            f"`{sc.get('command')}` on {_machine(m['scale'])}.", "",
            "| database | objects | touch code p50 | the ungrown store beside it | attach p50 | add object p50 "
            "| encode added p50 | synthetic among neighbours |", "|---|---|---|---|---|---|---|---|"]
    for db in ("sqlite", "postgresql"):
        for row in sc.get(db, {}).get("sizes", []):
            ref = row.get("reference_touch_code_s", {}).get("p50")
            out.append(f"| {db} | {row['objects']} | {_ms(row['touch_code_s']['p50'])} | {_ms(ref)} "
                       f"| {_ms(row['attach_s']['p50'])} "
                       f"| {_ms(row['add_object_s']['p50'])} | {_ms(row['encode_s']['p50'])} | "
                       f"{100 * row['synthetic_neighbour_rate']:.0f} % |")
    ratios = "; ".join(f"{db} {sc[db]['latency_ratio_100k']:.2f}" + (
        f" (attach alone {sc[db]['attach_ratio_100k']:.2f})" if "attach_ratio_100k" in sc[db] else "")
        for db in ("sqlite", "postgresql") if db in sc)
    out += ["", f"Touch-code latency at the largest size / the ungrown store's beside it: "
            f"{sc['latency_ratio_100k']:.2f}, the worse database (goal ≤ 1.2; {ratios}); adding an object "
            f"(checks, files, rows, version bump) p50 {_ms(sc['add_object_s'])} (goal ≤ 50 ms), the worse size "
            "and database. 'encode added' is the worker's "
            "encoding of the new object and its following of the store, which the next prediction would otherwise pay.",
            "", "Query plans of the attach path's store look-ups at the largest size:", ""]
    for db in ("sqlite", "postgresql"):
        for name, plan in sc.get(db, {}).get("query_plans", {}).items():
            out += [f"- {db} `{name}`: index used: {plan['uses_index']}, full scan of objects: {plan['full_scan']}",
                    "", "```", *plan["plan"], "```", ""]
    return "\n".join(out) + "\n"


def latency_figure(report: JsonObject, path: Path) -> None:
    """Per-stage bars: ours (catalog, YCB), the paper configuration here, the paper's published times."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    p = report["pipeline"]
    stages = list(STAGE_NAMES)
    series = []
    for g in ("catalog", "ycb"):
        if g in p:
            series.append((f"ours, {g}", [p[g].get(f"{s}_s", {}).get("p50") or np.nan for s in stages]))
            pc = p[g]["paper_config"]
            series.append((f"paper config here, {g}", [(p[g]["data_s"] if s == "data" else pc.get(f"{s}_s", {}))
                                                       .get("p50") or np.nan for s in stages]))
    series.append(("paper (RTX 2080 Ti)", [p["paper_s"][s] for s in stages]))
    fig, ax = plt.subplots(figsize=(10, 4.8))
    width = 0.8 / len(series)
    x = np.arange(len(stages))
    for i, (name, vals) in enumerate(series):
        ax.bar(x + (i - (len(series) - 1) / 2) * width, vals, width, label=name)
    for j, s in enumerate(stages):
        ax.hlines(p["goals_s"][s], j - 0.45, j + 0.45, colors="k", linestyles="--", linewidth=1,
                  label="goal" if j == 0 else "_nolegend_")
    ax.set_xticks(x, [STAGE_NAMES[s] for s in stages])
    ax.set_ylabel("seconds (p50)")
    ax.set_title("Pipeline latency per stage, K = 1 (paper config here: end to end is the in-process sum)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def scale_figure(report: JsonObject, path: Path) -> None:
    """Touch-code and add-object latency against the number of stored objects, per database."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = report["scale"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2))
    for db in ("sqlite", "postgresql"):
        rows = sc.get(db, {}).get("sizes", [])
        if not rows:
            continue
        n = [r["objects"] for r in rows]
        axes[0].plot(n, [1000 * r["touch_code_s"]["p50"] for r in rows], "o-", label=f"{db}: prediction")
        if all("reference_touch_code_s" in r for r in rows):
            axes[0].plot(n, [1000 * r["reference_touch_code_s"]["p50"] for r in rows], "^:",
                         label=f"{db}: the ungrown store, beside it")
        axes[0].plot(n, [1000 * r["attach_s"]["p50"] for r in rows], "s--", label=f"{db}: of which attach")
        axes[1].plot(n, [1000 * r["add_object_s"]["p50"] for r in rows], "o-", label=f"{db}: add object")
        axes[1].plot(n, [1000 * r["encode_s"]["p50"] for r in rows], "s--", label=f"{db}: encode it")
    axes[1].axhline(50, color="k", linestyle=":", linewidth=1, label="goal (add)")
    for ax, title in zip(axes, ("touch-code prediction p50", "adding an object p50"), strict=True):
        ax.set_xscale("log")
        ax.set_xlabel("objects in the store")
        ax.set_ylabel("ms")
        ax.set_ylim(bottom=0)
        ax.set_title(title)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)  # below: lines stay clear
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(pipeline: JsonObject, load: JsonObject, scale: JsonObject, out: Path,
                 docs: Path) -> list[Path]:
    """Write the JSON, the Markdown beside it and the two figures; returns their paths."""
    report = assemble(pipeline, load, scale)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    md = out.with_suffix(".md")
    md.write_text(markdown(report))
    lat, scl = docs / "latency.png", docs / "scale.png"
    latency_figure(report, lat)
    scale_figure(report, scl)
    return [out, md, lat, scl]
