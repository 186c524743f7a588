"""Alembic migrations: upgrade, downgrade to base and back, on SQLite and PostgreSQL; the db CLI."""

import pytest
import sqlalchemy as sa
import typer
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from typer.testing import CliRunner

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.cli.db import db_app

STORE_TABLES = set(store.Base.metadata.tables)
HEAD = db.head_revision()


def previous(revision: str) -> str | None:
    """The revision one step below ``revision`` (``None`` below the first)."""
    script = ScriptDirectory.from_config(db.alembic_config("sqlite://"))
    down = script.get_revision(revision).down_revision
    assert down is None or isinstance(down, str)  # one straight chain, no merges
    return down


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
        "object_embeddings",  # migration 0003
        "grasp_answers", "jobs",  # migration 0004
    }


def test_upgrade_creates_every_table(db_url):
    assert db.current_revision(db_url) is None
    assert db.upgrade(db_url) == HEAD
    assert tables(db_url) == STORE_TABLES | {"alembic_version"}
    assert db.current_revision(db_url) == HEAD


def test_revisions_form_one_chain():
    chain, rev = [], HEAD
    while rev is not None:
        chain.append(rev)
        rev = previous(rev)
    assert chain[-2:] == ["0002", "0001"]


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
    assert db.upgrade(db_url) == HEAD
    assert tables(db_url) == STORE_TABLES | {"alembic_version"}
    assert db.downgrade(db_url) == previous(HEAD)  # default: one step
    assert db.downgrade(db_url, "base") is None
    assert tables(db_url) <= {"alembic_version"}


def _objects_table(url: str) -> tuple[list, set[str]]:
    """Columns (name, type, nullable) and constraint/index names of ``objects``."""
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            insp = sa.inspect(conn)
            cols = [(c["name"], str(c["type"]), c["nullable"]) for c in insp.get_columns("objects")]
            names = ({insp.get_pk_constraint("objects")["name"]}
                     | {c["name"] for c in insp.get_foreign_keys("objects") + insp.get_unique_constraints("objects")}
                     | {c["name"] for c in insp.get_check_constraints("objects")}
                     | {i["name"] for i in insp.get_indexes("objects") if "duplicates_constraint" not in i})
            return cols, names
    finally:
        engine.dispose()


def _rows(url: str, sql: str) -> list[tuple]:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            return [tuple(r) for r in conn.execute(sa.text(sql))]
    finally:
        engine.dispose()


def test_0002_content_digest_up_and_down_keeps_rows(db_url):
    """0002 adds the nullable objects.content_sha256 and drops it again; rows, parts, constraints stay."""
    assert db.upgrade(db_url, "0001") == "0001"
    at_0001 = _objects_table(db_url)
    engine = db.make_engine(db_url)
    with engine.begin() as conn:
        def one(sql: str, **kw: object) -> int:
            return conn.execute(sa.text(sql + " RETURNING id"), kw).scalar_one()

        gt = one("INSERT INTO grasp_types (name, opposition, summary, finger_groups)"
                 " VALUES ('power', 'palm', '', '[]')")
        sg = one("INSERT INTO similarity_groups (kind, name, description) VALUES ('shape', 'cylinder', '')")
        lg = one("INSERT INTO similarity_groups (kind, name, description) VALUES ('layout', 'one_part', '')")
        cat = one("INSERT INTO categories (name, parent, split, grasp_type_id, shape_group_id, layout_group_id,"
                  " size_min_m, size_max_m, position) VALUES ('mug', 'vessel', 'seen', :g, :s, :l, 0.1, 0.2, 0)",
                  g=gt, s=sg, l=lg)
        pt = one("INSERT INTO part_templates (category_id, name, position, touch_code, required)"
                 " VALUES (:c, 'body', 0, 1, true)", c=cat)
        obj = one("INSERT INTO objects (key, category_id, source, split, mesh_path, mesh_sha256, units)"
                  " VALUES ('mug/0000', :c, 'catalog', 'train', 'catalog/meshes/mug/0000.ply', :h, 'm')",
                  c=cat, h="a" * 64)
        conn.execute(sa.text("INSERT INTO object_parts (object_id, part_template_id, touch_code) VALUES (:o, :p, 1)"),
                     {"o": obj, "p": pt})
    engine.dispose()

    assert db.upgrade(db_url, "0002") == "0002"
    cols, names = _objects_table(db_url)
    assert [c for c in cols if c[0] == "content_sha256"] == [("content_sha256", "VARCHAR(64)", True)]
    assert [c for c in cols if c[0] != "content_sha256"] == at_0001[0] and names == at_0001[1]
    assert _rows(db_url, "SELECT key, content_sha256 FROM objects") == [("mug/0000", None)]
    engine = db.make_engine(db_url)
    with engine.begin() as conn:
        conn.execute(sa.text("UPDATE objects SET content_sha256 = :h"), {"h": "b" * 64})
    engine.dispose()

    assert db.downgrade(db_url, "0001") == "0001"
    assert _objects_table(db_url) == at_0001
    assert _rows(db_url, "SELECT key, mesh_sha256 FROM objects") == [("mug/0000", "a" * 64)]
    assert _rows(db_url, "SELECT object_id FROM object_parts") == [(obj,)]
    assert db.upgrade(db_url) == HEAD
    assert _rows(db_url, "SELECT content_sha256 FROM objects") == [(None,)]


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
    assert db.upgrade(sqlite_url) == HEAD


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
    assert r.exit_code == 0 and f"revision {HEAD} (head)" in r.stdout, r.output
    assert f"{HEAD} (head)" in run("current").stdout
    r = run("downgrade", "-1")
    assert r.exit_code == 0 and f"revision {previous(HEAD)}" in r.stdout and "(head)" not in r.stdout, r.output
    assert f"head is {HEAD}" in run("current").stdout
    assert run("upgrade").exit_code == 0
    r = run("downgrade", "base")
    assert r.exit_code == 0 and "base" in r.stdout, r.output
    assert tables(sqlite_url) <= {"alembic_version"}
    assert f"head is {HEAD}" in run("current").stdout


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


def test_0007_orders_link_ends_and_keeps_the_oldest_duplicate(db_url):
    """0007 swaps reversed ends, removes duplicates (the lowest id stays), then refuses reversed ends and
    duplicates; its downgrade lifts both refusals and keeps the rows."""
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.ontology.sync import load_into

    assert db.upgrade(db_url, "0006") == "0006"
    engine = db.make_engine(db_url)
    with db.session_scope(engine) as s:
        load_into(s, default_ontology())
    with engine.begin() as conn:
        found = conn.execute(sa.text("SELECT name, id FROM categories WHERE name IN ('mug', 'cup', 'hammer')"))
        ids = {n: i for n, i in found}
        lo, hi = sorted((ids["mug"], ids["cup"]))
        pairs = [(lo, hi), (hi, lo), (lo, hi), (ids["hammer"], ids["mug"]) if ids["hammer"] > ids["mug"]
                 else (ids["mug"], ids["hammer"])]
        for i, (a, b) in enumerate(pairs):
            conn.execute(sa.text("INSERT INTO similarity_links (kind, category_a_id, category_b_id, note)"
                                 " VALUES ('shape', :a, :b, :n)"), {"a": a, "b": b, "n": f"link {i}"})
        conn.execute(sa.text("INSERT INTO similarity_links (kind, category_a_id, category_b_id, note)"
                             " VALUES ('layout', :a, :b, 'other kind')"), {"a": hi, "b": lo})
    engine.dispose()
    assert db.upgrade(db_url, "0007") == "0007"
    rows = _rows(db_url, "SELECT kind, category_a_id, category_b_id, note FROM similarity_links ORDER BY id")
    h, m = sorted((ids["hammer"], ids["mug"]))
    assert rows == [("shape", lo, hi, "link 0"), ("shape", h, m, "link 3"), ("layout", lo, hi, "other kind")]
    engine = db.make_engine(db_url)
    try:
        for a, b in ((hi, lo), (lo, hi)):  # reversed: the CHECK; again: the unique key
            with pytest.raises(sa.exc.IntegrityError), engine.begin() as conn:
                conn.execute(sa.text("INSERT INTO similarity_links (kind, category_a_id, category_b_id, note)"
                                     " VALUES ('shape', :a, :b, '')"), {"a": a, "b": b})
        assert db.downgrade(db_url, "0006") == "0006"
        with engine.begin() as conn:
            conn.execute(sa.text("INSERT INTO similarity_links (kind, category_a_id, category_b_id, note)"
                                 " VALUES ('shape', :a, :b, 'reversed again')"), {"a": hi, "b": lo})
    finally:
        engine.dispose()
    assert len(_rows(db_url, "SELECT id FROM similarity_links")) == 4
