"""``ccfg db ...`` (schema migrations) and ``ccfg ontology load`` (ontology into the store).

Bad input (unknown revision, unreachable database, missing or invalid file, a load that would
orphan objects) prints one ``error: ...`` line on stderr and exits 1.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Optional

import typer

from ccfg.kg.ontology import OntologyError, check, load_ontology
from ccfg.kg.ontology.sync import OntologyLoadError, load_into
from ccfg.kg.store import db

db_app = typer.Typer(help="The SQL store's schema: Alembic migrations.", no_args_is_help=True)

UrlOpt = Annotated[
    Optional[str], typer.Option("--url", help="database URL (default: CCFG_DATABASE_URL, else SQLite under CCFG_HOME)")
]


@contextmanager
def _user_errors() -> Iterator[None]:
    """Turn the errors a user can fix into one ``error:`` line and exit code 1."""
    try:
        yield
    except (db.DatabaseError, OntologyError, OntologyLoadError) as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(1) from None


def _at(revision: str | None) -> str:
    return f"revision {revision}" if revision else "base (empty schema)"


def _migrate(action: Callable[..., str | None], url: str | None, revision: str) -> None:
    with _user_errors():
        now = action(url, revision)
    head = db.head_revision()
    typer.echo(f"database at {_at(now)}{' (head)' if now == head else ''}")


@db_app.command("upgrade")
def upgrade_cmd(
    revision: Annotated[str, typer.Argument(help="target revision")] = "head", url: UrlOpt = None
) -> None:
    """Migrate the schema up (to the newest revision by default)."""
    _migrate(db.upgrade, url, revision)


@db_app.command("downgrade", context_settings={"ignore_unknown_options": True})
def downgrade_cmd(
    revision: Annotated[str, typer.Argument(help="target revision, -N for N steps, or base for all")] = "-1",
    url: UrlOpt = None,
) -> None:
    """Migrate the schema down (one step by default; base drops every table)."""
    _migrate(db.downgrade, url, revision)


@db_app.command("current")
def current_cmd(url: UrlOpt = None) -> None:
    """Print the schema revision of the database."""
    with _user_errors():
        now = db.current_revision(url)
    head = db.head_revision()
    typer.echo(f"{_at(now)}{' (head)' if now == head else f' (head is {head})'}")


def ontology_load(
    path: Annotated[Optional[Path], typer.Argument(help="ontology YAML (default: the packaged one)")] = None,
    url: UrlOpt = None,
) -> None:
    """Upsert the ontology into the store (idempotent; refuses to orphan stored objects)."""
    with _user_errors():
        onto = load_ontology(path)
        problems = check(onto)
        if problems:
            more = f" (and {len(problems) - 1} more; see `ccfg ontology check`)" if len(problems) > 1 else ""
            raise OntologyLoadError(f"ontology {path or 'data'} is invalid: {problems[0]}{more}")
        revision, head = db.current_revision(url), db.head_revision()
        if revision != head:
            raise db.DatabaseError(f"database schema is at {_at(revision)}, not {head}: run `ccfg db upgrade`")
        engine = db.make_engine(url)
        try:
            with db.session_scope(engine) as session:
                report = load_into(session, onto)
        finally:
            engine.dispose()
    what = f"loaded: {report.summary()}" if report.changed else "already loaded, nothing changed"
    typer.echo(f"ontology v{onto.version} {what}; knowledge-graph version {report.version}")
