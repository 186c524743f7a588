"""``ccfg eval <what>``: measured quality on catalog test objects, written as JSON and Markdown reports."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import RotationPriorOpt, emit_json, new_app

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
