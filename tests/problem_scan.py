"""The scan of every problem document the test suite receives: no server path, no validator dump.

:func:`install` wraps ``httpx.Client.send`` (every client of the suite: the ``live_server`` clients of
``tests/service/conftest.py``, Starlette's ``TestClient``, the fault tests' ``served`` clients), so each
answer a test receives is looked at: a problem document (``application/problem+json``, or one embedded
in a JSON answer: an object with ``status`` and ``detail``, such as a failed job's) must not name a
server folder (pytest's temporary root, where every test's ``CCFG_HOME`` lives; ``$CCFG_HOME``; the
repository; the Python environment), and no answer may carry a pydantic dump ("validation errors
for", "errors.pydantic.dev"). A finding fails the test (its setup, call or teardown) that received it;
:data:`SCAN` counts the problem documents seen (the run's summary line gives the number).
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

#: Texts no answer may carry: a pydantic ``ValidationError`` as text.
DUMP_MARKERS = ("pydantic.dev", "validation errors for", "validation error for")
REPO = Path(__file__).resolve().parents[1]


@dataclass
class ProblemScan:
    """What the scan looks for and what it found."""

    paths: list[str] = field(default_factory=list)
    seen: int = 0
    findings: list[str] = field(default_factory=list)

    def hide(self, *paths: str | Path) -> None:
        """Add server folders no problem document may name (as given and resolved)."""
        for p in paths:
            for form in {str(p), str(Path(p).resolve())}:
                if len(form) > 4 and form not in self.paths:
                    self.paths.append(form)

    def server_paths(self) -> list[str]:
        home = os.environ.get("CCFG_HOME", "")
        return self.paths + ([home] if os.path.isabs(home) else [])

    def check_problem(self, where: str, doc: Any) -> None:
        """One problem document (JSON data): counted, and each finding kept."""
        self.seen += 1
        text = json.dumps(doc)
        for path in self.server_paths():
            if path in text:
                self.findings.append(f"{where}: a problem document names the server path {path}: {text[:300]}")
                return

    def check_response(self, response: httpx.Response) -> None:
        """Every problem document of one answer (the answer read first when it is JSON)."""
        kind = response.headers.get("content-type", "").split(";")[0].strip().lower()
        if not (kind.endswith("json") or kind.startswith("text/")):
            return
        where = f"{response.request.method} {response.request.url.path} -> {response.status_code}"
        text = response.read().decode("utf-8", "replace")
        low = text.lower()
        for marker in DUMP_MARKERS:
            if marker in low:
                self.findings.append(f"{where}: the answer carries a validator dump ({marker!r}): {text[:300]}")
                return
        if kind == "application/problem+json":
            self.check_problem(where, _json(text))
        elif kind.endswith("json"):
            for doc in embedded_problems(_json(text)):
                self.check_problem(where, doc)

    def new_findings(self, since: int) -> list[str]:
        return self.findings[since:]


def _json(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def embedded_problems(data: Any, depth: int = 0) -> list[Any]:
    """Problem documents inside a JSON answer (objects with ``status`` and ``detail``), a few levels deep."""
    if depth > 6:
        return []
    if isinstance(data, dict):
        if "status" in data and "detail" in data:
            return [data]
        return [p for v in data.values() for p in embedded_problems(v, depth + 1)]
    if isinstance(data, list):
        return [p for v in data[:200] for p in embedded_problems(v, depth + 1)]
    return []


SCAN = ProblemScan()
_original_send = httpx.Client.send


def _scanned_send(self: httpx.Client, request: httpx.Request, **kwargs: Any) -> httpx.Response:
    response = _original_send(self, request, **kwargs)
    if not kwargs.get("stream") or "problem+json" in response.headers.get("content-type", ""):
        SCAN.check_response(response)
    return response


def install(basetemp: Path) -> None:
    """Scan every answer of every ``httpx.Client`` from now on; ``basetemp``: pytest's temporary folder."""
    root = next((p for p in (basetemp, *basetemp.parents) if p.name.startswith("pytest-of-")), basetemp)
    SCAN.hide(root, REPO, sys.prefix)
    httpx.Client.send = _scanned_send  # type: ignore[method-assign]
