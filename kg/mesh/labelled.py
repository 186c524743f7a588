"""A triangle mesh with a part label on every face, and its binary PLY form.

PLY layout written by :meth:`LabelledMesh.to_ply_bytes` (binary little endian, deterministic bytes)::

    ply
    format binary_little_endian 1.0
    comment ccfg labelled_mesh 1
    comment parts <name0> <name1> ...
    element vertex N
    property double x
    property double y
    property double z
    element face M
    property list uchar int vertex_indices
    property uchar part
    end_header

Vertices are float64 so a write/read round trip is exact. :func:`read_ply` reads this layout back, and
also any binary little/big-endian or ASCII PLY of triangles with scalar vertex properties and an
optional integer face property ``part`` (or ``label``); without one, every face gets part 0.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ccfg.kg.errors import CcfgError

PLY_MAGIC_COMMENT = "ccfg labelled_mesh 1"
#: Length units a caller may give meshes in, and their factor to metres.
UNIT_SCALE: dict[str, float] = {"m": 1.0, "mm": 1e-3}

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


class PlyError(CcfgError, ValueError):
    """Raised when a PLY file cannot be read as a labelled triangle mesh."""


@dataclass
class LabelledMesh:
    """A mesh in metres, in its object frame, whose face ``f`` belongs to part ``part_names[face_part[f]]``.

    Attributes:
        mesh: the triangle mesh (metres, object frame).
        face_part: int array, shape ``(n_faces,)``, index into ``part_names`` for every face.
        part_names: the category's part list, in ontology order.
    """

    mesh: trimesh.Trimesh
    face_part: np.ndarray
    part_names: list[str]

    def __post_init__(self) -> None:
        self.face_part = np.asarray(self.face_part, dtype=np.int64)
        if self.face_part.shape != (len(self.mesh.faces),):
            raise ValueError(f"face_part has shape {self.face_part.shape}, mesh has {len(self.mesh.faces)} faces")
        if len(self.face_part) and (self.face_part.min() < 0 or self.face_part.max() >= len(self.part_names)):
            raise ValueError("face_part holds an index outside part_names")

    # ------------------------------------------------------------------------------------ derived
    def part_area_fractions(self) -> dict[str, float]:
        """Surface-area fraction of every part (0 for absent ones), in part order."""
        area = self.mesh.area_faces
        tot = float(area.sum()) or 1.0
        per = np.bincount(self.face_part, weights=area, minlength=len(self.part_names))
        return {n: float(per[i] / tot) for i, n in enumerate(self.part_names)}

    def present_parts(self) -> list[str]:
        """Names of the parts that own at least one face."""
        idx = np.unique(self.face_part)
        return [self.part_names[i] for i in idx]

    # ---------------------------------------------------------------------------------------- PLY
    def to_ply_bytes(self) -> bytes:
        """The binary PLY encoding (same mesh -> same bytes)."""
        if len(self.part_names) > 255:
            raise ValueError("at most 255 parts fit the uchar part property")
        for n in self.part_names:
            if not n or any(c.isspace() for c in n):
                raise ValueError(f"part name {n!r} must be non-empty without whitespace")
        v = np.ascontiguousarray(self.mesh.vertices, dtype="<f8")
        f = np.asarray(self.mesh.faces, dtype=np.int64)
        if len(v) and len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("face refers to a missing vertex")
        header = (
            "ply\nformat binary_little_endian 1.0\n"
            f"comment {PLY_MAGIC_COMMENT}\n"
            f"comment parts {' '.join(self.part_names)}\n"
            f"element vertex {len(v)}\nproperty double x\nproperty double y\nproperty double z\n"
            f"element face {len(f)}\nproperty list uchar int vertex_indices\nproperty uchar part\n"
            "end_header\n"
        ).encode("ascii")
        rec = np.empty(len(f), dtype=[("n", "u1"), ("v", "<i4", (3,)), ("part", "u1")])
        rec["n"] = 3
        rec["v"] = f
        rec["part"] = self.face_part
        return header + v.tobytes() + rec.tobytes()

    def sha256(self) -> str:
        """Hex SHA-256 of :meth:`to_ply_bytes` (a content fingerprint)."""
        return hashlib.sha256(self.to_ply_bytes()).hexdigest()

    def write_ply(self, path: str | Path) -> str:
        """Write the binary PLY to ``path``; returns the SHA-256 of the bytes written."""
        data = self.to_ply_bytes()
        Path(path).write_bytes(data)
        return hashlib.sha256(data).hexdigest()

    @classmethod
    def from_ply_bytes(cls, data: bytes, part_names: list[str] | None = None) -> LabelledMesh:
        """Parse PLY bytes (see the module docstring); ``part_names`` overrides the file's."""
        return read_ply_bytes(data, part_names)

    @classmethod
    def read_ply(cls, path: str | Path, part_names: list[str] | None = None) -> LabelledMesh:
        return read_ply(path, part_names)


def coded_mesh(mesh: trimesh.Trimesh, points: np.ndarray, codes: np.ndarray) -> tuple[LabelledMesh, list[int]]:
    """``mesh`` labelled by per-point touch codes: each face takes the code of the point nearest to its
    centroid, and the faces of one code form one part (named ``code_XXXX``, hex). Returns the labelled mesh
    and the code of each part (ascending). ``points`` are in the mesh's frame and units."""
    from scipy.spatial import cKDTree

    centroids = np.asarray(mesh.vertices)[np.asarray(mesh.faces)].mean(1)
    nearest = cKDTree(np.asarray(points)).query(centroids)[1]
    distinct, part = np.unique(np.asarray(codes, dtype=np.int64)[nearest], return_inverse=True)
    return LabelledMesh(mesh, part, [f"code_{int(c):04x}" for c in distinct]), [int(c) for c in distinct]


def read_ply(path: str | Path, part_names: list[str] | None = None, require_labels: bool = False) -> LabelledMesh:
    """Read a labelled PLY file (``require_labels``: refuse one without a face ``part``/``label`` property)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise PlyError(f"cannot read {path}: {exc.strerror}") from exc
    return read_ply_bytes(data, part_names, require_labels)


#: Longest PLY header read (bytes): a real header is a few hundred.
MAX_HEADER_BYTES = 64 * 1024
#: Most vertices per list property entry (faces are triangles; other elements' lists are skipped over).
MAX_LIST_ITEMS = 1024
_INT_TYPES = frozenset({"i1", "u1", "i2", "u2", "i4", "u4"})


class PlyTooLarge(PlyError):
    """The PLY declares more faces than the caller's limit (``count``, ``limit``), found from the header alone."""

    def __init__(self, count: int, limit: int) -> None:
        super().__init__(f"the PLY declares {count} faces, more than the limit of {limit}")
        self.count, self.limit = count, limit


@dataclass
class _Element:
    name: str
    count: int
    props: list[tuple[str, str, str, str | None]]  # (name, "scalar" | "list", type, list item type)


def _header(data: bytes) -> tuple[str, list[str] | None, list[_Element], bytes]:
    """``(format, part names from the comment, elements, body)``, checked (:class:`PlyError` naming the line)."""
    if not data.startswith(b"ply"):
        raise PlyError("not a PLY file (no 'ply' magic)")
    end = data.find(b"end_header", 0, MAX_HEADER_BYTES)
    if end < 0:
        raise PlyError("not a PLY file (no end_header" + (f" in the first {MAX_HEADER_BYTES} bytes)"
                                                           if len(data) > MAX_HEADER_BYTES else ")"))
    nl = data.find(b"\n", end)
    body = data[nl + 1:] if nl >= 0 else b""
    lines = data[:end].decode("ascii", errors="replace").replace("\r", "").split("\n")
    fmt: str | None = None
    file_parts: list[str] | None = None
    elements: list[_Element] = []
    for number, line in enumerate(lines[1:], start=2):
        tok = line.split()
        if not tok:
            continue
        bad = PlyError(f"malformed PLY header line {number}: {line[:80]!r}")
        if tok[0] == "format":
            if len(tok) < 2:
                raise bad
            fmt = tok[1]
        elif tok[0] == "comment" and len(tok) >= 2 and tok[1] == "parts":
            file_parts = tok[2:]
        elif tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit():
                raise bad
            elements.append(_Element(tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise PlyError(f"PLY header line {number}: property before any element")
            if len(tok) >= 2 and tok[1] == "list":
                if len(tok) != 5:
                    raise bad
                count_type = _ply_type(tok[2])
                if count_type not in _INT_TYPES:
                    raise PlyError(f"PLY header line {number}: a list count must be an integer type, not {tok[2]!r}")
                elements[-1].props.append((tok[4], "list", count_type, _ply_type(tok[3])))
            else:
                if len(tok) != 3:
                    raise bad
                elements[-1].props.append((tok[2], "scalar", _ply_type(tok[1]), None))
        elif tok[0] not in ("comment", "obj_info"):
            raise bad
    if fmt not in ("binary_little_endian", "binary_big_endian", "ascii"):
        raise PlyError(f"unsupported PLY format {fmt!r}")
    return fmt, file_parts, elements, body


def _read_ascii(body: bytes, elements: list[_Element]) -> dict[str, dict[str, np.ndarray]]:
    try:
        words = body.decode("ascii").split()
    except UnicodeDecodeError:
        raise PlyError("the ASCII PLY body holds bytes that are not ASCII") from None
    total = sum(el.count * len(el.props) for el in elements)
    if total > len(words):
        raise PlyError(f"the ASCII PLY body is too short: the header declares at least {total} values, "
                       f"the body has {len(words)}")
    values: dict[str, dict[str, np.ndarray]] = {}
    pos = 0
    try:
        for el in elements:
            cols: dict[str, list] = {name: [] for name, *_ in el.props}
            for _ in range(el.count):
                for name, kind, _t, _it in el.props:
                    if kind == "list":
                        k = int(words[pos])
                        if not 0 <= k <= MAX_LIST_ITEMS:
                            raise PlyError(f"element {el.name!r}: a list of {k} items")
                        cols[name].append([float(w) for w in words[pos + 1:pos + 1 + k]])
                        if len(cols[name][-1]) != k:
                            raise IndexError
                        pos += 1 + k
                    else:
                        cols[name].append(float(words[pos]))
                        pos += 1
            arrays = {}
            for k_, v in cols.items():
                if v and isinstance(v[0], list) and len({len(x) for x in v}) > 1:
                    raise PlyError("only PLY files whose faces all have the same vertex count are supported")
                arrays[k_] = np.asarray(v, dtype=np.float64)
            values[el.name] = arrays
    except IndexError:
        raise PlyError("the ASCII PLY body ends before the header's counts are read") from None
    except ValueError as exc:
        raise PlyError(f"the ASCII PLY body holds a value that is not a number ({str(exc)[:60]})") from None
    return values


def _read_binary(body: bytes, elements: list[_Element], order: str) -> dict[str, dict[str, np.ndarray]]:
    values: dict[str, dict[str, np.ndarray]] = {}
    pos = 0
    for el in elements:
        lists = [p for p in el.props if p[1] == "list"]
        if len(lists) > 1:
            raise PlyError(f"element {el.name!r} has more than one list property")
        k = 0
        if lists:
            # every entry of the list is taken to have the first entry's length (triangles), then checked
            pre_size = sum(np.dtype(p[2]).itemsize for p in el.props[: el.props.index(lists[0])])
            count_size = np.dtype(lists[0][2]).itemsize
            if el.count and pos + pre_size + count_size > len(body):
                raise PlyError(f"PLY body too short for element {el.name!r}")
            k = int(np.frombuffer(body, dtype=order + lists[0][2], count=1, offset=pos + pre_size)[0]) \
                if el.count else 3
            if not 0 <= k <= MAX_LIST_ITEMS:
                raise PlyError(f"element {el.name!r}: a list of {k} items")
        fields: list[tuple] = []
        for name, kind, t, it in el.props:
            if kind == "list":
                assert it is not None
                fields += [("__n", order + t), (name, order + it, (k,))]
            else:
                fields.append((name, order + t))
        try:
            dt = np.dtype(fields)
        except (ValueError, TypeError) as exc:  # e.g. a property name given twice
            raise PlyError(f"element {el.name!r}: {exc}") from None
        need = dt.itemsize * el.count
        if pos + need > len(body):
            raise PlyError(f"PLY body too short for element {el.name!r}: the header declares {el.count} of them "
                           f"({need} bytes), {max(0, len(body) - pos)} bytes are left")
        rec = np.frombuffer(body, dtype=dt, count=el.count, offset=pos)
        pos += need
        if lists and el.count and not (rec["__n"] == k).all():
            raise PlyError("only PLY files whose faces all have the same vertex count are supported")
        assert dt.names is not None  # a structured dtype
        values[el.name] = {n: rec[n] for n in dt.names if n != "__n"}
    return values


def read_ply_bytes(data: bytes, part_names: list[str] | None = None, require_labels: bool = False,
                   max_faces: int | None = None) -> LabelledMesh:
    """Parse a PLY of triangles with an optional face ``part`` property into a :class:`LabelledMesh`.

    Every malformed file (header, counts, body length, face indices, labels) raises :class:`PlyError`
    with a one-line reason; a face count over ``max_faces`` raises :class:`PlyTooLarge` from the header,
    before the body is read.
    """
    fmt, file_parts, elements, body = _header(data)
    by_name = {el.name: el for el in elements}
    if "vertex" not in by_name or "face" not in by_name:
        raise PlyError("PLY needs vertex and face elements")
    if max_faces is not None and by_name["face"].count > max_faces:
        raise PlyTooLarge(by_name["face"].count, max_faces)
    values = _read_ascii(body, elements) if fmt == "ascii" else \
        _read_binary(body, elements, "<" if fmt == "binary_little_endian" else ">")
    vx = values["vertex"]
    try:
        verts = np.column_stack([vx["x"], vx["y"], vx["z"]]).astype(np.float64)
    except KeyError as exc:
        raise PlyError("vertex element lacks x, y or z") from exc
    fc = values["face"]
    idx_name = "vertex_indices" if "vertex_indices" in fc else "vertex_index" if "vertex_index" in fc else None
    if idx_name is None:
        raise PlyError("face element lacks vertex_indices")
    faces = np.asarray(fc[idx_name])
    if faces.dtype == object or faces.ndim != 2:
        raise PlyError("faces of mixed vertex counts are not supported")
    if faces.shape[1] != 3 and len(faces):
        raise PlyError(f"faces have {faces.shape[1]} vertices; only triangles are supported")
    if faces.size and (not np.isfinite(faces).all() or (faces != np.round(faces)).any()):
        raise PlyError("face vertex indices must be integers")
    faces = faces.reshape(-1, 3).astype(np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= len(verts)):
        bad = int(faces.min()) if faces.min() < 0 else int(faces.max())
        raise PlyError(f"a face refers to vertex {bad}, but the PLY has vertices 0..{len(verts) - 1}")
    label_name = "part" if "part" in fc else "label" if "label" in fc else None
    if require_labels and label_name is None:
        raise PlyError("the PLY has no face property 'part' (or 'label') giving each face's part")
    if label_name:
        raw = np.asarray(fc[label_name])
        if raw.size and (not np.isfinite(raw).all() or (raw != np.round(raw)).any() or raw.min() < 0):
            raise PlyError(f"the face property {label_name!r} must hold part indices 0, 1, 2 ...")
        labels = raw.astype(np.int64)
    else:
        labels = np.zeros(len(faces), dtype=np.int64)
    names = part_names or file_parts
    if names is None:
        names = [f"part{i}" for i in range(int(labels.max()) + 1 if len(labels) else 1)]
    if len(labels) and labels.max() >= len(names):
        raise PlyError(f"the face property {label_name!r} holds part {int(labels.max())}, but there are "
                       f"{len(names)} parts ({', '.join(names)})")
    mesh = trimesh.Trimesh(verts, faces, process=False)
    return LabelledMesh(mesh, labels, list(names))


def ply_part_names(data: bytes) -> list[str] | None:
    """The part names a PLY's header comment gives (``comment parts ...``), or ``None`` (:class:`PlyError` if bad)."""
    return _header(data)[1]


def _ply_type(t: str) -> str:
    try:
        return _PLY_TYPES[t]
    except KeyError:
        raise PlyError(f"unknown PLY type {t[:40]!r}") from None
