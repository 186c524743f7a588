"""``ccfg bench reliability``: concurrent admin writers and ``kill -9`` mid-upload against a real server.

On a tiny home of its own (the ontology and the scale-0.02 catalog objects of four categories, built in a
temporary folder; PostgreSQL: a scratch database created on the given server and dropped after) the bench
serves ccfg in a child process (``ccfg serve``, its own process group, the in-process worker, few optimiser
steps) and runs

* **operations**: randomised *bursts* of concurrent admin calls, every call of a burst released at once —
  labelled-mug uploads (identical ones in parallel, re-uploads after deletes), similarity links (identical
  ones in parallel, (a, b) beside (b, a)), deletes (several of one key in parallel, unknown keys) — each
  burst mixed with anonymous reads, touch-code requests and grasps of stored objects;
* **crash trials**: an admin upload of a large mesh (a mug subdivided to about 160 000 faces) with the server
  process group killed (``SIGKILL``) at a random delay into it, the server started again (its start-up sweep
  is the only clean-up), then checked.

After each run: every stored row has its files and every file under ``catalog/meshes`` and
``catalog/samples`` is one a row names (``ccfg db check --json`` beside this bench's own look, where the
command exists); every accepted write is there (an object that got 201 is stored unless an accepted delete
removed it; a link that got 201 is stored unless an accepted delete removed one of its ends); one change-log
entry per effective write; every anonymous endpoint answers 2xx or 4xx for every object left.

The same functions run, with small counts, in ``tests/faults/test_reliability.py``.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import re
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import sqlalchemy as sa

from ccfg.kg.errors import CcfgError
from ccfg.kg.machine import describe
from ccfg.kg.progress import ProgressFn
from ccfg.service.bench.server import free_port
from ccfg.service.types import JsonObject

#: Categories of the tiny home (as the service tests' store): drill, glue_gun, mug, hammer.
CATEGORIES = ("drill", "glue_gun", "mug", "hammer")
KINDS = ("shape", "layout", "grasp_type")
STEPS = "[4,8]"
GOALS: JsonObject = {"server_errors": 0, "inconsistent_rows": 0, "lost_accepted_writes": 0, "orphans_after_crashes": 0}


class ReliabilityError(CcfgError):
    """The bench could not run (a server that does not start, a database that cannot be made)."""


@dataclass(frozen=True)
class ReliabilityRun:
    """What one reliability bench runs.

    Attributes:
        operations: admin operations per database (the anonymous ones come on top).
        crash_trials: kill -9 trials in all (spread over the databases in turn).
        databases: ``sqlite`` and/or ``postgresql``.
        postgres_url: the PostgreSQL server a scratch database is made on.
        seed: seeds the operations and the crash delays.
        subdivisions: how often the crash trials' mug is subdivided (each: 4x the faces).
    """

    operations: int = 200
    crash_trials: int = 10
    databases: Sequence[str] = ("sqlite", "postgresql")
    postgres_url: str = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
    seed: int = 0
    subdivisions: int = 3


# ------------------------------------------------------------------------------ home, database, server
def build_home(dest: Path, categories: Sequence[str] = CATEGORIES) -> Path:
    """A ``CCFG_HOME`` at ``dest`` with a migrated SQLite store (``ccfg.sqlite``): the ontology and the
    scale-0.02 catalog objects of ``categories`` (two or three each)."""
    from ccfg.kg.catalog.build import insert_object, make, plan_tasks
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.ontology.sync import load_into
    from ccfg.kg.store import db

    dest.mkdir(parents=True, exist_ok=True)
    url = sqlite_url(dest)
    db.upgrade(url)
    engine = db.make_engine(url)
    try:
        with db.session_scope(engine) as s:
            load_into(s, default_ontology())
        for task in [t for t in plan_tasks(default_ontology(), scale=0.02) if t.category in categories]:
            made = make(task, dest)
            with db.session_scope(engine) as s:
                insert_object(s, made)
    finally:
        engine.dispose()
    return dest


def sqlite_url(home: Path) -> str:
    return f"sqlite:///{home / 'ccfg.sqlite'}"


@contextlib.contextmanager
def database(kind: str, home: Path, postgres_url: str | None = None) -> Iterator[str]:
    """The store of ``home`` on ``kind``: its own SQLite file, or a scratch PostgreSQL database on
    ``postgres_url`` holding a copy of its rows (created here, dropped at the end)."""
    if kind == "sqlite":
        yield sqlite_url(home)
        return
    if kind != "postgresql":
        raise ReliabilityError(f"databases are sqlite and postgresql, not {kind!r}")
    from ccfg.kg.store import db
    from ccfg.service.bench.scale import copy_store, scratch_database

    with scratch_database("postgresql", postgres_url) as url:
        src = db.make_engine(sqlite_url(home))
        try:
            copy_store(src, url).dispose()
        finally:
            src.dispose()
        yield url


@dataclass
class Server:
    """``ccfg serve`` in a child process of its own process group, and a client on it."""

    proc: subprocess.Popen
    client: httpx.Client
    admin: dict[str, str]

    def kill(self) -> None:
        """``kill -9`` of the server's process group: no clean-up of any kind runs."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30)


def serve_env(home: Path, url: str, admin_key: str, warm_up: bool = True) -> dict[str, str]:
    """The server's environment: the home, its store, the admin key, few optimiser steps; without ``warm_up``
    the models load at the first task that needs them (the crash trials start many servers). No orphan age is
    set: the start-up sweep must clear what a killed writer left with its own defaults."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("CCFG_")}
    return env | {"CCFG_HOME": str(home), "CCFG_DATABASE_URL": url, "CCFG_ADMIN_KEYS": admin_key,
                  "CCFG_SYNTHESIS_STEPS": STEPS, "CCFG_WORKER": "inprocess", "CCFG_QUEUE_SIZE": "64",
                  "CCFG_WARM_UP": str(warm_up).lower()}


@contextlib.contextmanager
def serve(home: Path, url: str, log: Path, warm_up: bool = True, timeout_s: float = 240.0) -> Iterator[Server]:
    """Serve ``home`` over ``url`` until the worker has started (with ``warm_up``: its models loaded); the process
    group is stopped at the end."""
    key = "bench-" + secrets.token_hex(12)
    port = free_port()
    with open(log, "a") as out:
        proc = subprocess.Popen([sys.executable, "-m", "ccfg.service.cli", "serve", "--port", str(port)],
                                env=serve_env(home, url, key, warm_up), stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    server = Server(proc, httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120), {"X-API-Key": key})
    try:
        _wait_started(server, log, timeout_s)
        yield server
    finally:
        server.client.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                server.kill()


def _wait_started(server: Server, log: Path, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            worker = server.client.get("/readyz").json().get("checks", {}).get("worker", {})
            if worker.get("started") and worker.get("workers"):
                return
        except (httpx.HTTPError, ValueError):
            pass
        if server.proc.poll() is not None or time.monotonic() > deadline:
            raise ReliabilityError(f"ccfg serve did not start (log {log}):\n{log.read_text()[-2000:]}")
        time.sleep(0.3)


# ------------------------------------------------------------------------------ the requests
def mug_ply(seed: int, subdivisions: int = 0) -> bytes:
    """A labelled mug (PLY, face property ``part``) of generator seed ``seed``, each face split in four
    ``subdivisions`` times (the parts kept)."""
    from ccfg.kg.catalog.shapes import generate
    from ccfg.kg.mesh.labelled import LabelledMesh

    lm = generate("mug", seed).mesh
    mesh, parts = lm.mesh, lm.face_part
    for _ in range(subdivisions):  # trimesh puts the four faces of face f at 4f .. 4f + 3
        mesh, parts = mesh.subdivide(), np.repeat(parts, 4)
    return LabelledMesh(mesh, parts, lm.part_names).to_ply_bytes()


@dataclass(frozen=True)
class Op:
    """One request: ``kind`` upload, link, delete (admin) or read, touch, grasp (anonymous)."""

    kind: str
    target: Any


@dataclass
class Record:
    """What one request got: its status (0: no answer) and the fields of its body that the tally reads."""

    op: Op
    status: int
    body: JsonObject = field(default_factory=dict)
    error: str = ""

    @property
    def admin(self) -> bool:
        return self.op.kind in ("upload", "link", "delete")


def send(server: Server, op: Op, meshes: Callable[[int], bytes]) -> Record:
    """Send ``op`` (``meshes(seed)``: the PLY of an upload's seed); transport failures are status 0."""
    c, admin = server.client, server.admin
    try:
        if op.kind == "upload":
            r = c.post("/v1/admin/objects", headers=admin, data={"category": "mug"},
                       files={"mesh": (f"mug{op.target}.ply", meshes(op.target))})
        elif op.kind == "link":
            kind, ends, what = op.target
            r = c.post("/v1/admin/similarity-links", headers=admin, json={"kind": kind, what: list(ends)})
        elif op.kind == "delete":
            r = c.delete(f"/v1/admin/objects/{op.target}", headers=admin)
        elif op.kind == "touch":
            r = c.post("/v1/touch-codes", files={"mesh": ("q.ply", meshes(op.target))}, data={"units": "m"})
        elif op.kind == "grasp":
            r = c.post("/v1/grasps", json={"object": op.target, "k": 1})
        else:
            r = c.get(op.target)
    except httpx.HTTPError as exc:
        return Record(op, 0, error=type(exc).__name__)
    body: JsonObject = {}
    if r.headers.get("content-type", "").startswith(("application/json", "application/problem+json")):
        with contextlib.suppress(ValueError):
            parsed = r.json()
            body = {k: parsed[k] for k in ("key", "id", "deleted", "kg_version", "type") if isinstance(parsed, dict)
                    and k in parsed}
    return Record(op, r.status_code, body)


def _constant(data: bytes) -> Callable[[int], bytes]:
    """``meshes`` of :func:`send` that give ``data`` whatever the seed."""
    return lambda seed: data


def run_burst(server: Server, ops: Sequence[Op], meshes: Callable[[int], bytes]) -> list[Record]:
    """Send ``ops`` at once (one thread each, released together by a barrier)."""
    gate = threading.Barrier(len(ops))

    def one(op: Op) -> Record:
        gate.wait()
        return send(server, op, meshes)

    with ThreadPoolExecutor(len(ops)) as pool:
        return list(pool.map(one, ops))


@dataclass
class Planner:
    """Draws random bursts from what is known of the store so far (catalog keys, keys that got 201)."""

    rng: random.Random
    catalog: list[str]
    seeds: int = 10
    uploaded: dict[int, str] = field(default_factory=dict)

    def learn(self, records: Sequence[Record]) -> None:
        for r in records:
            if r.op.kind == "upload" and r.status == 201:
                self.uploaded[r.op.target] = r.body["key"]

    def _keys(self) -> list[str]:
        return self.catalog + list(self.uploaded.values())

    def _link(self) -> Op:
        rng = self.rng
        if rng.random() < 0.15:
            return Op("link", (rng.choice(KINDS), tuple(rng.sample(list(CATEGORIES), 2)), "categories"))
        return Op("link", (rng.choice(KINDS), tuple(rng.sample(self._keys(), 2)), "objects"))

    def _delete(self) -> Op:
        known = list(self.uploaded.values())
        if not known or self.rng.random() < 0.1:
            return Op("delete", f"mug/upload-{secrets.token_hex(6)}")  # unknown: 404
        return Op("delete", self.rng.choice(known))

    def _anonymous(self) -> Op:
        rng, key = self.rng, self.rng.choice(self._keys())
        x = rng.random()
        if x < 0.12:
            return Op("grasp", key)
        if x < 0.22:
            return Op("touch", rng.randrange(self.seeds))
        return Op("read", rng.choice(anonymous_paths(key)))

    def burst(self, room: int) -> list[Op]:
        """At most ``room`` admin operations (2 to 8) and one to three anonymous ones."""
        rng = self.rng
        n = min(room, rng.randint(2, 8))
        shape = rng.choice(("same-upload", "same-link", "swapped-link", "same-delete", "mixed", "mixed"))
        if shape == "same-upload":
            ops = [Op("upload", rng.randrange(self.seeds))] * n
        elif shape == "same-link":
            ops = [self._link()] * n
        elif shape == "swapped-link":
            kind, ends, what = self._link().target
            ops = [Op("link", (kind, ends[:: 1 if i % 2 else -1], what)) for i in range(n)]
        elif shape == "same-delete":
            ops = [self._delete()] * n
        else:
            makers = (lambda: Op("upload", rng.randrange(self.seeds)), self._link, self._delete)
            ops = [rng.choice(makers)() for _ in range(n)]
        return ops + [self._anonymous() for _ in range(rng.randint(1, 3))]


def anonymous_paths(key: str) -> list[str]:
    """The anonymous GET routes, for one object ``key``."""
    return ["/health", "/readyz", "/v1/catalog/stats", "/v1/objects?limit=50", "/v1/objects?category=mug",
            f"/v1/objects/{key}", f"/v1/objects/{key}/mesh", f"/v1/graph/neighbours/{key}",
            "/v1/similarity-links?limit=1000", f"/v1/similarity-links?object={key}", "/v1/changes?limit=5",
            "/v1/ontology", "/v1/categories", "/v1/categories/mug", "/v1/groups", "/v1/grasp-types"]


# ------------------------------------------------------------------------------ the store as it is
@dataclass
class StoreState:
    """What the store holds: object keys, links (id -> kind and end keys or names), the change log."""

    objects: set[str]
    links: dict[int, tuple[str, frozenset[str]]]
    versions: list[int]


def store_state(url: str) -> StoreState:
    from ccfg.kg import store
    from ccfg.kg.store import db

    engine = db.make_engine(url)
    try:
        with engine.connect() as c:
            keys = dict(c.execute(sa.select(store.Object.id, store.Object.key)).all())
            cats = dict(c.execute(sa.select(store.Category.id, store.Category.name)).all())
            link = store.SimilarityLink
            links: dict[int, tuple[str, frozenset[str]]] = {}
            for lid, kind, oa, ob, ca, cb in c.execute(sa.select(link.id, link.kind, link.object_a_id, link.object_b_id,
                                                                 link.category_a_id, link.category_b_id)):
                ids, names_of = ((oa, ob), keys) if oa is not None else ((ca, cb), cats)
                names = tuple(names_of[x] for x in ids if x is not None)
                links[int(lid)] = (str(kind), frozenset(names))
            versions = list(c.scalars(sa.select(store.KgChange.version).order_by(store.KgChange.version)))
    finally:
        engine.dispose()
    return StoreState(set(keys.values()), links, [int(v) for v in versions])


def files_check(home: Path, url: str) -> JsonObject:
    """This bench's own look at rows and files: rows whose mesh or samples file is missing, and files under
    ``catalog/meshes`` or ``catalog/samples`` that no row names (temporary files included)."""
    from ccfg.kg import store
    from ccfg.kg.catalog.build import catalog_dir, samples_path
    from ccfg.kg.store import db

    engine = db.make_engine(url)
    try:
        with engine.connect() as c:
            rows = c.execute(sa.select(store.Object.key, store.Object.mesh_path)).all()
    finally:
        engine.dispose()
    named: set[Path] = set()
    missing = []
    for key, mesh in rows:
        paths = [Path(home) / mesh, samples_path(home, key)]
        named.update(p.resolve() for p in paths)
        if not all(p.is_file() for p in paths):
            missing.append(key)
    root = catalog_dir(home)
    present = [p for d in ("meshes", "samples") if (root / d).is_dir() for p in (root / d).rglob("*") if p.is_file()]
    orphans = sorted(str(p.relative_to(home)) for p in present if p.resolve() not in named)
    return {"rows_without_files": sorted(missing), "files_without_rows": orphans}


def db_check(home: Path, url: str) -> JsonObject:
    """``ccfg db check --json`` on the store: its exit status and report (``faults``: rows with missing or
    unreadable files, ``orphans``: files without rows, ``temps``: leftovers of writers that are gone)."""
    done = subprocess.run([sys.executable, "-m", "ccfg.service.cli", "db", "check", "--json"],
                          env=serve_env(home, url, "unused"), capture_output=True, text=True, timeout=300)
    try:
        report = json.loads(done.stdout)
    except json.JSONDecodeError:
        report = {"unparsed": done.stdout[-500:], "stderr": done.stderr[-500:]}
    return {"rc": done.returncode, "report": report}


def consistency(home: Path, url: str) -> JsonObject:
    """Rows and files by this bench's look and by ``ccfg db check`` (the larger count of each)."""
    own, check = files_check(home, url), db_check(home, url)
    report = check["report"]
    stray = len(report.get("orphans", ())) + len(report.get("temps", ()))
    return {"own": own, "db_check": check, "db_check_clean": check["rc"] == 0 and report.get("ok") is True,
            "inconsistent_rows": max(len(own["rows_without_files"]), len(report.get("faults", ()))),
            "orphans": max(len(own["files_without_rows"]), stray)}


# ------------------------------------------------------------------------------ counting
def tally(records: Sequence[Record], before: StoreState, after: StoreState) -> JsonObject:
    """5xx, lost accepted writes and change-log entries of a run's records against the store after it.

    Per object key, accepted uploads and deletes alternate (a 201 needs the key absent, a 200 present), so the
    key must be there at the end exactly when it got one more 201 than 200s; per link id (201), the link must
    be there unless an accepted delete removed one of its object ends.
    """
    up, down = Counter[str](), Counter[str]()
    lost: list[str] = []
    twice: list[str] = []
    for r in records:
        if r.op.kind == "upload" and r.status == 201:
            up[r.body["key"]] += 1
        elif r.op.kind == "delete" and r.status == 200:
            down[r.op.target] += 1
    for key in set(up) | set(down):
        if up[key] - down[key] not in (0, 1):
            twice.append(key)
        elif (up[key] - down[key] == 1) != (key in after.objects):
            lost.append(key)
    accepted_links = [r for r in records if r.op.kind == "link" and r.status == 201]
    for r in accepted_links:
        _, ends, what = r.op.target
        if int(r.body["id"]) not in after.links and not (what == "objects" and any(down[e] for e in ends)):
            lost.append(f"link {r.body['id']}")
    pairs = Counter((kind, ends) for kind, ends in after.links.values())
    effective = sum(up.values()) + sum(down.values()) + len(accepted_links)
    entries = len(after.versions) - len(before.versions)
    admin = [r for r in records if r.admin]
    anon = [r for r in records if not r.admin]
    return {"admin_operations": len(admin), "anonymous_requests": len(anon),
            "server_errors": sum(r.status >= 500 for r in records),
            "server_error_requests": sorted({f"{r.status} {r.op.kind} {r.op.target}" for r in records
                                             if r.status >= 500})[:20],
            "no_answer": sum(r.status == 0 for r in records),
            "admin_statuses": _statuses(admin), "anonymous_statuses": _statuses(anon),
            "lost_accepted_writes": len(lost), "lost": sorted(lost)[:20],
            "double_accepted_objects": sorted(twice), "duplicate_link_rows": sum(n - 1 for n in pairs.values()),
            "effective_writes": effective, "change_log_entries": entries,
            "kg_version_steps": (after.versions[-1] if after.versions else 0)
            - (before.versions[-1] if before.versions else 0)}


def _statuses(records: Sequence[Record]) -> dict[str, dict[str, int]]:
    out: dict[str, Counter] = {}
    for r in records:
        out.setdefault(r.op.kind, Counter())[str(r.status)] += 1
    return {k: dict(sorted(v.items())) for k, v in sorted(out.items())}


def probe_anonymous(server: Server, keys: Sequence[str]) -> JsonObject:
    """Every anonymous GET route for every object ``keys`` names, one touch-code request and one grasp of an
    object of each kind of source: the statuses (a stored object whose files went must not make a 5xx)."""
    records = [send(server, Op("read", p), _constant(b"")) for k in keys for p in anonymous_paths(k)]
    ply = mug_ply(1)
    records.append(send(server, Op("touch", 0), _constant(ply)))
    for key in [min(keys)] + [k for k in sorted(keys) if "upload-" in k][:1]:
        records.append(send(server, Op("grasp", key), _constant(b"")))
    bad = sorted({f"{r.status} {r.op.kind} {r.op.target}" for r in records if r.status >= 500 or r.status == 0})
    return {"requests": len(records), "statuses": dict(Counter(str(r.status) for r in records)),
            "server_errors": sum(r.status >= 500 or r.status == 0 for r in records), "bad": bad[:20]}


# ------------------------------------------------------------------------------ the runs
def run_operations(server: Server, operations: int, seed: int, progress: ProgressFn | None = None) -> list[Record]:
    """``operations`` admin operations in random bursts (each with anonymous requests beside it)."""
    catalog = [o["key"] for o in server.client.get("/v1/objects", params={"limit": 1000}).json()["items"]]
    planner = Planner(random.Random(seed), catalog)
    cache: dict[int, bytes] = {}

    def meshes(s: int) -> bytes:
        if s not in cache:
            cache[s] = mug_ply(1000 + s)
        return cache[s]

    records: list[Record] = []
    done = 0
    while done < operations:
        got = run_burst(server, planner.burst(operations - done), meshes)
        planner.learn(got)
        records += got
        done += sum(r.admin for r in got)
        if progress:
            progress(done, operations, f"{sum(r.status >= 500 for r in records)} 5xx")
    return records


def operations_run(home: Path, url: str, operations: int, seed: int, progress: ProgressFn | None = None) -> JsonObject:
    """:func:`run_operations` on a server over ``home`` and ``url``, then the tally, the probe and the check."""
    before = store_state(url)
    t0 = time.perf_counter()
    with serve(home, url, home / "serve.log") as server:
        records = run_operations(server, operations, seed, progress)
        wall = time.perf_counter() - t0
        after = store_state(url)
        probe = probe_anonymous(server, sorted(after.objects))
    return tally(records, before, after) | {"wall_s": round(wall, 1), "probe": probe,
                                            "consistency": consistency(home, url),
                                            "server_log_errors": log_errors(home / "serve.log")}


def log_errors(log: Path, most: int = 5) -> list[str]:
    """The last lines of up to ``most`` tracebacks or ERROR records of a server log (what a 5xx came from)."""
    text = log.read_text(errors="replace") if log.exists() else ""
    blocks = [b for b in re.split(r"\n(?=\S)", text) if "Traceback" in b or " ERROR " in b or b.startswith("ERROR")]
    return ["\n".join(b.splitlines()[-12:]) for b in blocks[-most:]]


@contextlib.contextmanager
def write_lock(url: str) -> Iterator[None]:
    """Hold the store's write lock (SQLite ``BEGIN IMMEDIATE``; PostgreSQL a lock on ``objects`` that blocks
    inserts): an upload meanwhile writes its files and waits at its INSERT, so a kill then hits that window."""
    import sqlite3

    from ccfg.kg.store import db

    parsed = sa.make_url(url)
    if parsed.get_backend_name() == "sqlite":
        conn = sqlite3.connect(str(parsed.database), isolation_level=None)
        try:
            conn.execute("BEGIN IMMEDIATE")
            yield
            conn.rollback()
        finally:
            conn.close()
        return
    engine = db.make_engine(url)
    try:
        with engine.connect() as c:
            tx = c.begin()
            try:
                c.exec_driver_sql("LOCK TABLE objects IN SHARE ROW EXCLUSIVE MODE")
                yield
            finally:
                tx.rollback()
    finally:
        engine.dispose()


@dataclass(frozen=True)
class Crash:
    """One crash trial: the kill ``delay_s`` after the upload is sent; with ``held`` the store's write lock is
    held meanwhile (:func:`write_lock`: the kill comes while the upload's files are on disk and its row is not)."""

    delay_s: float
    held: bool = False


class _Chain:
    """Servers one after another over one home: each trial kills the current one, and the next one (its start-up
    sweep the only clean-up) is checked and then serves the next trial."""

    def __init__(self, home: Path, url: str) -> None:
        self.home, self.url, self.log = home, url, home / "serve.log"
        self.stack = contextlib.ExitStack()
        self.server = self.start()

    def start(self) -> Server:
        return self.stack.enter_context(serve(self.home, self.url, self.log, warm_up=False))

    def crash(self, trial: Crash, mesh: bytes) -> JsonObject:
        """Upload ``mesh``, kill the server ``trial.delay_s`` into it, start the next one and check the store."""
        answer: list[Record] = []
        server = self.server
        with write_lock(self.url) if trial.held else contextlib.nullcontext():
            sender = threading.Thread(target=lambda: answer.append(send(server, Op("upload", 0), _constant(mesh))),
                                      daemon=True)
            sender.start()
            time.sleep(trial.delay_s)
            server.kill()
        sender.join(timeout=30)
        left = files_check(self.home, self.url)  # what the kill left, before the next start's sweep
        self.server = self.start()
        state = store_state(self.url)
        statuses = [send(self.server, Op("read", p), _constant(b"")).status
                    for p in ("/v1/objects?limit=1000", "/health")]
        status = answer[0].status if answer else 0
        key = answer[0].body.get("key") if answer else None
        return {"delay_s": round(trial.delay_s, 3), "held_write_lock": trial.held, "upload_status": status,
                "files_left_by_kill": len(left["files_without_rows"]),
                "lost_accepted_write": bool(status == 201 and key not in state.objects),
                "after_restart_statuses": statuses} | consistency(self.home, self.url)

    def time_upload(self, meshes: Sequence[bytes]) -> float:
        """Seconds the last upload of ``meshes`` takes without a crash, the ones before it warming the server up
        (its models loaded); the objects are deleted after."""
        took = 0.0
        for mesh in meshes:
            t0 = time.perf_counter()
            r = send(self.server, Op("upload", 0), _constant(mesh))
            took = time.perf_counter() - t0
            if r.status != 201:
                raise ReliabilityError(f"the crash trials' upload got {r.status} without a crash")
            self.server.client.delete(f"/v1/admin/objects/{r.body['key']}", headers=self.server.admin)
        return took


def _offset(meshes: Callable[[int], bytes], by: int, i: int) -> bytes:
    return meshes(by + i)


def crash_trials(home: Path, url: str, trials: Callable[[float], Sequence[Crash]], meshes: Callable[[int], bytes],
                 progress: ProgressFn | None = None) -> JsonObject:
    """Crash trials on one home: ``trials(t)`` makes them from the time ``t`` (s) an upload takes without a crash
    (measured first, with ``meshes(-1)`` after ``meshes(-2)``); trial ``i`` uploads ``meshes(i)``, a new mesh each
    (one that got 201 before its kill would make the next trial's a quick 409)."""
    chain = _Chain(home, url)
    with chain.stack:
        took = chain.time_upload([meshes(-2), meshes(-1)])
        runs: list[JsonObject] = []
        todo = trials(took)
        for i, trial in enumerate(todo):
            runs.append(chain.crash(trial, meshes(i)))
            if progress:
                progress(i + 1, len(todo), f"{Path(url).name[:20]} crash at {trial.delay_s:.2f} s"
                         f"{' (write lock held)' if trial.held else ''}: {runs[-1]['upload_status']}")
    return {"upload_s": round(took, 3), "runs": runs}


def random_crashes(rng: random.Random, n: int) -> Callable[[float], list[Crash]]:
    """``n`` trials at random delays: even ones anywhere in an upload's time ``t`` (0.05 t to 1.1 t), odd ones
    with the write lock held and the kill 0.1 s to 1.5 s after ``t``."""
    def make(took: float) -> list[Crash]:
        return [Crash(rng.uniform(0.05, 1.1) * took) if i % 2 == 0 else Crash(took + rng.uniform(0.1, 1.5), True)
                for i in range(n)]
    return make


def crash_summary(trials: Sequence[JsonObject]) -> JsonObject:
    return {"trials": len(trials), "orphans": sum(t["orphans"] for t in trials),
            "inconsistent_rows": sum(t["inconsistent_rows"] for t in trials),
            "lost_accepted_writes": sum(t["lost_accepted_write"] for t in trials),
            "killed_before_answer": sum(t["upload_status"] == 0 for t in trials),
            "files_left_by_kill": sum(t["files_left_by_kill"] > 0 for t in trials)}


def bench_reliability(run: ReliabilityRun, *, progress: ProgressFn | None = None) -> JsonObject:
    """The operations on each database, then the crash trials (spread over the databases in turn); the
    top-level figures are sums over both."""
    rng = random.Random(run.seed)
    root = Path(tempfile.mkdtemp(prefix="ccfg-reliability-"))
    out: JsonObject = {}
    trials: dict[str, list[JsonObject]] = {}
    try:
        template = build_home(root / "template")

        def large(i: int) -> bytes:
            return mug_ply(500 + i, run.subdivisions)
        for i, kind in enumerate(run.databases):
            home = root / kind
            shutil.copytree(template, home)
            with database(kind, home, run.postgres_url) as url:
                out[kind] = operations_run(home, url, run.operations, run.seed + i, progress)
                n = len(range(i, run.crash_trials, len(run.databases)))
                if n:
                    out[kind]["crash"] = crash_trials(home, url, random_crashes(rng, n),
                                                      partial(_offset, large, 100 * i), progress)
                    trials[kind] = out[kind]["crash"]["runs"]
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return summary(out, trials, run)


def summary(per_db: JsonObject, trials: dict[str, list[JsonObject]], run: ReliabilityRun) -> JsonObject:
    """The top-level figures (sums over the databases) beside each database's."""
    dbs = [per_db[k] for k in run.databases if k in per_db]
    every = [t for ts in trials.values() for t in ts]
    crash = crash_summary(every)
    measured = {"server_errors": sum(d["server_errors"] + d["probe"]["server_errors"] for d in dbs),
                "inconsistent_rows": sum(d["consistency"]["inconsistent_rows"] for d in dbs)
                + crash["inconsistent_rows"],
                "lost_accepted_writes": sum(d["lost_accepted_writes"] for d in dbs) + crash["lost_accepted_writes"],
                "orphans_after_crashes": crash["orphans"]}
    return measured | {
        "orphans_after_operations": sum(d["consistency"]["orphans"] for d in dbs),
        "change_log_matches_writes": all(d["change_log_entries"] == d["effective_writes"] for d in dbs),
        "goals": GOALS, "goals_met": all(measured[k] <= v for k, v in GOALS.items()), "crash": crash,
        **per_db, "operations": run.operations, "crash_trials": run.crash_trials, "databases": list(run.databases),
        "seed": run.seed, "machine": describe()}


def report_md(result: JsonObject) -> str:
    """``reports/reliability.md``: goals against what was measured, per database and for the crash trials."""
    from ccfg.kg.machine import describe_text

    dbs = [k for k in result["databases"] if k in result]
    lines = ["# Reliability: concurrent admin writers and kill -9 mid-upload", "",
             f"`{result.get('command', 'ccfg bench reliability')}` on {describe_text(result['machine'])}: "
             f"{result['operations']} randomised concurrent admin operations per database ({', '.join(dbs)}), "
             f"mixed with anonymous reads, touch codes and grasps; {result['crash_trials']} crash trials "
             "(`kill -9` of the server's process group during an admin upload of a large mesh, restart, check).", "",
             "| goal | target | measured | met |", "|---|---|---|---|"]
    for name, target in result["goals"].items():
        met = "yes" if result[name] <= target else "no"
        lines.append(f"| {name.replace('_', ' ')} | {target} | {result[name]} | {met} |")
    lines += ["", "| database | admin ops | anonymous | 5xx | no answer | inconsistent rows | orphans | lost writes | "
              "change-log entries / effective writes | duplicate link rows | db check clean |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for k in dbs:
        d, c = result[k], result[k]["consistency"]
        lines.append(f"| {k} | {d['admin_operations']} | {d['anonymous_requests'] + d['probe']['requests']} | "
                     f"{d['server_errors'] + d['probe']['server_errors']} | {d['no_answer']} | "
                     f"{c['inconsistent_rows']} | "
                     f"{c['orphans']} | {d['lost_accepted_writes']} | {d['change_log_entries']} / "
                     f"{d['effective_writes']} | {d['duplicate_link_rows']} | {c.get('db_check_clean', 'n/a')} |")
    errors = [f"{k}: {e}" for k in dbs for e in result[k]["server_error_requests"] + result[k]["probe"]["bad"]]
    lines += ["", "Server errors: " + ("; ".join(errors) if errors else "none")]
    lines += ["", "Admin statuses: " + "; ".join(f"{k}: {_fmt(result[k]['admin_statuses'])}" for k in dbs), ""]
    cr = result["crash"]
    lines += [f"Crash trials: {cr['trials']}, {cr['killed_before_answer']} killed before the answer, "
              f"{cr['files_left_by_kill']} left files on disk at the kill; after the restart "
              f"{cr['orphans']} orphan files, {cr['inconsistent_rows']} rows without files, "
              f"{cr['lost_accepted_writes']} lost accepted uploads.", ""]
    return "\n".join(lines)


def _fmt(statuses: dict[str, dict[str, int]]) -> str:
    return ", ".join(f"{op} " + "/".join(f"{n}x{s}" for s, n in v.items()) for op, v in statuses.items())
