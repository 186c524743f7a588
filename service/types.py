"""Names for what the service passes as plain data."""

from __future__ import annotations

from typing import Any, TypeAlias

#: A JSON object whose fields no model of ours names: a problem document's extensions, a task's answer as it
#: crosses the queue, a stored answer's candidates, a checks report. Where the fields are known, a model is used.
JsonObject: TypeAlias = dict[str, Any]
