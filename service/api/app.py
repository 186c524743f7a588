"""The FastAPI application: ``create_app()`` wires settings, the store, the worker backend and the routes."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager, suppress
from typing import Any

from fastapi import FastAPI
from sqlalchemy.engine import Engine
from starlette.concurrency import run_in_threadpool

from ccfg.kg.ontology.stored import OntologyCache
from ccfg.service import problems
from ccfg.service.api import docs, openapi
from ccfg.service.api.edge import EdgeGuard, EdgeSettings, SecurityHeaders
from ccfg.service.api.limits import BodyLimit
from ccfg.service.api.routes import admin, catalog, graph, grasps, health, jobs, ontology, touch_codes, ui
from ccfg.service.engine import service_engine
from ccfg.service.settings import Settings, get_settings
from ccfg.service.workers.backends import make_backend
from ccfg.service.workers.sweep import AnswerLimits, sweep_answers

API_PREFIX = "/v1"
log = logging.getLogger(__name__)


async def _never_fatal(what: str, fn: Callable[..., Any], *args: Any) -> None:
    """``fn(*args)`` in a worker thread (off the event loop); an error is logged, its first line only."""
    try:
        await run_in_threadpool(fn, *args)
    except Exception as exc:  # noqa: BLE001
        log.warning("%s skipped: %s: %s", what, type(exc).__name__, (str(exc).splitlines() or [""])[0][:200])


async def _sweep_answers(engine: Engine, settings: Settings) -> None:
    """Bound the stored grasp answers now and every ``answer_sweep_s`` (:func:`ccfg.service.workers.sweep.
    sweep_answers`) until cancelled; the first pass runs beside the start, not before it."""
    limits = AnswerLimits.of(settings)
    while True:
        await _never_fatal("answer sweep", sweep_answers, engine, settings.home, limits)
        await asyncio.sleep(settings.answer_sweep_every_s)


def create_app(settings: Settings | None = None, edge: EdgeSettings | None = None) -> FastAPI:
    """Build the app on ``settings`` (default: from the environment); the worker starts with the app.

    ``edge``: the HTTP edge's limits (:mod:`ccfg.service.api.edge`, default from the environment).
    """
    settings = settings or get_settings()
    edge = edge or EdgeSettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from ccfg.service.workers.sweep import sweep

        # what a killed process left behind (never fatal: the store may be down at start)
        await _never_fatal("start-up sweep", sweep, app.state.engine, settings.home, edge.orphan_min_age_s,
                           settings.request_timeout_s)
        app.state.worker.start()
        answers = asyncio.create_task(_sweep_answers(app.state.engine, settings))
        try:
            yield
        finally:
            answers.cancel()
            with suppress(asyncio.CancelledError):
                await answers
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
        docs_url=None,
        redoc_url=None,  # served with local assets by ccfg.service.api.docs
    )
    app.state.settings = settings
    app.state.edge = edge
    app.state.engine = service_engine(settings.database_url)
    app.state.ontology = OntologyCache(app.state.engine)
    app.state.worker = make_backend(settings)
    problems.install(app)
    openapi.install(app)
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes)
    app.add_middleware(EdgeGuard, edge=edge)
    app.add_middleware(SecurityHeaders)  # outermost of ours: its headers go on every refusal too
    docs.install(app)
    app.include_router(health.router)
    for router in (ontology.router, catalog.router, graph.router, touch_codes.router, grasps.router, jobs.router,
                   admin.router):
        app.include_router(router, prefix=API_PREFIX)
    app.include_router(ui.router)
    app.mount("/static", ui.static_files(), name="static")
    return app
