"""What the OpenAPI document says about errors and binary answers, in one place.

Every route lists its error answers through :func:`problems` (RFC 9457 problem documents, media type
``application/problem+json``, schema :class:`ProblemDetail`) and its binary answers through
:func:`binary`, so the document is complete without repeating the same dictionaries in each route.
"""

from __future__ import annotations

from http import HTTPStatus

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel, ConfigDict, Field

from ccfg.service.problems import PROBLEM_JSON
from ccfg.service.types import JsonObject


class ProblemDetail(BaseModel):
    """An RFC 9457 problem document; extension members (``errors``, ``retry_after_s`` ...) may follow."""

    model_config = ConfigDict(extra="allow")

    type: str = Field("about:blank", description="a URI reference naming the problem type, e.g. /problems/not-found")
    title: str = Field(description="the HTTP status phrase")
    status: int = Field(description="the HTTP status code")
    detail: str = Field(description="what went wrong in this occurrence")
    instance: str | None = Field(None, description="the request path")


PROBLEM_REF = "#/components/schemas/ProblemDetail"

#: What each error status means across the API (the route-specific text goes in ``detail``).
MEANINGS = {
    400: "the request cannot be read (a malformed upload or JSON body, or a Host header this service does not "
         "answer to)",
    401: "no admin API key given (X-API-Key or Authorization: Bearer)",
    403: "the admin API key is not valid",
    404: "no such resource",
    406: "none of the accepted media types can be produced",
    409: "conflicts with what is stored (duplicate object, link or category; a stored object whose files are "
         "missing)",
    410: "the grasp answer expired (its time to live or the total cap on stored answers; see expired_at)",
    413: "upload too large: bytes, faces or points over the configured limits",
    414: "the URL is longer than the configured limit",
    415: "unsupported content type or mesh format",
    422: "the input is well formed but not valid (validation errors, bad labels, implausible size)",
    431: "the request headers are larger than the configured limit",
    503: "not ready (model not loaded, store, queue or workers unreachable) or the queue is full (see "
         "Retry-After)",
    504: "the answer took longer than the request time-out; submit long work as a job",
}


def problems(*codes: int) -> dict[int | str, JsonObject]:
    """OpenAPI ``responses`` entries for the error ``codes``, each a problem document."""
    out: dict[int | str, JsonObject] = {}
    for code in codes:
        entry: JsonObject = {
            "description": f"{HTTPStatus(code).phrase}: {MEANINGS.get(code, '')}".rstrip(": "),
            "content": {PROBLEM_JSON: {"schema": {"$ref": PROBLEM_REF}}},
        }
        if code == 503:
            entry["headers"] = {"Retry-After": {"description": "seconds to wait before retrying (full queue, store "
                                                              "or workers unreachable)",
                                                "schema": {"type": "integer"}}}
        if code == 401:
            entry["headers"] = {"WWW-Authenticate": {"description": "the schemes accepted",
                                                     "schema": {"type": "string"}}}
        out[code] = entry
    return out


def binary(media_types: dict[str, str], description: str) -> dict[int | str, JsonObject]:
    """An OpenAPI ``200`` entry for a binary answer in one of ``media_types`` (media type -> what it is)."""
    return {200: {"description": description + " (" + "; ".join(f"{m}: {w}" for m, w in media_types.items()) + ")",
                  "content": {m: {"schema": {"type": "string", "format": "binary"}} for m in media_types}}}


def merge(*parts: dict[int | str, JsonObject]) -> dict[int | str, JsonObject]:
    """Several ``responses`` dictionaries in one."""
    out: dict[int | str, JsonObject] = {}
    for p in parts:
        out.update(p)
    return out


#: Request-body models named in ``openapi_extra`` (see :func:`body`): registered as components at build time.
REQUEST_MODELS: dict[str, type[BaseModel]] = {}


def _ref(name: str) -> dict[str, str]:
    return {"$ref": f"#/components/schemas/{name}"}


def _non_empty(prop: JsonObject) -> JsonObject:
    """A form field's schema when it must be given: the server reads an empty text field (or no value of a
    repeated one) as left out, so a required one is non-empty."""
    prop = dict(prop)
    if prop.get("type") == "array":
        prop["minItems"] = max(1, prop.get("minItems", 0))
        prop["items"] = _non_empty(prop.get("items", {}))
    elif prop.get("type") == "string" and prop.get("format") != "binary" and "enum" not in prop:
        prop["minLength"] = max(1, prop.get("minLength", 0))
    return prop


def form_body(form: JsonObject, required: tuple[str, ...] = (), one_of: tuple[str, ...] = ()) -> JsonObject:
    """The JSON schema of a multipart form: the fields of ``form`` and no other (the server refuses unknown
    fields), the ``required`` ones non-empty, and at least one of ``one_of`` (each then non-empty)."""
    props = {name: _non_empty(prop) if name in required else prop for name, prop in form.items()}
    schema: JsonObject = {"type": "object", "properties": props, "required": list(required),
                          "additionalProperties": False}
    if one_of:
        schema["anyOf"] = [{"required": [name], "properties": {name: _non_empty(form[name])}} for name in one_of]
    return schema


def body(json_model: type[BaseModel] | None = None, form: JsonObject | None = None,
         required_form: tuple[str, ...] = (), one_of_form: tuple[str, ...] = ()) -> JsonObject:
    """``openapi_extra`` of a route that reads its body itself: a JSON model and/or multipart form fields.

    ``form`` maps field name -> JSON schema (``{"type": "string", "format": "binary"}`` for a file); see
    :func:`form_body` for ``required_form`` and ``one_of_form``.
    """
    content: JsonObject = {}
    if json_model is not None:
        REQUEST_MODELS[json_model.__name__] = json_model
        content["application/json"] = {"schema": _ref(json_model.__name__)}
    if form is not None:
        content["multipart/form-data"] = {"schema": form_body(form, required_form, one_of_form)}
    return {"requestBody": {"required": True, "content": content}}


def json_answer(name: str, description: str, status: int = 200) -> dict[int | str, JsonObject]:
    """A ``responses`` entry whose JSON schema is the component ``name`` (registered lazily)."""
    return {status: {"description": description, "content": {"application/json": {"schema": _ref(name)}}}}


def _register(schemas: JsonObject, models: list[type[BaseModel]]) -> None:
    for model in models:
        schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
        schemas.update(schema.pop("$defs", {}))
        schemas[model.__name__] = schema


#: Answers any request may get from the HTTP edge (:mod:`ccfg.service.api.edge`), before a route sees it.
EDGE_CODES = (400, 414, 431)


def _limit_candidates(doc: JsonObject, max_candidates: int) -> None:
    """Every ``k`` (grasp candidates) in a request schema gets the server's ``maximum``."""
    bodies = [media.get("schema", {}) for path in doc.get("paths", {}).values() for op in path.values()
              for media in op.get("requestBody", {}).get("content", {}).values()]
    for schema in [*doc["components"]["schemas"].values(), *bodies]:
        k = schema.get("properties", {}).get("k")
        if isinstance(k, dict) and k.get("type") == "integer":
            k["maximum"] = max_candidates


def install(app: FastAPI) -> None:
    """Make ``app.openapi()`` name :class:`ProblemDetail` and give every error as a problem document.

    FastAPI documents request-validation errors as its own ``HTTPValidationError`` JSON; this API
    answers them (``ccfg.service.problems``) as ``application/problem+json`` with an ``errors`` list, so
    the document says that instead. Every operation also lists the edge's refusals (:data:`EDGE_CODES`),
    those reading the store its 503, those with a body 413, and ``k`` carries the server's
    ``max_candidates`` as its maximum.
    """

    def openapi() -> JsonObject:
        if app.openapi_schema:
            return app.openapi_schema
        doc = get_openapi(title=app.title, version=app.version, summary=app.summary, description=app.description,
                          routes=app.routes, tags=app.openapi_tags)
        schemas = doc.setdefault("components", {}).setdefault("schemas", {})
        from ccfg.service.api.grasp_schema import MODELS  # imports torch: only when the document is built

        _register(schemas, [ProblemDetail, *REQUEST_MODELS.values(), *MODELS])
        schemas.pop("HTTPValidationError", None)
        schemas.pop("ValidationError", None)
        edge = problems(*EDGE_CODES, 413, 503)
        for name, path in doc.get("paths", {}).items():
            for op in path.values():
                responses = op.get("responses", {})
                if "422" in responses:
                    responses["422"] = {"description": f"Unprocessable Content: {MEANINGS[422]}",
                                        "content": {PROBLEM_JSON: {"schema": {"$ref": PROBLEM_REF}}}}
                codes = [*EDGE_CODES, *((413,) if "requestBody" in op else ()),
                         *((503,) if name.startswith("/v1/") or name == "/health" else ())]
                for code in codes:
                    responses.setdefault(str(code), edge[code])
        settings = getattr(app.state, "settings", None)
        if settings is not None:
            _limit_candidates(doc, settings.max_candidates)
        app.openapi_schema = doc
        return doc

    app.openapi = openapi  # type: ignore[method-assign]
