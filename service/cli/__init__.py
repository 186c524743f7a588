"""The ``ccfg`` command line: one entry point for every stage, each command a thin layer over a library.

Command modules import only the standard library and typer at module level; a command imports what
it needs (torch, trimesh, the store) when it runs, so ``ccfg --help`` stays fast. Tooling follows one
naming: ``ccfg train <what>``, ``ccfg eval <what>``, ``ccfg bench <what>``, ``ccfg figure <what>``.
"""

from __future__ import annotations

import sys

import typer

from ccfg.service.cli import admin, serve, simulate, touch_codes, worker
from ccfg.service.cli.bench import bench_app
from ccfg.service.cli.catalog import catalog_app
from ccfg.service.cli.common import debugging, new_app, quiet_libraries
from ccfg.service.cli.db import db_app
from ccfg.service.cli.evaluate import eval_app
from ccfg.service.cli.figure import figure_app
from ccfg.service.cli.grasp import grasp
from ccfg.service.cli.ontology import ontology_app
from ccfg.service.cli.train import train_app

app = new_app("ccfg: cross-category functional grasp transfer.")
app.add_typer(ontology_app, name="ontology")
app.add_typer(db_app, name="db")
app.add_typer(catalog_app, name="catalog")
app.command("grasp")(grasp)
serve.register(app)
worker.register(app)
admin.register(app)
app.add_typer(train_app, name="train")
app.add_typer(eval_app, name="eval")
app.add_typer(bench_app, name="bench")
app.add_typer(figure_app, name="figure")
simulate.register(app, eval_app, bench_app)
touch_codes.register(app, train_app, eval_app, bench_app)


def main() -> None:
    """Run the CLI; a user error becomes one ``error:`` line and exit code 1, never a traceback; what libraries
    print to themselves (warnings, banners) stays off stderr unless ``CCFG_DEBUG=1``."""
    from ccfg.kg.errors import CcfgError

    quiet_libraries()
    try:
        app()
    except CcfgError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # noqa: BLE001 - last resort: no traceback for users
        if debugging():
            raise
        typer.echo(f"error: internal error ({type(exc).__name__}: {exc}); rerun with CCFG_DEBUG=1 for details",
                   err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
