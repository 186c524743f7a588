"""``GET /health`` (is the service up, what store does it serve) and ``GET /readyz`` (can it answer)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import exc as sa_exc

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.api.deps import EngineDep, SessionDep, SettingsDep, WorkerDep
from ccfg.service.api.openapi import problems
from ccfg.service.api.schemas import ReadyOut
from ccfg.service.problems import PROBLEM_JSON
from ccfg.service.types import JsonObject

router = APIRouter(tags=["health"])

#: ``meta`` key of the catalog fingerprint (``ccfg.kg.catalog.build.FINGERPRINT_META``, not imported: trimesh).
FINGERPRINT_META = "catalog_fingerprint"


@router.get("/health")
def health(session: SessionDep, settings: SettingsDep) -> dict:
    """Status, database backend, schema revision, knowledge-graph version and warnings.

    ``warnings`` names every committed model checkpoint trained on another catalog than the one in the
    store (its fingerprint differs): the service stays up and answers, but says so.
    """
    from ccfg.models.weights import fingerprint_warnings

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
        "worker": settings.worker,
    }


@router.get("/readyz", response_model=ReadyOut, responses=problems(503))
def readyz(request: Request, engine: EngineDep, worker_dep: WorkerDep) -> Any:
    """Ready when the store answers at the newest schema and a worker holds the hand model, the
    touch-code model and the graph; else 503 with every check (``checks``) in the problem document.

    ``checks.store_files`` names the stored objects the workers skipped so far because their files are missing
    or unreadable (it does not make the service unready: every other object is served)."""
    checks: JsonObject = {}
    try:
        with db.session_scope(engine) as s:
            revision = s.connection().exec_driver_sql("SELECT version_num FROM alembic_version").scalar()
            checks["store"] = {"ok": revision == db.head_revision(), "schema_revision": revision,
                               "kg_version": store.current_version(s)}
    except (sa_exc.SQLAlchemyError, db.DatabaseError) as exc:
        checks["store"] = {"ok": False, "error": str(exc).splitlines()[0]}
    worker = worker_dep.status()
    ready = [w for w in worker.get("workers", []) if w.get("synthesis") and w.get("touch_code_model")]
    reasons = sorted({w.get("touch_code_model_reason") or w.get("synthesis_error") or "" for w in worker["workers"]}
                     - {""})
    checks["worker"] = worker | {"ok": bool(ready)}
    checks["store_files"] = store_files_check(worker.get("workers", []))
    if checks["store"]["ok"] and ready:
        return {"status": "ready", "checks": checks}
    why = []
    if not checks["store"]["ok"]:
        why.append("the store is not reachable at the newest schema")
    if not worker.get("workers"):
        why.append("no worker has started" + (" (start one: ccfg worker)" if worker["backend"] == "celery" else ""))
    elif not ready:
        why.append("model not ready: " + ("; ".join(reasons) or "loading"))
    body = {"type": "/problems/not-ready", "title": "Service Unavailable", "status": 503, "detail": "; ".join(why),
            "instance": request.url.path, "checks": checks}
    return JSONResponse(body, status_code=503, media_type=PROBLEM_JSON)


def store_files_check(workers: list[JsonObject]) -> JsonObject:
    """The stored objects the workers skipped (their files missing or unreadable), as they met them: no file
    is read here, so ``/readyz`` stays cheap; ``ok`` is false while any is skipped."""
    skipped: dict[str, str] = {}
    for w in workers:
        skipped.update(w.get("skipped_objects") or {})
    return {"ok": not skipped, "skipped": dict(sorted(skipped.items())),
            "detail": (f"{len(skipped)} stored object(s) skipped: their files are missing or unreadable; "
                       "every other object is served") if skipped else "no stored object skipped so far"}
