"""The pipeline bench's verify-off / verify-on rows (service/bench/pipeline.py) against a stand-in client:
what is sent (the option, one seed per pass), what is counted (held, cached, fallback) and the goals."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ccfg.service.bench import pipeline


class FakeResponse:
    def __init__(self, status: int, doc: dict[str, Any]) -> None:
        self.status_code, self._doc, self.text = status, doc, str(doc)

    def json(self) -> dict[str, Any]:
        return self._doc


class FakeClient:
    """Answers like POST /v1/grasps: with verify, the best candidate held (cached on a seed seen before)."""

    def __init__(self) -> None:
        self.sent: list[dict[str, str]] = []

    def post(self, url: str, files: Any, data: dict[str, str], timeout: float) -> FakeResponse:
        seen = any(d.get("seed") == data["seed"] and d.get("verify") == "true" for d in self.sent)
        self.sent.append(dict(data))
        verified = ({"held": True, "cached": seen} if data.get("verify") == "true" else None)
        grasps = [{"verified": verified, "fallback": {"level": "grasp"} if "bowl" in files["mesh"][0] else None},
                  {"verified": None, "fallback": None}]
        return FakeResponse(201, {"grasps": grasps, "timings": {"synthesis": 0.1}})


@pytest.fixture
def objects(tmp_path: Path) -> list[pipeline.BenchObject]:
    out = []
    for name, group in (("mug", "catalog"), ("bowl", "ycb")):
        path = tmp_path / f"{name}.ply"
        path.write_bytes(b"ply")
        out.append(pipeline.BenchObject(name, path, group))
    return out


def test_verify_rows_send_off_then_on_with_a_seed_per_pass(objects):
    client = FakeClient()
    names: list[str] = []
    rows = pipeline.verify_rows(client, "http://x", objects, repeats=2, k=8, seed=5, progress=names.append)
    assert [(d["verify"], d["seed"], d["k"]) for d in client.sent] == [
        ("false", "5", "8"), ("true", "5", "8"), ("false", "5", "8"), ("true", "5", "8"),
        ("false", "6", "8"), ("true", "6", "8"), ("false", "6", "8"), ("true", "6", "8")]
    assert names == ["mug", "bowl", "mug", "bowl"] and len(rows) == 4
    assert all(r["off"] > 0 and r["on"] > 0 for r in rows)
    assert rows[0]["on_answer"] == {"verified": 1, "cached": 0, "held_best": True, "fallback": False}
    assert rows[1]["on_answer"]["cached"] == 1  # the second object of a pass shares the pass's seed here
    assert rows[1]["on_answer"]["fallback"] and rows[0]["off_answer"]["verified"] == 0


def test_verify_block_quantiles_goals_and_groups(objects):
    rows = pipeline.verify_rows(FakeClient(), "http://x", objects, repeats=1, k=8)
    rows[0]["on"], rows[1]["on"] = 1.0, 5.0  # p50 3.0 s, p90 4.6 s
    block = pipeline.verify_block(rows, 8, {"p50": 0.45, "p90": 0.6, "n": 2})
    on = block["end_to_end_verify_on_s"]
    assert on["p50"] == pytest.approx(3.0) and on["p90"] == pytest.approx(4.6) and on["n"] == 2
    assert block["goals_met"] == {"grasp_verify_off_p50": True, "end_to_end_verify_on_p50": False,
                                  "end_to_end_verify_on_p90": False}
    assert block["verify_on_held_best"] == 2 and block["fallback"] == 1 and block["k"] == 8
    assert set(block["groups"]) == {"catalog", "ycb"} and block["groups"]["ycb"]["fallback"] == 1
    assert pipeline.verify_block(rows, 8, None)["goals_met"]["grasp_verify_off_p50"] is None


def test_an_answer_without_candidates_counts_nothing():
    assert pipeline.verdicts({}) == {"verified": 0, "cached": 0, "held_best": False, "fallback": False}


class FailingVerify(FakeClient):
    """A service whose verify step fails (a 500): the row keeps the error, the run goes on."""

    def post(self, url: str, files: Any, data: dict[str, str], timeout: float) -> FakeResponse:
        if data.get("verify") == "true":
            self.sent.append(dict(data))
            return FakeResponse(500, {"title": "internal"})
        return super().post(url, files, data, timeout)


def test_a_failing_verify_request_is_kept_as_an_error(objects):
    rows = pipeline.verify_rows(FailingVerify(), "http://x", objects[:1], repeats=1, k=8)
    assert rows[0]["on"] is None and "500" in rows[0]["on_error"] and rows[0]["off"] > 0
    block = pipeline.verify_block(rows, 8, None)
    assert block["errors"] == 1 and block["end_to_end_verify_on_s"]["n"] == 0
    assert block["end_to_end_verify_on_s"]["not_graspable"] == 1
