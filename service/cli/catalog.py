"""``ccfg catalog ...``: build, inspect, render, import and export the object catalog."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ccfg.kg.catalog.build import build_catalog, catalog_stats
from ccfg.kg.catalog.io import export_dir, import_dir
from ccfg.kg.ontology import default_ontology
from ccfg.kg.ontology.sync import load_into
from ccfg.kg.progress import progress_bar
from ccfg.kg.settings import get_settings
from ccfg.kg.store import db

catalog_app = typer.Typer(help="The procedural object catalog.", no_args_is_help=True)


def prepared_engine():
    """An engine on the configured store, migrated to head with the ontology loaded (idempotent)."""
    db.upgrade(None, "head")
    engine = db.make_engine()
    with db.session_scope(engine) as s:
        load_into(s, default_ontology())
    return engine


@catalog_app.command("build")
def build(
    seed: Annotated[int, typer.Option(help="catalog seed")] = 0,
    scale: Annotated[float, typer.Option(help="objects per category: max(2, round(scale*n))")] = 1.0,
    workers: Annotated[int, typer.Option(help="generator processes")] = 2,
) -> None:
    """Generate the catalog into the store (continues an interrupted build)."""
    if scale <= 0:
        raise typer.BadParameter("must be > 0", param_hint="--scale")
    engine = prepared_engine()
    t0 = time.perf_counter()
    with progress_bar("catalog") as progress:
        fp = build_catalog(engine, get_settings().home, seed=seed, scale=scale, workers=workers, progress=progress)
    typer.echo(f"catalog: {fp['objects']} objects, fingerprint {fp['sha256'][:16]}…, "
               f"{time.perf_counter() - t0:.1f} s")


@catalog_app.command("stats")
def stats(as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """Counts of the stored catalog."""
    engine = db.make_engine()
    with db.session_scope(engine) as s:
        st = catalog_stats(s)
    if as_json:
        typer.echo(json.dumps(st, indent=2))
        return
    typer.echo(f"{st['objects']} objects in {st['categories']} categories "
               f"({st['seen_categories']} seen, {st['unseen_categories']} unseen); "
               f"{st['train_objects']} train, {st['test_objects']} test")


@catalog_app.command("render")
def render(
    out: Annotated[Path, typer.Option("--out", help="PNG to write")],
    category: Annotated[Optional[str], typer.Option(help="a grid of one category instead")] = None,
    limit: Annotated[int, typer.Option(help="objects in a one-category grid")] = 24,
) -> None:
    """Contact sheet: one object per category (or a grid of one), faces coloured by touch code."""
    from ccfg.kg.catalog.sheet import render_sheet  # imports pybullet, which prints on import

    engine = db.make_engine()
    n = render_sheet(engine, get_settings().home, out, category=category, limit=limit)
    typer.echo(f"wrote {out} ({n} objects)")


@catalog_app.command("import")
def import_cmd(
    folder: Annotated[Path, typer.Argument(help="folder of NAME.<mesh> + NAME.json files")],
    split: Annotated[str, typer.Option(help="train (known objects) or test")] = "train",
) -> None:
    """Import labelled meshes (checked first; nothing is stored if any is invalid)."""
    keys = import_dir(prepared_engine(), get_settings().home, folder, split=split)
    typer.echo(f"imported {len(keys)} object(s)" + (f": {', '.join(keys)}" if keys else " (all already stored)"))


@catalog_app.command("export")
def export_cmd(
    folder: Annotated[Path, typer.Argument(help="output folder")],
    key: Annotated[Optional[list[str]], typer.Option("--key", help="object key, e.g. hammer/0003 (repeatable)")] = None,
    category: Annotated[Optional[str], typer.Option(help="all objects of a category")] = None,
) -> None:
    """Export objects as PLY + JSON label files."""
    keys = export_dir(db.make_engine(), get_settings().home, folder, keys=key, category=category)
    typer.echo(f"exported {len(keys)} object(s) to {folder}")
