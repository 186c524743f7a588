"""``ccfg ontology ...``: show, check and document the grasp ontology."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from ccfg.kg.errors import CcfgError
from ccfg.kg.ontology import check, load_ontology
from ccfg.kg.ontology.doc import render_markdown, summary_json

ontology_app = typer.Typer(help="The grasp ontology: categories, parts, touch codes, groups.", no_args_is_help=True)
PathOpt = Annotated[Optional[Path], typer.Option("--file", help="ontology YAML (default: the packaged one)")]


@ontology_app.command("show")
def show(file: PathOpt = None, as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """Counts of categories, groups and split."""
    onto = load_ontology(file)
    s = summary_json(onto)
    if as_json:
        typer.echo(json.dumps(s, indent=2))
        return
    typer.echo(f"{s['categories']} categories: {s['seen_categories']} seen, {s['unseen_categories']} unseen")
    for kind, n in s["groups"].items():
        typer.echo(f"{kind}: {n} groups")


@ontology_app.command("check")
def check_cmd(file: PathOpt = None) -> None:
    """Validate every ontology rule; exits 1 naming each violation."""
    errors = check(load_ontology(file))
    for e in errors:
        typer.echo(f"error: {e}", err=True)
    if errors:
        raise typer.Exit(1)
    typer.echo("ontology ok")


@ontology_app.command("doc")
def doc(
    file: PathOpt = None,
    out: Annotated[Path, typer.Option("--out", help="Markdown file to write")] = Path("docs/ontology.md"),
) -> None:
    """Write the review page (docs/ontology.md)."""
    text = render_markdown(load_ontology(file))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    except OSError as exc:
        raise CcfgError(f"cannot write {out}: {exc.strerror}") from exc
    typer.echo(f"wrote {out}")
