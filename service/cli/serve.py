"""``ccfg serve`` (the API) and ``ccfg up`` (prepare the store and the catalog, then serve)."""

from __future__ import annotations

import time
from typing import Annotated

import typer

HostOpt = Annotated[str, typer.Option(help="bind address")]
PortOpt = Annotated[int, typer.Option(help="TCP port")]


def serve(host: HostOpt = "127.0.0.1", port: PortOpt = 8000) -> None:
    """Serve the API with uvicorn (the worker: CCFG_WORKER=inprocess, or celery with `ccfg worker`)."""
    import uvicorn

    from ccfg.service.api.app import create_app
    from ccfg.service.api.edge import server_options

    app = create_app()
    uvicorn.run(app, host=host, port=port, **server_options(app.state.edge))


def up(
    host: HostOpt = "127.0.0.1",
    port: PortOpt = 8000,
    scale: Annotated[float, typer.Option(help="catalog scale (1.0: the full 1768 objects)")] = 1.0,
    no_serve: Annotated[bool, typer.Option("--no-serve", help="prepare only")] = False,
) -> None:
    """The main job: migrate the store, load the ontology, build the catalog, make an admin key, serve."""
    from ccfg.service.api.security import ensure_admin_key
    from ccfg.service.cli.catalog import build_with_progress
    from ccfg.service.settings import get_settings

    t0 = time.perf_counter()
    settings = get_settings()
    typer.echo(f"store: {settings.database_url}")
    build_with_progress(seed=0, scale=scale, workers=2)
    key = ensure_admin_key(settings)
    if key is not None:
        typer.echo(f"admin key (shown once; kept in {settings.admin_key_file}, mode 0600; `ccfg admin-key` shows "
                   f"or rotates it): {key}")
    typer.echo(f"ready to serve after {time.perf_counter() - t0:.1f} s")
    if not no_serve:
        serve(host=host, port=port)


def register(app: typer.Typer) -> None:
    """Add ``serve`` and ``up`` to the root app."""
    app.command("serve")(serve)
    app.command("up")(up)
