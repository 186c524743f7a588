"""``GET /health``: is the service up, and what store does it serve."""

from __future__ import annotations

from fastapi import APIRouter

from ccfg.kg import store
from ccfg.kg.catalog.build import FINGERPRINT_META
from ccfg.kg.store import db
from ccfg.models.weights import fingerprint_warnings
from ccfg.service.deps import SessionDep, SettingsDep

router = APIRouter(tags=["health"])


@router.get("/health")
def health(session: SessionDep, settings: SettingsDep) -> dict:
    """Status, database backend, schema revision, knowledge-graph version and warnings.

    ``warnings`` names every committed model checkpoint trained on another catalog than the one in the
    store (its fingerprint differs): the service stays up and answers, but says so.
    """
    url = db.database_url(settings.database_url)
    fingerprint = (store.get_meta(session, FINGERPRINT_META) or {}).get("sha256")
    revision = session.connection().exec_driver_sql("SELECT version_num FROM alembic_version").scalar()
    return {
        "status": "ok",
        "database": url.get_backend_name(),
        "schema_revision": revision,
        "schema_is_head": revision == db.head_revision(),
        "kg_version": store.current_version(session),
        "catalog_fingerprint": fingerprint,
        "warnings": fingerprint_warnings(fingerprint),
    }
