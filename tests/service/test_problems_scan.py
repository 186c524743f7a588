"""Problem documents say nothing of the server: :func:`ccfg.service.problems.scrub` (home and code paths,
pydantic dumps) and the suite-wide scan of every problem document (:mod:`tests.problem_scan`)."""

from __future__ import annotations

import httpx
import pytest
from pydantic import BaseModel, ConfigDict, ValidationError

from ccfg.service import problems
from ccfg.service.problems import hide_path, problem_body, scrub
from tests import problem_scan


class _Finite(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False)
    x: float
    y: float
    n: int


def _dump() -> str:
    with pytest.raises(ValidationError) as err:
        _Finite(x=float("nan"), y=float("inf"), n="many")  # type: ignore[arg-type]
    return str(err.value)


def test_home_paths_are_named_not_shown(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    hide_path(home, "$CCFG_HOME")
    body = problem_body(500, f"cannot read {home}/catalog/meshes/mug/upload-1.ply", "/problems/store-inconsistent",
                        "/v1/grasps", errors=[{"loc": ["x"], "msg": f"no sample cache at {home.resolve()}/s"}])
    text = str(body)
    assert str(home) not in text and str(home.resolve()) not in text
    assert body["detail"] == "cannot read $CCFG_HOME/catalog/meshes/mug/upload-1.ply"
    assert body["errors"][0]["msg"] == "no sample cache at $CCFG_HOME/s"
    # a sibling that merely starts like the home is not the home
    assert scrub(f"{home}ly/x and {home}.") == f"{home}ly/x and $CCFG_HOME."


def test_code_and_environment_paths_are_named():
    import sys

    text = scrub(f"no checkpoint {problems.__file__} in {sys.prefix}/lib")
    assert text == "no checkpoint <ccfg>/service/problems.py in <python>/lib", text


def test_a_validator_dump_becomes_one_line():
    dump = _dump()
    assert "errors.pydantic.dev" in dump and "3 validation errors for _Finite" in dump
    body = problem_body(422, f"mug.ply: {dump}", "/problems/synthesis-input")
    detail = body["detail"]
    assert "pydantic" not in detail and "validation error" not in detail and "\n" not in detail
    assert detail.startswith("mug.ply: 3 invalid values: x (Input should be a finite number); y ("), detail
    assert "n (Input should be a valid integer" in detail and "input_value" not in detail


def test_the_app_hides_its_home(tmp_path):
    from fastapi import FastAPI

    from ccfg.service.settings import Settings

    app = FastAPI()
    app.state.settings = Settings(home=tmp_path / "served", database_url="sqlite://")
    problems.install(app)
    assert "$CCFG_HOME/x" == scrub(f"{tmp_path / 'served'}/x")


def _answer(kind: str, body: bytes, path: str = "/v1/grasps") -> httpx.Response:
    return httpx.Response(500, headers={"content-type": kind}, content=body,
                          request=httpx.Request("POST", f"http://testserver{path}"))


def test_the_scan_finds_paths_and_dumps(tmp_path):
    scan = problem_scan.ProblemScan()
    scan.hide(tmp_path)
    scan.check_response(_answer("application/problem+json", b'{"status": 500, "detail": "ok"}'))
    assert scan.seen == 1 and not scan.findings
    scan.check_response(_answer("application/problem+json",
                                f'{{"status": 500, "detail": "cannot read {tmp_path}/m.ply"}}'.encode()))
    job = f'{{"state": "failed", "error": {{"status": 500, "detail": "{tmp_path}/x"}}}}'.encode()
    scan.check_response(_answer("application/json", job, "/v1/jobs/1"))
    scan.check_response(_answer("application/json", b'{"detail": "1 validation error for Grasp"}'))
    assert scan.seen == 3 and len(scan.findings) == 3
    assert "POST /v1/grasps -> 500" in scan.findings[0] and str(tmp_path) in scan.findings[0]
    assert "/v1/jobs/1" in scan.findings[1] and "validator dump" in scan.findings[2]


def test_the_scan_is_installed_on_every_client():
    from fastapi.testclient import TestClient

    assert httpx.Client.send is problem_scan._scanned_send
    assert TestClient.send is problem_scan._scanned_send  # Starlette's client is an httpx.Client
    assert problem_scan.REPO.as_posix() in problem_scan.SCAN.paths
