"""Alembic migrations: upgrade, downgrade to base and back, on SQLite and PostgreSQL; the db CLI."""

import pytest
import sqlalchemy as sa
import typer
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from typer.testing import CliRunner

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.cli.db import db_app

STORE_TABLES = set(store.Base.metadata.tables)


def tables(url: str) -> set[str]:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            return set(sa.inspect(conn).get_table_names())
    finally:
        engine.dispose()


def test_store_has_the_designed_tables():
    assert STORE_TABLES == {
        "categories", "part_templates", "grasp_types", "similarity_groups", "memberships", "objects",
        "object_parts", "similarity_links", "kg_version", "kg_changes", "meta", "model_checkpoints",
    }


def test_upgrade_creates_every_table(db_url):
    assert db.current_revision(db_url) is None
    assert db.upgrade(db_url) == db.head_revision() == "0001"
    assert tables(db_url) == STORE_TABLES | {"alembic_version"}
    assert db.current_revision(db_url) == "0001"


def test_models_match_the_migration(db_engine):
    with db_engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": True}), store.Base.metadata)
    assert diff == []


def test_constraint_names_match_the_models(db_engine):
    with db_engine.connect() as conn:
        insp = sa.inspect(conn)
        found = {
            t: {insp.get_pk_constraint(t)["name"]}
            | {c["name"] for c in insp.get_foreign_keys(t) + insp.get_unique_constraints(t)}
            | {c["name"] for c in insp.get_check_constraints(t)}
            | {i["name"] for i in insp.get_indexes(t) if "duplicates_constraint" not in i}
            for t in STORE_TABLES
        }
    tables = store.Base.metadata.tables
    assert found == {t: {c.name for c in tables[t].constraints} | {i.name for i in tables[t].indexes} for t in tables}


def test_round_trip_to_base_and_back(db_url):
    db.upgrade(db_url)
    assert db.downgrade(db_url, "base") is None
    assert tables(db_url) <= {"alembic_version"}
    assert db.upgrade(db_url) == "0001"
    assert tables(db_url) == STORE_TABLES | {"alembic_version"}
    assert db.downgrade(db_url) is None  # default: one step, and there is one revision
    assert tables(db_url) <= {"alembic_version"}


def test_postgres_downgrade_leaves_no_types_or_sequences(postgres_url):
    db.upgrade(postgres_url)
    db.downgrade(postgres_url, "base")
    engine = db.make_engine(postgres_url)
    with engine.connect() as conn:
        types = conn.execute(sa.text(
            "SELECT typname FROM pg_type t JOIN pg_namespace n ON n.oid = t.typnamespace"
            " WHERE n.nspname = 'public' AND t.typtype IN ('e', 'd')"  # enums, domains
        )).scalars().all()
        sequences = conn.execute(sa.text("SELECT sequence_name FROM information_schema.sequences")).scalars().all()
    engine.dispose()
    assert types == [] and sequences == []


def test_upgrade_seeds_version_zero(db_session):
    assert store.current_version(db_session) == 0


@pytest.mark.parametrize("revision", ["zzz", "+1"])
def test_unknown_revision_is_a_database_error(sqlite_url, revision):
    db.upgrade(sqlite_url)
    with pytest.raises(db.DatabaseError, match="migration failed"):
        db.upgrade(sqlite_url, revision)


def test_unreachable_database_is_a_database_error():
    with pytest.raises(db.DatabaseError, match="cannot use database .*127.0.0.1:1/"):
        db.current_revision("postgresql+psycopg://nobody@127.0.0.1:1/none?connect_timeout=2")


def test_migrations_do_not_depend_on_the_working_directory(sqlite_url, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert db.upgrade(sqlite_url) == "0001"


# ------------------------------------------------------------------------------------ the CLI

app = typer.Typer()
app.add_typer(db_app, name="db")


def run(*args: str):
    return CliRunner().invoke(app, ["db", *args])


def assert_one_line_error(result, *words: str):
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    for word in words:
        assert word in lines[0]


def test_cli_upgrade_current_downgrade(sqlite_url):
    r = run("upgrade")
    assert r.exit_code == 0 and "revision 0001 (head)" in r.stdout, r.output
    assert "0001 (head)" in run("current").stdout
    r = run("downgrade", "-1")
    assert r.exit_code == 0 and "base" in r.stdout, r.output
    assert tables(sqlite_url) <= {"alembic_version"}
    assert run("upgrade").exit_code == 0
    assert run("downgrade", "base").exit_code == 0
    assert "head is 0001" in run("current").stdout


def test_cli_unknown_revision(sqlite_url):
    run("upgrade")
    assert_one_line_error(run("downgrade", "nope"), "nope")


def test_cli_unreachable_database():
    url = "postgresql+psycopg://nobody@127.0.0.1:1/none?connect_timeout=2"
    assert_one_line_error(run("upgrade", "--url", url), "127.0.0.1:1")


def test_cli_bad_url():
    assert_one_line_error(run("current", "--url", "nosuchdialect://x"), "nosuchdialect")


def test_cli_unwritable_sqlite_path():
    assert_one_line_error(run("upgrade", "--url", "sqlite:////proc/ccfg/x.sqlite"))
