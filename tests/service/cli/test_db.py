"""``ccfg db check`` and ``ccfg db repair``: a row whose file is deleted is reported, then repaired; an orphan
file is removed; exit 1 while something is wrong; a broken store is one ``error:`` line, no traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import sqlalchemy as sa
import typer
from typer.testing import CliRunner

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.store import edits
from ccfg.service.cli.db import db_app
from tests.kg.store.test_concurrency import mug

app = typer.Typer()
app.add_typer(db_app, name="db")


def ccfg(*args: str) -> tuple[int, str]:
    r = CliRunner().invoke(app, ["db", *args])
    return r.exit_code, r.output


@pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)
def test_check_reports_then_repair_fixes(db_engine_ontology: sa.Engine, ccfg_home: Path):
    key = edits.store_object(db_engine_ontology, ccfg_home, mug(1))[0]
    assert ccfg("check") == (0, "1 objects: all files present and readable, no stray files\n")
    samples_path(ccfg_home, key).unlink()
    orphan = ccfg_home / "catalog" / "meshes" / "mug" / "upload-000000000000.ply"
    orphan.write_bytes(b"x")
    rc, out = ccfg("check", "--json")
    report = json.loads(out)
    assert rc == 1 and report["ok"] is False
    assert report["faults"] == [{"key": key, "source": "upload", "file": "samples", "state": "missing"}]
    assert [o["path"] for o in report["orphans"]] == ["catalog/meshes/mug/upload-000000000000.ply"]
    rc, out = ccfg("repair")
    assert rc == 0, out
    assert f"regenerated samples of {key}" in out and "removed catalog/meshes/mug/upload-000000000000.ply" in out
    assert samples_path(ccfg_home, key).is_file() and not orphan.exists()
    assert ccfg("check")[0] == 0


def test_a_store_without_tables_is_one_line(ccfg_home: Path, tmp_path: Path):
    rc, out = ccfg("check", "--url", f"sqlite:///{tmp_path / 'empty.sqlite'}")
    assert rc == 1 and out.startswith("error: cannot check the store: no such table") and "Traceback" not in out
