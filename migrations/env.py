"""Alembic environment of the ccfg store.

Run programmatically by :mod:`ccfg.kg.store.db`, which hands over an open connection in
``config.attributes["connection"]``; from the ``alembic`` command line (``alembic -c
migrations/alembic.ini ...``) it connects to ``CCFG_DATABASE_URL`` (the settings' database).
"""

from __future__ import annotations

from typing import Any

from alembic import context
from sqlalchemy import pool
from sqlalchemy.engine import Connection

from ccfg.kg import store
from ccfg.kg.settings import get_settings
from ccfg.kg.store import db

config = context.config
target_metadata = store.Base.metadata


def _url() -> str:
    return config.attributes.get("url") or config.get_main_option("sqlalchemy.url") or get_settings().database_url


def _configure(**kwargs: Any) -> None:
    context.configure(
        target_metadata=target_metadata,
        render_as_batch=True,  # SQLite needs batch mode for ALTER; harmless elsewhere
        compare_type=True,
        **kwargs,
    )


def run_offline() -> None:
    """Emit SQL to stdout (``alembic upgrade --sql``)."""
    _configure(url=_url(), literal_binds=True, dialect_opts={"paramstyle": "named"})
    with context.begin_transaction():
        context.run_migrations()


def _run_on(connection: Connection) -> None:
    _configure(connection=connection)
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    """Migrate through the given connection, or a fresh one to :func:`_url`."""
    connection = config.attributes.get("connection")
    if connection is not None:
        _run_on(connection)
        return
    engine = db.make_engine(_url(), poolclass=pool.NullPool)
    try:
        with engine.connect() as conn:
            _run_on(conn)
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_offline()
else:
    run_online()
