"""The catalog fingerprint by content: it names the meshes, not the last bits of their floats.

A checkpoint cites the fingerprint of the catalog it was trained on, so the fingerprint must be the
same wherever the same catalog is built, yet change whenever the data do. Hashing the PLY bytes (the
``mesh_sha256`` of every object, still stored and still byte-exact within one machine) fails the
first half: one coordinate one ulp off (another CPU's SIMD or BLAS path) changes it.

Per object, :func:`object_digest` is the SHA-256 of a canonical encoding of

* the object key and the part names (in order),
* the vertices rounded to a micrometre, as integers (``rint(v * 1e6)``, little-endian int64),
* the faces (vertex indices) and the face part labels (little-endian int64),

so it survives last-bit noise and changes when a vertex moves by a micrometre or more, or when a face,
a label or a part name changes. (A coordinate that sits within an ulp of a half-micrometre boundary
can still round either way: about 3e-11 per coordinate, under 1e-3 even if every coordinate of the
full catalog moved by an ulp.) The store keeps it in ``objects.content_sha256``.

The catalog fingerprint, :func:`catalog_fingerprint`, is the SHA-256 over the build parameters (seed,
scale, generator version, as sorted JSON) and the sorted per-object digests (each already names its
key). It is stored in the ``meta`` row ``catalog_fingerprint`` as ``{seed, scale, generator_version,
objects, sha256}``, the shape it always had.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from typing import Any

import numpy as np

from ccfg.kg.mesh.labelled import LabelledMesh

#: Vertices are compared at this resolution (metres): the digest holds ``rint(v / VERTEX_QUANTUM_M)``.
VERTEX_QUANTUM_M = 1e-6
#: Version of the encoding below (part of every digest, so a change of encoding changes every digest).
DIGEST_FORMAT = "ccfg-content-digest 1"
_PER_METRE = 1_000_000.0  # 1 / VERTEX_QUANTUM_M, exactly


def quantized_vertices(lm: LabelledMesh) -> np.ndarray:
    """The vertices in whole micrometres (int64, (n, 3))."""
    v = np.asarray(lm.mesh.vertices, dtype=np.float64)
    if not np.isfinite(v).all():
        raise ValueError("mesh has non-finite vertices")
    return np.rint(v * _PER_METRE).astype(np.int64)


def object_digest(key: str, lm: LabelledMesh) -> str:
    """Hex SHA-256 of object ``key``'s content: key, part names, micrometre vertices, faces, face labels."""
    q = quantized_vertices(lm)
    faces = np.asarray(lm.mesh.faces, dtype=np.int64).reshape(-1, 3)
    labels = np.asarray(lm.face_part, dtype=np.int64)
    h = hashlib.sha256()
    header = f"{DIGEST_FORMAT}\nkey {key}\nparts {' '.join(lm.part_names)}\nvertices {len(q)}\nfaces {len(faces)}\n"
    h.update(header.encode("utf-8"))
    h.update(q.astype("<i8").tobytes())
    h.update(faces.astype("<i8").tobytes())
    h.update(labels.astype("<i8").tobytes())
    return h.hexdigest()


def catalog_fingerprint(digests: Iterable[str], params: dict[str, Any]) -> dict[str, Any]:
    """The fingerprint dict of a catalog: ``params | {"objects": n, "sha256": hex}`` where the hash runs
    over ``params`` (sorted JSON) and the sorted per-object digests; the order objects come in is irrelevant."""
    ordered = sorted(digests)
    h = hashlib.sha256()
    h.update(json.dumps(params, sort_keys=True, separators=(",", ":")).encode("utf-8") + b"\n")
    h.update("".join(f"{d}\n" for d in ordered).encode("ascii"))
    return dict(params) | {"objects": len(ordered), "sha256": h.hexdigest()}
