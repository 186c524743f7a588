"""The fuzz tests share the service tests' store template (the ontology and a few catalog objects)."""

from tests.service.conftest import store_template  # noqa: F401 - a fixture, used by name
