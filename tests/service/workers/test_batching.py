"""The in-process worker's batching, on fakes of the task halves: each waiting request's first half in turn,
one joint synthesis for those that began, each request's own answer or problem; a joint failure falls back to
each request alone, so only the one at fault fails."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

import ccfg.service.workers.tasks as tasks
import ccfg.synthesis.synthesize as synthesize
from ccfg.service.settings import Settings
from ccfg.service.workers.backends import InProcessWorker, _Item
from ccfg.service.workers.errors import TaskError


@dataclass
class FakeWork:
    name: str
    prepared: str
    discarded: bool = False

    def discard(self, home: Path) -> None:
        self.discarded = True


@pytest.fixture
def worker(monkeypatch, tmp_path):
    """A worker whose task halves are fakes: ``begin`` refuses payloads named 'bad', the joint synthesis
    records its calls and fails on a request named 'boom' (which also fails alone)."""
    calls: list[list[str]] = []
    works: list[FakeWork] = []

    def begin(ctx, payload):
        if payload["name"] == "bad":
            raise TaskError(422, "bad input", "/problems/invalid-input")
        works.append(FakeWork(payload["name"], f"prepared-{payload['name']}"))
        return works[-1]

    def run(prepared):
        calls.append(list(prepared))
        if "prepared-boom" in prepared:
            raise RuntimeError("the optimiser blew up")
        return [[f"grasps of {p}"] for p in prepared]

    def finish(ctx, work, grasps):
        return {"name": work.name, "grasps": grasps, "queued_s": 0.0}

    monkeypatch.setattr(tasks, "begin_grasps", begin)
    monkeypatch.setattr(tasks, "finish_grasps", finish)
    monkeypatch.setattr(synthesize, "synthesize_prepared", run)
    w = InProcessWorker(Settings(home=tmp_path, warm_up=False))
    w.ctx = type("Ctx", (), {"home": tmp_path})()  # type: ignore[assignment]
    return w, calls, works


def _items(*names: str) -> list[_Item]:
    return [_Item("grasps", {"name": n}) for n in names]


def test_waiting_requests_share_one_synthesis(worker):
    w, calls, _ = worker
    outs = w._grasps_together(_items("a", "b", "c"))
    assert calls == [["prepared-a", "prepared-b", "prepared-c"]]
    assert [o["ok"]["name"] for o in outs] == ["a", "b", "c"]
    assert [o["ok"]["grasps"] for o in outs] == [["grasps of prepared-a"], ["grasps of prepared-b"],
                                                  ["grasps of prepared-c"]]


def test_a_request_refused_at_its_first_half_gets_its_problem_and_the_others_go_on(worker):
    w, calls, _ = worker
    outs = w._grasps_together(_items("a", "bad", "c"))
    assert calls == [["prepared-a", "prepared-c"]]
    assert outs[1]["problem"]["status"] == 422 and outs[1]["problem"]["detail"] == "bad input"
    assert outs[0]["ok"]["name"] == "a" and outs[2]["ok"]["name"] == "c"


def test_a_joint_failure_runs_each_alone_and_fails_only_the_one_at_fault(worker):
    w, calls, works = worker
    outs = w._grasps_together(_items("a", "boom", "c"))
    assert calls[0] == ["prepared-a", "prepared-boom", "prepared-c"]
    assert calls[1:] == [["prepared-a"], ["prepared-boom"], ["prepared-c"]]
    assert outs[0]["ok"]["name"] == "a" and outs[2]["ok"]["name"] == "c"
    assert outs[1]["problem"]["status"] == 500 and "blew up" in outs[1]["problem"]["detail"]
    assert [w_.discarded for w_ in works] == [False, True, False]  # the failed one's answer mesh goes
