"""The API's grasp options mirror the library's (ccfg.synthesis.options.GraspOptions): the same names,
defaults and limits; a new library option must be added to the API or named server-only."""

from __future__ import annotations

import dataclasses

import pytest
from pydantic import ValidationError

from ccfg.service.api.schemas import SERVER_OPTIONS, GraspOptionsIn, GraspRequest, JobRequest
from ccfg.synthesis.options import GraspOptions, OptionsError

LIBRARY = {f.name: f.default for f in dataclasses.fields(GraspOptions)}


def test_every_option_is_the_clients_or_the_servers():
    api = GraspOptionsIn.model_fields
    assert set(api) | set(SERVER_OPTIONS) == set(LIBRARY), "a GraspOptions field is in neither list"
    assert not set(api) & set(SERVER_OPTIONS)
    for name, field in api.items():
        assert field.default == LIBRARY[name], name
    for model in (GraspRequest, JobRequest):  # the bodies that carry options carry all of them
        assert set(api) <= set(model.model_fields)


@pytest.mark.parametrize("bad", [{"k": 0}, {"seed": -1}, {"seed": 2**32}, {"mass_kg": 0}, {"mass_kg": 51},
                                 {"rotation_prior": "always"}, {"penetration": "exact"}])
def test_the_api_refuses_what_the_library_refuses(bad):
    with pytest.raises(ValidationError):
        GraspOptionsIn.model_validate(bad)
    with pytest.raises(OptionsError):
        GraspOptions(**bad)


def test_grasp_options_carry_the_servers_steps():
    o = GraspOptionsIn.model_validate({"k": 3, "seed": 2, "rotation_prior": "prior", "mass_kg": 0.5})
    assert o.grasp_options((4, 8)) == GraspOptions(k=3, seed=2, rotation_prior="prior", mass_kg=0.5, steps=(4, 8))
    assert GraspOptionsIn().grasp_options() == GraspOptions()
