"""``ccfg ontology ...``: show, check, document and load the grasp ontology."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import JsonOpt, emit_json, new_app, write_text

ontology_app = new_app("The grasp ontology: categories, parts, touch codes, groups.")
PathOpt = Annotated[Path | None, typer.Option("--file", help="ontology YAML (default: the packaged one)")]
UrlOpt = Annotated[
    str | None, typer.Option("--url", help="database URL (default: CCFG_DATABASE_URL, else SQLite under CCFG_HOME)")
]


@ontology_app.command("show")
def show(file: PathOpt = None, as_json: JsonOpt = False) -> None:
    """Counts of categories, groups and split."""
    from ccfg.kg.ontology import load_ontology
    from ccfg.kg.ontology.doc import summary_json

    s = summary_json(load_ontology(file))
    if as_json:
        emit_json(s)
        return
    typer.echo(f"{s['categories']} categories: {s['seen_categories']} seen, {s['unseen_categories']} unseen")
    for kind, n in s["groups"].items():
        typer.echo(f"{kind}: {n} groups")


@ontology_app.command("check")
def check_cmd(file: PathOpt = None) -> None:
    """Validate every ontology rule; exits 1 naming each violation."""
    from ccfg.kg.ontology import check, load_ontology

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
    from ccfg.kg.ontology import load_ontology
    from ccfg.kg.ontology.doc import render_markdown

    write_text(out, render_markdown(load_ontology(file)))
    typer.echo(f"wrote {out}")


@ontology_app.command("load")
def load(
    path: Annotated[Path | None, typer.Argument(help="ontology YAML (default: the packaged one)")] = None,
    url: UrlOpt = None,
) -> None:
    """Upsert the ontology into the store (idempotent; refuses to orphan stored objects)."""
    from ccfg.kg.ontology.sync import load_checked

    onto, report = load_checked(path, url)
    what = f"loaded: {report.summary()}" if report.changed else "already loaded, nothing changed"
    typer.echo(f"ontology v{onto.version} {what}; knowledge-graph version {report.version}")
