"""Fixtures of the fault tests: a throw-away PostgreSQL cluster on its own port, the API as a process that
can be killed, and the service tests' store template."""

from __future__ import annotations

import glob
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from tests.conftest import in_ci
from tests.service.conftest import ADMIN_KEY, free_port, redis_url, store_template  # noqa: F401 - fixtures


def _pg_bin() -> Path | None:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    path = found[-1] if found else shutil.which("initdb")
    return Path(path).parent if path else None


@dataclass
class Cluster:
    """A PostgreSQL cluster of its own (data folder, socket folder and port), started and stopped by a test."""

    bindir: Path
    data: Path
    sock: Path
    port: int
    log: Path
    as_user: list[str]

    @property
    def url(self) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/postgres"

    def _ctl(self, *args: str) -> None:
        subprocess.run([*self.as_user, str(self.bindir / "pg_ctl"), "-D", str(self.data), *args], check=True,
                       capture_output=True, timeout=120)

    def start(self) -> None:
        opts = f"-p {self.port} -k {self.sock} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=40"
        self._ctl("-o", opts, "-l", str(self.log), "-w", "-t", "60", "start")

    def stop(self, mode: str = "fast") -> None:
        self._ctl("-m", mode, "-w", "-t", "60", "stop")


@pytest.fixture
def pg_cluster() -> Iterator[Cluster]:
    """A throw-away cluster (``initdb`` in a temporary folder, a free port; never the shared server), removed
    at the end. The folder is made here, not under pytest's (mode 0700, root's), so that ``postgres`` can use it."""
    bindir = _pg_bin()
    if bindir is None:
        if in_ci():
            pytest.fail("CI=true, so the PostgreSQL fault test must run: no initdb found", pytrace=False)
        pytest.skip("no initdb (Debian's postgresql package) found")
    root = Path(tempfile.mkdtemp(prefix="ccfg-pgcluster-"))
    as_user: list[str] = []
    if os.geteuid() == 0:  # initdb refuses to run as root
        as_user = ["runuser", "-u", "postgres", "--"]
        shutil.chown(root, "postgres")
    cluster = Cluster(bindir, root / "data", root / "sock", free_port(), root / "log", as_user)
    cluster.sock.mkdir()
    if as_user:
        shutil.chown(cluster.sock, "postgres")
    subprocess.run([*as_user, str(bindir / "initdb"), "-D", str(cluster.data), "-A", "trust", "-U", "postgres",
                    "--no-sync", "-E", "UTF8"], check=True, capture_output=True, timeout=180)
    cluster.start()
    try:
        yield cluster
    finally:
        try:
            cluster.stop("immediate")
        except subprocess.CalledProcessError:
            pass  # already stopped
        shutil.rmtree(root, ignore_errors=True)


@dataclass
class Served:
    """The API as a separate process (``ccfg serve``), so that a test can kill it."""

    proc: subprocess.Popen
    client: httpx.Client


@contextmanager
def served(home: Path, log: Path, **env: str) -> Iterator[Served]:
    """``ccfg serve`` on a free port over ``home`` (SQLite, in-process worker); killed (its group) at the end."""
    port = free_port()
    environ = dict(os.environ, CCFG_HOME=str(home), CCFG_DATABASE_URL=f"sqlite:///{home / 'ccfg.sqlite'}",
                   CCFG_ADMIN_KEYS=ADMIN_KEY, CCFG_SYNTHESIS_STEPS="[10,20]", CCFG_ORPHAN_MIN_AGE_S="0",
                   CCFG_MAX_FACES="60000", **env)
    with open(log, "a") as out:
        proc = subprocess.Popen([sys.executable, "-m", "ccfg.service.cli", "serve", "--port", str(port)],
                                env=environ, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60)
    try:
        deadline = time.monotonic() + 180
        while True:
            try:
                if client.get("/health").status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"ccfg serve did not start:\n{log.read_text()[-3000:]}")
            time.sleep(0.3)
        yield Served(proc, client)
    finally:
        client.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


def kill(proc: subprocess.Popen) -> None:
    """``kill -9`` of a process and its group: no clean-up of any kind runs."""
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


# ------------------------------------------------------------------------------------ reliability (issue 19)


@pytest.fixture(scope="module")
def reliability_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reliability bench's tiny home (:func:`ccfg.service.bench.reliability.build_home`), built once a module."""
    from ccfg.service.bench.reliability import build_home

    return build_home(tmp_path_factory.mktemp("reliability") / "home")


@pytest.fixture
def postgres_server() -> str:
    """``CCFG_TEST_POSTGRES_URL``, the server the reliability runs make a scratch database on (skip without it,
    fail under ``CI=true``)."""
    from tests.conftest import POSTGRES_ENV

    url = os.environ.get(POSTGRES_ENV, "").strip()
    if not url:
        if in_ci():
            pytest.fail(f"CI=true, so the PostgreSQL reliability test must run: {POSTGRES_ENV} is not set",
                        pytrace=False)
        pytest.skip(f"{POSTGRES_ENV} is not set")
    return url
