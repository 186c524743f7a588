"""How a route reads a form into a model and hands work to the worker: every refusal a problem document."""

from __future__ import annotations

import asyncio

import pytest
from starlette.datastructures import FormData

from ccfg.service.api.dispatch import call_worker, form_model, form_schema, refuse_unknown
from ccfg.service.api.schemas import GraspOptionsIn
from ccfg.service.problems import Problem
from ccfg.service.settings import Settings
from ccfg.service.workers.backends import QueueFull, Unavailable
from ccfg.service.workers.errors import TaskError


def test_form_fields_are_read_like_a_json_body():
    o = form_model(FormData([("k", "3"), ("seed", "7"), ("support_plane_z", "-0.01"), ("mass_kg", ""),
                             ("category", "mug")]), GraspOptionsIn)
    assert (o.k, o.seed, o.support_plane_z, o.mass_kg) == (3, 7, -0.01, None)
    for bad in ([("k", "three")], [("k", "0")], [("mass_kg", "nan")], [("kk", "5")]):
        with pytest.raises(Problem) as exc:
            form_model(FormData(bad), GraspOptionsIn)
        assert exc.value.status == 422


def test_the_form_schema_lists_every_option_with_its_limits():
    schema = form_schema(GraspOptionsIn)
    assert set(schema) == set(GraspOptionsIn.model_fields)
    assert schema["k"]["minimum"] == 1 and schema["k"]["default"] == 1
    assert schema["mass_kg"]["type"] == "number" and "default" not in schema["mass_kg"]  # optional: left out
    assert schema["rotation_prior"]["enum"] == ["default", "prior", "none"]


class Backend:
    """A backend that answers with ``outcome`` (an answer, or an exception to raise)."""

    name = "fake"

    def __init__(self, outcome):
        self.outcome = outcome

    async def call(self, task, payload, timeout):
        if isinstance(self.outcome, BaseException):
            raise self.outcome
        return self.outcome


@pytest.mark.parametrize("outcome, status, kind", [
    (QueueFull(3), 503, "/problems/queue-full"),
    (Unavailable("no worker", "/problems/no-worker"), 503, "/problems/no-worker"),
    (TimeoutError(), 504, "/problems/timeout"),
    (TaskError(404, "no object 'x'", "/problems/not-found"), 404, "/problems/not-found"),
])
def test_worker_refusals_become_problems(outcome, status, kind, tmp_path):
    settings = Settings(home=tmp_path, request_timeout_s=1.0)
    with pytest.raises(Problem) as exc:
        asyncio.run(call_worker(Backend(outcome), settings, "grasps", {}))  # type: ignore[arg-type]
    assert exc.value.status == status and exc.value.type == kind
    if status == 503:
        assert "Retry-After" in (exc.value.headers or {})


def test_an_answer_comes_back_as_it_is(tmp_path):
    out = asyncio.run(call_worker(Backend({"ok": 1}), Settings(home=tmp_path), "grasps", {}))  # type: ignore[arg-type]
    assert out == {"ok": 1}


def test_unknown_form_fields_are_refused_by_name():
    refuse_unknown(FormData([("units", "m"), ("mesh", "x")]), {"mesh", "units", "format"})
    with pytest.raises(Problem) as exc:
        refuse_unknown(FormData([("units", "m"), ("kk", "5")]), {"mesh", "units", "format"})
    assert exc.value.status == 422 and "'kk'" in exc.value.detail
