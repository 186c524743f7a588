"""Schemathesis against the live OpenAPI document of the real app (uvicorn, in-process worker, SQLite).

Every operation is fuzzed with the admin key, with a fixed seed (Hypothesis ``derandomize``) and a bounded number
of examples, to at least :data:`MIN_CASES` cases in all: one module fixture runs the whole fuzz (schemathesis's
own test of each operation), so that each test here stands alone and in any order. Every response must conform
to the document (status code, content type, headers, body schema) and none may be a server error.

Checks left out, and why:

* ``positive_data_acceptance``: it takes every schema-valid request for one the server must accept, but
  the document cannot say which object keys exist, which category a mesh's labels fit, or that a PNG
  sent as a mesh is not one: those get 404 / 415 / 422 problem documents, as they should.
* ``ensure_resource_availability``, ``use_after_free``: stateful checks (links between operations);
  the document declares no links, and this run is not stateful.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.specs.openapi.checks import ensure_resource_availability, positive_data_acceptance, use_after_free

from ccfg.service.settings import Settings
from tests.service.conftest import ADMIN_KEY, live_server, make_home, settings_for

#: Examples per operation (Hypothesis stops earlier on an operation with few distinct inputs).
MAX_EXAMPLES = 25
#: Cases the whole run must reach.
MIN_CASES = 1000


def fuzz_settings(home: Path) -> Settings:
    # cheap synthesis: few optimiser steps, at most 2 candidates (k > 2 is refused, as the document says)
    return settings_for(home, max_candidates=2, synthesis_steps=(4, 8), request_timeout_s=60,
                        max_upload_bytes=2 * 1024 * 1024)


@pytest.fixture(scope="module")
def fuzz_home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_home(store_template, tmp_path_factory.mktemp("fuzz") / "home")


@pytest.fixture(scope="module")
def fuzz_client(fuzz_home: Path):
    with live_server(fuzz_settings(fuzz_home)) as client:
        yield client


def _document() -> dict:
    """The OpenAPI document the fuzzed server serves (built here so that the operations are known at collection;
    :func:`test_every_operation_of_the_live_document_was_fuzzed` checks that the live one is the same)."""
    from ccfg.service.api.app import create_app

    with tempfile.TemporaryDirectory() as home:
        app = create_app(fuzz_settings(Path(home)))
        doc = app.openapi()
        app.state.engine.dispose()
    return doc


DOCUMENT = _document()
schema = schemathesis.openapi.from_dict(DOCUMENT)
OPERATIONS = sorted(r.ok().label for r in schema.get_all_operations())


@dataclass
class Fuzzed:
    """One operation's fuzz run: cases sent, seconds in requests, and the first failure (``None``: all conform)."""

    cases: int = 0
    seconds: float = 0.0
    failure: BaseException | None = None


def _fuzz_operation(operation, client, run: Fuzzed, feedback) -> None:
    """Schemathesis's own Hypothesis test of ``operation`` (the one ``schema.parametrize()`` makes: the same
    phases, examples, coverage cases and seed), run here so that the whole run is one module fixture."""
    from schemathesis.pytest._test_builder import build_operation_test

    @settings(max_examples=MAX_EXAMPLES, derandomize=True, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), phases=[Phase.explicit, Phase.generate])
    def one_case(case) -> None:
        t0 = time.perf_counter()
        response = case.call(base_url=str(client.base_url), headers={"X-API-Key": ADMIN_KEY}, timeout=90)
        run.cases += 1
        run.seconds += time.perf_counter() - t0
        case.validate_response(
            response,
            excluded_checks=[positive_data_acceptance, ensure_resource_availability, use_after_free],
            headers={"X-API-Key": ADMIN_KEY},
        )

    test = build_operation_test(config=schema.config, operation=operation, test_func=one_case, given_kwargs={},
                                feedback=feedback)
    try:
        test()
    except Exception as exc:  # noqa: BLE001 - reported by that operation's test
        run.failure = exc


@pytest.fixture(scope="module")
def fuzzed(fuzz_client) -> dict[str, Fuzzed]:
    """Every operation of the document fuzzed once, for the tests below."""
    from schemathesis.checks import load_all_checks
    from schemathesis.generation.feedback import FeedbackSources
    from schemathesis.python._constants.orchestrator import make_constants_value_source

    load_all_checks()
    feedback = FeedbackSources(constants_value_source=make_constants_value_source(schema))
    runs: dict[str, Fuzzed] = {}
    for result in schema.get_all_operations():
        operation = result.ok()
        runs[operation.label] = Fuzzed()
        _fuzz_operation(operation, fuzz_client, runs[operation.label], feedback)
    return runs


@pytest.mark.parametrize("label", OPERATIONS)
def test_every_operation_conforms(label: str, fuzzed: dict[str, Fuzzed]) -> None:
    run = fuzzed[label]
    assert run.cases > 0, f"{label}: no case sent"
    if run.failure is not None:
        raise run.failure


def test_every_operation_of_the_live_document_was_fuzzed(fuzzed: dict[str, Fuzzed], fuzz_client,
                                                         fuzz_home: Path) -> None:
    """The fuzz run covered every operation of the live document, at least MIN_CASES cases in all, and left no
    upload behind."""
    assert fuzz_client.get("/openapi.json").json() == DOCUMENT
    assert set(fuzzed) == set(OPERATIONS) and all(run.cases for run in fuzzed.values())
    total = sum(run.cases for run in fuzzed.values())
    print(f"fuzz: {total} cases over {len(fuzzed)} operations, {sum(r.seconds for r in fuzzed.values()):.1f} s in "
          "requests")
    for label, run in sorted(fuzzed.items(), key=lambda kv: -kv[1].cases):
        print(f"  {run.cases:4d} cases {run.seconds:6.1f} s  {label}")
    assert total >= MIN_CASES, {label: run.cases for label, run in fuzzed.items()}
    assert not list((fuzz_home / "uploads").glob("*.npz"))  # every upload's arrays removed when done
