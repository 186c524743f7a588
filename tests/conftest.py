"""Shared fixtures: a temporary ``CCFG_HOME``, SQLite and PostgreSQL databases, migrated stores.

PostgreSQL tests need ``CCFG_TEST_POSTGRES_URL`` (a server URL whose user may create databases);
a fresh, uniquely named database is created for the test session and dropped afterwards. Without
the variable those tests skip, except under ``CI=true``, where a missing or unreachable server
fails them. Tests that use PostgreSQL are marked ``postgres`` automatically.
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

import pytest
import sqlalchemy as sa
from sqlalchemy import exc
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from ccfg.kg.settings import get_settings
from ccfg.kg.store import db

POSTGRES_ENV = "CCFG_TEST_POSTGRES_URL"
POSTGRES_EXAMPLE = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
POSTGRES_FIXTURES = {"postgres_database", "postgres_url"}


def in_ci() -> bool:
    """Whether the environment says it is CI (``CI=true``)."""
    return os.environ.get("CI", "").strip().lower() in {"1", "true", "yes"}


def _unavailable(reason: str) -> NoReturn:
    if in_ci():
        pytest.fail(f"CI=true, so PostgreSQL tests must run: {reason}", pytrace=False)
    pytest.skip(reason)


def pytest_sessionstart(session: pytest.Session) -> None:
    """Scan every problem document the suite receives (:mod:`tests.problem_scan`)."""
    from tests import problem_scan

    problem_scan.install(session.config._tmp_path_factory.getbasetemp())  # type: ignore[attr-defined]


def _fail_on_findings(since: int) -> None:
    from tests.problem_scan import SCAN

    found = SCAN.new_findings(since)
    if found:
        pytest.fail("; ".join(found[:3]), pytrace=False)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item: pytest.Item) -> Iterator[None]:
    from tests.problem_scan import SCAN

    since = len(SCAN.findings)
    yield
    _fail_on_findings(since)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Iterator[None]:
    from tests.problem_scan import SCAN

    since = len(SCAN.findings)
    yield
    _fail_on_findings(since)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    from tests.problem_scan import SCAN

    since = len(SCAN.findings)
    yield
    _fail_on_findings(since)


def pytest_sessionfinish(session: pytest.Session) -> None:
    """An xdist worker hands its count to the controller (:func:`pytest_testnodedown`)."""
    from tests.problem_scan import SCAN

    if hasattr(session.config, "workeroutput"):
        session.config.workeroutput["problem_documents"] = SCAN.seen  # type: ignore[attr-defined]


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: Any, error: Any) -> None:
    from tests.problem_scan import SCAN

    SCAN.seen += int(getattr(node, "workeroutput", {}).get("problem_documents", 0))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    from tests.problem_scan import SCAN

    terminalreporter.write_line(f"problem-document scan: {SCAN.seen} problem documents scanned, "
                                f"{len(SCAN.findings)} naming a server path or a validator dump")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test that uses a PostgreSQL fixture (directly or via ``db_url``) ``postgres``."""
    for item in items:
        params = getattr(getattr(item, "callspec", None), "params", {})
        if POSTGRES_FIXTURES & set(getattr(item, "fixturenames", ())) or params.get("db_url") == "postgres":
            item.add_marker(pytest.mark.postgres)


@pytest.fixture
def ccfg_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A fresh ``CCFG_HOME`` (and no ``CCFG_DATABASE_URL``), with the settings re-read."""
    home = tmp_path / "ccfg_home"
    home.mkdir()
    monkeypatch.setenv("CCFG_HOME", str(home))
    monkeypatch.delenv("CCFG_DATABASE_URL", raising=False)
    get_settings.cache_clear()
    yield home
    get_settings.cache_clear()


@pytest.fixture
def sqlite_url(ccfg_home: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """URL of an empty SQLite file under ``ccfg_home``, also set as ``CCFG_DATABASE_URL``."""
    url = f"sqlite:///{ccfg_home / 'ccfg.sqlite'}"
    monkeypatch.setenv("CCFG_DATABASE_URL", url)
    get_settings.cache_clear()
    return url


@pytest.fixture(scope="session")
def postgres_database() -> Iterator[str]:
    """URL of a PostgreSQL database created for this test session (dropped at the end)."""
    server = os.environ.get(POSTGRES_ENV, "").strip()
    if not server:
        _unavailable(f"{POSTGRES_ENV} is not set (e.g. {POSTGRES_ENV}={POSTGRES_EXAMPLE})")
    try:
        server_url = sa.make_url(server)
        admin = sa.create_engine(server_url, isolation_level="AUTOCOMMIT", poolclass=sa.pool.NullPool)
    except exc.ArgumentError as err:
        _unavailable(f"{POSTGRES_ENV}={server!r} is not a usable URL: {err}")
    name = f"ccfg_test_{os.getpid()}_{secrets.token_hex(4)}"
    try:
        with admin.connect() as conn:
            conn.execute(sa.text(f'CREATE DATABASE "{name}"'))
    except (exc.OperationalError, exc.InterfaceError, exc.ProgrammingError) as err:
        admin.dispose()
        reason = str(getattr(err, "orig", err)).strip().splitlines()[0]
        _unavailable(f"cannot create a database on {server_url.render_as_string()}: {reason}")
    try:
        yield server_url.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(
                sa.text(
                    "SELECT pg_terminate_backend(pid) FROM pg_stat_activity"
                    " WHERE datname = :n AND pid <> pg_backend_pid()"
                ),
                {"n": name},
            )
            conn.execute(sa.text(f'DROP DATABASE IF EXISTS "{name}"'))
        admin.dispose()


@pytest.fixture
def postgres_url(postgres_database: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """The session's PostgreSQL database with an empty ``public`` schema, set as ``CCFG_DATABASE_URL``."""
    engine = sa.create_engine(postgres_database, poolclass=sa.pool.NullPool)
    with engine.begin() as conn:
        conn.execute(sa.text("DROP SCHEMA public CASCADE"))
        conn.execute(sa.text("CREATE SCHEMA public"))
    engine.dispose()
    monkeypatch.setenv("CCFG_DATABASE_URL", postgres_database)
    get_settings.cache_clear()
    yield postgres_database
    get_settings.cache_clear()


@pytest.fixture(params=["sqlite", "postgres"])
def db_url(request: pytest.FixtureRequest) -> str:
    """An empty database, once on SQLite and once on PostgreSQL."""
    return request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "postgres_url")


def _server_admin() -> Engine:
    """An AUTOCOMMIT engine on the server of ``CCFG_TEST_POSTGRES_URL`` (to create and drop databases)."""
    return sa.create_engine(sa.make_url(os.environ[POSTGRES_ENV].strip()), isolation_level="AUTOCOMMIT",
                            poolclass=sa.pool.NullPool)


def _drop_database(admin: Engine, name: str) -> None:
    with admin.connect() as conn:
        conn.execute(sa.text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))


@pytest.fixture(scope="session")
def migrated_sqlite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A SQLite file migrated to the newest schema, once a session: :func:`db_engine` starts from a copy."""
    path = tmp_path_factory.mktemp("migrated_sqlite") / "ccfg.sqlite"
    db.upgrade(f"sqlite:///{path}")
    return path


@contextmanager
def _session_database(postgres_database: str, suffix: str, template: str | None = None) -> Iterator[tuple[str, str]]:
    """A database ``<session database>_<suffix>`` (a copy of ``template`` when given) for the block:
    ``(name, url)``; dropped at the end."""
    url = sa.make_url(postgres_database)
    name = f"{url.database}_{suffix}"
    admin = _server_admin()
    try:
        with admin.connect() as conn:
            conn.execute(sa.text(f'CREATE DATABASE "{name}"' + (f' TEMPLATE "{template}"' if template else "")))
        yield name, url.set(database=name).render_as_string(hide_password=False)
    finally:
        _drop_database(admin, name)
        admin.dispose()


@pytest.fixture(scope="session")
def migrated_postgres(postgres_database: str) -> Iterator[str]:
    """Name of a PostgreSQL database migrated to the newest schema, once a session: the template
    :func:`db_engine` makes the session's database from."""
    with _session_database(postgres_database, "migrated") as (name, url):
        db.upgrade(url)
        yield name


def _load_ontology(url: str) -> None:
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.ontology.sync import load_into

    engine = db.make_engine(url)
    try:
        with db.session_scope(engine) as s:
            load_into(s, default_ontology())
    finally:
        engine.dispose()


@pytest.fixture(scope="session")
def migrated_sqlite_ontology(migrated_sqlite: Path) -> Path:
    """:func:`migrated_sqlite` with the ontology loaded (:func:`db_engine_ontology` starts from a copy)."""
    path = migrated_sqlite.with_name("ccfg_ontology.sqlite")
    shutil.copyfile(migrated_sqlite, path)
    _load_ontology(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="session")
def migrated_postgres_ontology(postgres_database: str, migrated_postgres: str) -> Iterator[str]:
    """:func:`migrated_postgres` with the ontology loaded, a template too."""
    with _session_database(postgres_database, "ontology", template=migrated_postgres) as (name, url):
        _load_ontology(url)
        yield name


def _store_from_template(db_url: str, request: pytest.FixtureRequest, ontology: bool) -> Engine:
    """An engine on ``db_url`` made a copy of the session's migrated database (with the ontology or not)."""
    url = sa.make_url(db_url)
    suffix = "_ontology" if ontology else ""
    if url.get_backend_name() == "sqlite":
        shutil.copyfile(request.getfixturevalue(f"migrated_sqlite{suffix}"), str(url.database))
    else:
        template = request.getfixturevalue(f"migrated_postgres{suffix}")
        admin = _server_admin()
        try:
            _drop_database(admin, str(url.database))
            with admin.connect() as conn:
                conn.execute(sa.text(f'CREATE DATABASE "{url.database}" TEMPLATE "{template}"'))
        finally:
            admin.dispose()
    return db.make_engine(db_url)


@pytest.fixture
def db_engine(db_url: str, request: pytest.FixtureRequest) -> Iterator[Engine]:
    """An engine on ``db_url`` migrated to the newest schema (a copy of the session's migrated database: the
    same rows and schema as ``db.upgrade(db_url)`` makes, without running the migrations in every test)."""
    engine = _store_from_template(db_url, request, ontology=False)
    yield engine
    engine.dispose()


@pytest.fixture
def db_engine_ontology(db_url: str, request: pytest.FixtureRequest) -> Iterator[Engine]:
    """:func:`db_engine` with the packaged ontology loaded (as ``load_into(s, default_ontology())`` leaves it)."""
    engine = _store_from_template(db_url, request, ontology=True)
    yield engine
    engine.dispose()


@pytest.fixture
def db_session(db_engine: Engine) -> Iterator[Session]:
    """A session on the migrated store (rolled back and closed at the end)."""
    with db.session_factory(db_engine)() as session:
        yield session
        session.rollback()


@pytest.fixture(scope="session")
def make_store(tmp_path_factory: pytest.TempPathFactory) -> Iterator:
    """A factory: ``make_store(folder)`` -> engine on a migrated SQLite store in ``folder``, ontology loaded (a copy
    of one made so once a session, where ``folder`` has no store yet)."""
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.ontology.sync import load_into

    engines: list[Engine] = []
    template: list[Path] = []

    def prepare(path: Path) -> Engine:
        url = f"sqlite:///{path}"
        db.upgrade(url)
        engine = db.make_engine(url)
        with db.session_scope(engine) as s:
            load_into(s, default_ontology())
        return engine

    def make(folder: Path) -> Engine:
        path = Path(folder) / "ccfg.sqlite"
        if path.exists():  # an existing store: migrated and synced in place
            engine = prepare(path)
        else:
            if not template:
                template.append(tmp_path_factory.mktemp("store_template") / "ccfg.sqlite")
                prepare(template[0]).dispose()
            path.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(template[0], path)
            engine = db.make_engine(f"sqlite:///{path}")
        engines.append(engine)
        return engine

    yield make
    for engine in engines:
        engine.dispose()


@pytest.fixture(scope="session")
def small_catalog(tmp_path_factory: pytest.TempPathFactory, make_store) -> tuple:
    """The whole catalog at scale 0.02 (seed 0, 170 objects), built once a session with two workers:
    ``(engine, home, fingerprint, progress calls)``. Read it, do not change it (copy the home to change it)."""
    from ccfg.kg.catalog.build import build_catalog

    home = tmp_path_factory.mktemp("small_catalog")
    engine = make_store(home)
    calls: list[tuple[int, int]] = []
    fp = build_catalog(engine, home, seed=0, scale=0.02, workers=2, progress=lambda d, t, k: calls.append((d, t)))
    return engine, home, fp, calls


@pytest.fixture(scope="session")
def small_store_template(tmp_path_factory: pytest.TempPathFactory, make_store) -> Path:
    """A home with a migrated SQLite store holding the scale-0.02 catalog objects of mug and hammer (built once)."""
    from ccfg.kg.catalog.build import insert_object, make, plan_tasks
    from ccfg.kg.ontology import default_ontology

    home = tmp_path_factory.mktemp("small_store")
    engine = make_store(home)
    tasks = [t for t in plan_tasks(default_ontology(), scale=0.02) if t.category in ("mug", "hammer")]
    with db.session_scope(engine) as s:
        for t in tasks:
            insert_object(s, make(t, home))
    engine.dispose()
    return home


@pytest.fixture
def small_store(ccfg_home: Path, sqlite_url: str, small_store_template: Path) -> Path:
    """``CCFG_HOME`` with a copy of :func:`small_store_template` (its own, the test may change it)."""
    shutil.copytree(small_store_template, ccfg_home, dirs_exist_ok=True)
    return ccfg_home
