"""The pipeline, load and scale benchmarks on the small service store, for real (few objects, short runs),
and the report made from their results."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.bench import load, pipeline, scale
from ccfg.service.bench.report import write_report
from tests.service.conftest import make_home, one_error_line


@pytest.fixture(scope="module")
def bench_home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_home(store_template, tmp_path_factory.mktemp("bench") / "home")


@contextmanager
def bench_env(home: Path) -> Iterator[Path]:
    """The bench store as the process's (and its child services') settings; few optimiser steps served."""
    from ccfg.kg.settings import get_settings

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CCFG_HOME", str(home))
        mp.setenv("CCFG_DATABASE_URL", f"sqlite:///{home / 'ccfg.sqlite'}")
        mp.setenv("CCFG_SYNTHESIS_STEPS", "[10,20]")
        get_settings.cache_clear()
        try:
            yield home
        finally:
            get_settings.cache_clear()


@pytest.fixture(scope="module")
def pipeline_run(bench_home: Path, ycb_dir: Path) -> tuple[list, dict]:
    """One short pipeline benchmark (a catalog mug and a YCB mug, once each, over HTTP): its objects and result."""
    with bench_env(bench_home):
        objects = pipeline.catalog_objects(bench_home, ("mug",), 1) + pipeline.scan_objects(("025_mug",))
        return objects, pipeline.bench_pipeline(objects, repeats=1, k_beside=2, http=True, verify=False)


@pytest.fixture(scope="module")
def load_run(bench_home: Path) -> dict:
    """A short load benchmark (3 clients, 4 s, micro-batching on and off) on three stored test objects."""
    with bench_env(bench_home):
        engine = db.make_engine()
        try:
            with db.session_scope(engine) as s:
                keys = list(s.scalars(sa.select(store.Object.key).where(store.Object.split == "test").limit(3)))
        finally:
            engine.dispose()
        return load.bench_load(keys, clients=3, seconds=4.0)


def _scale_run(home: Path, url: str) -> dict:
    """The scale benchmark on the empty database ``url`` grown by 600 synthetic objects, with the synthetic rows
    it left there (``rows``: key and embedding size) and the starting size (``n0``)."""
    from ccfg.kg.settings import get_settings

    src = db.make_engine(f"sqlite:///{home / 'ccfg.sqlite'}")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CCFG_DATABASE_URL", url)
        get_settings.cache_clear()
        try:
            scale.ensure_known_embeddings(src, home)
            n0 = scale.object_count(src)
            r = scale.bench_scale_one(src, home, url, scale.ScaleRun(sizes=(n0, n0 + 600), queries=2, adds=1))
        finally:
            src.dispose()
            get_settings.cache_clear()
    check = db.make_engine(url)
    try:
        with check.connect() as c:
            rows = c.execute(sa.select(store.Object.key, store.ObjectEmbedding.dim)
                             .join(store.ObjectEmbedding, store.ObjectEmbedding.object_id == store.Object.id)
                             .where(store.Object.key.like(f"%/{scale.SYNTHETIC_TAG}%"))).all()
    finally:
        check.dispose()
    return {"result": r, "n0": n0, "rows": [tuple(row) for row in rows]}


@pytest.fixture(scope="module")
def scale_sqlite(bench_home: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    return _scale_run(bench_home, f"sqlite:///{tmp_path_factory.mktemp('scale') / 'scale.sqlite'}")


@pytest.fixture(scope="module")
def scale_postgres(bench_home: Path, postgres_database: str) -> dict:
    engine = sa.create_engine(postgres_database, poolclass=sa.pool.NullPool)
    with engine.begin() as conn:  # the session's database, emptied
        conn.execute(sa.text("DROP SCHEMA public CASCADE"))
        conn.execute(sa.text("CREATE SCHEMA public"))
    engine.dispose()
    return _scale_run(bench_home, postgres_database)


def test_pipeline_stages_ours_and_paper_config(pipeline_run: tuple[list, dict]) -> None:
    objects, r = pipeline_run
    assert [o.group for o in objects] == ["catalog", "ycb"]
    for stage in ("data_s", "transfer_s", "grasp_s", "end_to_end_s"):
        assert r[stage]["p50"] > 0 and r[stage]["p90"] >= r[stage]["p50"]
        # the headline is the worse group
        assert r[stage]["p50"] == max(r[g][stage]["p50"] for g in ("catalog", "ycb"))
    for g in ("catalog", "ycb"):
        ratio = r[g]["paper_config_ratio"]
        assert set(ratio) == {"transfer", "grasp", "end_to_end"} and all(v > 0 for v in ratio.values())
        assert r[g]["k8"]["grasp_s"]["n"] == 1 and "end_to_end_s" in r[g]["k8"]
    # end to end over HTTP, once per object (no stage timed against another: that is the benchmark's job, and
    # two stages measured apart can come in either order on a loaded machine)
    assert r["catalog"]["end_to_end_s"]["n"] == 1
    assert r["paper_s"] == pipeline.PAPER_S and "cpu" in r["machine"]
    assert r["verify"] == {"skipped": "verify not asked"}  # verify rows: tests/service/bench/test_pipeline_verify.py


def test_load_batching_on_and_off(load_run: dict) -> None:
    r = load_run
    for mode in ("batching_on", "batching_off"):
        m = r[mode]
        assert m["errors"] == 0 and m["requests_ok"] >= 1, m
        assert m["throughput_rps"] == pytest.approx(m["requests_ok"] / m["wall_s"])
        assert m["p99_s"] >= m["p50_s"] > 0
    assert r["batching_off"]["worker_stats"]["largest_batch"] == 1
    assert r["errors"] == 0 and r["throughput_rps"] == r["batching_on"]["throughput_rps"]


@pytest.mark.parametrize("kind", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def test_scale_synthetic_objects_are_drawn_and_indexed(kind: str, request: pytest.FixtureRequest) -> None:
    run = request.getfixturevalue(f"scale_{kind}")
    r, n0 = run["result"], run["n0"]
    first, grown = r["sizes"]
    assert first["added"] == 0 and first["synthetic_neighbour_rate"] == 0.0
    assert grown["added"] == 600 - 1 and grown["objects"] == n0 + 600 + 1  # one object added at each size
    assert grown["synthetic_neighbour_rate"] == 1.0  # objects added after training come first in the draw
    assert 0 < first["add_object_s"]["p50"] < 5 and grown["encode_s"]["p50"] > 0
    assert r["latency_ratio_100k"] == pytest.approx(grown["touch_code_s"]["p50"] / first["touch_code_s"]["p50"])
    assert set(r["query_plans"]) == {"newest", "catalog"}
    for plan in r["query_plans"].values():
        assert plan["uses_index"] and not plan["full_scan"], plan["plan"]
    rows = run["rows"]
    assert len(rows) == 599 and all(d > 0 for _, d in rows)  # real rows, each with its embeddings


def test_report_from_the_three(pipeline_run: tuple[list, dict], load_run: dict, scale_sqlite: dict,
                               scale_postgres: dict, tmp_path: Path) -> None:
    runs = {"sqlite": scale_sqlite["result"], "postgresql": scale_postgres["result"]}
    scale_results = {"latency_ratio_100k": max(r["latency_ratio_100k"] for r in runs.values()),
                     "add_object_s": max(r["add_object_s"] for r in runs.values()),
                     "sizes": [scale_sqlite["n0"], scale_sqlite["n0"] + 600], **runs}
    paths = write_report(pipeline_run[1], load_run, scale_results, out=tmp_path / "benchmarks.json",
                         docs=tmp_path / "docs")
    rep = json.loads(paths[0].read_text())
    p = rep["pipeline"]
    assert {"data_s", "transfer_s", "grasp_s", "end_to_end_s", "paper_config_ratio", "catalog", "ycb"} <= set(p)
    assert set(p["paper_config_ratio"]) == {"transfer", "grasp", "end_to_end"}
    assert {"throughput_rps", "p99_s", "errors", "batching_on", "batching_off"} <= set(rep["load"])
    assert {"latency_ratio_100k", "add_object_s", "sqlite"} <= set(rep["scale"])
    md = paths[1].read_text()
    assert "| touch-code transfer |" in md and "grasps/s" in md and "index used: True" in md
    from PIL import Image

    for png in paths[2:]:
        img = np.asarray(Image.open(png).convert("L"))
        assert img.shape[0] > 300 and img.std() > 10  # a drawn chart, not a blank page


def test_cli_refuses_bad_arguments(run_cli, tmp_path: Path) -> None:
    for args, word in ((["bench", "scale", "--sizes", "5000,100"], "ascending"),
                       (["bench", "scale", "--sizes", "a,b"], "integers"),
                       (["bench", "report", "--pipeline", str(tmp_path / "nope.json")], "no such file")):
        one_error_line(*run_cli(*args)[::2], word)
