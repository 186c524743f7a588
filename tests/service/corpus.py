"""The bad-input corpus, made here (nothing downloaded): meshes, labels and JSON bodies a hostile or careless
client sends. Each :class:`Bad` names what it is, the bytes, and what the API may answer (a 4xx, or the
correct answer where the input is odd but usable); the CLI answers every refused one with one ``error:``.
"""

from __future__ import annotations

import io
import json
import struct
from dataclasses import dataclass, field

import numpy as np
import trimesh

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.mesh.labelled import LabelledMesh

#: What a usable mesh gets from POST /v1/touch-codes: codes once the predictor is there, 503 until then.
READY = (200, 503)
#: A 10 cm box, vertices in metres.
BOX = trimesh.creation.box((0.1, 0.06, 0.04))


@dataclass
class Bad:
    """One corpus entry: a mesh file (``name``, ``data``) with the answers it may get."""

    what: str
    name: str
    data: bytes
    api: tuple[int, ...]  # statuses POST /v1/touch-codes may answer
    labelled_api: tuple[int, ...] = (422,)  # statuses POST /v1/grasps (with category mug) may answer
    cli: str | None = None  # a word the CLI's error line holds (None: the CLI accepts it)
    form: dict[str, str] = field(default_factory=dict)


def ply(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray | None = None,
        parts: tuple[str, ...] = ("body", "handle")) -> bytes:
    lm = LabelledMesh(trimesh.Trimesh(vertices, faces, process=False),
                      np.zeros(len(faces), dtype=int) if labels is None else labels, list(parts))
    return lm.to_ply_bytes()


def ascii_ply(header_extra: str = "", body: str = "", vertex_count: int = 3, face_count: int = 1,
              fmt: str = "ascii 1.0") -> bytes:
    return (f"ply\nformat {fmt}\n{header_extra}element vertex {vertex_count}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {face_count}\nproperty list uchar int vertex_indices\n"
            f"end_header\n{body}").encode()


def past_parts(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """A PLY naming the parts body and handle whose faces say part 7."""
    eight = tuple(f"p{i}" for i in range(8))
    data = ply(vertices, faces, np.full(len(faces), 7), parts=eight)
    return data.replace(("comment parts " + " ".join(eight)).encode(), b"comment parts body handle", 1)


def mug() -> LabelledMesh:
    return generate("mug", 0).mesh


def glb_oversized() -> bytes:
    data = bytearray(BOX.export(file_type="glb"))
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(bytes(data[20:20 + length]))
    doc["buffers"][0]["byteLength"] = 2**40
    for view in doc.get("bufferViews", []):
        view["byteLength"] = 2**40
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = bytes(data[20 + length:])
    rest = rest[:4] + struct.pack("<I", 0x4E4942) + rest[8:]  # keep the BIN chunk type
    rest = struct.pack("<I", 2**31) + rest[4:]  # and claim a 2 GiB BIN chunk
    body = struct.pack("<I", len(text)) + b"JSON" + text + rest
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def corpus() -> list[Bad]:
    """Every mesh entry (labels and JSON bodies are in :func:`label_cases` and :func:`json_bodies`)."""
    v, f = np.asarray(BOX.vertices), np.asarray(BOX.faces)
    stl = BOX.export(file_type="stl")
    m = mug()
    mv, mf, mp = np.asarray(m.mesh.vertices), np.asarray(m.mesh.faces), m.face_part
    nan_v = v.copy()
    nan_v[0, 0] = np.nan
    inf_v = v.copy()
    inf_v[1, 2] = np.inf
    flat = np.column_stack([np.linspace(0, 0.1, 8), np.zeros(8), np.zeros(8)])  # every face a line
    flat_f = np.array([[i, i + 1, i + 2] for i in range(6)])
    tri = ply(np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], float), np.array([[0, 1, 2]]))
    two = trimesh.util.concatenate([trimesh.creation.box((0.06, 0.06, 0.08)),
                                    trimesh.creation.box((0.02, 0.02, 0.05)).apply_translation((0.06, 0, 0))])
    two_parts = np.array([0] * 12 + [1] * 12)
    mm = ply(mv * 1000, mf, mp)
    return [
        Bad("empty file", "empty.ply", b"", (422,), cli="empty"),
        Bad("wrong extension", "mesh.txt", ply(v, f), (415,), (415,), cli="no part labels"),
        Bad("truncated binary STL", "cut.stl", stl[: len(stl) // 2], (422,), (422,), cli="no part labels"),
        Bad("ASCII garbage (.ply)", "garbage.ply", b"ply\nthis is not a header at all\n" * 20 + b"end_header\n",
            (422,), cli="malformed PLY header"),
        Bad("ASCII garbage (.obj)", "garbage.obj", b"hello mesh { } 1 2 3\n" * 50, (422,), (422,),
            cli="no part labels"),
        Bad("NaN coordinate", "nan.ply", ply(nan_v, f), (422,), cli="non-finite"),
        Bad("infinite coordinate", "inf.ply", ply(inf_v, f), (422,), cli="non-finite"),
        Bad("a single triangle", "triangle.ply", tri, (*READY, 422), cli="required part"),
        Bad("degenerate faces only", "flat.ply", ply(flat, flat_f), (422,), cli="degenerate"),
        Bad("10 million faces declared", "huge.ply", ascii_ply(face_count=10_000_000, fmt="binary_little_endian 1.0"),
            (413,), (413,), cli="10000000 faces"),
        Bad("GLB with an oversized buffer length", "big.glb", glb_oversized(), (422,), (422,), cli="no part labels"),
        Bad("millimetre mesh declared as metres", "mug_mm.ply", mm, (422,), (422,), cli="--units mm",
            form={"units": "m"}),
        Bad("disconnected pieces (labelled as a mug)", "two_boxes.ply", ply(two.vertices, two.faces, two_parts),
            READY, (201,)),
        Bad("path-traversal file name", "../../../../etc/passwd.ply", m.to_ply_bytes(), READY, (201,)),
        Bad("unicode file name", "ドリル\u202e🔧.ply", m.to_ply_bytes(), READY, (201,)),
        Bad("a mug's labelled PLY sent as a hammer", "mug.ply", m.to_ply_bytes(), READY, (422,),
            cli="those of mug", form={"category": "hammer"}),
        Bad("label index past the parts", "labels.ply", past_parts(mv, mf), (422,), cli="holds part"),
        Bad("malformed header: count not a number", "h1.ply", ascii_ply().replace(b"vertex 3", b"vertex three"),
            (422,), cli="malformed PLY header"),
        Bad("malformed header: property without a name", "h2.ply", ascii_ply().replace(b"property float z",
                                                                                        b"property float"),
            (422,), cli="malformed PLY header"),
        Bad("malformed header: float list count", "h3.ply", ascii_ply().replace(b"list uchar", b"list float"),
            (422,), cli="integer type"),
        Bad("malformed header: no end_header", "h4.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n", (422,),
            cli="end_header"),
        Bad("malformed header: unknown format", "h5.ply", ascii_ply(fmt="binary_middle_endian 1.0"), (422,),
            cli="unsupported PLY format"),
        Bad("ASCII body shorter than its counts", "short.ply", ascii_ply(body="0 0 0\n1 0 0\n", vertex_count=3),
            (422,), cli="too short"),
        Bad("face index out of range", "idx.ply", ascii_ply(body="0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 99\n"), (422,),
            cli="refers to vertex 99"),
        Bad("negative face index", "neg.ply", ascii_ply(body="0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 -1\n"), (422,),
            cli="refers to vertex -1"),
        Bad("fractional face index", "frac.ply", ascii_ply(body="0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 1.5\n"), (422,),
            cli="integers"),
    ]


def label_cases() -> list[tuple[str, object]]:
    """``labels`` form values (for a drill-sized mug mesh sent as category mug) that must be refused."""
    n = len(mug().mesh.faces)
    return [
        ("labels naming unknown parts", {"face_labels": ["lid"] * n}),
        ("another category's parts", {"face_labels": ["trigger"] * n}),
        ("too few labels", {"face_labels": ["body"]}),
        ("labels that are not text", {"face_labels": [[1]] * n}),
        ("labels not an object", ["body"] * n),
        ("labels with neither key", {"parts": []}),
    ]


def json_bodies() -> list[tuple[str, bytes, int]]:
    """Raw JSON bodies for POST /v1/touch-codes and the status each must get."""
    pts = [[0.001 * i, 0.0, 0.0] for i in range(20)]
    return [
        ("NaN in JSON", json.dumps({"points": pts}).replace("0.0]", "NaN]", 1).encode(), 400),
        ("Infinity in JSON", json.dumps({"points": pts}).replace("0.0]", "Infinity]", 1).encode(), 400),
        ("nested 100 000 deep", b"[" * 100_000 + b"]" * 100_000, 400),
        ("invalid UTF-8", b'{"points": "\xff\xfe"}', 400),
        ("oversized point cloud (200 001 points)", json.dumps({"points": [[0, 0, 0]] * 200_001}).encode(), 413),
        ("points of two coordinates", json.dumps({"points": [[0.0, 1.0]] * 20}).encode(), 422),
        ("a 10 km object", json.dumps({"points": [[10_000.0 * (i % 2), 0, 0] for i in range(20)]}).encode(), 422),
    ]


def import_cases() -> list[tuple[str, str | bytes, str]]:
    """``NAME.json`` texts for ``ccfg catalog import`` (beside a good mug PLY) and a word of each error line."""
    n = len(mug().mesh.faces)
    return [
        ("a list, not an object", json.dumps(["mug"]), "must be an object"),
        ("no category", json.dumps({"face_labels": ["body"] * n}), "unknown category"),
        ("category a number", json.dumps({"category": 3, "face_labels": ["body"] * n}), "unknown category"),
        ("units inch", json.dumps({"category": "mug", "units": "inch", "face_labels": ["body"] * n}), "units"),
        ("face_labels a dict", json.dumps({"category": "mug", "face_labels": {"a": 1}}), "one part per face"),
        ("labels not text", json.dumps({"category": "mug", "face_labels": [[0]] * n}), "part names"),
        ("unknown parts", json.dumps({"category": "mug", "face_labels": ["lid"] * n}), "not parts of mug"),
        ("another category's", json.dumps({"category": "hammer", "face_labels": ["body"] * n}), "hammer"),
        ("nested deep", "[" * 100_000 + "]" * 100_000, "cannot read label JSON"),
        ("not UTF-8", b"\xff\xfe{", "cannot read label JSON"),
    ]


def buffer(data: bytes) -> io.BytesIO:
    return io.BytesIO(data)
