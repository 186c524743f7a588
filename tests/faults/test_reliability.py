"""Concurrent admin writers and ``kill -9`` mid-upload, for real (issue 19), with the functions of ``ccfg bench
reliability`` at small counts: real ``ccfg serve`` processes over a tiny home, SQLite and PostgreSQL.

8 identical uploads, links ((a, b) and (b, a) too) and deletes in parallel, anonymous reads beside them: one
201 (200) and 409s (404s), never a 5xx; the store consistent after (``ccfg db check`` clean, no row without
files, no file without a row), one change-log entry per effective write, every anonymous endpoint 2xx/4xx.
Three crash trials: the upload killed early, midway and while its files are on disk and its row waits on the
store's write lock; the next start's sweep leaves the store consistent, without orphans.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from ccfg.service.bench.reliability import (
    Crash,
    Op,
    Record,
    Server,
    consistency,
    crash_summary,
    crash_trials,
    database,
    mug_ply,
    probe_anonymous,
    run_burst,
    serve,
    store_state,
    tally,
)

MESH = mug_ply(3)


@pytest.fixture(params=["sqlite", "postgresql"])
def store(request: pytest.FixtureRequest, reliability_template: Path, tmp_path: Path) -> Iterator[tuple[Path, str]]:
    """A copy of the tiny home and its store on the parameter's database (PostgreSQL: a scratch database)."""
    home = Path(shutil.copytree(reliability_template, tmp_path / "home"))
    server = request.getfixturevalue("postgres_server") if request.param == "postgresql" else None
    with database(request.param, home, server) as url:
        yield home, url


def statuses(records: list[Record], kind: str) -> list[int]:
    return sorted(r.status for r in records if r.op.kind == kind)


def burst(server: Server, ops: list[Op], reads: list[str]) -> list[Record]:
    """``ops`` at once, anonymous reads of ``reads`` beside them."""
    return run_burst(server, ops + [Op("read", p) for p in reads], lambda seed: MESH)


def test_parallel_identical_writes(store: tuple[Path, str]) -> None:
    home, url = store
    before = store_state(url)
    with serve(home, url, home / "serve.log") as s:
        records = burst(s, [Op("upload", 3)] * 8, ["/v1/objects?category=mug", "/v1/catalog/stats"])
        assert statuses(records, "upload") == [201] + [409] * 7
        key = next(r.body["key"] for r in records if r.status == 201)
        same = ("shape", ("mug/0000", "hammer/0000"), "objects")
        records += burst(s, [Op("link", same)] * 8, ["/v1/similarity-links", f"/v1/graph/neighbours/{key}"])
        swapped = [Op("link", ("layout", ends, "objects")) for ends in [(key, "mug/0001"), ("mug/0001", key)] * 4]
        records += burst(s, swapped, [f"/v1/objects/{key}", f"/v1/objects/{key}/mesh"])
        assert statuses(records, "link") == [201, 201] + [409] * 14
        deletes = burst(s, [Op("delete", key)] * 8, [f"/v1/graph/neighbours/{key}", f"/v1/objects/{key}",
                                                      f"/v1/objects/{key}/mesh", "/v1/objects?category=mug"])
        assert statuses(deletes, "delete") == [200] + [404] * 7
        records += deletes + burst(s, [Op("upload", 4)], [])  # an uploaded object the probe reads and grasps
        after = store_state(url)
        probe = probe_anonymous(s, sorted(after.objects))
    counts = tally(records, before, after)
    bad = sorted({f"{r.status} {r.op.kind} {r.op.target}" for r in records if r.status >= 500 or r.status == 0})
    assert counts["server_errors"] == 0 and counts["no_answer"] == 0, bad
    assert probe["server_errors"] == 0, probe["bad"]
    assert set(probe["statuses"]) <= {"200", "201"}, probe["statuses"]  # the stored objects all answer
    assert counts["lost_accepted_writes"] == 0, counts["lost"]
    assert counts["duplicate_link_rows"] == 0 and not counts["double_accepted_objects"]
    # upload, two links, a delete (its layout link cascades), an upload: one entry and one version step each
    assert counts["effective_writes"] == counts["change_log_entries"] == counts["kg_version_steps"] == 5, counts
    assert {r.status for r in records if not r.admin} <= {200, 404}, counts["anonymous_statuses"]
    check = consistency(home, url)
    assert check["own"] == {"rows_without_files": [], "files_without_rows": []}, check["own"]
    assert check["db_check_clean"], check["db_check"]


def test_crash_trials(reliability_template: Path, tmp_path: Path) -> None:
    """``kill -9`` early in an upload, midway, and with its files written and its INSERT waiting on the write lock
    (SQLite); the next start leaves no orphan, no row without files, nothing accepted lost."""
    home = Path(shutil.copytree(reliability_template, tmp_path / "home"))
    with database("sqlite", home) as url:
        out = crash_trials(home, url, lambda t: [Crash(0.1 * t), Crash(0.6 * t), Crash(t + 0.5, held=True)],
                           lambda i: mug_ply(600 + i, 2))
    runs = out["runs"]
    summary = crash_summary(runs)
    assert runs[2]["upload_status"] == 0 and runs[2]["files_left_by_kill"] > 0, runs[2]  # the window was hit
    assert summary["orphans"] == 0, [r["own"]["files_without_rows"] for r in runs]
    assert summary["inconsistent_rows"] == 0 and summary["lost_accepted_writes"] == 0, runs
    assert all(r["after_restart_statuses"] == [200, 200] for r in runs), runs
    assert all(r["db_check_clean"] for r in runs), [r["db_check"] for r in runs]
