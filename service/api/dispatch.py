"""How a route reads a body it parses itself and hands work to the worker backend."""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any, TypeVar, cast

from fastapi import Request
from pydantic import BaseModel
from starlette.datastructures import FormData, UploadFile
from starlette.requests import ClientDisconnect

from ccfg.service.api.schemas import parse
from ccfg.service.problems import STORE_ERRORS, Problem, clip, quoted, store_unavailable
from ccfg.service.settings import Settings
from ccfg.service.types import JsonObject
from ccfg.service.workers.backends import Backend, QueueFull, Unavailable
from ccfg.service.workers.errors import TaskError

M = TypeVar("M", bound=BaseModel)
#: Form fields a route reads itself, beside its options model's (:func:`form_model`).
FORM_EXTRA = frozenset({"category", "labels", "units", "format", "kind", "objects"})
JSON_TYPES = ("application/json",)
FORM_TYPES = ("multipart/form-data",)


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def loads(raw: bytes | str) -> Any:
    """Strict JSON: no ``NaN`` or ``Infinity`` (Python's reader takes them, JSON has none); 400 when unreadable,
    too deeply nested included."""
    try:
        return json.loads(raw, parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError is a ValueError
        raise Problem(400, f"the body is not valid JSON: {clip(exc, 200)}", "/problems/bad-json") from None
    except RecursionError:
        raise Problem(400, "the body is not valid JSON: nested too deeply", "/problems/bad-json") from None


async def read_body(request: Request, form: bool = True) -> tuple[str, Any]:
    """``("json", data)`` or ``("form", FormData)``; 415 for other content types, 400 for unreadable JSON."""
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media in JSON_TYPES or media.endswith("+json"):
        try:
            return "json", loads(await request.body())
        except ClientDisconnect:  # a body that broke off (uvicorn answered it already): nothing to log
            raise Problem(400, "the request body ended early", "/problems/bad-request") from None
    if form and media in FORM_TYPES:
        try:
            return "form", await request.form(max_files=64, max_fields=256)
        except Problem:
            raise
        except Exception as exc:  # noqa: BLE001 - multipart parser errors
            reason = clip(str(exc).strip(), 200)
            raise Problem(400, "the multipart body cannot be read" + (f": {reason}" if reason else " (malformed)"),
                          "/problems/bad-form") from None
    accepted = "application/json" + (" or multipart/form-data" if form else "")
    raise Problem(415, f"content type {quoted(media) if media else '(none)'} is not accepted here: send {accepted}",
                  "/problems/unsupported-media-type")


def form_text(data: FormData, name: str, default: str | None = None) -> str | None:
    """A text field of a form (400 when it is a file)."""
    value = data.get(name)
    if value is None:
        return default
    if not isinstance(value, str):
        raise Problem(400, f"form field {name!r} must be text, not a file", "/problems/bad-form")
    return value


def refuse_unknown(data: FormData, known: Iterable[str]) -> None:
    """422 for form fields a route does not read, as for a JSON body's unknown members (the document says
    ``additionalProperties: false``)."""
    unknown = sorted(set(data.keys()) - set(known))
    if unknown:
        raise Problem(422, f"unknown form field(s): {', '.join(quoted(k) for k in unknown[:10])}",
                      "/problems/validation")


def form_model(data: FormData, model: type[M]) -> M:
    """``model`` validated from the form's text fields (a 422 like a JSON body's: unknown fields included)."""
    refuse_unknown(data, {*model.model_fields, *FORM_EXTRA, "mesh", "meshes"})
    values = {name: form_text(data, name) for name in model.model_fields}
    values = {k: v for k, v in values.items() if v not in (None, "")}
    return cast(M, parse(model, values))


def form_schema(model: type[BaseModel]) -> JsonObject:
    """The JSON schema of ``model``'s fields as multipart text fields (for ``openapi_extra``)."""
    props = model.model_json_schema()["properties"]
    out: JsonObject = {}
    for name, prop in props.items():
        prop = dict(prop)
        if "anyOf" in prop:  # "X or null": a form field that is left out
            kinds = [p for p in prop.pop("anyOf") if p.get("type") != "null"]
            prop |= kinds[0] if len(kinds) == 1 else {"anyOf": kinds}
            prop.pop("default", None)
        prop.pop("title", None)
        out[name] = prop
    return out


def form_files(data: FormData, name: str) -> list[UploadFile]:
    """The files of a (repeatable) form field."""
    return [v for v in data.getlist(name) if not isinstance(v, str)]


def form_json(data: FormData, name: str) -> Any:
    """A form field holding JSON text (``None`` when absent)."""
    text = form_text(data, name)
    if not text:
        return None
    try:
        return json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:
        raise Problem(422, f"form field {name!r} must hold JSON: {clip(exc, 200)}", "/problems/validation") \
            from None


async def call_worker(worker: Backend, settings: Settings, task: str, payload: JsonObject) -> JsonObject:
    """Run ``task`` on the worker backend: its answer, or the problem it (or the queue, or the clock) gives."""
    try:
        return await worker.call(task, payload, settings.request_timeout_s)
    except QueueFull as exc:
        raise Problem(503, str(exc), "/problems/queue-full", headers={"Retry-After": str(exc.retry_after)},
                      retry_after_s=exc.retry_after) from None
    except Unavailable as exc:
        raise Problem(503, exc.detail, exc.type, headers={"Retry-After": str(exc.retry_after)},
                      retry_after_s=exc.retry_after) from None
    except TimeoutError:
        raise Problem(504, f"no answer within {settings.request_timeout_s:g} s; the work goes on: submit long work "
                           "as a job (POST /v1/jobs)", "/problems/timeout") from None
    except TaskError as exc:
        headers = {"Retry-After": str(exc.extra["retry_after_s"])} if "retry_after_s" in exc.extra else None
        raise Problem(exc.status, exc.detail, exc.type, headers=headers, **exc.extra) from None
    except STORE_ERRORS as exc:  # the Celery backend's Redis or the store went away under the call
        raise store_unavailable(exc) from None
