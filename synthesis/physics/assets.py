"""Files the simulators load, made once and cached under ``$CCFG_HOME/cache/physics``, keyed by content.

* the Shadow hand URDF (:func:`hand_urdf`), written by :func:`ccfg.synthesis.hand.urdf.write_urdf` and
  keyed by the sha256 of the MJCF files and of the writer's source, so a change of either makes a new
  one; the gymnasium-robotics ``LICENSE.md`` is written beside it;
* an object's convex decomposition (:func:`convex_decomposition`): pybullet's V-HACD on the mesh, each
  piece then *tightened* to the mesh (:func:`tighten`: the hull of the mesh's own surface points that
  lie in the piece, which removes V-HACD's voxel inflation of up to a few millimetres where the surface
  is convex), keyed by the sha256 of its vertices and faces and of :data:`VHACD_PARAMS`. The same convex
  pieces are the object's collision shapes in pybullet and in MuJoCo.

Writes go to a temporary folder renamed into place, so concurrent processes never see half a file.
Units: metres, in the mesh's own frame.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from ccfg.kg.settings import get_settings

#: pybullet.vhacd parameters: V-HACD's documented defaults, written out so that the cache key and the
#: report name them (finer settings cost 5-20x the time and still fill a mug's handle with one hull).
VHACD_PARAMS: dict[str, float | int] = {
    "resolution": 100000, "depth": 20, "concavity": 0.0025, "planeDownsampling": 4, "convexhullDownsampling": 4,
    "alpha": 0.05, "beta": 0.05, "gamma": 0.00125, "pca": 0, "mode": 0, "maxNumVerticesPerCH": 64,
    "minVolumePerCH": 0.0001,
}


def cache_dir(kind: str, home: Path | None = None) -> Path:
    """``$CCFG_HOME/cache/physics/<kind>`` (created)."""
    out = Path(home or get_settings().home) / "cache" / "physics" / kind
    out.mkdir(parents=True, exist_ok=True)
    return out


def _publish(tmp: Path, final: Path) -> None:
    """Move a finished temporary file or folder into place unless another process was first."""
    try:
        os.replace(tmp, final) if tmp.is_file() else tmp.rename(final)
    except OSError:
        if not final.exists():
            raise
        shutil.rmtree(tmp, ignore_errors=True) if tmp.is_dir() else tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def quiet_stdout():
    """Silence C-level stdout (V-HACD and pybullet print to file descriptor 1)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


def hand_urdf_key() -> str:
    """sha256 (hex, 16 characters) of the hand MJCF files and of the URDF writer's source."""
    from ccfg.synthesis.hand import urdf
    from ccfg.synthesis.hand.shadow_hand import HAND_DIR, assets_dir

    h = hashlib.sha256()
    for name in ("robot.xml", "shared.xml", "shared_asset.xml"):
        h.update((assets_dir() / HAND_DIR / name).read_bytes())
    h.update(inspect.getsource(urdf).encode())
    return h.hexdigest()[:16]


def hand_urdf(home: Path | None = None) -> Path:
    """Path of the cached Shadow hand URDF (written on first use)."""
    from ccfg.synthesis.hand.urdf import URDF_NAME, write_urdf

    final = cache_dir("hand_urdf", home) / hand_urdf_key()
    if not (final / URDF_NAME).is_file():
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=final.parent))
        write_urdf(tmp)
        _publish(tmp, final)
    return final / URDF_NAME


def mesh_key(vertices: np.ndarray, faces: np.ndarray) -> str:
    """sha256 (hex) of a mesh's float64 vertices and int64 faces."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return h.hexdigest()


def _read_obj_parts(path: Path) -> list[np.ndarray]:
    """Vertex arrays ``[V, 3]`` of each ``o`` object in a V-HACD OBJ file."""
    parts: list[list[list[float]]] = []
    for line in path.read_text().splitlines():
        if line.startswith("o ") or (line.startswith("v ") and not parts):
            parts.append([])
        if line.startswith("v "):
            parts[-1].append([float(v) for v in line.split()[1:4]])
    return [np.asarray(p, dtype=np.float64) for p in parts if len(p) >= 4]


def convex_decomposition(mesh, home: Path | None = None) -> list[np.ndarray]:
    """Convex pieces of ``mesh`` (a trimesh in metres): one vertex array ``[V, 3]`` per convex hull."""
    return read_pieces(convex_decomposition_file(mesh, home))


def read_pieces(path: Path) -> list[np.ndarray]:
    """The convex pieces of a decomposition file (one ``o`` object each; mesh frame, metres)."""
    return _read_obj_parts(Path(path))


def write_pieces(path: Path, pieces: list[np.ndarray]) -> Path:
    """Write convex pieces as an OBJ file, one ``o`` object (hull vertices and faces) each, as pybullet reads."""
    from scipy.spatial import ConvexHull

    lines, base = [], 1
    for k, v in enumerate(pieces):
        faces = ConvexHull(v).simplices
        lines.append(f"o piece_{k}")
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in faces]
        base += len(v)
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


#: Surface samples per mesh for :func:`tighten`, and how far outside a piece (m) a point still counts.
TIGHTEN_SAMPLES, TIGHTEN_TOL_M = 40000, 0.0015


def tighten(mesh, pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Each V-HACD piece replaced by the convex hull of the mesh surface points inside it.

    Surface points are the mesh's vertices and :data:`TIGHTEN_SAMPLES` area-uniform samples (seed 0); a
    point belongs to a piece if it is within :data:`TIGHTEN_TOL_M` of the piece's hull. A piece with too
    few points, or whose points are flat, is kept as V-HACD made it.
    """
    import trimesh
    from scipy.spatial import ConvexHull, QhullError

    rng_pts, _ = trimesh.sample.sample_surface(mesh, TIGHTEN_SAMPLES, seed=0)
    pts = np.concatenate([np.asarray(mesh.vertices, dtype=np.float64), np.asarray(rng_pts, dtype=np.float64)])
    out = []
    for piece in pieces:
        try:
            hull = ConvexHull(piece)
            inside = (pts @ hull.equations[:, :3].T + hull.equations[:, 3] <= TIGHTEN_TOL_M).all(1)
            sel = pts[inside]
            tight = sel[ConvexHull(sel).vertices] if len(sel) >= 4 else None
        except (QhullError, ValueError):
            tight = None
        out.append(piece if tight is None or len(tight) < 4 else tight)
    return out


def convex_decomposition_file(mesh, home: Path | None = None) -> Path:
    """The cached OBJ of ``mesh``'s convex decomposition (one ``o`` object per convex hull).

    Cached by :func:`mesh_key` and :data:`VHACD_PARAMS`; falls back to the mesh's convex hull when
    V-HACD returns nothing usable.
    """
    import pybullet as p

    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    params = repr(sorted(VHACD_PARAMS.items())) + f"tighten {TIGHTEN_SAMPLES} {TIGHTEN_TOL_M}"
    key = hashlib.sha256((mesh_key(vertices, faces) + params).encode()).hexdigest()
    final = cache_dir("vhacd", home) / f"{key[:32]}.obj"
    if not final.is_file():
        folder = cache_dir("vhacd", home)
        with tempfile.TemporaryDirectory(dir=folder, prefix=".tmp-") as tmp:
            src, out = Path(tmp) / "in.obj", Path(tmp) / "out.obj"
            lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
            lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
            src.write_text("\n".join(lines) + "\n")
            with quiet_stdout():
                p.vhacd(str(src), str(out), str(Path(tmp) / "log.txt"), **VHACD_PARAMS)
            if not out.is_file() or not _read_obj_parts(out):
                write_pieces(out, [np.asarray(mesh.convex_hull.vertices)])
            write_pieces(out, tighten(mesh, _read_obj_parts(out)))
            staged = folder / f".{final.name}.{os.getpid()}"
            shutil.copyfile(out, staged)
            _publish(staged, final)
    return final
