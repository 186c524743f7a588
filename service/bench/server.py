"""A ccfg service in a child process on a free loopback port, for the HTTP benchmarks.

The child is ``python -m ccfg.service.cli serve`` with the caller's ``CCFG_HOME`` and database and any
extra ``CCFG_*`` settings (say ``CCFG_BATCHING=false``); :func:`running_service` waits until
``/readyz`` answers 200 (store, hand model and touch-code model loaded) and stops the child after.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx

from ccfg.kg.errors import CcfgError


class ServiceStartError(CcfgError):
    """The benchmark's service did not become ready."""


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stop_process(proc: subprocess.Popen, timeout_s: float = 20.0) -> None:
    """Terminate ``proc``, and kill it if it has not exited after ``timeout_s``."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)


@contextmanager
def running_service(env: Mapping[str, str] | None = None, timeout_s: float = 300.0,
                    log: Path | None = None) -> Iterator[str]:
    """Serve ccfg in a child process; yields its base URL (``http://127.0.0.1:PORT``).

    Args:
        env: extra environment of the child (``CCFG_*`` settings).
        timeout_s: how long to wait for ``/readyz``.
        log: file for the child's output (default: discarded).
    """
    port = free_port()
    child_env = dict(os.environ) | dict(env or {})
    out = open(log, "ab") if log else subprocess.DEVNULL  # noqa: SIM115 - closed below
    proc = subprocess.Popen([sys.executable, "-m", "ccfg.service.cli", "serve", "--port", str(port)], env=child_env,
                            stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            if proc.poll() is not None:
                raise ServiceStartError(f"the service exited with code {proc.returncode} before it was ready")
            try:
                if httpx.get(f"{url}/readyz", timeout=5.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise ServiceStartError(f"the service was not ready within {timeout_s:.0f} s")
            time.sleep(0.25)
        yield url
    finally:
        stop_process(proc)
        if log:
            out.close()  # type: ignore[union-attr]
