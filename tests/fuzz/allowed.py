"""What schemathesis' positive-data check (ST202) may find: the refusals of schema-valid requests that an
OpenAPI document cannot express, per operation, each by status, problem type and (where the type is a broad
one) the words of its detail, with its reason.

The document cannot say which keys, ids and names are stored (404, or 422 for a name in a body), what is
stored already (409), what a file's bytes hold (415, 413, 422 for a mesh's content) or a rule across fields
(422: equal lengths, an order, the sum of two lists). Any other refusal of a schema-valid request is a gap
between the document and the server, fixed in one or the other: ``tests/fuzz/test_openapi.py`` fails on it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

NOT_FOUND, VALIDATION, INVALID = "/problems/not-found", "/problems/validation", "/problems/invalid-input"


@dataclass(frozen=True)
class Allowed:
    """A refusal the document cannot rule out: ``status`` with problem ``type`` (and, when given, a detail or
    validation error matching the regular expression ``detail``), and ``why``."""

    status: int
    type: str
    why: str
    detail: str | None = None

    def matches(self, status: int, body: Any) -> bool:
        if not isinstance(body, dict) or (status, body.get("type")) != (self.status, self.type):
            return False
        if self.detail is None:
            return True
        errors = body.get("errors") if isinstance(body.get("errors"), list) else []
        words = [str(body.get("detail", "")), *(str(e.get("msg", "")) for e in errors if isinstance(e, dict))]
        return any(re.search(self.detail, w) for w in words)


# ------------------------------------------------------------------ what is stored (404, 409, names in a body)
UNKNOWN_KEY = Allowed(404, NOT_FOUND, "names an object key, answer, job, link, category or grasp type that is "
                                      "not stored", r"^no (object|grasp answer|job|similarity link|category|"
                                                    r"grasp type) ")
UNKNOWN_NAME = Allowed(422, INVALID, "names a category, grasp type or group that is not stored",
                       r"^unknown (category|grasp type|shape group|layout group) ")
DUPLICATE = Allowed(409, "/problems/conflict", "the object, link, category or group is stored already")

# ------------------------------------------------------------------ what a file holds
NOT_A_MESH = Allowed(422, "/problems/unreadable-mesh", "the file is not a readable mesh of its format")
WRONG_FORMAT = Allowed(415, "/problems/unsupported-media-type", "the file's name and content type name no mesh "
                                                                "format (and no 'format' is declared)",
                       r"^cannot tell the mesh format")
MESH_LIMITS = Allowed(413, "/problems/too-large", "the file holds more faces (or bytes) than the server's limit",
                      r" (faces|bytes), more than the limit")
MESH_CONTENT = Allowed(422, INVALID, "the mesh has no surface or non-finite coordinates",
                       r"(non-finite coordinates|is degenerate \(zero area\))")
BAD_LABELS = Allowed(422, "/problems/invalid-labels", "the mesh's part labels do not fit it or its category")
LABELS_JSON = Allowed(422, VALIDATION, "a form field declared as JSON text (contentMediaType application/json) "
                                       "is not JSON: a string's content is beyond what the schema constrains",
                      r"^form field 'labels' must hold JSON")

# ------------------------------------------------------------------ what the numbers mean together
IMPLAUSIBLE = Allowed(422, "/problems/implausible-size", "the mesh's or points' extent (from all coordinates "
                                                         "together) is not one a hand grasps")
ZERO_NORMAL = Allowed(422, INVALID, "a normal's length (from its three numbers) is zero", r"^normals must have a "
                                                                                          r"length")

# ------------------------------------------------------------------ rules across fields
SAME_LENGTH = Allowed(422, VALIDATION, "points, normals and codes are of one length", r"same length")
NORMALS_MATCH = Allowed(422, INVALID, "normals are as many as points", r"^normals must match points")
JOB_ITEMS = Allowed(422, VALIDATION, "a job's 'objects' and 'meshes' together hold 1..64 items",
                    r"^a job holds 1\.\.\d+ items")
CODE_JOB = Allowed(422, VALIDATION, "a touch-code job (kind) holds no stored object (items)",
                   r"^touch-code jobs take meshes")
CATEGORY_RULES = Allowed(422, INVALID, "the ontology's rules across a category's parts and size (unique names, "
                                       "a required touched part, an untouched part, low < high) and groups (a new "
                                       "group needs a description)",
                         r"(duplicate part names|required part|every part is touched|size_m must satisfy|"
                         r"give a description)")

_MESH = (NOT_A_MESH, WRONG_FORMAT, MESH_LIMITS, IMPLAUSIBLE, MESH_CONTENT)
_CLOUD = (IMPLAUSIBLE, ZERO_NORMAL, SAME_LENGTH, NORMALS_MATCH)
_BY_KEY = ("DELETE /v1/admin/objects/{key}", "DELETE /v1/admin/similarity-links/{link_id}",
           "GET /v1/categories/{name}", "GET /v1/graph/neighbours/{key}", "GET /v1/grasp-types/{name}",
           "GET /v1/grasp-types/{name}/pregrasp.png", "GET /v1/grasps/{answer_id}",
           "GET /v1/grasps/{answer_id}/render.png", "GET /v1/grasps/{answer_id}/scene.glb", "GET /v1/jobs/{job_id}",
           "GET /v1/objects/{key}", "GET /v1/objects/{key}/mesh")

#: Operation label -> the refusals of schema-valid requests it may answer.
ALLOWED: dict[str, tuple[Allowed, ...]] = {
    **{label: (UNKNOWN_KEY,) for label in _BY_KEY},
    "POST /v1/grasps": (UNKNOWN_KEY, UNKNOWN_NAME, *_MESH, BAD_LABELS, LABELS_JSON, *_CLOUD),
    "POST /v1/touch-codes": (*_MESH, *_CLOUD),
    "POST /v1/jobs": (UNKNOWN_KEY, *_MESH, *_CLOUD, JOB_ITEMS, CODE_JOB),
    "POST /v1/admin/objects": (UNKNOWN_NAME, *_MESH, BAD_LABELS, LABELS_JSON, DUPLICATE),
    "POST /v1/admin/similarity-links": (UNKNOWN_KEY, DUPLICATE),
    "POST /v1/admin/categories": (UNKNOWN_NAME, DUPLICATE, CATEGORY_RULES),
}


def allowed(label: str, status: int, body: Any) -> Allowed | None:
    """The entry of :data:`ALLOWED` that lets operation ``label`` refuse with ``status`` and problem ``body``."""
    return next((a for a in ALLOWED.get(label, ()) if a.matches(status, body)), None)
