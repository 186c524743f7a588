"""``ccfg db ...``: the SQL store's schema migrations (Alembic)."""

from __future__ import annotations

from typing import Annotated

import typer

from ccfg.service.cli.common import new_app
from ccfg.service.cli.ontology import UrlOpt

db_app = new_app("The SQL store's schema: Alembic migrations.")


def _at(revision: str | None) -> str:
    return f"revision {revision}" if revision else "base (empty schema)"


def _migrate(action: str, url: str | None, revision: str) -> None:
    from ccfg.kg.store import db

    now = getattr(db, action)(url, revision)
    head = db.head_revision()
    typer.echo(f"database at {_at(now)}{' (head)' if now == head else ''}")


@db_app.command("upgrade")
def upgrade_cmd(
    revision: Annotated[str, typer.Argument(help="target revision")] = "head", url: UrlOpt = None
) -> None:
    """Migrate the schema up (to the newest revision by default)."""
    _migrate("upgrade", url, revision)


@db_app.command("downgrade", context_settings={"ignore_unknown_options": True})
def downgrade_cmd(
    revision: Annotated[str, typer.Argument(help="target revision, -N for N steps, or base for all")] = "-1",
    url: UrlOpt = None,
) -> None:
    """Migrate the schema down (one step by default; base drops every table)."""
    _migrate("downgrade", url, revision)


@db_app.command("current")
def current_cmd(url: UrlOpt = None) -> None:
    """Print the schema revision of the database."""
    from ccfg.kg.store import db

    now = db.current_revision(url)
    head = db.head_revision()
    typer.echo(f"{_at(now)}{' (head)' if now == head else f' (head is {head})'}")
