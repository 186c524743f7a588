"""The Celery backend: the app, its one task, and what ``ccfg worker`` runs.

Settings that make a killed worker's work come back soon: late acks (a task is acknowledged after it
ran), ``task_reject_on_worker_lost``, prefetch 1 (a worker holds one task at a time) and a Redis
visibility timeout of ``visibility_timeout_s`` (default 5 minutes; Redis's default is an hour), after
which an unacknowledged task is delivered again. Workers use the solo pool (one task at a time in the
process that holds the models) and publish a heartbeat with their readiness under
``<queue>:worker:<hostname>`` (expires after :data:`HEARTBEAT_TTL_S`).
"""

from __future__ import annotations

import json
import logging
import socket
import threading
from typing import TYPE_CHECKING

from celery import Celery

from ccfg.service.settings import Settings
from ccfg.service.types import JsonObject

if TYPE_CHECKING:
    from ccfg.service.workers.tasks import WorkerContext

log = logging.getLogger(__name__)

RUN_TASK = "ccfg.run"
HEARTBEAT_S, HEARTBEAT_TTL_S = 5.0, 20

_ctx: WorkerContext | None = None
_ctx_lock = threading.Lock()


def heartbeat_key(settings: Settings, hostname: str) -> str:
    return f"{settings.queue_name}:worker:{hostname}"


def heartbeat_pattern(settings: Settings) -> str:
    return f"{settings.queue_name}:worker:*"


def context(settings: Settings) -> WorkerContext:
    """This process's :class:`~ccfg.service.workers.tasks.WorkerContext` (made and warmed once)."""
    global _ctx
    with _ctx_lock:
        if _ctx is None:
            from ccfg.service.workers.tasks import WorkerContext as Context

            ctx = Context(settings)
            ctx.warm()
            _ctx = ctx
        return _ctx


def make_celery(settings: Settings) -> Celery:
    """The Celery app on ``settings.redis_url`` with the ``ccfg.run`` task."""
    app = Celery("ccfg", broker=settings.redis_url, backend=settings.redis_url, set_as_current=False)
    transport = {"visibility_timeout": settings.visibility_timeout_s}
    app.conf.update(
        task_acks_late=True, task_reject_on_worker_lost=True, worker_prefetch_multiplier=1,
        broker_transport_options=transport, result_backend_transport_options=transport,
        task_serializer="json", result_serializer="json", accept_content=["json"], result_expires=3600,
        task_default_queue=settings.queue_name, worker_hijack_root_logger=False,
        broker_connection_retry_on_startup=True, worker_send_task_events=False, task_track_started=False,
    )

    @app.task(name=RUN_TASK)
    def run(task: str, payload: JsonObject) -> JsonObject:
        from ccfg.service.workers.tasks import execute

        return execute(context(settings), task, payload)

    return app


def restore_unacked(app: Celery) -> None:
    """Put back on their queue the tasks a lost worker took and never acknowledged, once they are older than
    the visibility time-out (kombu's own periodic restore runs in the event loop, which the solo pool does
    not use, so without this a killed worker's task would wait for a worker's clean shutdown)."""
    with app.connection_for_write() as conn:
        conn.default_channel.qos.restore_visible(num=100, interval=1)


def _heartbeat(settings: Settings, hostname: str, stop: threading.Event, app: Celery | None = None) -> None:
    import redis

    client = redis.Redis.from_url(settings.redis_url, socket_timeout=2)
    key = heartbeat_key(settings, hostname)
    while not stop.is_set():
        try:
            status = context(settings).status() | {"hostname": hostname}
            client.set(key, json.dumps(status), ex=HEARTBEAT_TTL_S)
            if app is not None:
                restore_unacked(app)
        except Exception as exc:  # noqa: BLE001 - Redis away for a moment: try again
            log.warning("heartbeat failed: %s", exc)
        stop.wait(HEARTBEAT_S)
    try:
        client.delete(key)
    finally:
        client.close()


def run_worker(settings: Settings, loglevel: str = "INFO") -> None:
    """``ccfg worker``: warm the models, publish heartbeats, consume ``settings.queue_name`` (solo pool)."""
    hostname = f"ccfg-{socket.gethostname()}-{threading.get_native_id()}"
    context(settings)  # models loaded before the first task is taken
    stop = threading.Event()
    app = make_celery(settings)
    beat = threading.Thread(target=_heartbeat, args=(settings, hostname, stop, app), daemon=True)
    beat.start()
    try:
        app.worker_main(["worker", "--pool=solo", "--concurrency=1", f"--loglevel={loglevel}",
                         "-Q", settings.queue_name, "-n", f"{hostname}@%h", "--without-gossip", "--without-mingle",
                         "--prefetch-multiplier=1"])
    finally:
        stop.set()
        beat.join(timeout=5)
