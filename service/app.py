"""The FastAPI application: ``create_app()`` wires settings, the store and the routes."""

from __future__ import annotations

from fastapi import FastAPI

from ccfg.kg.settings import Settings, get_settings
from ccfg.kg.store.db import make_engine
from ccfg.service import problems
from ccfg.service.routes import catalog, health, ontology

API_PREFIX = "/v1"


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app on ``settings`` (default: from the environment)."""
    settings = settings or get_settings()
    app = FastAPI(
        title="ccfg",
        version="0.1.0",
        summary="Cross-category functional grasp transfer: touch codes and Shadow-hand grasps.",
        description=(
            "All lengths in metres, in the object frame; quaternions are (w, x, y, z); joint angles in radians by name."
        ),
    )
    app.state.settings = settings
    app.state.engine = make_engine(settings.database_url)
    problems.install(app)
    app.include_router(health.router)
    app.include_router(ontology.router, prefix=API_PREFIX)
    app.include_router(catalog.router, prefix=API_PREFIX)
    return app
