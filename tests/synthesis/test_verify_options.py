"""The verify options: checked like the others, carried through JSON, the budget from the options, the
environment or the default."""

from __future__ import annotations

import pytest

from ccfg.synthesis.options import (
    DEFAULT_VERIFY_BUDGET_S,
    MAX_VERIFY_BUDGET_S,
    VERIFY_BUDGET_ENV,
    GraspOptions,
    OptionsError,
    verify_budget_s,
)


def test_verify_is_off_by_default_and_round_trips():
    assert GraspOptions().verify is False and GraspOptions().verify_budget_s is None
    o = GraspOptions(k=4, verify=True, verify_budget_s=2.5)
    doc = o.to_json()
    assert doc["verify"] is True and doc["verify_budget_s"] == 2.5
    assert GraspOptions.from_json(doc) == o


@pytest.mark.parametrize("bad", [{"verify": 1}, {"verify": "yes"}, {"verify_budget_s": 0}, {"verify_budget_s": -1.0},
                                 {"verify_budget_s": MAX_VERIFY_BUDGET_S + 1}, {"verify_budget_s": float("nan")},
                                 {"verify_budget_s": True}, {"verify_budget_s": "2"}])
def test_bad_verify_options_are_one_line_errors(bad):
    with pytest.raises(OptionsError) as err:
        GraspOptions(**bad)
    assert "\n" not in str(err.value) and next(iter(bad)) in str(err.value)


def test_the_budget_comes_from_the_options_then_the_environment_then_the_default(monkeypatch):
    monkeypatch.delenv(VERIFY_BUDGET_ENV, raising=False)
    assert verify_budget_s(GraspOptions()) == DEFAULT_VERIFY_BUDGET_S == verify_budget_s()
    monkeypatch.setenv(VERIFY_BUDGET_ENV, "3.5")
    assert verify_budget_s(GraspOptions()) == 3.5
    assert verify_budget_s(GraspOptions(verify_budget_s=0.75)) == 0.75
    for bad in ("soon", "0", "1e9", "nan"):
        monkeypatch.setenv(VERIFY_BUDGET_ENV, bad)
        with pytest.raises(OptionsError, match=VERIFY_BUDGET_ENV):
            verify_budget_s(GraspOptions())
