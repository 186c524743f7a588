"""GraspOptions: one typed record of a request's options: checked when made, keyword-only, frozen, JSON and back."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ccfg.synthesis.options import GraspOptions, OptionsError, parse_rotation_prior, rotation_prior_for


def test_defaults_are_one_candidate_the_default_prior_and_holding():
    o = GraspOptions()
    assert (o.k, o.seed, o.steps, o.rotation_prior, o.support_plane_z, o.mass_kg, o.penetration, o.success,
            o.candidates) == (1, 0, None, "default", None, None, "estimate", "holding", None)


@pytest.mark.parametrize("changes, words", [
    ({"k": 0}, "k must be"), ({"k": True}, "k must be"), ({"k": 2.0}, "k must be"), ({"seed": -1}, "seed must be"),
    ({"seed": 2**32}, "seed must be"), ({"steps": (5,)}, "steps"), ({"steps": 30}, None), ({"steps": (5, -1)}, "steps"),
    ({"steps": "many"}, "steps"), ({"rotation_prior": "sometimes"}, "rotation_prior"),
    ({"rotation_prior": 3}, "rotation_prior"), ({"support_plane_z": float("nan")}, "finite"),
    ({"mass_kg": 0.0}, "mass_kg"), ({"mass_kg": 50.5}, "mass_kg"), ({"penetration": "exact"}, "penetration"),
    ({"success": "touching"}, "success"), ({"candidates": ()}, "candidates"), ({"candidates": (0, 24)}, "candidates"),
])
def test_options_are_checked_when_made(changes, words):
    if words is None:  # a total, split 1:2 by the optimiser
        GraspOptions(**changes)
        return
    with pytest.raises(OptionsError, match=words):
        GraspOptions(**changes)


def test_keyword_only_frozen_and_replace_checks_again():
    with pytest.raises(TypeError):
        GraspOptions(2)  # type: ignore[misc]
    o = GraspOptions(k=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.k = 4  # type: ignore[misc]
    assert o.replace(seed=5) == GraspOptions(k=3, seed=5)
    with pytest.raises(OptionsError):
        o.replace(k=-1)


def test_json_round_trip():
    o = GraspOptions(k=4, seed=9, steps=(3, 7), rotation_prior=Path("/x/prior.pt"), support_plane_z=-0.01,
                     mass_kg=0.4, penetration="mesh", success="contact", candidates=(1, 5))
    doc = o.to_json()
    assert doc["steps"] == [3, 7] and doc["rotation_prior"] == {"path": "/x/prior.pt"} and doc["candidates"] == [1, 5]
    assert GraspOptions.from_json(doc) == o
    assert GraspOptions.from_json({}) == GraspOptions()
    with pytest.raises(OptionsError, match="unknown grasp option"):
        GraspOptions.from_json({"kk": 5})


def test_the_default_prior_is_made_explicit():
    assert rotation_prior_for(GraspOptions(k=1)) == ("prior", "rotation_prior=default with k = 1")
    assert rotation_prior_for(GraspOptions(k=2)) == ("none", "rotation_prior=default with k > 1")
    assert rotation_prior_for(GraspOptions(k=8, rotation_prior="prior"))[0] == "prior"
    assert rotation_prior_for(GraspOptions(rotation_prior="none"))[0] == "none"
    assert parse_rotation_prior("prior") == "prior" and parse_rotation_prior("a/b.pt") == Path("a/b.pt")
