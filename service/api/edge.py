"""The HTTP edge, hardened as a production service's: trusted hosts, URL and header limits, security headers.

Settings come from the environment (prefix ``CCFG_``), next to :class:`ccfg.kg.settings.Settings`:

* ``CCFG_ALLOWED_HOSTS`` (comma-separated; default ``localhost, 127.0.0.1, ::1`` and ``testserver``, the
  name test clients send, which no DNS resolves): a request whose ``Host`` is not one of them gets 400
  (a DNS-rebinding page cannot reach the API). ``*`` allows any; ``*.example.org`` a domain's hosts.
  Behind a proxy or in docker-compose, list the names clients use.
* ``CCFG_MAX_URL_BYTES`` (default 8192): a longer path and query string gets 414.
* ``CCFG_MAX_HEADER_BYTES`` (default 32768): larger request headers in all get 431.
* ``CCFG_ORPHAN_MIN_AGE_S`` (default 600): at start, admin-object files no row names and older than this
  are removed (:func:`ccfg.kg.store.edits.sweep_orphan_files`), as are upload arrays no queued job needs.

Every answer carries ``X-Content-Type-Options: nosniff``, ``X-Frame-Options: DENY``,
``Referrer-Policy: no-referrer``, ``Cross-Origin-Resource-Policy: same-origin``, ``Cross-Origin-Opener-Policy:
same-origin`` and a ``Content-Security-Policy``: ``default-src 'none'; frame-ancestors 'none'`` for data
(JSON, meshes, pictures), and for pages one that forbids framing, plug-ins and foreign bases unless the
page set its own (the docs pages do: scripts from this server only). Refusals are problem documents.

``HEAD`` on a ``GET`` route answers as ``GET`` without the body (:func:`head_as_get`). Served by uvicorn
with :func:`server_options` (``ccfg serve``, the tests' servers): no ``server`` banner, and the requests
uvicorn refuses itself (a malformed request line, a request line or headers over its buffer) are answered
by :class:`EdgeH11Protocol` as problem documents with the security headers too (414 for a request line too
long to read, 431 for headers, 400 otherwise).
"""

from __future__ import annotations

import json
from http import HTTPStatus
from typing import Any

import h11
from h11._connection import DEFAULT_MAX_INCOMPLETE_EVENT_SIZE
from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from uvicorn.protocols.http.h11_impl import H11Protocol

from ccfg.service.problems import PROBLEM_JSON, problem_body

DATA_CSP = "default-src 'none'; frame-ancestors 'none'"
PAGE_CSP = "frame-ancestors 'none'; base-uri 'self'; object-src 'none'"
SECURITY_HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-resource-policy", b"same-origin"),
    (b"cross-origin-opener-policy", b"same-origin"),
)


class EdgeSettings(BaseSettings):
    """Limits of the HTTP edge (see the module docstring)."""

    model_config = SettingsConfigDict(env_prefix="CCFG_", extra="ignore")

    allowed_hosts: str = "localhost,127.0.0.1,::1,testserver"
    max_url_bytes: int = Field(default=8192, ge=256)
    max_header_bytes: int = Field(default=32768, ge=1024)
    orphan_min_age_s: float = Field(default=600.0, ge=0)

    def hosts(self) -> list[str]:
        return [h.strip().lower() for h in self.allowed_hosts.split(",") if h.strip()]


def host_allowed(host: str, allowed: list[str]) -> bool:
    """Whether a ``Host`` header value (port stripped, IPv6 brackets removed) is one of ``allowed``."""
    name = host.strip().lower()
    if name.startswith("["):
        name = name[1:].split("]", 1)[0]
    elif name.count(":") == 1:
        name = name.split(":", 1)[0]
    for pattern in allowed:
        if pattern == "*" or name == pattern or (pattern.startswith("*.") and name.endswith(pattern[1:])):
            return True
    return False


def refusal(status: int, detail: str, type_: str, instance: str = "", **extra: Any
            ) -> tuple[list[tuple[bytes, bytes]], bytes]:
    """``(headers, body)`` of a refusal answered below the app: a problem document with the security
    headers, the connection closed."""
    body = json.dumps(problem_body(status, detail, type_, instance or None, **extra)).encode()
    return [(b"content-type", PROBLEM_JSON.encode()), (b"content-length", str(len(body)).encode()),
            (b"connection", b"close"), *SECURITY_HEADERS, (b"content-security-policy", DATA_CSP.encode())], body


async def send_problem(send: Send, scope: Scope, status: int, detail: str, type_: str,
                       **extra: Any) -> None:
    """Answer a refused request from a middleware: a problem document, the connection closed."""
    headers, body = refusal(status, detail, type_, scope.get("path", ""), **extra)
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


async def head_as_get(app: ASGIApp, scope: Scope, receive: Receive, send: Send) -> None:
    """Run ``app``; a ``HEAD`` request runs as ``GET`` and its answer goes without the body (its headers,
    ``content-length`` included, are the ``GET``'s)."""
    if scope.get("method") != "HEAD":
        await app(scope, receive, send)
        return

    async def headers_only(message: Message) -> None:
        if message["type"] == "http.response.body":
            message = {**message, "body": b""}
        await send(message)

    await app({**scope, "method": "GET"}, receive, headers_only)


class EdgeGuard:
    """ASGI middleware refusing untrusted hosts (400), overlong URLs (414) and oversized headers (431)."""

    def __init__(self, app: ASGIApp, edge: EdgeSettings) -> None:
        self.app, self.edge, self.allowed = app, edge, edge.hosts()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = scope.get("headers") or []
        size = sum(len(k) + len(v) + 4 for k, v in headers)
        if size > self.edge.max_header_bytes:
            await send_problem(send, scope, 431, f"the request headers are {size} bytes, more than the limit of "
                                                 f"{self.edge.max_header_bytes}", "/problems/headers-too-large")
            return
        url = len(scope.get("raw_path") or scope.get("path", "").encode()) + len(scope.get("query_string") or b"")
        if url > self.edge.max_url_bytes:
            await send_problem(send, scope, 414, f"the URL is {url} bytes, more than the limit of "
                                                 f"{self.edge.max_url_bytes}", "/problems/uri-too-long")
            return
        hosts = [v.decode("latin-1") for k, v in headers if k == b"host"]
        if "*" not in self.allowed and (len(hosts) != 1 or not host_allowed(hosts[0], self.allowed)):
            await send_problem(send, scope, 400, "the Host header is not one this service answers to (see "
                                                 "CCFG_ALLOWED_HOSTS)", "/problems/untrusted-host")
            return
        await head_as_get(self.app, scope, receive, send)


class SecurityHeaders:
    """ASGI middleware adding the security headers of the module docstring to every answer."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers") or [])
                present = {k.lower() for k, _ in headers}
                headers += [(k, v) for k, v in SECURITY_HEADERS if k not in present]
                if b"content-security-policy" not in present:
                    kind = next((v for k, v in headers if k.lower() == b"content-type"), b"")
                    headers.append((b"content-security-policy",
                                    (PAGE_CSP if kind.startswith(b"text/html") else DATA_CSP).encode()))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, with_headers)


class EdgeH11Protocol(H11Protocol):
    """uvicorn's h11 protocol whose own refusals are problem documents with the security headers.

    uvicorn answers a request h11 cannot parse with a plain-text 400 from ``send_400_response``; this
    one tells from what is left unread why (a first line longer than h11's buffer: 414; headers over it:
    431; anything else: 400) and answers as the app's middlewares do.
    """

    def send_400_response(self, msg: str) -> None:
        status, detail, type_ = self._why()
        headers, body = refusal(status, detail, type_)
        for event in (h11.Response(status_code=status, headers=headers, reason=HTTPStatus(status).phrase.encode()),
                      h11.Data(data=body), h11.EndOfMessage()):
            self.transport.write(self.conn.send(event) or b"")
        self.transport.close()

    def _why(self) -> tuple[int, str, str]:
        data, _ = self.conn.trailing_data
        limit = self.config.h11_max_incomplete_event_size or DEFAULT_MAX_INCOMPLETE_EVENT_SIZE
        if len(data) > limit:
            if b"\n" not in data:
                return 414, f"the request line is more than {limit} bytes", "/problems/uri-too-long"
            return 431, f"the request headers are more than {limit} bytes", "/problems/headers-too-large"
        return 400, "the request is not valid HTTP/1.1 (request line or headers malformed)", "/problems/bad-request"


def server_options(edge: EdgeSettings | None = None) -> dict[str, Any]:
    """The ``uvicorn.Config`` keywords every server of the app is started with: :class:`EdgeH11Protocol`, no
    ``server`` banner, and an h11 buffer that holds a request line and headers within this edge's limits (so
    that the edge's 414 and 431 answer them, not h11)."""
    edge = edge or EdgeSettings()
    return {"http": EdgeH11Protocol, "server_header": False,
            "h11_max_incomplete_event_size": edge.max_url_bytes + edge.max_header_bytes + 1024}
