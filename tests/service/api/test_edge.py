"""The HTTP edge on a live uvicorn server: no ``server`` banner, uvicorn's own refusals as problem documents
with the security headers, ``HEAD`` on every ``GET`` route, chunked bodies over the limit 413."""

from __future__ import annotations

import asyncio
import json
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from ccfg.service.api.dispatch import read_body
from ccfg.service.api.edge import SECURITY_HEADERS
from ccfg.service.problems import Problem
from tests.service.conftest import live_server, settings_for

LIMIT = 64 * 1024


@pytest.fixture(scope="module")
def served(migrated_sqlite_ontology: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    """The app on a store with the ontology and no objects, uploads limited to :data:`LIMIT` bytes."""
    home = tmp_path_factory.mktemp("edge_home")
    shutil.copyfile(migrated_sqlite_ontology, home / "ccfg.sqlite")
    with live_server(settings_for(home, warm_up=False, max_upload_bytes=LIMIT), wait_ready=False) as client:
        yield client


def raw(client: httpx.Client, request: bytes) -> tuple[int, dict[str, str], bytes]:
    """Send ``request`` bytes as they are; the answer's status, headers (lower-case names) and body."""
    with socket.create_connection((client.base_url.host, client.base_url.port), timeout=30) as conn:
        conn.sendall(request)
        data = b""
        try:
            while chunk := conn.recv(65536):
                data += chunk
        except ConnectionResetError:
            pass
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict((k.strip().lower(), v.strip()) for k, _, v in (line.partition(":") for line in lines[1:]))
    return int(lines[0].split()[1]), headers, body


def assert_problem(status: int, headers: dict[str, str], body: bytes, expected: int) -> dict:
    assert status == expected, body
    assert headers["content-type"] == "application/problem+json"
    assert "server" not in headers
    for name, value in SECURITY_HEADERS:
        assert headers[name.decode()] == value.decode()
    assert "default-src 'none'" in headers["content-security-policy"]
    doc = json.loads(body)
    assert doc["status"] == expected and doc["type"].startswith("/problems/") and doc["detail"]
    return doc


@pytest.mark.parametrize("request_bytes, status, words", [
    (b"GET /v1/" + b"a" * 1_000_000 + b" HTTP/1.1\r\nHost: localhost\r\n\r\n", 414, "request line is more than"),
    (b"GET /health HTTP/1.1\r\nHost: localhost\r\nHost: evil.example\r\n\r\n", 400, "not valid HTTP/1.1"),
    (b"GARBAGE\r\n\r\n", 400, "not valid HTTP/1.1"),
    (b"GET /health HTTP/1.1\r\n\r\n", 400, "not valid HTTP/1.1"),
    (b"POST /v1/touch-codes HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\n"
     b"Transfer-Encoding: chunked\r\n\r\nZZZ\r\n", 400, "not valid HTTP/1.1"),
    (b"GET /health HTTP/1.1\r\n" + b"X-A: b\r\n" * 12_000 + b"Host: localhost\r\n\r\n", 431, "headers are"),
], ids=["1MB-url", "duplicate-host", "malformed-line", "no-host", "bad-chunk", "many-headers"])
def test_refusals_below_the_app_are_problem_documents(served, request_bytes, status, words):
    doc = assert_problem(*raw(served, request_bytes), status)
    assert words in doc["detail"]


def test_no_server_banner(served):
    for r in (served.get("/health"), served.get("/v1/nope"), served.post("/v1/grasps", json={})):
        assert "server" not in r.headers, r.headers


def _get_paths(client: httpx.Client) -> list[str]:
    spec = client.get("/openapi.json").json()
    paths = [p for p, ops in spec["paths"].items() if "get" in ops]
    return [p.replace("{", "").replace("}", "") for p in paths] + ["/", "/docs", "/openapi.json"]


def test_head_answers_every_get_route_as_get_without_the_body(served):
    paths = _get_paths(served)
    assert len(paths) > 15
    for path in paths:
        get, head = served.get(path), served.head(path)
        assert head.status_code == get.status_code, path
        assert head.content == b"", path
        assert head.headers.get("content-type") == get.headers.get("content-type"), path
        if "content-length" in get.headers:
            assert head.headers["content-length"] == get.headers["content-length"], path
    assert served.head("/v1/grasps").status_code == 405  # a POST route: HEAD is GET, which it does not take


def _chunks(data: bytes, size: int = 8192) -> Iterator[bytes]:
    for i in range(0, len(data), size):
        yield data[i:i + size]


@pytest.mark.parametrize("path, kind, body", [
    ("/v1/grasps", "multipart/form-data; boundary=b",
     b'--b\r\nContent-Disposition: form-data; name="mesh"; filename="m.ply"\r\n\r\n' + b"x" * (2 * LIMIT)
     + b"\r\n--b--\r\n"),
    ("/v1/touch-codes", "multipart/form-data; boundary=b",
     b'--b\r\nContent-Disposition: form-data; name="mesh"; filename="m.ply"\r\n\r\n' + b"x" * (2 * LIMIT)
     + b"\r\n--b--\r\n"),
    ("/v1/touch-codes", "application/json", b'{"points": [' + b"[0, 0, 0]," * LIMIT + b"[0, 0, 0]]}"),
], ids=["grasps-form", "touch-codes-form", "touch-codes-json"])
def test_a_chunked_body_over_the_limit_is_413(served, path, kind, body):
    r = served.post(path, content=_chunks(body), headers={"content-type": kind})
    assert "content-length" not in r.request.headers and r.request.headers["transfer-encoding"] == "chunked"
    assert r.status_code == 413, r.text
    assert r.headers["content-type"] == "application/problem+json"
    assert r.json()["detail"] == f"the request body is larger than the limit of {LIMIT} bytes"
    assert r.json()["limit"] == LIMIT


class _Unreadable:
    """A request whose multipart parser fails with ``message``."""

    headers = {"content-type": "multipart/form-data; boundary=b"}

    def __init__(self, message: str) -> None:
        self.message = message

    async def form(self, **_: int) -> None:
        raise ValueError(self.message)


@pytest.mark.parametrize("message, detail", [
    ("", "the multipart body cannot be read (malformed)"),
    ("  ", "the multipart body cannot be read (malformed)"),
    ("Missing boundary", "the multipart body cannot be read: Missing boundary"),
])
def test_an_unreadable_form_never_ends_in_a_dangling_colon(message, detail):
    with pytest.raises(Problem) as exc:
        asyncio.run(read_body(_Unreadable(message)))  # type: ignore[arg-type]
    assert exc.value.status == 400 and exc.value.detail == detail


def _mug_ply(tmp_path: Path) -> bytes:
    from ccfg.kg.catalog.shapes import generate

    generate("mug", 0).mesh.write_ply(tmp_path / "mug.ply")
    return (tmp_path / "mug.ply").read_bytes()


@pytest.mark.parametrize("z, words", [
    ("5", "mug.ply: support plane z=5 m is more than 5 cm outside the object's extent along z ("),
    ("1e308", None),  # refused by the schema's bound or by the extent check: a 422 either way, never a dump
])
def test_a_support_plane_the_object_cannot_rest_on_is_422(served, tmp_path, z, words):
    r = served.post("/v1/grasps", files={"mesh": ("mug.ply", _mug_ply(tmp_path))},
                    data={"category": "mug", "support_plane_z": z, "units": "m"})
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == "application/problem+json"
    assert "pydantic" not in r.text and "validation errors for" not in r.text
    if words:
        assert r.json()["detail"].startswith(words), r.json()


def test_zero_length_normals_are_422(served):
    points = [[0.01 * (i % 5), 0.01 * (i // 5 % 5), 0.01 * (i // 25)] for i in range(128)]
    normals = [[0.0, 0.0, 1.0]] * 127 + [[0.0, 0.0, 0.0]]
    r = served.post("/v1/touch-codes", json={"points": points, "normals": normals})
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "normals must have a length: 1 of 128 are zero (the first is row 127)"
