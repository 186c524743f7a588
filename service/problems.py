"""RFC 9457 problem details for every error the API returns."""

from __future__ import annotations

from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from ccfg.kg.errors import CcfgError

PROBLEM_JSON = "application/problem+json"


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


def problem_response(status: int, detail: str, type_: str = "about:blank", instance: str | None = None,
                     headers: dict[str, str] | None = None, **extra: Any) -> JSONResponse:
    body = {"type": type_, "title": HTTPStatus(status).phrase, "status": status, "detail": detail}
    if instance:
        body["instance"] = instance
    body.update(extra)
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON, headers=headers)


def install(app: FastAPI) -> None:
    """Register handlers so that every error, ours or the framework's, is a problem document."""

    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem) -> JSONResponse:
        return problem_response(exc.status, exc.detail, exc.type, request.url.path, exc.headers, **exc.extra)

    @app.exception_handler(CcfgError)
    async def _ccfg(request: Request, exc: CcfgError) -> JSONResponse:
        return problem_response(422, str(exc), "/problems/invalid-input", request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return problem_response(exc.status_code, str(exc.detail), instance=request.url.path,
                                headers=dict(exc.headers or {}))

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", "")} for e in exc.errors()]
        return problem_response(422, "request validation failed", "/problems/validation", request.url.path,
                                errors=errors)
