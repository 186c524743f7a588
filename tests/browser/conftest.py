"""Fixtures of the browser tests: the real app on a small store, Debian's Chromium driven by Playwright, a page
that fails its test on any console error the test did not provoke.

The store is the service tests' template (the ontology and the scale-0.02 objects of drill, glue_gun, mug and
hammer; :mod:`tests.service.conftest`), served by uvicorn on a free port with few optimiser steps. Chromium is
``CCFG_CHROMIUM`` (default ``/usr/bin/chromium``, Debian's ``chromium`` package); without it the tests skip,
except under ``CI=true``, where they fail. WebGL comes from SwiftShader (no GPU). ``CCFG_UI_SCREENSHOTS=DIR``
keeps each view's screenshot there (``docs/ui`` is made that way); otherwise they go to a temporary folder.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.conftest import in_ci
from tests.service.conftest import ADMIN_KEY, live_server, make_home, settings_for, store_template, ycb_dir

__all__ = ["ADMIN_KEY", "store_template", "ycb_dir"]

CHROMIUM_ENV = "CCFG_CHROMIUM"
SHOTS_ENV = "CCFG_UI_SCREENSHOTS"
#: Flags for a headless Chromium with no network beyond loopback and no GPU (WebGL from SwiftShader).
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader"]
DESKTOP = {"width": 1280, "height": 800}
NETWORK_ERROR = re.compile(r"Failed to load resource: the server responded with a status of (\d+)")


@dataclass
class Server:
    base_url: str
    client: httpx.Client
    home: Path


@pytest.fixture(scope="session")
def ui_server(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """The app on a copy of the small store, its worker warm (hand model loaded)."""
    home = make_home(store_template, tmp_path_factory.mktemp("ui") / "home")
    with live_server(settings_for(home)) as client:
        yield Server(str(client.base_url).rstrip("/"), client, home)


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = os.environ.get(CHROMIUM_ENV, "/usr/bin/chromium")
    if shutil.which(path) is None:
        reason = f"no Chromium at {path} (apt-get install chromium, or set {CHROMIUM_ENV})"
        if in_ci():
            pytest.fail(f"CI=true, so the browser tests must run: {reason}", pytrace=False)
        pytest.skip(reason)
    return path


@pytest.fixture(scope="module")
def browser(chromium_path: str) -> Iterator[Any]:
    """Chromium under Playwright's sync API, closed with the module: while it is open, an event loop runs in the
    main thread (``asyncio.run`` in a later test would fail)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e .[dev])")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="session")
def shots(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Where the screenshots go."""
    folder = Path(os.environ[SHOTS_ENV]) if os.environ.get(SHOTS_ENV) else tmp_path_factory.mktemp("shots")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@dataclass
class Console:
    """Console errors and uncaught exceptions of a page. The browser logs every error answer of a request as a
    console error ("Failed to load resource: ... status of N"); a test names those it provokes with :meth:`allow`
    (status and path), and every other console error fails the test."""

    errors: list[str] = field(default_factory=list)
    allowed: list[tuple[int, str]] = field(default_factory=list)

    def allow(self, status: int, path: str) -> None:
        self.allowed.append((status, path))

    def on_console(self, msg: Any) -> None:
        if msg.type != "error":
            return
        m = NETWORK_ERROR.search(msg.text)
        url = (msg.location or {}).get("url", "")
        if m and any(int(m.group(1)) == s and p in url for s, p in self.allowed):
            return
        self.errors.append(f"{msg.text} ({url})")

    def on_page_error(self, exc: Any) -> None:
        self.errors.append(f"uncaught: {exc}")


@pytest.fixture
def console() -> Console:
    return Console()


@pytest.fixture
def page(browser: Any, ui_server: Server, console: Console) -> Iterator[Any]:
    """A fresh page (its own context: no session storage shared) at 1280x800; no unexpected console errors."""
    context = browser.new_context(viewport=DESKTOP, base_url=ui_server.base_url)
    context.set_default_timeout(60_000)
    pg = context.new_page()
    pg.on("console", console.on_console)
    pg.on("pageerror", console.on_page_error)
    try:
        yield pg
        pg.wait_for_timeout(200)  # late console messages
        assert not console.errors, "console errors:\n" + "\n".join(console.errors)
    finally:
        context.close()
