"""``ccfg ontology load``: idempotent, and bad input is one error line."""

import pytest
from typer.testing import CliRunner

from ccfg.kg.ontology import DATA_FILE
from ccfg.service.cli import app


def test_cli_load_twice(sqlite_url):
    from ccfg.kg.store import db

    db.upgrade(sqlite_url)
    first = CliRunner().invoke(app, ["ontology", "load"])
    assert first.exit_code == 0 and "knowledge-graph version 1" in first.stdout, first.output
    second = CliRunner().invoke(app, ["ontology", "load", str(DATA_FILE)])
    assert second.exit_code == 0 and "nothing changed" in second.stdout, second.output


@pytest.mark.parametrize("case", ["missing file", "not migrated"])
def test_cli_errors_are_one_line(sqlite_url, tmp_path, case):
    args = [str(tmp_path / "nope.yaml")] if case == "missing file" else []
    r = CliRunner().invoke(app, ["ontology", "load", *args])
    assert r.exit_code == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in r.output
    assert ("nope.yaml" if case == "missing file" else "ccfg db upgrade") in lines[0]
