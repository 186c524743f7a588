"""``ccfg worker``: a Celery worker holding the models (for ``CCFG_WORKER=celery``)."""

from __future__ import annotations

from typing import Annotated

import typer


def worker(
    loglevel: Annotated[str, typer.Option(help="Celery log level")] = "INFO",
) -> None:
    """Serve model tasks from Redis (CCFG_REDIS_URL, queue CCFG_QUEUE_NAME): solo pool, late acks, prefetch 1."""
    from ccfg.service.settings import get_settings
    from ccfg.service.workers.celery_app import run_worker

    settings = get_settings()
    typer.echo(f"worker: store {settings.database_url}, broker {settings.redis_url}, queue {settings.queue_name}")
    run_worker(settings, loglevel)


def register(app: typer.Typer) -> None:
    """Add ``worker`` to the root app."""
    app.command("worker")(worker)
