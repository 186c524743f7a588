"""``ccfg bench load``: concurrent clients against a running service, micro-batching on and off.

``clients`` threads each send ``POST /v1/grasps`` (``{"object": key, "k": 1}``: stored catalog test
objects in turn, the default seed, as a robot asking for grasps of known objects would) one after
another for ``seconds``, over
loopback to a service in a child process (:mod:`ccfg.service.bench.server`; the in-process worker, the
SQLite store of ``CCFG_HOME``). The run is bounded: each request has a timeout and clients stop sending
at the deadline. Throughput counts answered grasp requests (201) per second of the run; latency is at
the client; errors are every other status or a transport failure, by kind. The worker's own counters
(batches, largest batch, object models reused) are read from ``/readyz`` at the end.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ccfg.kg.machine import describe
from ccfg.service.types import JsonObject


def default_objects() -> list[str]:
    """The first test object of each Table 2 category (as ``ccfg bench pipeline`` uses)."""
    from ccfg.kg.catalog.build import first_objects
    from ccfg.service.bench.pipeline import DEFAULT_CATEGORIES

    return [k for k, _, _ in first_objects("test", 1, list(DEFAULT_CATEGORIES))]


@dataclass
class _Tally:
    """What the clients of one run count together: latencies (s) of answered requests, errors by kind."""

    latencies: list[float] = field(default_factory=list)
    errors: Counter = field(default_factory=Counter)
    lock: threading.Lock = field(default_factory=threading.Lock)


def _client(url: str, keys: Sequence[str], offset: int, deadline: float, tally: _Tally, timeout_s: float) -> None:
    import httpx

    lat, errors, lock = tally.latencies, tally.errors, tally.lock
    i = 0
    with httpx.Client(timeout=timeout_s) as c:
        while time.perf_counter() < deadline:
            key = keys[(offset + i) % len(keys)]
            t0 = time.perf_counter()
            try:
                r = c.post(f"{url}/v1/grasps", json={"object": key, "k": 1})
                kind = None if r.status_code == 201 else f"http_{r.status_code}"
            except httpx.HTTPError as exc:
                kind = type(exc).__name__
            dt = time.perf_counter() - t0
            with lock:
                if kind is None:
                    lat.append(dt)
                else:
                    errors[kind] += 1
            i += 1


def load_once(url: str, keys: Sequence[str], clients: int = 8, seconds: float = 60.0,
              timeout_s: float = 120.0) -> JsonObject:
    """One load run against ``url``: throughput, latency quantiles, errors."""
    import httpx

    tally = _Tally()
    lat, errors = tally.latencies, tally.errors
    t0 = time.perf_counter()
    deadline = t0 + seconds
    threads = [threading.Thread(target=_client, args=(url, keys, j, deadline, tally, timeout_s))
               for j in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    ready = httpx.get(f"{url}/readyz", timeout=10.0).json()
    worker = ready.get("checks", {}).get("worker", {})
    workers = worker.get("workers") or [{}]
    a = np.asarray(lat) if lat else np.zeros(1)
    return {"throughput_rps": len(lat) / wall, "requests_ok": len(lat), "errors": int(sum(errors.values())),
            "error_kinds": dict(errors), "p50_s": float(np.percentile(a, 50)), "p90_s": float(np.percentile(a, 90)),
            "p99_s": float(np.percentile(a, 99)), "wall_s": wall, "clients": clients,
            "worker_stats": worker.get("stats"), "object_models": workers[0].get("object_models")}


def bench_load(keys: Sequence[str] | None = None, clients: int = 8, seconds: float = 60.0,
               modes: Sequence[bool] = (True, False)) -> JsonObject:
    """:func:`load_once` with micro-batching on and off (a fresh service each); the headline figures are
    those of the default setting (on), ``errors`` the sum of both runs."""
    from ccfg.service.bench.server import running_service

    keys = list(keys) if keys else default_objects()
    out: JsonObject = {}
    for on in modes:
        env = {"CCFG_BATCHING": "true" if on else "false", "CCFG_WORKER": "inprocess",
               "CCFG_QUEUE_SIZE": str(max(32, 4 * clients))}
        with running_service(env) as url:
            import httpx

            httpx.post(f"{url}/v1/grasps", json={"object": keys[0], "k": 1}, timeout=300.0)  # warm-up
            out["batching_on" if on else "batching_off"] = load_once(url, keys, clients, seconds)
    head = out.get("batching_on") or out["batching_off"]
    return {"throughput_rps": head["throughput_rps"], "p50_s": head["p50_s"], "p99_s": head["p99_s"],
            "errors": int(sum(v["errors"] for v in out.values())), **out, "objects": list(keys),
            "clients": clients, "seconds": seconds, "request": {"k": 1, "body": "JSON {object, k}", "seed": 0},
            "goal": {"throughput_rps": 4.0, "errors": 0}, "machine": describe()}
