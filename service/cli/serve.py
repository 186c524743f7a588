"""``ccfg serve`` (the API) and ``ccfg up`` (prepare the store and the catalog, then serve)."""

from __future__ import annotations

from typing import Annotated

import typer

HostOpt = Annotated[str, typer.Option(help="bind address")]
PortOpt = Annotated[int, typer.Option(help="TCP port")]


def serve(host: HostOpt = "127.0.0.1", port: PortOpt = 8000) -> None:
    """Serve the API with uvicorn."""
    import uvicorn

    from ccfg.service.app import create_app

    uvicorn.run(create_app(), host=host, port=port)


def up(
    host: HostOpt = "127.0.0.1",
    port: PortOpt = 8000,
    scale: Annotated[float, typer.Option(help="catalog scale (1.0: the full 1768 objects)")] = 1.0,
    no_serve: Annotated[bool, typer.Option("--no-serve", help="prepare only")] = False,
) -> None:
    """The main job: migrate the store, load the ontology, build the catalog, serve."""
    from ccfg.kg.settings import get_settings
    from ccfg.service.cli.catalog import build_with_progress

    typer.echo(f"store: {get_settings().database_url}")
    build_with_progress(seed=0, scale=scale, workers=2)
    if not no_serve:
        serve(host=host, port=port)


def register(app: typer.Typer) -> None:
    """Add ``serve`` and ``up`` to the root app."""
    app.command("serve")(serve)
    app.command("up")(up)
