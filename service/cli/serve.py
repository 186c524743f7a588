"""``ccfg serve`` (the API) and ``ccfg up`` (prepare the store, then serve)."""

from __future__ import annotations

from typing import Annotated

import typer

from ccfg.kg.settings import get_settings


def serve(
    host: Annotated[str, typer.Option(help="bind address")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port")] = 8000,
) -> None:
    """Serve the API with uvicorn."""
    import uvicorn

    from ccfg.service.app import create_app

    uvicorn.run(create_app(), host=host, port=port)


def up(
    host: Annotated[str, typer.Option(help="bind address")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port")] = 8000,
    scale: Annotated[float, typer.Option(help="catalog scale (1.0: the full 1768 objects)")] = 1.0,
    no_serve: Annotated[bool, typer.Option("--no-serve", help="prepare only")] = False,
) -> None:
    """The main job: migrate the store, load the ontology, build the catalog, serve."""
    from ccfg.service.cli.catalog import build, prepared_engine

    prepared_engine().dispose()
    typer.echo(f"store ready at {get_settings().database_url}")
    build(seed=0, scale=scale, workers=2)
    if not no_serve:
        serve(host=host, port=port)


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)
    app.command("up")(up)
