"""``ccfg catalog ...``: build, inspect, render, import and export the object catalog."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from ccfg.service.cli.common import JsonOpt, emit_json, new_app

catalog_app = new_app("The procedural object catalog.")


def build_with_progress(seed: int = 0, scale: float = 1.0, workers: int = 2) -> dict:
    """Migrate the store, load the ontology and build (or finish) the catalog with a progress bar."""
    from ccfg.kg.catalog.build import build_catalog
    from ccfg.kg.ontology.sync import prepare_store
    from ccfg.kg.progress import progress_bar
    from ccfg.kg.settings import get_settings

    engine = prepare_store()
    t0 = time.perf_counter()
    try:
        with progress_bar("catalog") as progress:
            fp = build_catalog(engine, get_settings().home, seed=seed, scale=scale, workers=workers,
                               progress=progress)
    finally:
        engine.dispose()
    typer.echo(f"catalog: {fp['objects']} objects, fingerprint {fp['sha256'][:16]}…, "
               f"{time.perf_counter() - t0:.1f} s")
    return fp


@catalog_app.command("build")
def build(
    seed: Annotated[int, typer.Option(help="catalog seed")] = 0,
    scale: Annotated[float, typer.Option(help="objects per category: max(2, round(scale*n))")] = 1.0,
    workers: Annotated[int, typer.Option(help="generator processes")] = 2,
) -> None:
    """Generate the catalog into the store (continues an interrupted build)."""
    if scale <= 0:
        raise typer.BadParameter("must be > 0", param_hint="--scale")
    build_with_progress(seed, scale, workers)


@catalog_app.command("stats")
def stats(as_json: JsonOpt = False) -> None:
    """Counts of the stored catalog."""
    from ccfg.kg.catalog.build import catalog_stats
    from ccfg.kg.store import db

    engine = db.make_engine()
    try:
        with db.session_scope(engine) as s:
            st = catalog_stats(s)
    finally:
        engine.dispose()
    if as_json:
        emit_json(st)
        return
    modified = f"; modified since the fingerprint (digest now {str(st.get('digest_now'))[:12]})" \
        if st.get("modified") else ""
    typer.echo(f"{st['objects']} objects in {st['categories']} categories "
               f"({st['seen_categories']} seen, {st['unseen_categories']} unseen); "
               f"{st['train_objects']} train, {st['test_objects']} test{modified}")


@catalog_app.command("render")
def render(
    out: Annotated[Path, typer.Option("--out", help="PNG to write")],
    category: Annotated[str | None, typer.Option(help="a grid of one category instead")] = None,
    limit: Annotated[int, typer.Option(help="objects in a one-category grid")] = 24,
) -> None:
    """Contact sheet: one object per category (or a grid of one), faces coloured by touch code."""
    from ccfg.kg.catalog.sheet import render_sheet
    from ccfg.kg.settings import get_settings
    from ccfg.kg.store import db

    engine = db.make_engine()
    try:
        n = render_sheet(engine, get_settings().home, out, category=category, limit=limit)
    finally:
        engine.dispose()
    typer.echo(f"wrote {out} ({n} objects)")


@catalog_app.command("import")
def import_cmd(
    folder: Annotated[Path, typer.Argument(help="folder of NAME.<mesh> + NAME.json files")],
    split: Annotated[str, typer.Option(help="train (known objects) or test")] = "train",
) -> None:
    """Import labelled meshes (checked first; nothing is stored if any is invalid)."""
    from ccfg.kg.catalog.io import import_dir
    from ccfg.kg.ontology.sync import prepare_store
    from ccfg.kg.settings import get_settings

    engine = prepare_store()
    try:
        keys = import_dir(engine, get_settings().home, folder, split=split)
    finally:
        engine.dispose()
    typer.echo(f"imported {len(keys)} object(s)" + (f": {', '.join(keys)}" if keys else " (all already stored)"))


@catalog_app.command("export")
def export_cmd(
    folder: Annotated[Path, typer.Argument(help="output folder")],
    key: Annotated[list[str] | None, typer.Option("--key", help="object key, e.g. hammer/0003 (repeatable)")] = None,
    category: Annotated[str | None, typer.Option(help="all objects of a category")] = None,
) -> None:
    """Export objects as PLY + JSON label files."""
    from ccfg.kg.catalog.io import export_dir
    from ccfg.kg.settings import get_settings
    from ccfg.kg.store import db

    engine = db.make_engine()
    try:
        keys = export_dir(engine, get_settings().home, folder, keys=key, category=category)
    finally:
        engine.dispose()
    typer.echo(f"exported {len(keys)} object(s) to {folder}")
