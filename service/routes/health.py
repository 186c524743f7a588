"""``GET /health``: is the service up, and what store does it serve."""

from __future__ import annotations

from fastapi import APIRouter

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.deps import SessionDep, SettingsDep

router = APIRouter(tags=["health"])


@router.get("/health")
def health(session: SessionDep, settings: SettingsDep) -> dict:
    """Status, database backend, schema revision and knowledge-graph version."""
    url = db.database_url(settings.database_url)
    revision = session.connection().exec_driver_sql("SELECT version_num FROM alembic_version").scalar()
    return {
        "status": "ok",
        "database": url.get_backend_name(),
        "schema_revision": revision,
        "schema_is_head": revision == db.head_revision(),
        "kg_version": store.current_version(session),
    }
