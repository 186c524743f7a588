"""RFC 9457 problem details for every error the API returns.

Nothing a client sent is echoed at length: every text taken from a request (a key, a file name, a
field's value, a path) goes through :func:`clip` before it enters a ``detail``, and validation errors
list at most :data:`MAX_ERRORS` entries with clipped locations and messages.
"""

from __future__ import annotations

import logging
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy import exc as sa_exc
from starlette.exceptions import HTTPException as StarletteHTTPException

from ccfg.kg.errors import CcfgError
from ccfg.service.types import JsonObject

log = logging.getLogger(__name__)

PROBLEM_JSON = "application/problem+json"
#: Longest piece of client input quoted in a problem document (characters).
CLIP = 120
#: Most validation errors listed in one problem document.
MAX_ERRORS = 20
#: Seconds a client is told to wait when the store does not answer.
STORE_RETRY_AFTER_S = 2
#: Errors meaning the store cannot be reached or used just now (server down or restarting, pool exhausted,
#: a SQLite file locked past its busy timeout): 503, never 500.
STORE_ERRORS: tuple[type[Exception], ...] = (sa_exc.OperationalError, sa_exc.InterfaceError,
                                             sa_exc.DisconnectionError, sa_exc.TimeoutError)


def clip(value: Any, limit: int = CLIP) -> str:
    """``value`` as text, control characters replaced, cut to ``limit`` characters (``…`` and the length after)."""
    text = value if isinstance(value, str) else str(value)
    cut = "".join(c if c.isprintable() else "\ufffd" for c in text[:limit])
    return cut if len(text) <= limit else f"{cut}… ({len(text)} characters)"


def quoted(value: Any, limit: int = CLIP) -> str:
    """``repr``-like quoting of clipped client input: ``'drill/0000'``."""
    return "'" + clip(value, limit).replace("'", "\\'") + "'"


class Problem(Exception):
    """An API error rendered as ``application/problem+json``.

    Args:
        status: HTTP status code.
        detail: human-readable explanation specific to this occurrence.
        type_: a URI reference naming the problem type (relative: ``/problems/<slug>``).
        headers: response headers (e.g. ``Retry-After``, ``WWW-Authenticate``).
        extra: extension members added to the body.
    """

    def __init__(self, status: int, detail: str, type_: str = "about:blank", headers: dict[str, str] | None = None,
                 **extra: Any) -> None:
        super().__init__(detail)
        self.status, self.detail, self.type, self.extra = status, detail, type_, extra
        self.headers = headers or {}


def problem_body(status: int, detail: str, type_: str = "about:blank", instance: str | None = None,
                 **extra: Any) -> JsonObject:
    """The problem document itself (``instance`` clipped: it is the request path)."""
    body: JsonObject = {"type": type_, "title": HTTPStatus(status).phrase, "status": status, "detail": detail}
    if instance:
        body["instance"] = clip(instance, 256)
    body.update(extra)
    return body


def problem_response(status: int, detail: str, type_: str = "about:blank", instance: str | None = None,
                     headers: dict[str, str] | None = None, **extra: Any) -> JSONResponse:
    return JSONResponse(problem_body(status, detail, type_, instance, **extra), status_code=status,
                        media_type=PROBLEM_JSON, headers=headers)


def store_unavailable(exc: BaseException) -> Problem:
    """The 503 for a store that does not answer (the driver's first line is logged, not sent)."""
    reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()
    log.warning("store unavailable: %s: %s", type(exc).__name__, reason[0] if reason else "")
    return Problem(503, "the store is not reachable just now; retry shortly", "/problems/store-unavailable",
                   headers={"Retry-After": str(STORE_RETRY_AFTER_S)}, retry_after_s=STORE_RETRY_AFTER_S)


def validation_errors(errors: Any, prefix: tuple[Any, ...] = ()) -> list[JsonObject]:
    """Pydantic errors as ``[{loc, msg}]``: at most :data:`MAX_ERRORS`, locations and messages clipped."""
    out = []
    for e in list(errors)[:MAX_ERRORS]:
        loc = [x if isinstance(x, int) else clip(x, 64) for x in (*prefix, *e.get("loc", ()))]
        out.append({"loc": loc, "msg": clip(e.get("msg", ""), 200)})
    return out


def install(app: FastAPI) -> None:
    """Register handlers so that every error, ours or the framework's, is a problem document."""

    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem) -> JSONResponse:
        return problem_response(exc.status, exc.detail, exc.type, request.url.path, exc.headers, **exc.extra)

    @app.exception_handler(CcfgError)
    async def _ccfg(request: Request, exc: CcfgError) -> JSONResponse:
        return problem_response(422, clip(exc, 500), "/problems/invalid-input", request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return problem_response(exc.status_code, clip(exc.detail, 500), instance=request.url.path,
                                headers=dict(exc.headers or {}))

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return problem_response(422, "request validation failed", "/problems/validation", request.url.path,
                                errors=validation_errors(exc.errors()))

    for error in STORE_ERRORS:
        @app.exception_handler(error)
        async def _store(request: Request, exc: Exception) -> JSONResponse:
            p = store_unavailable(exc)
            return problem_response(p.status, p.detail, p.type, request.url.path, p.headers, **p.extra)

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:
        # a bug: the traceback goes to the log (Starlette re-raises after this answer), not to the client
        return problem_response(500, "internal error: the request could not be completed (see the server log)",
                                "/problems/internal", request.url.path)
