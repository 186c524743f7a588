"""The one settings object of ccfg (environment variables prefixed ``CCFG_``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Runtime configuration.

    Attributes:
        home: runtime data (meshes, caches, the SQLite file); ``CCFG_HOME``, default ``./var``.
        database_url: SQLAlchemy URL; ``CCFG_DATABASE_URL``, default SQLite under ``home``.
        admin_keys: API keys of the admin endpoints, comma-separated (``CCFG_ADMIN_KEYS``); the key that
            ``ccfg up`` keeps in ``home/admin_key`` is accepted too. No built-in default: without any key
            every admin call is refused.
        worker: where models run: ``inprocess`` (a worker thread of the API process) or ``celery``
            (``ccfg worker`` processes fed through Redis); ``CCFG_WORKER``.
        redis_url: broker and result backend of the Celery backend; ``CCFG_REDIS_URL``.
        queue_name: the Celery queue (and the prefix of the workers' heartbeat keys in Redis).
        warm_up: load the models when a worker starts (else at its first task).
        batching: let the in-process worker take several queued grasp requests at once and run their
            syntheses, of different objects, as one optimiser batch (each request gets the grasps it
            would get alone); off: one request after another (see ``ccfg.service.workers.backends``).
        batch_max: requests per batch pass.
        batch_wait_ms: how long the worker waits for more requests to join a batch.
        queue_size: requests waiting for the worker beyond which the API answers 503 with Retry-After.
        request_timeout_s: how long a request waits for its answer before 504 (the work goes on; use
            ``/v1/jobs`` for long work).
        visibility_timeout_s: Celery (Redis) visibility timeout: a job a killed worker held is
            redelivered after this long.
        max_upload_bytes: largest upload (413 beyond).
        max_faces: most faces of an uploaded mesh (413 beyond).
        max_points: most points of an uploaded point cloud (413 beyond).
        max_candidates: most grasp candidates per object and request.
        synthesis_steps: optimiser steps ``[stage1, stage2]`` for the API's grasps (default: the
            optimiser's own); small values make tests fast.
    """

    model_config = SettingsConfigDict(env_prefix="CCFG_", extra="ignore")

    home: Path = Path("./var")
    database_url: str = ""
    admin_keys: str = Field(default="", repr=False)
    worker: Literal["inprocess", "celery"] = "inprocess"
    redis_url: str = "redis://127.0.0.1:6379/0"
    queue_name: str = "ccfg"
    warm_up: bool = True
    batching: bool = True
    batch_max: int = Field(default=8, ge=1, le=64)
    batch_wait_ms: int = Field(default=10, ge=0, le=1000)
    queue_size: int = Field(default=32, ge=1)
    request_timeout_s: float = Field(default=120.0, gt=0)
    visibility_timeout_s: int = Field(default=300, ge=10)
    max_upload_bytes: int = Field(default=32 * 1024 * 1024, ge=1024)
    max_faces: int = Field(default=400_000, ge=1)
    max_points: int = Field(default=100_000, ge=1)
    max_candidates: int = Field(default=16, ge=1, le=64)
    synthesis_steps: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _default_database(self) -> Settings:
        if not self.database_url:
            self.database_url = f"sqlite:///{(self.home / 'ccfg.sqlite').resolve()}"
        return self

    @property
    def admin_key_file(self) -> Path:
        """Where ``ccfg up`` keeps the generated admin key (mode 0600)."""
        return self.home / "admin_key"


@lru_cache
def get_settings() -> Settings:
    """Settings read once from the environment (call ``get_settings.cache_clear()`` to re-read)."""
    return Settings()
