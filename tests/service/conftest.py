"""Fixtures of the API tests: a small store, the real app served by uvicorn on a free port, YCB scans.

The store template is built once per session: the ontology and the scale-0.02 catalog objects of a few
categories (two or three each). Each test module copies it into its own ``CCFG_HOME`` (SQLite) or
loads its rows into the session's PostgreSQL database. Grasp synthesis runs with few optimiser steps
(``synthesis_steps``) and 1-2 candidates, so a grasp takes about a second.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
import sqlalchemy as sa

from ccfg.kg.store import db
from ccfg.service.bench.server import free_port, stop_process
from ccfg.service.settings import Settings
from tests.conftest import in_ci

#: Categories of the test store: drill (unseen, test objects), glue_gun (drill's layout, train), mug, hammer.
CATEGORIES = ("drill", "glue_gun", "mug", "hammer")
ADMIN_KEY = "test-admin-key-0123456789"
STEPS = (10, 20)
REDIS_ENV = "CCFG_TEST_REDIS_URL"


@pytest.fixture(scope="session")
def store_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A ``CCFG_HOME`` with a migrated SQLite store: the ontology and the catalog objects of :data:`CATEGORIES`."""
    from ccfg.service.bench.reliability import build_home

    return build_home(tmp_path_factory.mktemp("service_template"), CATEGORIES)


def copy_rows(src_url: str, dst_url: str) -> None:
    """Put the template's ontology and objects into the empty database ``dst_url`` (same keys, parts, files)."""
    from ccfg.kg import store
    from ccfg.kg.catalog.build import Made, Task, insert_object
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.ontology.sync import load_into

    db.upgrade(dst_url)
    src, dst = db.make_engine(src_url), db.make_engine(dst_url)
    try:
        with db.session_scope(src) as s:
            rows = []
            for o in s.scalars(sa.select(store.Object).order_by(store.Object.id)):
                parts = [(p.part_template.name, p.touch_code, p.face_count, p.area_fraction) for p in o.parts]
                rows.append(Made(Task(o.key, o.category.name, o.split, 0), o.mesh_path, o.mesh_sha256,
                                 o.generator_params or {}, parts))
        with db.session_scope(dst) as s:
            load_into(s, default_ontology())
            for made in rows:
                insert_object(s, made)
    finally:
        src.dispose()
        dst.dispose()


def make_home(template: Path, dest: Path) -> Path:
    """A copy of the template's ``CCFG_HOME`` (meshes, samples, SQLite file)."""
    shutil.copytree(template, dest)
    return dest


def settings_for(home: Path, database_url: str | None = None, **overrides: Any) -> Settings:
    """Test settings: the home, its database, the admin key, few optimiser steps, short waits."""
    values: dict[str, Any] = dict(home=home, database_url=database_url or f"sqlite:///{home / 'ccfg.sqlite'}",
                                  admin_keys=ADMIN_KEY, synthesis_steps=STEPS, request_timeout_s=120.0,
                                  batch_wait_ms=50, max_faces=60_000)
    values.update(overrides)
    return Settings(**values)


@contextmanager
def live_server(settings: Settings, wait_ready: bool = True) -> Iterator[httpx.Client]:
    """The real app (``create_app``) served by uvicorn in a thread; yields an HTTP client on it.

    With ``wait_ready`` the client comes once the worker has warmed up (``/readyz`` reports it started).
    """
    import uvicorn

    from ccfg.service.api.app import create_app
    from ccfg.service.api.edge import server_options

    port = free_port()
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on",
                                           **server_options(app.state.edge)))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 60
        while not server.started:
            if time.monotonic() > deadline or not thread.is_alive():
                raise RuntimeError("the server did not start")
            time.sleep(0.05)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=180) as client:
            if wait_ready:
                wait_for_worker(client)
            yield client
    finally:
        server.should_exit = True
        thread.join(timeout=90)


def wait_for_worker(client: httpx.Client, timeout: float = 180) -> dict[str, Any]:
    """Poll ``/readyz`` until a worker reports (ready or not: the touch-code model may be missing)."""
    deadline = time.monotonic() + timeout
    while True:
        body = client.get("/readyz").json()
        worker = body.get("checks", {}).get("worker", {})
        if worker.get("started") and worker.get("workers"):
            return body
        if time.monotonic() > deadline:
            raise TimeoutError(f"no worker after {timeout} s: {body}")
        time.sleep(0.25)


def wait_for_job(client: httpx.Client, location: str, timeout: float = 180) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        job = client.get(location).json()
        if job["state"] in ("done", "failed"):
            return job
        if time.monotonic() > deadline:
            raise TimeoutError(f"job still {job['state']} after {timeout} s")
        time.sleep(0.2)


@pytest.fixture(scope="session")
def ycb_dir() -> Path:
    """The YCB scans (``CCFG_YCB_DIR``, default ``../shared/meshes/ycb``); missing under ``CI=true`` fails."""
    from ccfg.kg.scans import ScanFolderError, scan_folder

    try:
        return scan_folder()
    except ScanFolderError as exc:
        if in_ci():
            pytest.fail(f"CI=true, so the YCB scans must be there: {exc}", pytrace=False)
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def redis_url() -> str:
    """``CCFG_TEST_REDIS_URL``, reachable (skip without it, fail under ``CI=true``)."""
    import redis

    url = os.environ.get(REDIS_ENV, "").strip()
    reason = f"{REDIS_ENV} is not set (e.g. {REDIS_ENV}=redis://127.0.0.1:6379/15)"
    if url:
        try:
            redis.Redis.from_url(url, socket_timeout=2).ping()
            return url
        except redis.RedisError as exc:
            reason = f"Redis at {url} is not reachable: {exc}"
    if in_ci():
        pytest.fail(f"CI=true, so the Celery tests must run: {reason}", pytrace=False)
    pytest.skip(reason)


@contextmanager
def celery_worker(settings: Settings, log: Path) -> Iterator[subprocess.Popen]:
    """``ccfg worker`` in a subprocess on ``settings`` (its own queue); stopped (its process group) at the end."""
    env = dict(os.environ, CCFG_HOME=str(settings.home), CCFG_DATABASE_URL=settings.database_url,
               CCFG_REDIS_URL=settings.redis_url, CCFG_QUEUE_NAME=settings.queue_name, CCFG_WORKER="celery",
               CCFG_SYNTHESIS_STEPS=f"[{STEPS[0]},{STEPS[1]}]",
               # the worker restores a lost worker's tasks after its own visibility time-out, not the API's
               CCFG_VISIBILITY_TIMEOUT_S=str(settings.visibility_timeout_s))
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "ccfg.service.cli", "worker", "--loglevel", "WARNING"],
                                env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        yield proc
    finally:
        stop_process(proc, 30.0)


@pytest.fixture
def run_cli(monkeypatch, capsys):
    """Run ``ccfg ARGS`` in this process: (exit code, stdout, stderr)."""
    from ccfg.service.cli import main

    def run(*args: str) -> tuple[int | None, str, str]:
        monkeypatch.setattr(sys, "argv", ["ccfg", *args])
        with pytest.raises(SystemExit) as exc:
            main()
        out = capsys.readouterr()
        return exc.value.code, out.out, out.err

    return run


def one_error_line(code, err: str, word: str) -> None:
    """The CLI refused with exit code != 0 and one ``error:`` line naming ``word``, no traceback."""
    assert code not in (0, None), err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert word in err and "Traceback" not in err and "internal error" not in err, err
