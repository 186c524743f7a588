"""``ccfg eval <what>``: measured quality on catalog test objects, written as JSON and Markdown reports."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import (
    JsonOpt,
    RotationPriorOpt,
    command_line,
    emit_json,
    new_app,
    parse_shard,
    write_text,
)

eval_app = new_app("Evaluations (JSON and Markdown reports).")


@eval_app.command("synthesis")
def synthesis(
    per_category: Annotated[int, typer.Option(min=1, help="test objects per category")] = 2,
    candidates: Annotated[int, typer.Option(min=1, help="candidates per object")] = 8,
    out: Annotated[Path | None, typer.Option(help="report JSON (a .md is written beside it)")] = None,
    bench_json: Annotated[Path | None, typer.Option("--bench", help="a `ccfg bench grasp` JSON to include")] = None,
    rotation_prior: RotationPriorOpt = "default",
) -> None:
    """Contact, penetration and limits of the best grasp on catalog test objects (ground-truth codes)."""
    from ccfg.kg.progress import progress_bar
    from ccfg.synthesis.synthesize import parse_rotation_prior
    from ccfg.synthesis.tools.evaluate import evaluate, write_report

    with progress_bar("evaluate") as progress:
        report = evaluate(per_category, candidates, rotation_prior=parse_rotation_prior(rotation_prior),
                          progress=progress)
    bench = json.loads(bench_json.read_text()) if bench_json else None
    if out:
        write_report(out, report, bench)
    emit_json(report["overall"])


def _choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    from ccfg.kg.errors import CcfgError

    if value not in choices:
        raise CcfgError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


@eval_app.command("grasps")
def grasps(
    per_category: Annotated[int, typer.Option(min=1, help="test objects per category")] = 10,
    six_axis: Annotated[str, typer.Option(help="six-axis row for: headline, all or none")] = "all",
    six_axis_per_category: Annotated[int | None, typer.Option(min=1, help="six-axis row on the first N objects of "
                                                                          "a category (default 3)")] = 3,
    mujoco: Annotated[str, typer.Option(help="MuJoCo for: all, headline (Table 2 categories and the scans) or "
                                             "none")] = "all",
    ycb: Annotated[bool, typer.Option(help="also the YCB scans")] = True,
    catalog: Annotated[bool, typer.Option(help="the catalog test objects")] = True,
    categories: Annotated[str | None, typer.Option(help="comma-separated categories (default all; also "
                                                        "restricts the YCB scans)")] = None,
    variants: Annotated[str, typer.Option(help="comma-separated: verify_off, verify_on, before")] = (
        "verify_off,verify_on,before"),
    uniform: Annotated[str, typer.Option(help="uniform-density columns for: verify_off, all or none")] = "verify_off",
    verify_budget_s: Annotated[float | None, typer.Option(min=0.0, help="verify budget of the verify-on grasps "
                                                                        "(default: CCFG_VERIFY_BUDGET_S)")] = None,
    shard: Annotated[str, typer.Option(help="i/n: this process takes every n-th category from the i-th")] = "0/1",
    merge: Annotated[bool, typer.Option("--merge", help="build the report of all shards from the cache alone")
                     ] = False,
    seed: Annotated[int, typer.Option(help="synthesis and disturbance seed")] = 0,
    cache: Annotated[Path, typer.Option(help="JSONL cache of grasps, verdicts and rows (resumable, shared by "
                                             "the shards)")] = Path("var/grasp_success_cache.jsonl"),
    out: Annotated[Path | None, typer.Option(help="report JSON (a .md is written beside it)")] = None,
    bench_json: Annotated[Path | None, typer.Option("--bench", help="a `ccfg bench simulate` JSON to include")
                          ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Table 2: simulated success of the best grasp per test object and YCB scan (verify off and on, the
    before row), JSONL-cached; shard it with --shard i/n, then --merge."""

    from ccfg.kg.progress import progress_bar
    from ccfg.synthesis.tools.eval_grasps import UNIFORM_CHOICES, VARIANTS, EvalConfig, evaluate, top_level
    from ccfg.synthesis.tools.success_report import report_markdown

    for name, value in (("--six-axis", six_axis), ("--mujoco", mujoco)):
        _choice(name, value, ("headline", "all", "none"))
    chosen = tuple(v.strip() for v in variants.split(",") if v.strip())
    for v in chosen:
        _choice("--variants", v, VARIANTS)
    cfg = EvalConfig(per_category=per_category, seed=seed, six_axis=six_axis, mujoco=mujoco, ycb=ycb, catalog=catalog,
                     six_axis_per_category=six_axis_per_category, variants=chosen,
                     uniform=_choice("--uniform", uniform, UNIFORM_CHOICES), verify_budget_s=verify_budget_s,
                     shard=parse_shard(shard),
                     categories=[c.strip() for c in categories.split(",")] if categories else None)
    command = command_line()
    with progress_bar("eval grasps") as progress:
        report = evaluate(cfg, cache, progress, command=command, merge=merge)
    bench = json.loads(bench_json.read_text()) if bench_json else None
    summary = top_level(report) | ({"bench": {"p50_s": bench["p50_s"]}} if bench else {})
    if out:
        write_text(out, json.dumps(summary | {"report": report} | ({"bench": bench} if bench else {}), indent=1))
        write_text(out.with_suffix(".md"), report_markdown(report, bench))
    gt, on = summary["ground_truth"], (summary["verify_on"] or {}).get("ground_truth")
    typer.echo(json.dumps(summary, indent=2) if as_json else
               f"ground truth, verify off: seen {gt and gt['seen_avg']}, unseen {gt and gt['unseen_avg']}; verify on: "
               f"seen {on and on['seen_avg']}, unseen {on and on['unseen_avg']}; agreement with MuJoCo "
               f"{summary['agreement_mujoco']}; {report['seconds']:.0f} s")
