"""``ccfg db ...``: the SQL store's schema migrations (Alembic), and its check and repair against the files."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from ccfg.service.cli.common import JsonOpt, emit_json, new_app
from ccfg.service.cli.ontology import UrlOpt

db_app = new_app("The SQL store: schema migrations (Alembic), check and repair against its files.")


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


StaleOpt = Annotated[float, typer.Option("--stale-s", help="a temporary file whose writer started this long ago "
                                                           "is a leftover even if its process id is alive")]


def _run_integrity(action: str, url: str | None, stale_s: float) -> Any:
    """Check or repair the store of ``url`` (default: the settings') against the files under ``CCFG_HOME``."""
    import sqlalchemy as sa

    from ccfg.kg.errors import CcfgError
    from ccfg.kg.settings import get_settings
    from ccfg.kg.store import db, integrity

    engine = db.make_engine(url)
    try:
        run = integrity.check_store if action == "check" else integrity.repair_store
        return run(engine, get_settings().home, stale_s)
    except sa.exc.SQLAlchemyError as exc:
        reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()
        raise CcfgError(f"cannot {action} the store: {reason[0] if reason else type(exc).__name__}") from None
    finally:
        engine.dispose()


def _summary(report: Any) -> str:
    problems = [f"{f.key}: {f.file} {f.state}" for f in report.faults]
    problems += [f"{s.path}: {'no row names it' if s.kind == 'orphan' else 'left by a writer that is gone'}"
                 for s in (*report.orphans, *report.temps)]
    head = (f"{report.objects} objects: " + ("all files present and readable, no stray files" if report.ok else
            f"{len(report.faults)} rows with bad files, {len(report.orphans)} files without rows, "
            f"{len(report.temps)} temporary leftovers"))
    return "\n".join([head, *(f"  {p}" for p in problems)])


@db_app.command("check")
def check_cmd(as_json: JsonOpt = False, url: UrlOpt = None, stale_s: StaleOpt = 600.0) -> None:
    """Check the store against its files: rows whose mesh or samples are missing or unreadable, files without
    rows, temporary leftovers (exit 1 when anything is wrong)."""
    report = _run_integrity("check", url, stale_s)
    if as_json:
        emit_json(report.as_dict())
    else:
        typer.echo(_summary(report))
    if not report.ok:
        raise typer.Exit(1)


@db_app.command("repair")
def repair_cmd(as_json: JsonOpt = False, url: UrlOpt = None, stale_s: StaleOpt = 600.0) -> None:
    """Repair what `ccfg db check` finds: remove files without rows and leftovers, regenerate missing samples,
    delete (change-logged) rows whose mesh is missing or unreadable (exit 1 when something is left)."""
    report = _run_integrity("repair", url, stale_s)
    if as_json:
        emit_json(report.as_dict())
    else:
        for what, items in (("removed", report.removed), ("regenerated samples of", report.regenerated),
                            ("deleted the row of", report.deleted), ("kept (a writer holds it)", report.busy)):
            for item in items:
                typer.echo(f"{what} {item}")
        typer.echo(_summary(report.after))
    if not report.after.ok:
        raise typer.Exit(1)
