"""The FastAPI application: ``create_app()`` wires settings, the store, the worker backend and the routes."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from ccfg.kg.ontology.stored import OntologyCache
from ccfg.kg.settings import Settings, get_settings
from ccfg.kg.store.db import make_engine
from ccfg.service import openapi, problems
from ccfg.service.limits import BodyLimit
from ccfg.service.routes import admin, catalog, graph, grasps, health, jobs, ontology, touch_codes, ui
from ccfg.service.worker import make_backend

API_PREFIX = "/v1"


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app on ``settings`` (default: from the environment); the worker starts with the app."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.worker.start()
        try:
            yield
        finally:
            app.state.worker.stop()
            app.state.engine.dispose()

    app = FastAPI(
        title="ccfg",
        version="0.1.0",
        summary="Cross-category functional grasp transfer: touch codes and Shadow-hand grasps.",
        description=(
            "All lengths in metres, in the object frame; quaternions are (w, x, y, z); joint angles in radians by "
            "name. Errors are RFC 9457 problem documents (application/problem+json). Admin routes need an API key "
            "(X-API-Key or Authorization: Bearer)."
        ),
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.engine = make_engine(settings.database_url)
    app.state.ontology = OntologyCache(app.state.engine)
    app.state.worker = make_backend(settings)
    problems.install(app)
    openapi.install(app)
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes)
    app.include_router(health.router)
    for router in (ontology.router, catalog.router, graph.router, touch_codes.router, grasps.router, jobs.router,
                   admin.router):
        app.include_router(router, prefix=API_PREFIX)
    app.include_router(ui.router)
    app.mount("/static", ui.static_files(), name="static")
    return app
