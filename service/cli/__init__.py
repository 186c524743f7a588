"""The ``ccfg`` command line: one entry point for every stage (ontology, db, catalog, serve)."""

from __future__ import annotations

import os
import sys

import typer

from ccfg.kg.errors import CcfgError
from ccfg.models.rotation_prior.train import rotation_prior_app
from ccfg.service.cli.catalog import catalog_app
from ccfg.service.cli.db import db_app, ontology_load
from ccfg.service.cli.grasp import bench_app, grasp, synthesis_app
from ccfg.service.cli.ontology import ontology_app
from ccfg.service.cli.serve import register as register_serve

app = typer.Typer(help="ccfg: cross-category functional grasp transfer.", no_args_is_help=True,
                  pretty_exceptions_enable=False)
ontology_app.command("load")(ontology_load)
app.add_typer(ontology_app, name="ontology")
app.add_typer(db_app, name="db")
app.add_typer(catalog_app, name="catalog")
app.add_typer(rotation_prior_app, name="rotation-prior")
app.add_typer(synthesis_app, name="synthesis")
app.add_typer(bench_app, name="bench")
app.command("grasp")(grasp)
register_serve(app)


def main() -> None:
    """Run the CLI; a user error becomes one ``error:`` line and exit code 1, never a traceback."""
    try:
        app()
    except CcfgError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # noqa: BLE001 - last resort: no traceback for users
        if os.environ.get("CCFG_DEBUG"):
            raise
        typer.echo(f"error: internal error ({type(exc).__name__}: {exc}); rerun with CCFG_DEBUG=1 for details",
                   err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
