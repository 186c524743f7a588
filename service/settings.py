"""The service's settings: the knowledge graph's (:class:`ccfg.kg.settings.Settings`: home, database, mesh
size) and the worker, queue, Redis and HTTP ones, one object (environment variables prefixed ``CCFG_``)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from ccfg.kg import settings as kg_settings


class Settings(kg_settings.Settings):
    """Runtime configuration of the service (every field of the knowledge graph's, and these).

    Attributes:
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
        max_points: most points of an uploaded point cloud (413 beyond).
        max_candidates: most grasp candidates per object and request.
        synthesis_steps: optimiser steps ``[stage1, stage2]`` for the API's grasps (default: the
            optimiser's own); small values make tests fast.
        answer_ttl_s: how long a stored grasp answer (``GET /v1/grasps/{id}``, its scene and picture) is kept
            (``CCFG_ANSWER_TTL_S``, default a day); after it, the answer is 410 Gone.
        answer_max_mb: most megabytes (10^6 bytes) of stored grasp answers in all, counted as their JSON text
            and their mesh under ``answers/`` (``CCFG_ANSWER_MAX_MB``); beyond it the oldest go first (410 too).
        answer_sweep_s: seconds between two sweeps of expired and over-cap answers in the API process
            (default ``min(answer_ttl_s / 10, 60)``: the store may hold the cap plus what is written between
            two sweeps, so a short interval keeps that small; a sweep with nothing to do is one index read).
        answer_tombstone_s: how long the server remembers an expired answer's id (so that it is 410, not
            404), counted from its expiry; after it, or beyond ``answer_tombstones_max`` of them (oldest
            first), the id is unknown (404). A tombstone is about 200 bytes.
        answer_tombstones_max: most remembered expired answers.
    """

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
    max_points: int = Field(default=100_000, ge=1)
    max_candidates: int = Field(default=16, ge=1, le=64)
    synthesis_steps: tuple[int, int] | None = None
    answer_ttl_s: float = Field(default=86_400.0, gt=0)
    answer_max_mb: float = Field(default=512.0, gt=0)
    answer_sweep_s: float | None = Field(default=None, gt=0)
    answer_tombstone_s: float = Field(default=7 * 86_400.0, ge=0)
    answer_tombstones_max: int = Field(default=100_000, ge=0)

    @property
    def answer_sweep_every_s(self) -> float:
        """Seconds between two answer sweeps: ``answer_sweep_s``, else ``min(answer_ttl_s / 10, 60)``."""
        return self.answer_sweep_s or min(self.answer_ttl_s / 10, 60.0)

    @property
    def admin_key_file(self) -> Path:
        """Where ``ccfg up`` keeps the generated admin key (mode 0600)."""
        return self.home / "admin_key"


def get_settings() -> Settings:
    """The settings as the environment says now (read each call: the service reads them once per process or
    command, and a test that changes the environment needs no cache cleared)."""
    return Settings()
