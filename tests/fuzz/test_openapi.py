"""Schemathesis against the live OpenAPI document of the real app (uvicorn, in-process worker, SQLite).

Every operation is fuzzed with the admin key, with a fixed seed (Hypothesis ``derandomize``) and a
bounded number of examples, to at least :data:`MIN_CASES` cases in all. Every response must conform to
the document (status code, content type, headers, body schema) and none may be a server error, except
the one 5xx the document promises while the touch-code predictor is not installed: 503 "model not ready"
(problem type ``/problems/model-not-ready`` or ``/problems/not-ready``).

Checks left out, and why:

* ``positive_data_acceptance``: it takes every schema-valid request for one the server must accept, but
  the document cannot say which object keys exist, which category a mesh's labels fit, or that a PNG
  sent as a mesh is not one: those get 404 / 415 / 422 problem documents, as they should.
* ``not_a_server_error`` is replaced by :func:`no_server_error`, which is the same but for that 503.
* ``ensure_resource_availability``, ``use_after_free``: stateful checks (links between operations);
  the document declares no links, and this run is not stateful.
"""

from __future__ import annotations

import tempfile
import time
from collections import Counter
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import CheckContext, not_a_server_error
from schemathesis.core.failures import ServerError
from schemathesis.specs.openapi.checks import ensure_resource_availability, positive_data_acceptance, use_after_free

from ccfg.kg.settings import Settings
from tests.service.conftest import ADMIN_KEY, live_server, make_home, settings_for

#: Examples per operation (Hypothesis stops earlier on an operation with few distinct inputs).
MAX_EXAMPLES = 25
#: Cases the whole run must reach.
MIN_CASES = 1000
NOT_READY = ("/problems/model-not-ready", "/problems/not-ready")
CASES: Counter[str] = Counter()
SECONDS: Counter[str] = Counter()


def fuzz_settings(home: Path) -> Settings:
    # cheap synthesis: few optimiser steps, at most 2 candidates (k > 2 is refused, as the document says)
    return settings_for(home, max_candidates=2, synthesis_steps=(4, 8), request_timeout_s=60,
                        max_upload_bytes=2 * 1024 * 1024)


def _document() -> dict:
    """The OpenAPI document the fuzzed server serves (built here so that the cases can be made at collection;
    :func:`test_enough_cases_over_every_operation` checks that the live one is the same)."""
    from ccfg.service.api.app import create_app

    with tempfile.TemporaryDirectory() as home:
        app = create_app(fuzz_settings(Path(home)))
        doc = app.openapi()
        app.state.engine.dispose()
    return doc


DOCUMENT = _document()
schema = schemathesis.openapi.from_dict(DOCUMENT)


@pytest.fixture(scope="module")
def fuzz_home(store_template: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_home(store_template, tmp_path_factory.mktemp("fuzz") / "home")


@pytest.fixture(scope="module")
def fuzz_client(fuzz_home: Path):
    with live_server(fuzz_settings(fuzz_home)) as client:
        yield client


def no_server_error(ctx: CheckContext, response, case) -> bool | None:
    """No 5xx but the documented 503 "model not ready"."""
    if response.status_code < 500:
        return None
    try:
        kind = response.json().get("type")
    except Exception:  # noqa: BLE001 - not JSON: a server error whatever it says
        kind = None
    if response.status_code == 503 and kind in NOT_READY:
        return None
    raise ServerError(operation=case.operation.label, status_code=response.status_code)


@schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck), phases=[Phase.explicit, Phase.generate])
def test_every_operation_conforms(case, fuzz_client) -> None:
    t0 = time.perf_counter()
    response = case.call(base_url=str(fuzz_client.base_url), headers={"X-API-Key": ADMIN_KEY}, timeout=90)
    CASES[case.operation.label] += 1
    SECONDS[case.operation.label] += time.perf_counter() - t0
    case.validate_response(
        response,
        excluded_checks=[not_a_server_error, positive_data_acceptance,
                         ensure_resource_availability, use_after_free],
        additional_checks=[no_server_error],
        headers={"X-API-Key": ADMIN_KEY},
    )


def test_enough_cases_over_every_operation(fuzz_client, fuzz_home: Path) -> None:
    """The run above covered every operation of the live document, at least MIN_CASES cases in all, and left no
    upload behind."""
    if not CASES:
        pytest.skip("the fuzz run did not run in this session")
    assert fuzz_client.get("/openapi.json").json() == DOCUMENT
    operations = {op.label for op in (r.ok() for r in schema.get_all_operations())}
    assert operations <= set(CASES), sorted(operations - set(CASES))
    print(f"fuzz: {sum(CASES.values())} cases over {len(CASES)} operations, {sum(SECONDS.values()):.1f} s in requests")
    for label, n in CASES.most_common():
        print(f"  {n:4d} cases {SECONDS[label]:6.1f} s  {label}")
    assert sum(CASES.values()) >= MIN_CASES, dict(CASES)
    assert not list((fuzz_home / "uploads").glob("*.npz"))  # every upload's arrays removed when done
