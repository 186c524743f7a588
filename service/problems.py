"""RFC 9457 problem details for every error the API returns.

Nothing a client sent is echoed at length: every text taken from a request (a key, a file name, a
field's value, a path) goes through :func:`clip` before it enters a ``detail``, and validation errors
list at most :data:`MAX_ERRORS` entries with clipped locations and messages.

Nothing of the server shows either: :func:`problem_body` passes every text through :func:`scrub`, which
names the server's folders (``CCFG_HOME``, the code, the Python environment; :func:`hide_path`) by what
they are (``$CCFG_HOME/catalog/...``) and turns a validator's dump ("3 validation errors for Grasp ...
errors.pydantic.dev ...") into one line of fields and reasons. This is defence in depth: errors are meant
to be worded where they arise.
"""

from __future__ import annotations

import logging
import re
import sys
from http import HTTPStatus
from pathlib import Path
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


#: Server folders never named in an answer: absolute path -> the name shown instead (:func:`hide_path`).
_HIDDEN: dict[str, str] = {}
_PYDANTIC_HEAD = re.compile(r"\b(\d+) validation errors? for [\w.\[\], ]+")
_PYDANTIC_URL = re.compile(r"\s*For further information visit \S*")
_PYDANTIC_META = re.compile(r"\s*\[type=[^\]]*\]")


def hide_path(path: str | Path, name: str) -> None:
    """Name the server folder ``path`` (as given and resolved) ``name`` in every problem document."""
    for form in {str(Path(path)), str(Path(path).resolve())}:
        if len(form) > 1 and Path(form).is_absolute():
            _HIDDEN[form.rstrip("/")] = name


def _validator_dump(text: str) -> str:
    """A pydantic ``ValidationError`` text as one line: ``N invalid value(s): loc (reason); ...``."""
    items: list[str] = []
    for line in text.splitlines():
        if not line.strip() or _PYDANTIC_URL.fullmatch(line):
            continue
        line = _PYDANTIC_META.sub("", line)
        head = _PYDANTIC_HEAD.search(line)
        if head:
            n = int(head[1])
            items.append(line[:head.start()] + f"{n} invalid value{'s' if n != 1 else ''}:")
        elif line.startswith("  ") and items and not items[-1].endswith(")"):
            items[-1] += f" ({line.strip()})"
        else:
            items.append(line.strip())
    return " ".join(items[:1]) + (" " + "; ".join(items[1:]) if len(items) > 1 else "")


def scrub(text: str) -> str:
    """``text`` without server paths (see :func:`hide_path`) or a validator's dump (see the module docstring)."""
    for path in sorted(_HIDDEN, key=len, reverse=True):
        if path in text:  # the folder itself or a path under it, not /tmp/homely beside /tmp/home
            name = _HIDDEN[path]
            text = re.sub(re.escape(path) + r"(?![\w-]|\.\w)", lambda _: name, text)  # noqa: B023 - used at once
    if "pydantic.dev" in text or _PYDANTIC_HEAD.search(text):
        text = _validator_dump(text)
    return text


def _scrubbed(value: Any) -> Any:
    """``value`` with :func:`scrub` applied to every text in it (lists and objects included)."""
    if isinstance(value, str):
        return scrub(value)
    if isinstance(value, dict):
        return {k: _scrubbed(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_scrubbed(v) for v in value]
    return value


hide_path(Path(__file__).resolve().parents[1], "<ccfg>")
hide_path(sys.prefix, "<python>")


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
    """The problem document itself (``instance`` clipped: it is the request path; every text scrubbed)."""
    body: JsonObject = {"type": type_, "title": HTTPStatus(status).phrase, "status": status, "detail": scrub(detail)}
    if instance:
        body["instance"] = clip(instance, 256)
    body.update(_scrubbed(extra))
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
    """Register handlers so that every error, ours or the framework's, is a problem document (and hide the
    app's ``CCFG_HOME`` in them)."""
    home = getattr(getattr(app.state, "settings", None), "home", None)
    if home is not None:
        hide_path(home, "$CCFG_HOME")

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
