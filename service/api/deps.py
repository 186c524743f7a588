"""Typed FastAPI dependencies: settings, the store engine, a session per request, the stored ontology,
the worker backend and the admin key check."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Header, Request
from sqlalchemy.engine import Engine
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

from ccfg.kg.ontology import Ontology
from ccfg.kg.ontology.stored import OntologyCache
from ccfg.kg.store.db import session_factory
from ccfg.service.problems import Problem
from ccfg.service.settings import Settings
from ccfg.service.workers.backends import Backend


def get_settings_dep(request: Request) -> Settings:
    """The app's settings (:func:`ccfg.service.api.app.create_app`)."""
    return request.app.state.settings


def get_engine(request: Request) -> Engine:
    """The app's store engine."""
    return request.app.state.engine


EngineDep = Annotated[Engine, Depends(get_engine)]


def get_session(engine: Annotated[Engine, Depends(get_engine)]) -> Iterator[Session]:
    """A read-only session for the request (routes write through their own ``session_scope``).

    Nothing is committed when the request ends: a commit there runs after the answer was sent, and a store
    that died in between would make it fail where no problem document can be sent any more (the client saw
    a reset connection). Closing rolls back, and a dead connection is discarded without an error.
    """
    session = session_factory(engine)()
    try:
        yield session
    finally:
        try:
            session.close()
        except SQLAlchemyError:  # the store went away under the request (its ROLLBACK failed): drop the connection
            try:
                session.invalidate()
            except SQLAlchemyError:
                pass


SettingsDep = Annotated[Settings, Depends(get_settings_dep)]
SessionDep = Annotated[Session, Depends(get_session)]


def get_ontology_cache(request: Request) -> OntologyCache:
    """The app's cache of the stored ontology (for routes that read it in a session of their own)."""
    return request.app.state.ontology


OntologyCacheDep = Annotated[OntologyCache, Depends(get_ontology_cache)]


def get_ontology(ontologies: OntologyCacheDep, session: SessionDep) -> Ontology:
    """The ontology as stored (the packaged file's categories and those made through the API)."""
    return ontologies.get(session)


def get_worker(request: Request) -> Backend:
    """The worker backend (:mod:`ccfg.service.workers.backends`)."""
    return request.app.state.worker


OntologyDep = Annotated[Ontology, Depends(get_ontology)]
WorkerDep = Annotated[Backend, Depends(get_worker)]


def require_admin(
    settings: SettingsDep,
    x_api_key: Annotated[str | None, Header(description="admin API key")] = None,
    authorization: Annotated[str | None, Header(description="Bearer <admin API key>")] = None,
) -> None:
    """Refuse the request unless it carries an admin key (401 without one, 403 with a wrong one)."""
    from ccfg.service.api.security import configured_keys, key_from_headers, key_matches

    given = key_from_headers(x_api_key, authorization)
    challenge = {"WWW-Authenticate": 'Bearer realm="ccfg admin", ApiKey header="X-API-Key"'}
    if given is None:
        raise Problem(401, "admin calls need an API key: X-API-Key: KEY or Authorization: Bearer KEY",
                      "/problems/unauthorized", headers=challenge)
    keys = configured_keys(settings)
    if not keys or not key_matches(given, keys):
        raise Problem(403, "the API key is not valid" + ("" if keys else " (no admin key is configured)"),
                      "/problems/forbidden")


AdminDep = Depends(require_admin)
