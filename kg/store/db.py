"""Engines, sessions and schema migrations of the ccfg store.

Every engine from :func:`make_engine` turns SQLite foreign keys on for each connection. The
schema is migrated through Alembic's Python API with a programmatic config whose
``script_location`` is the installed ``ccfg.migrations`` package, so nothing depends on the
working directory. Failures the caller can act on (bad URL, unreachable database, unknown
revision) are raised as :class:`DatabaseError` with a one-line message.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.util import CommandError
from sqlalchemy import event, exc
from sqlalchemy.engine import URL, Connection, Engine
from sqlalchemy.orm import Session, sessionmaker

import ccfg.migrations
from ccfg.kg.errors import CcfgError
from ccfg.kg.settings import get_settings

MIGRATIONS_DIR = Path(ccfg.migrations.__file__).resolve().parent


class DatabaseError(CcfgError, RuntimeError):
    """A database problem with a one-line, user-facing message."""


def database_url(url: str | URL | None = None) -> URL:
    """``url`` parsed, or the settings' database URL when ``None``."""
    text = get_settings().database_url if url is None else url
    try:
        return sa.make_url(text)
    except exc.ArgumentError as err:
        raise DatabaseError(f"invalid database URL {str(text)!r}: {err}") from err


def _shown(url: URL) -> str:
    return url.render_as_string(hide_password=True)


#: How long a SQLite connection waits for another process's write lock before "database is locked" (ms):
#: sharded evaluations and the service write to one file at once (Python's default is 5 s).
SQLITE_BUSY_TIMEOUT_MS = 30_000


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    """Foreign keys on and the busy timeout, on every new SQLite connection."""
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    finally:
        cursor.close()


def make_engine(url: str | URL | None = None, **kwargs: Any) -> Engine:
    """An engine for ``url`` (default: the settings' database); SQLite gets foreign keys on and a 30 s busy
    timeout.

    The parent folder of a SQLite file is created when missing. ``kwargs`` go to
    :func:`sqlalchemy.create_engine`.
    """
    parsed = database_url(url)
    is_sqlite = parsed.get_backend_name() == "sqlite"
    if is_sqlite and parsed.database not in (None, "", ":memory:") and not parsed.database.startswith("file:"):
        try:
            Path(parsed.database).expanduser().parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise DatabaseError(f"cannot create the folder of {_shown(parsed)}: {err.strerror}") from err
    try:
        engine = sa.create_engine(parsed, **kwargs)
    except exc.ArgumentError as err:  # includes NoSuchModuleError (unknown dialect or driver)
        raise DatabaseError(f"cannot use database URL {_shown(parsed)}: {err}") from err
    if is_sqlite:
        event.listen(engine, "connect", _sqlite_pragmas)
    return engine


def session_factory(engine: Engine) -> sessionmaker[Session]:
    """A session factory bound to ``engine`` (objects stay loaded after commit)."""
    return sessionmaker(bind=engine, expire_on_commit=False)


@contextmanager
def session_scope(engine: Engine) -> Iterator[Session]:
    """A session in one transaction: committed on success, rolled back on any exception."""
    with session_factory(engine)() as session, session.begin():
        yield session


# ------------------------------------------------------------------------------------ migrations


def alembic_config(url: str | URL | None = None) -> Config:
    """A programmatic Alembic config for the packaged migrations (no ini file, no cwd)."""
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.attributes["url"] = database_url(url).render_as_string(hide_password=False)
    return cfg


def head_revision() -> str:
    """The newest revision of the packaged migrations."""
    head = ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()
    if head is None:
        raise DatabaseError(f"no migrations found in {MIGRATIONS_DIR}")
    return head


def _reason(err: exc.DBAPIError) -> str:
    text = str(err.orig if err.orig is not None else err).strip()
    return text.splitlines()[0] if text else type(err).__name__


@contextmanager
def _connected(url: str | URL | None) -> Iterator[tuple[Config, Connection]]:
    """A config sharing one transaction's connection, with errors turned into :class:`DatabaseError`."""
    cfg = alembic_config(url)
    engine = make_engine(url, poolclass=sa.pool.NullPool)
    shown = _shown(engine.url)
    try:
        with engine.begin() as connection:
            cfg.attributes["connection"] = connection
            yield cfg, connection
    except CommandError as err:
        raise DatabaseError(f"migration failed on {shown}: {err}") from err
    except (exc.OperationalError, exc.InterfaceError) as err:
        raise DatabaseError(f"cannot use database {shown}: {_reason(err)}") from err
    except exc.ProgrammingError as err:  # e.g. missing privileges
        raise DatabaseError(f"migration failed on {shown}: {_reason(err)}") from err
    finally:
        engine.dispose()


def current_revision(url: str | URL | None = None) -> str | None:
    """The schema revision of the database (``None`` for an empty one)."""
    with _connected(url) as (_, connection):
        return MigrationContext.configure(connection).get_current_revision()


def upgrade(url: str | URL | None = None, revision: str = "head") -> str | None:
    """Migrate the database up to ``revision``; returns the revision it is at afterwards."""
    with _connected(url) as (cfg, connection):
        command.upgrade(cfg, revision)
        return MigrationContext.configure(connection).get_current_revision()


def downgrade(url: str | URL | None = None, revision: str = "-1") -> str | None:
    """Migrate the database down to ``revision`` (default one step; ``"base"`` drops everything).

    Returns the revision it is at afterwards (``None`` at base).
    """
    with _connected(url) as (cfg, connection):
        command.downgrade(cfg, revision)
        return MigrationContext.configure(connection).get_current_revision()
