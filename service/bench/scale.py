"""``ccfg bench scale``: touch-code and add-object latency as the knowledge graph grows to 100 000 objects.

The store of ``CCFG_HOME`` (the catalog) is copied into a scratch database — a SQLite file, or a
PostgreSQL database created for the run and dropped after — and grown in steps by **synthetic known
objects**: real rows of ``objects`` (source ``import``, split ``train``, key ``<category>/synthetic-N``),
with the parts (touch codes) and cached auto-encoder embeddings of a catalog training object of their
category (a little noise on ``z``/``z'``), so they are what the attach path draws from the store and what
the GAT reads. At each size the bench measures

* ``touch_code_s``: one prediction (:meth:`~ccfg.models.transfer.predictor.TouchCodePredictor.predict`,
  2048 points of a catalog test object, in millimetres, turned at random) after the predictor has
  followed the store (the version bump of the growth); p50/p90 over ``queries`` predictions;
* ``add_object_s``: :func:`~ccfg.kg.store.edits.store_object` of a labelled mesh (checks, files, rows,
  version bump — what ``POST /v1/admin/objects`` commits), and ``encode_s``, the worker's encoding of it
  afterwards (its embeddings cached, so that the next prediction can attach to it);
* ``synthetic_neighbour_rate``: the fraction of queries whose store neighbours include a synthetic object
  (objects added after training come first in the draw, so all of them should).

``query_plans`` holds the database's plan (SQLite ``EXPLAIN QUERY PLAN``, PostgreSQL ``EXPLAIN``) of
the attach path's store look-ups at the largest size. ``latency_ratio_100k`` is touch-code p50 at the
largest size over that of an ungrown copy of the store measured side by side (each prediction on the
grown store followed by the same one on the copy), so the drift of a shared machine during the run does
not enter it.
"""

from __future__ import annotations

import contextlib
import secrets
import shutil
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import sqlalchemy as sa
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.machine import describe
from ccfg.kg.progress import ProgressFn
from ccfg.service.bench.pipeline import quantiles
from ccfg.service.types import JsonObject

DEFAULT_SIZES = (1768, 10_000, 30_000, 100_000)


@dataclass(frozen=True)
class ScaleRun:
    """What one scale benchmark grows and measures, and with which model.

    Attributes:
        sizes: store sizes (objects) to grow through, ascending.
        queries: touch-code predictions per size.
        adds: objects added per size.
        seed: seeds the synthetic objects and the queries.
        weights_dir: the predictor's checkpoints (default: the shipped ones).
    """

    sizes: Sequence[int] = DEFAULT_SIZES
    queries: int = 10
    adds: int = 5
    seed: int = 0
    weights_dir: Path | None = None

SYNTHETIC_SOURCE = "import"
SYNTHETIC_TAG = "synthetic-"


# ------------------------------------------------------------------------------ scratch stores
def copy_store(src: Engine, dst_url: str) -> Engine:
    """Migrate ``dst_url`` and copy every row of ``src``'s tables into it (ids kept); returns its engine."""
    from ccfg.kg.store import db

    db.upgrade(dst_url)
    dst = db.make_engine(dst_url)
    tables = store.Base.metadata.sorted_tables
    with src.connect() as s_conn, dst.begin() as d_conn:
        for t in reversed(tables):
            d_conn.execute(t.delete())
        for t in tables:
            rows = [dict(r._mapping) for r in s_conn.execute(sa.select(t))]
            for i in range(0, len(rows), 2000):
                d_conn.execute(t.insert(), rows[i : i + 2000])
        _reset_sequences(d_conn, [t.name for t in tables if "id" in t.c and isinstance(t.c.id.type, sa.Integer)])
    return dst


def _reset_sequences(conn: sa.Connection, tables: Sequence[str]) -> None:
    """After rows were written with explicit ids: each table's id sequence past its largest id (PostgreSQL;
    SQLite needs nothing)."""
    if conn.dialect.name != "postgresql":
        return
    for name in tables:
        conn.execute(sa.text(f"SELECT setval(pg_get_serial_sequence('{name}', 'id'), "
                             f"COALESCE((SELECT MAX(id) FROM {name}), 0) + 1, false)"))


@contextlib.contextmanager
def scratch_database(kind: str, server_url: str | None = None) -> Iterator[str]:
    """A URL of an empty scratch database: a SQLite file in a temporary folder, or a PostgreSQL database
    created on ``server_url`` (dropped at the end)."""
    if kind == "sqlite":
        folder = Path(tempfile.mkdtemp(prefix="ccfg-scale-"))
        try:
            yield f"sqlite:///{folder / 'scale.sqlite'}"
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        return
    if not server_url:
        raise ValueError("a PostgreSQL server URL is needed")
    base = sa.make_url(server_url)
    name = f"ccfg_scale_{int(time.time())}_{secrets.token_hex(3)}"
    admin = sa.create_engine(base, isolation_level="AUTOCOMMIT", poolclass=sa.pool.NullPool)
    with admin.connect() as conn:
        conn.execute(sa.text(f'CREATE DATABASE "{name}"'))
    try:
        yield base.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(sa.text("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = :n "
                                 "AND pid <> pg_backend_pid()"), {"n": name})
            conn.execute(sa.text(f'DROP DATABASE IF EXISTS "{name}"'))
        admin.dispose()


# ------------------------------------------------------------------------------ growth
def _templates(engine: Engine, checkpoint: str) -> list[JsonObject]:
    """Catalog training objects with embeddings under ``checkpoint``: their row, parts and vectors."""
    with engine.connect() as c:
        objs = c.execute(
            sa.select(store.Object.id, store.Object.category_id, store.Object.mesh_path, store.Object.mesh_sha256,
                      store.Object.key, store.ObjectEmbedding.label_sha256, store.ObjectEmbedding.dim,
                      store.ObjectEmbedding.z, store.ObjectEmbedding.z_prime)
            .join(store.ObjectEmbedding, store.ObjectEmbedding.object_id == store.Object.id)
            .where(store.Object.source == "catalog", store.Object.split == "train",
                   store.ObjectEmbedding.checkpoint_sha256 == checkpoint)
            .order_by(store.Object.id)).all()
        parts = c.execute(sa.select(store.ObjectPart.object_id, store.ObjectPart.part_template_id,
                                    store.ObjectPart.touch_code, store.ObjectPart.face_count,
                                    store.ObjectPart.area_fraction)).all()
    by_obj: dict[int, list[tuple]] = {}
    for p in parts:
        by_obj.setdefault(p[0], []).append(tuple(p[1:]))
    return [{"id": o[0], "category_id": o[1], "mesh_path": o[2], "mesh_sha256": o[3], "key": o[4],
             "label_sha256": o[5], "dim": o[6], "z": np.frombuffer(o[7], "<f4"), "zp": np.frombuffer(o[8], "<f4"),
             "parts": by_obj[o[0]]} for o in objs if o[0] in by_obj]


def _share_samples(home: Path, template: str, key: str) -> None:
    """Give synthetic object ``key`` its template's sample cache (a hard link, a copy where links fail): every row
    stands for readable files, or the predictor skips it (:mod:`ccfg.models.transfer.files`)."""
    from ccfg.kg.catalog.build import samples_path

    src, dst = samples_path(home, template), samples_path(home, key)
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        dst.hardlink_to(src)
    except OSError:
        shutil.copyfile(src, dst)


def grow(engine: Engine, home: Path, checkpoint: str, n: int, seed: int = 0, chunk: int = 5000) -> int:
    """Add ``n`` synthetic known objects (see the module docstring; their sample caches linked to their
    templates' under ``home``) in one version bump; returns the count."""
    rng = np.random.default_rng(seed)
    temps = _templates(engine, checkpoint)
    if not temps:
        raise RuntimeError("no catalog training object has embeddings under the served auto-encoder")
    with engine.begin() as c:
        start = int(c.scalar(sa.select(sa.func.max(store.Object.id))) or 0) + 1
        pid = int(c.scalar(sa.select(sa.func.max(store.ObjectPart.id))) or 0) + 1
        eid = int(c.scalar(sa.select(sa.func.max(store.ObjectEmbedding.id))) or 0) + 1
        cats: dict[int, str] = {int(i): str(n) for i, n in c.execute(sa.select(store.Category.id, store.Category.name))}
        now = store.utcnow()
        for first in range(0, n, chunk):
            objs, parts, embs = [], [], []
            for i in range(first, min(n, first + chunk)):
                t = temps[int(rng.integers(len(temps)))]
                oid = start + i
                key = f"{cats[t['category_id']]}/{SYNTHETIC_TAG}{oid:07d}"
                _share_samples(home, t["key"], key)
                objs.append({"id": oid, "key": key,
                             "category_id": t["category_id"], "source": SYNTHETIC_SOURCE, "split": "train",
                             "mesh_path": t["mesh_path"], "mesh_sha256": t["mesh_sha256"], "units": "m",
                             "generator_params": {"synthetic_from": t["id"]}, "created_at": now})
                for tid, code, faces, area in t["parts"]:
                    parts.append({"id": pid, "object_id": oid, "part_template_id": tid, "touch_code": code,
                                  "face_count": faces, "area_fraction": area})
                    pid += 1
                noise = rng.normal(scale=0.01, size=(2, t["dim"])).astype("<f4")
                embs.append({"id": eid, "object_id": oid, "checkpoint_sha256": checkpoint,
                             "label_sha256": t["label_sha256"], "dim": t["dim"],
                             "z": (t["z"] + noise[0]).astype("<f4").tobytes(),
                             "z_prime": (t["zp"] + noise[1]).astype("<f4").tobytes(), "created_at": now})
                eid += 1
            c.execute(sa.insert(store.Object), objs)
            c.execute(sa.insert(store.ObjectPart), parts)
            c.execute(sa.insert(store.ObjectEmbedding), embs)
        _reset_sequences(c, ("objects", "object_parts", "object_embeddings"))
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as c:
        c.exec_driver_sql("ANALYZE")  # planner statistics, as autovacuum (PostgreSQL) would gather them
    from ccfg.kg.store.db import session_scope

    with session_scope(engine) as s:
        store.bump_version(s, f"bench scale: {n} synthetic objects")
    return n


def ensure_known_embeddings(engine: Engine, home: Path, weights_dir: Path | None = None) -> int:
    """Encode (and cache in the store) every catalog training object under the served auto-encoder, so
    that each can be a template of synthetic objects; returns how many objects have embeddings."""
    from ccfg.kg.graph.nodes import load_nodes
    from ccfg.kg.store.db import session_scope
    from ccfg.models.transfer.checkpoint import build, load
    from ccfg.models.transfer.embeddings import ensure_embeddings
    from ccfg.models.transfer.train.pipeline import SERVED
    from ccfg.models.weights import weight_path

    wdir = Path(weights_dir) if weights_dir is not None else weight_path(SERVED["autoencoder"]).parent
    from ccfg.models.transfer.autoencoder import TouchAutoEncoder

    ck = load(wdir / SERVED["autoencoder"], "autoencoder")
    ae = build(ck)
    assert isinstance(ae, TouchAutoEncoder)
    with session_scope(engine) as s:
        return len(ensure_embeddings(s, home, ae, ck.sha256, load_nodes(s, split="train", sources=["catalog"])))


def object_count(engine: Engine) -> int:
    with engine.connect() as c:
        return int(c.scalar(sa.select(sa.func.count()).select_from(store.Object)) or 0)


# ------------------------------------------------------------------------------ measurements
def _queries(engine: Engine, home: Path, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    from ccfg.kg.catalog.build import samples_path
    from ccfg.kg.mesh.sampling import load_samples
    from ccfg.models.transfer.evaluate.bench import _random_pose

    with engine.connect() as c:
        keys = list(c.scalars(sa.select(store.Object.key).where(store.Object.split == "test",
                                                                 store.Object.source == "catalog")
                              .order_by(store.Object.id)))
    rng = np.random.default_rng(seed)
    picks = [keys[int(i)] for i in rng.choice(len(keys), size=min(n, len(keys)), replace=False)]
    out = []
    for key in picks:
        s = load_samples(samples_path(home, key))
        rot, shift = _random_pose(rng)
        out.append(((s["xyz"] @ rot.T + shift) * 1000.0, s["normal"] @ rot.T))
    return out


def _upload(engine: Engine, home: Path, i: int) -> Any:
    """A labelled mesh to add: a catalog test object's, its vertices nudged so that each is a new mesh."""
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.kg.ontology.stored import stored_ontology
    from ccfg.kg.store.db import session_scope
    from ccfg.kg.store.edits import check_labelled

    with session_scope(engine) as s:
        key, cat, path = s.execute(
            sa.select(store.Object.key, store.Category.name, store.Object.mesh_path).join(store.Category)
            .where(store.Object.split == "test", store.Object.source == "catalog").order_by(store.Object.id)
            .offset(i % 50).limit(1)).one()
        category = stored_ontology(s).categories[cat]
    lm = read_ply(Path(home) / path)
    v = np.asarray(lm.mesh.vertices) * (1.0 + 1e-4 * (i + 1))
    labels = {"face_labels": [lm.part_names[j] for j in lm.face_part]}
    return check_labelled(f"{key.replace('/', '_')}_{i}.ply", v, np.asarray(lm.mesh.faces), labels, category)


def measure(engine: Engine, home: Path, predictor: Any, queries: list[tuple[np.ndarray, np.ndarray]], adds: range,
            reference: Any = None) -> JsonObject:
    """Touch-code and add-object latency on the store as it is now (``adds``: the indices of the uploads
    added, see ``_upload``); with ``reference`` (a predictor on an ungrown copy of the store) each
    prediction is followed by the same one there, so that the two are measured side by side under the
    same load."""
    from ccfg.kg.store.db import session_scope
    from ccfg.kg.store.edits import store_object

    t0 = time.perf_counter()
    predictor.predict(points=queries[0][0], normals=queries[0][1], units="mm", seed=0)  # follows the store
    follow_s = time.perf_counter() - t0
    times, attach, synth, ref_times, ref_attach = [], [], 0, [], []
    for i, (pts, nrm) in enumerate(queries):
        r = predictor.predict(points=pts, normals=nrm, units="mm", seed=i)
        times.append(r.timings["total"])
        attach.append(r.timings["attach"])
        if reference is not None:
            rr = reference.predict(points=pts, normals=nrm, units="mm", seed=i)
            ref_times.append(rr.timings["total"])
            ref_attach.append(rr.timings["attach"])
        with session_scope(engine) as s:
            nbs = predictor.neighbours(s, 0, {k: v.group for k, v in r.groups.items()})
        synth += any(SYNTHETIC_TAG in nb.node.key for nb in nbs if not nb.in_graph)
    add_t, enc_t = [], []
    for j in adds:
        item = _upload(engine, home, j)
        t0 = time.perf_counter()
        _, oid, _ = store_object(engine, home, item, split="train", source="upload")
        add_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        with session_scope(engine) as s:  # what the worker does after an admin insert
            predictor.add_known(s, oid)
        enc_t.append(time.perf_counter() - t0)
    ref = {"reference_touch_code_s": quantiles(ref_times), "reference_attach_s": quantiles(ref_attach)} if ref_times \
        else {}
    return ref | {"objects": object_count(engine), "touch_code_s": quantiles(times),
            "attach_s": quantiles(attach), "follow_store_s": follow_s, "add_object_s": quantiles(add_t),
            "encode_s": quantiles(enc_t), "synthetic_neighbour_rate": synth / len(queries)}


def query_plans(engine: Engine, predictor: Any) -> JsonObject:
    """The database's plans of the attach path's store look-ups, and whether each uses an index."""
    from ccfg.kg.graph.attach import known_ids_query

    with engine.connect() as c:  # the three categories with the most objects
        cat_ids = list(c.scalars(sa.select(store.Object.category_id).group_by(store.Object.category_id)
                                 .order_by(sa.func.count().desc()).limit(3)))
    plans: JsonObject = {}
    for name, q in known_ids_query(cat_ids, 8, 0, exclude=[1, 2, 3]).items():
        sql = str(q.compile(engine, compile_kwargs={"literal_binds": True}))
        prefix = "EXPLAIN QUERY PLAN " if engine.dialect.name == "sqlite" else "EXPLAIN "
        with engine.connect() as c:  # the driver's own SQL (psycopg's "%%" escape kept), not re-escaped by text()
            rows = [" ".join(str(x) for x in r) for r in c.exec_driver_sql(prefix + sql)]
        text = "\n".join(rows)
        plans[name] = {"plan": rows, "uses_index": ("USING INDEX" in text or "USING COVERING INDEX" in text
                                                    or "Index Scan" in text or "Index Only Scan" in text
                                                    or "Bitmap Index Scan" in text),
                       "full_scan": any(("SCAN objects" in r and "USING" not in r) or "Seq Scan on objects" in r
                                        for r in rows)}
    return plans


def bench_scale_one(src: Engine, home: Path, url: str, run: ScaleRun | None = None, *,
                    reference_url: str | None = None, progress: ProgressFn | None = None) -> JsonObject:
    """The measurements of one database (``url``, empty) grown through ``run.sizes`` (default :class:`ScaleRun`).

    With ``reference_url`` (another empty database of the same kind) the store is copied there too and left
    as it is; every prediction on the grown store is followed by the same one on it, and
    ``latency_ratio_100k`` is the grown store's p50 over the reference's at the largest size (side by side,
    so the machine's drift during the run does not enter the ratio). Without it, the ratio is the largest
    size's p50 over the first size's.
    """
    from ccfg.models.transfer.predictor import TouchCodePredictor

    run = ScaleRun() if run is None else run
    sizes, adds, seed, weights_dir = run.sizes, run.adds, run.seed, run.weights_dir
    engine = copy_store(src, url)
    ref_engine = copy_store(src, reference_url) if reference_url else None
    try:
        predictor = TouchCodePredictor(engine, home, weights_dir)
        reference = TouchCodePredictor(ref_engine, home, weights_dir) if ref_engine is not None else None
        qs = _queries(engine, home, run.queries, seed)
        for pts, nrm in qs:  # warm-up (compiled statements, caches): the first size is not paying for it
            for p in (predictor, reference):
                if p is not None:
                    p.predict(points=pts, normals=nrm, units="mm", seed=0)
        rows: list[JsonObject] = []
        for n, size in enumerate(sizes):
            have = object_count(engine)
            t0 = time.perf_counter()
            added = grow(engine, home, predictor.ae_ck.sha256, size - have, seed + n) if size > have else 0
            grow_s = time.perf_counter() - t0
            rows.append(measure(engine, home, predictor, qs, range(n * adds, (n + 1) * adds), reference)
                        | {"target": size, "added": added, "grow_s": grow_s})
            if progress:
                progress(n + 1, len(sizes), f"{engine.dialect.name}: {rows[-1]['objects']} objects")
        plans = query_plans(engine, predictor)
    finally:
        engine.dispose()
        if ref_engine is not None:
            ref_engine.dispose()
        from ccfg.kg.catalog.build import catalog_dir

        for linked in (catalog_dir(home) / "samples").glob(f"*/{SYNTHETIC_TAG}*.npz"):  # the run's store is gone
            linked.unlink(missing_ok=True)
    base: JsonObject = rows[-1] if reference_url else rows[0]
    def ref(name: str) -> float:  # the reference copy's figure where it ran beside, else the store's own
        return float(base[f"reference_{name}" if f"reference_{name}" in base else name]["p50"])

    first, first_attach = ref("touch_code_s"), ref("attach_s")
    last = rows[-1]["touch_code_s"]["p50"]
    return {"dialect": engine.dialect.name, "sizes": rows, "latency_ratio_100k": last / first,
            "ratio_against": "the ungrown store, side by side" if reference_url else "the first size",
            "attach_ratio_100k": rows[-1]["attach_s"]["p50"] / first_attach,
            "add_object_s": max(r["add_object_s"]["p50"] for r in rows), "query_plans": plans}


def bench_scale(src: Engine, home: Path, postgres_url: str | None, run: ScaleRun | None = None, *,
                progress: ProgressFn | None = None) -> JsonObject:
    """:func:`bench_scale_one` on SQLite and (with ``postgres_url``, a server URL) PostgreSQL; the
    top-level figures are the worse of the two."""
    run = ScaleRun() if run is None else run
    ensure_known_embeddings(src, home, run.weights_dir)
    out: JsonObject = {}
    for kind in ("sqlite", "postgresql") if postgres_url else ("sqlite",):
        with scratch_database(kind, postgres_url) as url, scratch_database(kind, postgres_url) as ref_url:
            out[kind] = bench_scale_one(src, home, url, run, reference_url=ref_url, progress=progress)
    dbs = [out[k] for k in ("sqlite", "postgresql") if k in out]
    return {"latency_ratio_100k": max(d["latency_ratio_100k"] for d in dbs),
            "add_object_s": max(d["add_object_s"] for d in dbs), **out, "sizes": list(run.sizes),
            "queries": run.queries, "adds": run.adds, "goal": {"latency_ratio_100k": 1.2, "add_object_s": 0.05},
            "machine": describe()}
