"""Where models run: the worker backends behind the API (``CCFG_WORKER``).

Request handlers never load a model: they hand a task (:mod:`ccfg.service.workers.tasks`) to the backend and
wait for its answer, at most ``request_timeout_s`` (then 504; the work goes on). Both backends run the
same tasks on the same :class:`~ccfg.service.workers.tasks.WorkerContext`.

* :class:`InProcessWorker` (default): one worker thread of the API process, a bounded queue
  (``queue_size``; a full queue answers 503 with Retry-After), and micro-batching: with ``batching`` on,
  the worker takes up to ``batch_max`` grasp requests that are waiting (or arrive within
  ``batch_wait_ms``) in one pass, and their syntheses, of different objects or the same, run as one
  optimiser batch: each request's first half (:func:`~ccfg.service.workers.tasks.begin_grasps`: its
  subject, its input errors, its prepared synthesis request), then one
  :func:`~ccfg.synthesis.synthesize.synthesize_prepared` call for all of them (both stages and the
  evaluation for all their candidates; each request gets the grasps it would get alone), then each
  request's second half (:func:`~ccfg.service.workers.tasks.finish_grasps`: its stored answer), all on
  the worker thread (:meth:`InProcessWorker._grasps_together`). With ``batching`` off every request runs
  alone, one after another. Jobs run when no request waits, oldest first, claimed from the store, so jobs left queued
  or running by a stopped process are picked up by the next one.
* :class:`CeleryWorker` (``CCFG_WORKER=celery``): tasks go through Redis to ``ccfg worker`` processes
  (:mod:`ccfg.service.workers.celery_app`: solo pool, late acks, prefetch 1, a visibility timeout of
  ``visibility_timeout_s``, so a killed worker's task is redelivered within minutes). Jobs are sent
  as tasks too and recorded in the store. Workers publish a heartbeat (their readiness) in Redis.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import logging
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, cast

from ccfg.service.problems import STORE_ERRORS
from ccfg.service.settings import Settings
from ccfg.service.subjects import JobTask
from ccfg.service.types import JsonObject
from ccfg.service.workers.errors import TaskError

if TYPE_CHECKING:
    import redis

    from ccfg.service.workers.tasks import WorkerContext

log = logging.getLogger(__name__)

#: Tasks the in-process worker may take together in one batch pass.
BATCHABLE = frozenset({"grasps"})


class QueueFull(Exception):
    """The worker's queue is full: try again after ``retry_after`` seconds."""

    def __init__(self, retry_after: int) -> None:
        super().__init__(f"the worker queue is full; retry after {retry_after} s")
        self.retry_after = retry_after


class Unavailable(Exception):
    """No worker can take the task now (none has a live heartbeat, or the broker does not answer): a 503."""

    def __init__(self, detail: str, type_: str, retry_after: int = 5) -> None:
        super().__init__(detail)
        self.detail, self.type, self.retry_after = detail, type_, retry_after


class Backend(Protocol):
    """What the API needs of a worker backend."""

    name: str

    def start(self) -> None: ...

    def stop(self) -> None: ...

    async def call(self, task: str, payload: JsonObject, timeout: float) -> JsonObject: ...

    def submit_job(self, job_id: str) -> None: ...

    def status(self) -> JsonObject: ...


def _unwrap(out: JsonObject) -> JsonObject:
    if "problem" in out:
        raise TaskError.from_problem(out["problem"])
    return out["ok"]


# ------------------------------------------------------------------------------------ in-process


@dataclass
class _Item:
    task: str
    payload: JsonObject
    future: concurrent.futures.Future = field(default_factory=concurrent.futures.Future)
    queued_at: float = field(default_factory=time.perf_counter)
    cancelled: bool = False


class InProcessWorker:
    """One worker thread with a bounded queue and micro-batching (see the module docstring)."""

    name = "inprocess"

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.queue: queue.Queue[_Item] = queue.Queue(maxsize=settings.queue_size)
        self._held: deque[_Item] = deque()  # taken while collecting a batch, not batchable with it
        self._stop = threading.Event()
        self._jobs = threading.Event()
        self._thread: threading.Thread | None = None
        self.ctx: WorkerContext | None = None
        self.ready = threading.Event()
        self.stats = {"tasks": 0, "batches": 0, "batched_requests": 0, "largest_batch": 0, "jobs": 0,
                      "store_errors": 0}
        self._store_lost = False
        self._durations: deque[float] = deque(maxlen=32)

    # -- lifecycle
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="ccfg-worker", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._jobs.set()
        if self._thread is not None:
            self._thread.join(timeout=60)
        while True:  # nothing waits for ever on a stopped worker
            try:
                item = self._held.popleft() if self._held else self.queue.get_nowait()
            except queue.Empty:
                break
            if item.future.set_running_or_notify_cancel():
                item.future.set_result({"problem": TaskError(503, "the worker stopped", "/problems/stopped").problem()})
        if self.ctx is not None:
            self.ctx.dispose()

    # -- the API side
    def retry_after(self) -> int:
        mean = sum(self._durations) / len(self._durations) if self._durations else 1.0
        return max(1, round(mean * (self.queue.qsize() + 1)))

    async def call(self, task: str, payload: JsonObject, timeout: float) -> JsonObject:
        item = _Item(task, payload)
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            raise QueueFull(self.retry_after()) from None
        try:
            out = await asyncio.wait_for(asyncio.wrap_future(item.future), timeout)
        except TimeoutError:
            item.cancelled = True
            raise
        return _unwrap(out)

    def submit_job(self, job_id: str) -> None:
        self._jobs.set()

    def status(self) -> JsonObject:
        ctx = self.ctx.status() if self.ctx is not None and self.ready.is_set() else None
        alive = self._thread is not None and self._thread.is_alive()
        return {"backend": self.name, "started": self.ready.is_set(), "alive": alive, "queued": self.queue.qsize(),
                "queue_size": self.settings.queue_size, "batching": self.settings.batching,
                "batch_max": self.settings.batch_max, "stats": dict(self.stats), "workers": [ctx] if ctx else []}

    # -- the worker thread
    def _next(self, timeout: float) -> _Item | None:
        if self._held:
            return self._held.popleft()
        try:
            return self.queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def _collect(self, first: _Item) -> list[_Item]:
        """``first`` and the batchable requests that wait or arrive within ``batch_wait_ms``."""
        batch = [first]
        if not (self.settings.batching and first.task in BATCHABLE):
            return batch
        deadline = time.perf_counter() + self.settings.batch_wait_ms / 1000
        while len(batch) < self.settings.batch_max:
            try:
                item = self.queue.get(timeout=max(0.0, deadline - time.perf_counter()))
            except queue.Empty:
                break
            (batch if item.task == first.task else self._held).append(item)
        return batch

    def _run(self) -> None:
        from ccfg.service.workers.tasks import WorkerContext

        self.ctx = WorkerContext(self.settings)
        try:
            if self.settings.warm_up:
                self.ctx.warm()
            self._recover_jobs()
        except Exception:  # noqa: BLE001 - the worker keeps serving; /readyz reports what failed
            log.exception("worker warm-up failed")
            self._store_lost = True  # recover the jobs left running once the store answers
        self.ready.set()
        self._jobs.set()
        while not self._stop.is_set():
            try:
                self._step()
            except STORE_ERRORS as exc:  # the store went away: wait, then requeue what it interrupted
                self.stats["store_errors"] += 1
                log.warning("worker: the store is not reachable (%s); retrying", type(exc).__name__)
                self._store_lost = True
                self._stop.wait(1.0)
            except Exception:  # noqa: BLE001 - a bug must not end the only worker thread
                log.exception("worker step failed")
                self._stop.wait(0.2)

    def _context(self) -> WorkerContext:
        assert self.ctx is not None, "the worker thread has not started"
        return self.ctx

    def _step(self) -> None:
        """One turn of the worker thread: a batch of waiting requests, else the oldest queued job."""
        from ccfg.service.workers.tasks import claim_job, run_job

        if self._store_lost:  # jobs a store outage interrupted go back to queued once it answers
            self._recover_jobs()
            self._store_lost = False
            self._jobs.set()
        first = self._next(0.2)
        if first is None:
            if self._jobs.is_set():
                job_id = claim_job(self._context())
                if job_id is None:
                    self._jobs.clear()
                else:
                    self.stats["jobs"] += 1
                    run_job(self._context(), job_id)
            return
        batch = [i for i in self._collect(first) if not (i.cancelled or i.future.cancelled())]
        if len(batch) > 1:
            self.stats["batches"] += 1
            self.stats["batched_requests"] += len(batch)
        self.stats["largest_batch"] = max(self.stats["largest_batch"], len(batch))
        self._run_batch(batch)

    def _run_batch(self, batch: list[_Item]) -> None:
        """The batch path: several grasp requests (batching on) together, see :meth:`_grasps_together`;
        a single request as it is."""
        from ccfg.service.workers.tasks import execute

        if len(batch) > 1 and self.settings.batching and batch[0].task == "grasps":
            items = [i for i in batch if i.future.set_running_or_notify_cancel()]  # others timed out (504)
            t0 = time.perf_counter()
            for item in items:
                item.payload["queued_s"] = t0 - item.queued_at
            outs = self._grasps_together(items) if len(items) > 1 else [
                execute(self._context(), i.task, i.payload) for i in items]
            share = (time.perf_counter() - t0) / max(1, len(items))
            for item, out in zip(items, outs, strict=True):
                self._durations.append(share)
                item.future.set_result(out)
                self.stats["tasks"] += 1
            return
        for item in batch:
            if not item.future.set_running_or_notify_cancel():  # its request timed out before it ran
                continue
            t0 = time.perf_counter()
            if item.task in ("grasps", "touch_codes"):
                item.payload["queued_s"] = t0 - item.queued_at
            out = execute(self._context(), item.task, item.payload)
            self._durations.append(time.perf_counter() - t0)
            item.future.set_result(out)
            self.stats["tasks"] += 1

    def _grasps_together(self, items: list[_Item]) -> list[JsonObject]:
        """Run grasp tasks so that their syntheses are one optimiser batch; ``execute``'s result per item.

        Each task's first half (:func:`~ccfg.service.workers.tasks.begin_grasps`) runs in turn: a request
        whose input cannot be used gets its problem here, the others their prepared synthesis requests.
        Those run in one :func:`~ccfg.synthesis.synthesize.synthesize_prepared` call, and each task's second
        half stores its answer. Should the joint run fail, each request is run alone, so that only one that
        fails alone gets the error.
        """
        from ccfg.service.workers.tasks import GraspWork, begin_grasps, finish_grasps, guarded
        from ccfg.synthesis.synthesize import synthesize_prepared

        ctx = self._context()
        outs: list[JsonObject] = []
        works: list[tuple[int, GraspWork]] = []
        for i, item in enumerate(items):
            def begin(payload: JsonObject = item.payload) -> GraspWork:
                return begin_grasps(ctx, payload)

            begun = guarded("grasps", begin)
            outs.append(begun)
            if "ok" in begun:
                works.append((i, begun["ok"]))
        answers: list[Any]
        try:
            answers = list(synthesize_prepared([w.prepared for _, w in works])) if works else []
        except Exception:  # noqa: BLE001 - each request alone: only the one it concerns fails
            log.exception("joint synthesis of %d grasp requests failed; running them one by one", len(works))
            answers = []
            for _, w in works:
                try:
                    answers.append(synthesize_prepared([w.prepared])[0])
                except Exception as exc:  # noqa: BLE001 - answered as that request's problem
                    answers.append(exc)
        for (i, work), answer in zip(works, answers, strict=True):
            def finish(work: GraspWork = work, answer: Any = answer) -> JsonObject:
                if isinstance(answer, BaseException):
                    work.discard(ctx.home)
                    raise answer
                return finish_grasps(ctx, work, answer)

            outs[i] = guarded("grasps", finish)
        return outs

    def _recover_jobs(self) -> None:
        """Jobs a stopped process left running go back to queued (this backend owns every job it runs)."""
        import sqlalchemy as sa

        from ccfg.kg import store
        from ccfg.kg.store.db import session_scope

        with session_scope(self._context().engine) as s:
            result = s.execute(sa.update(store.Job).where(store.Job.state == "running").values(state="queued"))
            n = cast(sa.CursorResult, result).rowcount
        if n:
            log.info("requeued %d job(s) left running by a stopped process", n)


# ------------------------------------------------------------------------------------ celery


class CeleryWorker:
    """Tasks through Redis to ``ccfg worker`` processes (see :mod:`ccfg.service.workers.celery_app`)."""

    name = "celery"

    def __init__(self, settings: Settings) -> None:
        from ccfg.service.workers.celery_app import make_celery

        self.settings = settings
        self.app = make_celery(settings)
        self._redis: redis.Redis | None = None

    def _client(self) -> redis.Redis:
        if self._redis is None:
            import redis

            self._redis = redis.Redis.from_url(self.settings.redis_url, socket_timeout=2)
        return self._redis

    def start(self) -> None:
        pass

    def stop(self) -> None:
        if self._redis is not None:
            self._redis.close()

    def queued(self) -> int:
        return int(self._client().llen(self.settings.queue_name))

    async def call(self, task: str, payload: JsonObject, timeout: float) -> JsonObject:
        from celery.exceptions import TimeoutError as CeleryTimeout

        from ccfg.service.workers.celery_app import RUN_TASK

        waiting, workers = await asyncio.to_thread(self._queue_and_workers)
        if not workers:  # a request would wait its whole time-out for nobody: say so at once
            raise Unavailable("no worker is running (start one: ccfg worker); retry shortly", "/problems/no-worker")
        if waiting >= self.settings.queue_size:
            raise QueueFull(max(1, waiting))
        try:
            result = self.app.send_task(RUN_TASK, args=(task, payload), queue=self.settings.queue_name)
        except Exception as exc:  # noqa: BLE001 - kombu's connection errors
            raise self._broker_down(exc) from None
        try:
            out = await asyncio.to_thread(result.get, timeout=timeout, interval=0.05)
        except CeleryTimeout:
            raise TimeoutError from None
        except Exception as exc:  # noqa: BLE001 - the result backend (Redis) went away while waiting
            raise self._broker_down(exc) from None
        finally:
            try:
                result.forget()
            except Exception:  # noqa: BLE001 - nothing to forget on a broker that is gone
                pass
        return _unwrap(out)

    def _queue_and_workers(self) -> tuple[int, int]:
        """``(tasks waiting, workers with a live heartbeat)``; :class:`Unavailable` when Redis does not answer."""
        from ccfg.service.workers.celery_app import heartbeat_pattern

        try:
            client = self._client()
            workers = sum(1 for _ in client.scan_iter(heartbeat_pattern(self.settings), count=100))
            return self.queued(), workers
        except Exception as exc:  # noqa: BLE001 - redis.RedisError and socket errors
            raise self._broker_down(exc) from None

    @staticmethod
    def _broker_down(exc: BaseException) -> Unavailable:
        log.warning("broker not reachable: %s: %s", type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "")
        return Unavailable("the task queue (Redis) is not reachable just now; retry shortly",
                           "/problems/broker-unavailable")

    def submit_job(self, job_id: str) -> None:
        """Send the job to the workers (:class:`Unavailable` when the broker does not take it)."""
        from ccfg.service.workers.celery_app import RUN_TASK

        try:
            self.app.send_task(RUN_TASK, args=("job", JobTask(job_id=job_id).model_dump()),
                               queue=self.settings.queue_name)
        except Exception as exc:  # noqa: BLE001 - kombu's connection errors
            raise self._broker_down(exc) from None

    def status(self) -> JsonObject:
        from ccfg.service.workers.celery_app import heartbeat_pattern

        workers = []
        try:
            client = self._client()
            for key in client.scan_iter(heartbeat_pattern(self.settings)):
                raw = client.get(key)
                if raw:
                    workers.append(json.loads(raw))
            queued = self.queued()
        except Exception as exc:  # noqa: BLE001 - Redis down: reported through /readyz
            return {"backend": self.name, "started": False, "error": f"redis: {exc}", "workers": []}
        return {"backend": self.name, "started": bool(workers), "queued": queued,
                "queue_size": self.settings.queue_size, "batching": False, "workers": workers}


def make_backend(settings: Settings) -> Backend:
    """The backend ``settings.worker`` names."""
    return CeleryWorker(settings) if settings.worker == "celery" else InProcessWorker(settings)
