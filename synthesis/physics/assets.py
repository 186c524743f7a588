"""Files the simulators load, made once and cached under ``$CCFG_HOME/cache/physics``, keyed by content.

* the Shadow hand URDF (:func:`hand_urdf`), written by :func:`ccfg.synthesis.hand.urdf.write_urdf` and
  keyed by the sha256 of the MJCF files and of the writer's source, so a change of either makes a new
  one; the gymnasium-robotics ``LICENSE.md`` is written beside it;
* an object's convex decomposition (:func:`convex_decomposition`): pybullet's V-HACD on the mesh, each
  piece then *tightened* to the mesh (the hull of the mesh's own surface points that lie in the piece,
  which removes V-HACD's voxel inflation of up to a few millimetres where the surface is convex) and
  pieces the object fills poorly split (:func:`refine`: handle loops, the gap under a trigger), keyed by
  the sha256 of the mesh's vertices and faces, :data:`VHACD_PARAMS` and :func:`refine_params`. The same
  convex pieces are the object's collision shapes in pybullet and in MuJoCo.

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
from typing import Any

import numpy as np

from ccfg.kg.settings import get_settings

#: pybullet.vhacd parameters: V-HACD's documented defaults, written out so that the cache key and the
#: report name them (finer settings cost 5-20x the time and still fill a mug's handle with one hull).
VHACD_PARAMS: dict[str, float | int] = {
    "resolution": 100000, "depth": 20, "concavity": 0.0025, "planeDownsampling": 4, "convexhullDownsampling": 4,
    "alpha": 0.05, "beta": 0.05, "gamma": 0.00125, "pca": 0, "mode": 0, "maxNumVerticesPerCH": 64,
    "minVolumePerCH": 0.0001,
}


def refine_params() -> dict[str, float]:
    """The constants of :func:`tighten` and :func:`refine` (they key the decomposition cache)."""
    return {"samples": TIGHTEN_SAMPLES, "tol_m": TIGHTEN_TOL_M, "min_fill": REFINE_MIN_FILL,
            "max_pieces": REFINE_MAX_PIECES, "mc_points": REFINE_MC_POINTS, "min_points": REFINE_MIN_POINTS}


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
#: :func:`refine`: pieces whose hull is less than :data:`REFINE_MIN_FILL` full of the object are split,
#: the emptiest first, until every piece is full enough or there are :data:`REFINE_MAX_PIECES`; the fill
#: is estimated from :data:`REFINE_MC_POINTS` uniform points in the hull (seeded).
REFINE_MIN_FILL, REFINE_MAX_PIECES, REFINE_MC_POINTS = 0.7, 32, 800
#: A piece with fewer surface points than this is not split.
REFINE_MIN_POINTS = 24


def as_trimesh(mesh: Any) -> Any:
    """The trimesh of a :class:`~ccfg.kg.mesh.labelled.LabelledMesh` (its ``mesh``), or ``mesh`` itself."""
    return getattr(mesh, "mesh", mesh)


def surface_points(mesh, n: int = TIGHTEN_SAMPLES, seed: int = 0) -> np.ndarray:
    """The mesh's vertices and ``n`` area-uniform surface samples (seeded), ``[N, 3]``."""
    import trimesh

    samples, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.concatenate([np.asarray(mesh.vertices, dtype=np.float64), np.asarray(samples, dtype=np.float64)])


def _hull_vertices(points: np.ndarray) -> np.ndarray | None:
    """The convex hull's vertices of ``points``, or ``None`` if there are too few or they are flat."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points) < 4:
        return None
    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        return None


def _members(points: np.ndarray, piece: np.ndarray) -> np.ndarray:
    """Indices of ``points`` within :data:`TIGHTEN_TOL_M` of the convex hull of ``piece``."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        eq = ConvexHull(piece).equations
    except (QhullError, ValueError):
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero((points @ eq[:, :3].T + eq[:, 3] <= TIGHTEN_TOL_M).all(1))


def tighten(mesh, pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Each V-HACD piece replaced by the convex hull of the mesh surface points inside it.

    A point belongs to a piece if it is within :data:`TIGHTEN_TOL_M` of the piece's hull. A piece with
    too few points, or whose points are flat, is kept as V-HACD made it.
    """
    pts = surface_points(mesh)
    out = []
    for piece in pieces:
        tight = _hull_vertices(pts[_members(pts, piece)])
        out.append(piece if tight is None else tight)
    return out


def hull_fill(query, hull: np.ndarray, seed: int = 0) -> float:
    """Fraction of the convex hull of ``hull`` (points) inside the object (``query``: a MeshQuery)."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(hull).equations
    rng = np.random.default_rng(seed)
    lo, hi = hull.min(0), hull.max(0)
    inside: list[np.ndarray] = []
    for _ in range(20):
        cand = rng.uniform(lo, hi, (4 * REFINE_MC_POINTS, 3))
        inside.append(cand[(cand @ eq[:, :3].T + eq[:, 3] <= 0).all(1)])
        if sum(len(c) for c in inside) >= REFINE_MC_POINTS:
            break
    pts = np.concatenate(inside)[:REFINE_MC_POINTS]
    return float(query.inside(pts).mean()) if len(pts) else 1.0


def _split(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two overlapping halves of ``points`` by the plane through their centroid normal to the longest
    principal axis (points within :data:`TIGHTEN_TOL_M` of the plane go to both)."""
    centre = points.mean(0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    side = (points - centre) @ vt[0]
    return points[side <= TIGHTEN_TOL_M], points[side >= -TIGHTEN_TOL_M]


def refine(mesh, pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Tightened V-HACD pieces, those the object fills poorly split until they fit (see the constants).

    V-HACD as pybullet runs it stops splitting early (it ignores its concavity parameter), so a mug's
    handle or a kettle's handle loop becomes one hull and fingers through the loop start inside it. A
    piece is taken as the surface points inside it; while some piece's hull is less than
    :data:`REFINE_MIN_FILL` inside the object (generalised winding number), the emptiest is cut in two by
    the plane through its points' centroid normal to their longest axis, each half becoming the hull of
    its points. Deterministic (seeded).
    """
    import heapq

    from ccfg.synthesis.physics.penetration import MeshQuery

    query = MeshQuery.from_trimesh(mesh)
    pts = surface_points(mesh)
    groups: list[np.ndarray] = []
    for piece in pieces:
        own = pts[_members(pts, piece)]
        groups.append(own if _hull_vertices(own) is not None else np.asarray(piece, dtype=np.float64))
    heap = [(hull_fill(query, g, k), k) for k, g in enumerate(groups)]
    heapq.heapify(heap)
    done: dict[int, np.ndarray] = {}
    while heap:
        fill, k = heapq.heappop(heap)
        g = groups[k]
        if fill >= REFINE_MIN_FILL or len(g) < REFINE_MIN_POINTS or len(done) + len(heap) + 2 > REFINE_MAX_PIECES:
            done[k] = g
            continue
        halves = [h for h in _split(g) if _hull_vertices(h) is not None]
        if len(halves) < 2:
            done[k] = g
            continue
        for h in halves:
            groups.append(h)
            heapq.heappush(heap, (hull_fill(query, h, len(groups) - 1), len(groups) - 1))
    out = []
    for k in sorted(done):
        v = _hull_vertices(done[k])
        out.append(done[k] if v is None else v)
    return out


def convex_decomposition_file(mesh, home: Path | None = None) -> Path:
    """The cached OBJ of ``mesh``'s convex decomposition (one ``o`` object per convex hull).

    Cached by :func:`mesh_key` and :data:`VHACD_PARAMS`; falls back to the mesh's convex hull when
    V-HACD returns nothing usable.
    """
    import pybullet as p

    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    params = repr(sorted(VHACD_PARAMS.items())) + repr(refine_params())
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
            write_pieces(out, refine(mesh, _read_obj_parts(out)))
            staged = folder / f".{final.name}.{os.getpid()}"
            shutil.copyfile(out, staged)
            _publish(staged, final)
    return final


def _hull_volume(points: np.ndarray) -> float:
    """Volume (m^3) of the convex hull of ``points`` (0 for flat or too few points)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return float(ConvexHull(points).volume) if len(points) >= 4 else 0.0
    except (QhullError, ValueError):
        return 0.0


def _fewer_vertices(piece: np.ndarray, max_vertices: int) -> np.ndarray:
    """A piece's hull with at most ``max_vertices`` vertices: farthest-point samples of its hull vertices
    (from the one farthest from the centroid; deterministic), whose hull lies inside the original."""
    v = _hull_vertices(piece)
    v = np.asarray(piece if v is None else v, dtype=np.float64)
    if len(v) <= max_vertices:
        return v
    chosen = [int(np.argmax(np.linalg.norm(v - v.mean(0), axis=1)))]
    dist = np.linalg.norm(v - v[chosen[0]], axis=1)
    while len(chosen) < max_vertices:
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.linalg.norm(v - v[k], axis=1))
    out = _hull_vertices(v[chosen])
    return v[chosen] if out is None else out


def coarse_pieces(pieces: list[np.ndarray], max_pieces: int, max_vertices: int) -> list[np.ndarray]:
    """Fewer, simpler convex pieces for a fast trial (the verify trial's collision shape).

    While there are more than ``max_pieces``, the two pieces whose joint convex hull adds the least volume
    beyond theirs are merged into that hull (greedy agglomeration, as approximate decompositions merge
    their clusters: V-HACD's and CoACD's merge step); then each hull keeps at most ``max_vertices``
    vertices (:func:`_fewer_vertices`). Merging can only grow the shape (never uncovering a surface the
    hand touches), vertex reduction only shrinks a hull within its own vertices. Mesh frame, metres.
    """
    if max_pieces < 1 or max_vertices < 4:
        raise ValueError("coarse pieces need max_pieces >= 1 and max_vertices >= 4")
    groups = [np.asarray(p, dtype=np.float64) for p in pieces if len(p) >= 4]
    vols = [_hull_volume(g) for g in groups]
    cost: dict[tuple[int, int], float] = {}

    def merged_cost(a: int, b: int) -> float:
        return _hull_volume(np.concatenate([groups[a], groups[b]])) - vols[a] - vols[b]

    alive = set(range(len(groups)))
    for a in alive:
        for b in alive:
            if a < b:
                cost[a, b] = merged_cost(a, b)
    while len(alive) > max_pieces:
        a, b = min((k for k in cost if k[0] in alive and k[1] in alive), key=lambda k: (cost[k], k))
        joined = np.concatenate([groups[a], groups[b]])
        hull = _hull_vertices(joined)
        groups.append(joined if hull is None else hull)
        vols.append(_hull_volume(groups[-1]))
        alive -= {a, b}
        new = len(groups) - 1
        for c in alive:
            cost[c, new] = merged_cost(c, new)
        alive.add(new)
    return [_fewer_vertices(groups[k], max_vertices) for k in sorted(alive)]


def coarse_decomposition_file(mesh, max_pieces: int, max_vertices: int, home: Path | None = None) -> Path:
    """The cached OBJ of :func:`coarse_pieces` of ``mesh``'s convex decomposition
    (:func:`convex_decomposition_file`), keyed by that file's content and the two caps."""
    fine = convex_decomposition_file(mesh, home)
    key = hashlib.sha256(fine.read_bytes() + f"coarse:{max_pieces}:{max_vertices}".encode()).hexdigest()
    folder = cache_dir("vhacd", home)
    final = folder / f"coarse-{key[:32]}.obj"
    if not final.is_file():
        staged = folder / f".{final.name}.{os.getpid()}"
        write_pieces(staged, coarse_pieces(read_pieces(fine), max_pieces, max_vertices))
        _publish(staged, final)
    return final


#: Surface samples :func:`cluster_pieces` clusters (seeded).
CLUSTER_SAMPLES = 3000


def cluster_pieces(mesh, n_pieces: int, max_vertices: int, seed: int = 0, oversample: int = 1) -> list[np.ndarray]:
    """A fast approximate convex decomposition: the mesh's surface cut into ``n_pieces`` chunks, each chunk's
    convex hull a piece (at most ``max_vertices`` vertices, :func:`_fewer_vertices`).

    The vertices and :data:`CLUSTER_SAMPLES` area-uniform surface samples are clustered by position
    (k-means, ``scipy.cluster.vq.kmeans2``, k-means++ seeding from ``seed``), so that each chunk spans the
    object's cross-section where it is thinner than a chunk (a handle's slab, a wall's arc) and its hull is a
    convex part of the solid -- the clustering step of approximate convex decompositions (V-HACD's voxel
    clusters, CoACD's cuts) without their search; milliseconds instead of seconds, for a trial that needs a
    collision shape at once (the verify trial of a just-uploaded mesh). With ``oversample > 1`` the surface
    is cut into ``oversample * n_pieces`` chunks first, then merged back to ``n_pieces`` by
    :func:`coarse_pieces` (the pair whose joint hull adds least volume first: merges across a concavity,
    a handle's loop, cost volume and come last). Mesh frame, metres.
    """
    from scipy.cluster.vq import kmeans2

    if n_pieces < 1 or max_vertices < 4:
        raise ValueError("cluster pieces need n_pieces >= 1 and max_vertices >= 4")
    pts = surface_points(as_trimesh(mesh), CLUSTER_SAMPLES, seed)
    k = min(n_pieces * max(1, oversample), max(1, len(pts) // 8))
    rng = np.random.default_rng(seed)
    _, label = kmeans2(pts, k, minit="++", seed=rng)
    out = []
    for c in range(k):
        own = pts[label == c]
        hull = _hull_vertices(own)
        if hull is not None:
            out.append(_fewer_vertices(hull, max_vertices))
    if not out:
        out = [_fewer_vertices(pts, max_vertices)]
    return coarse_pieces(out, n_pieces, max_vertices) if len(out) > n_pieces else out


def cluster_decomposition_file(mesh, n_pieces: int, max_vertices: int, home: Path | None = None,
                               oversample: int = 1) -> Path:
    """The cached OBJ of :func:`cluster_pieces` of ``mesh``, keyed by :func:`mesh_key`, the caps,
    ``oversample`` and :data:`CLUSTER_SAMPLES`."""
    tm = as_trimesh(mesh)
    key = hashlib.sha256((mesh_key(np.asarray(tm.vertices), np.asarray(tm.faces))
                          + f"cluster:{n_pieces}:{max_vertices}:{CLUSTER_SAMPLES}:{oversample}").encode()).hexdigest()
    folder = cache_dir("vhacd", home)
    final = folder / f"cluster-{key[:32]}.obj"
    if not final.is_file():
        staged = folder / f".{final.name}.{os.getpid()}"
        write_pieces(staged, cluster_pieces(tm, n_pieces, max_vertices, oversample=oversample))
        _publish(staged, final)
    return final
