"""Schemathesis against the live OpenAPI document of the real app (uvicorn, in-process worker, SQLite).

Every operation is fuzzed with the admin key, with a fixed seed (Hypothesis ``derandomize``) and a bounded number
of examples, to at least :data:`MIN_CASES` cases in all: one module fixture runs the whole fuzz (schemathesis's
own test of each operation), so that each test here stands alone and in any order. Every response must conform
to the document (status code, content type, headers, body schema) and none may be a server error.

Schemathesis' ``positive_data_acceptance`` (ST202) runs too, strict: a schema-valid request must get a 2xx.
The only refusals of schema-valid data let through are those of :data:`tests.fuzz.allowed.ALLOWED`, per
operation, by status and problem type, each with why a document cannot say it (which keys or names exist,
a duplicate, a file's content, a rule across fields). Every finding is collected (the run does not stop at the
first), so a failing test lists them all.

Checks left out, and why:

* ``ensure_resource_availability``, ``use_after_free``: stateful checks (links between operations);
  the document declares no links, and this run is not stateful.
"""

from __future__ import annotations

import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.core.failures import FailureGroup
from schemathesis.openapi.checks import RejectedPositiveData
from schemathesis.specs.openapi.checks import ensure_resource_availability, use_after_free

from ccfg.service.settings import Settings
from tests.fuzz.allowed import ALLOWED, Allowed, allowed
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
# positive data must get a 2xx: every other answer to it is a finding unless ALLOWED lists it
schema.config.checks.positive_data_acceptance.expected_statuses = ["2xx"]
OPERATIONS = sorted(r.ok().label for r in schema.get_all_operations())


@dataclass
class Fuzzed:
    """One operation's fuzz run: cases sent, seconds in requests, its findings (none: all conform) and how often
    each allowed refusal of schema-valid data was met."""

    cases: int = 0
    seconds: float = 0.0
    findings: dict[str, str] = field(default_factory=dict)
    allowed: Counter[Allowed] = field(default_factory=Counter)
    error: BaseException | None = None

    def record(self, label: str, failures: FailureGroup, response, case) -> None:
        """Keep each distinct failure (by check, status and problem type) with a command reproducing it, except
        the refusals :data:`~tests.fuzz.allowed.ALLOWED` lets through."""
        try:
            body = response.json()
        except ValueError:
            body = None
        kind = body.get("type") if isinstance(body, dict) else None
        for failure in failures.exceptions:
            if isinstance(failure, RejectedPositiveData):
                entry = allowed(label, response.status_code, body)
                if entry is not None:
                    self.allowed[entry] += 1
                    continue
            key = f"{failure.code} {failure.title} [{response.status_code} {kind}]"
            if key not in self.findings:
                curl = case.as_curl_command({"X-API-Key": "$KEY"}, base_url="$BASE")
                self.findings[key] = f"{failure.message}\n{clip(response.text)}\n{clip(curl, 2000)}"


def clip(text: str, n: int = 600) -> str:
    return text if len(text) <= n else text[:n] + "..."


def _fuzz_operation(operation, client, run: Fuzzed, feedback) -> None:
    """Schemathesis's own Hypothesis test of ``operation`` (the one ``schema.parametrize()`` makes: the same
    phases, examples, coverage cases and seed), run here so that the whole run is one module fixture; every
    failure is recorded in ``run`` and the run goes on."""
    from schemathesis.pytest._test_builder import build_operation_test

    @settings(max_examples=MAX_EXAMPLES, derandomize=True, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), phases=[Phase.explicit, Phase.generate])
    def one_case(case) -> None:
        t0 = time.perf_counter()
        response = case.call(base_url=str(client.base_url), headers={"X-API-Key": ADMIN_KEY}, timeout=90)
        run.cases += 1
        run.seconds += time.perf_counter() - t0
        try:
            case.validate_response(response, excluded_checks=[ensure_resource_availability, use_after_free],
                                   headers={"X-API-Key": ADMIN_KEY})
        except FailureGroup as failures:
            run.record(operation.label, failures, response, case)

    test = build_operation_test(config=schema.config, operation=operation, test_func=one_case, given_kwargs={},
                                feedback=feedback)
    try:
        test()
    except Exception as exc:  # noqa: BLE001 - reported by that operation's test
        run.error = exc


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
    if run.error is not None:
        raise run.error
    assert not run.findings, f"{label}: {len(run.findings)} finding(s)\n" + "\n\n".join(
        f"{key}\n{detail}" for key, detail in run.findings.items())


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
        for entry, n in run.allowed.most_common():
            print(f"         {n:4d} allowed {entry.status} {entry.type}: {entry.why}")
        for entry in set(ALLOWED.get(label, ())) - set(run.allowed):
            print(f"            0 allowed {entry.status} {entry.type}: {entry.why} (not met in this run)")
    assert total >= MIN_CASES, {label: run.cases for label, run in fuzzed.items()}
    assert not list((fuzz_home / "uploads").glob("*.npz"))  # every upload's arrays removed when done


def test_the_allow_list_names_operations_of_the_document() -> None:
    assert set(ALLOWED) <= set(OPERATIONS)
    assert allowed("GET /v1/jobs/{job_id}", 404, {"type": "/problems/not-found", "detail": "no job 'x'"})
    assert not allowed("GET /v1/jobs/{job_id}", 404, {"type": "/problems/not-found", "detail": "no route"})
    assert not allowed("GET /v1/jobs/{job_id}", 422, {"type": "/problems/validation", "detail": "no job 'x'"})
    assert not allowed("GET /v1/changes", 404, {"type": "/problems/not-found", "detail": "no job 'x'"})
