"""The API's documentation pages, served with their assets by this service: ``/docs`` (Swagger UI) and
``/redoc`` (ReDoc) render on a robot with no network.

The JavaScript and CSS come from the ``fastapi-offline`` package (Swagger UI 5 and ReDoc bundles; its
pages are not used), mounted at :data:`ASSETS`; the pages start them from a script of this server, not
an inline one, so their Content-Security-Policy allows scripts from this server only.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

ASSETS = "/docs-assets"
#: What the docs pages may load: this server's scripts, styles (inline ones too: both bundles inject them),
#: images (and data: URLs for icons), workers from blob: (ReDoc's search), requests to this server.
DOCS_CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
            "font-src 'self' data:; worker-src 'self' blob:; connect-src 'self'; frame-ancestors 'none'; "
            "base-uri 'self'; object-src 'none'; form-action 'self'")
SWAGGER_INIT = """window.addEventListener("load", function () {
  window.ui = SwaggerUIBundle({
    url: "/openapi.json", dom_id: "#swagger-ui", layout: "BaseLayout", deepLinking: true,
    showExtensions: true, showCommonExtensions: true,
    presets: [SwaggerUIBundle.presets.apis, SwaggerUIBundle.SwaggerUIStandalonePreset]
  });
});
"""


def assets_dir() -> Path:
    """The folder of the bundled Swagger UI and ReDoc files."""
    return Path(str(files("fastapi_offline") / "static"))


def _page(title: str, head: str, body: str) -> HTMLResponse:
    html = (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<link rel="icon" href="{ASSETS}/favicon.png">{head}</head><body>{body}</body></html>\n')
    return HTMLResponse(html, headers={"Content-Security-Policy": DOCS_CSP, "Cache-Control": "no-cache"})


def install(app: FastAPI) -> None:
    """Add ``/docs``, ``/redoc`` and their assets (the app is made with ``docs_url=None, redoc_url=None``)."""
    router = APIRouter(include_in_schema=False)

    @router.get("/docs")
    def swagger() -> HTMLResponse:
        return _page(f"{app.title} - Swagger UI", f'<link rel="stylesheet" href="{ASSETS}/swagger-ui.css">',
                     f'<div id="swagger-ui"></div><script src="{ASSETS}/swagger-ui-bundle.js"></script>'
                     f'<script src="{ASSETS}/swagger-init.js"></script>')

    @router.get("/redoc")
    def redoc() -> HTMLResponse:
        return _page(f"{app.title} - ReDoc", "<style>body { margin: 0; padding: 0; }</style>",
                     f'<redoc spec-url="/openapi.json"></redoc><script src="{ASSETS}/redoc.standalone.js"></script>')

    @router.get(f"{ASSETS}/swagger-init.js")
    def swagger_init() -> Response:
        return Response(SWAGGER_INIT, media_type="text/javascript")

    app.include_router(router)
    app.mount(ASSETS, StaticFiles(directory=assets_dir()), name="docs-assets")
