"""Z-buffered pictures of coloured triangle meshes, touch-code colours, contact sheets and GLB export.

Rendering uses pybullet's CPU TinyRenderer (a real z-buffer, no GPU, no screen) on a private
``DIRECT`` client that is reset before and after every picture, so it is safe to call many times in
one process and never touches other pybullet clients. Every coloured piece becomes one pybullet
visual shape (split into several when it exceeds pybullet's per-shape vertex/index limits), with
per-corner normals smoothed below a crease angle, reversed back faces (so open meshes are lit from
both sides), a key light plus a fill light on top of ambient, 2x supersampling and thin dark
outlines at silhouettes and part boundaries. pybullet 3.2.7 leaks the Python lists handed to
``createVisualShape``; :func:`_mesh_visual_shape` gives those references back, so memory stays flat
over thousands of pictures.

Frames: the object frame is z-up. ``view="front"`` looks along +y (camera on the -y side, +x to the
right), ``"side"`` looks along -x (camera on +x), ``"top"`` looks down -z (+x right, +y up) and
``"iso"`` is azimuth -45 deg, elevation 30 deg (camera at +x, -y, +z). Azimuth is measured about +z
from +x to the camera; elevation is the camera's angle above the xy plane.

The pieces (:mod:`.pieces`), the colour helpers (:func:`touch_code_color`, :func:`describe_code`) and the picture layout
(:func:`contact_sheet`) live in :mod:`ccfg.kg.render.sheet` and are re-exported here.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ccfg.kg.render.glb import export_glb
from ccfg.kg.render.pieces import Piece, pieces_from_labelled
from ccfg.kg.render.sheet import (
    COMMON_CODES,
    GREY,
    contact_sheet,
    describe_code,
    legend_for_codes,
    touch_code_color,
)

__all__ = [
    "COMMON_CODES",
    "GREY",
    "VIEWS",
    "Camera",
    "Piece",
    "Style",
    "contact_sheet",
    "describe_code",
    "export_glb",
    "legend_for_codes",
    "pieces_from_labelled",
    "render",
    "touch_code_color",
]

#: Named views as ``(azimuth_deg, elevation_deg)``; see the module docstring for the frame.
VIEWS: dict[str, tuple[float, float]] = {
    "iso": (-45.0, 30.0),
    "front": (-90.0, 0.0),
    "back": (90.0, 0.0),
    "side": (0.0, 0.0),
    "left": (180.0, 0.0),
    "top": (-90.0, 90.0),
    "bottom": (-90.0, -90.0),
}

# pybullet refuses a mesh visual shape with more than 131072 vertices or 524288 indices; pieces are
# split into chunks of at most this many faces (<= 60000 vertices, doubled for back faces: 120000).
_MAX_FACES_PER_SHAPE = 20000

_AMBIENT = 0.48
_DIFFUSE = 0.58
_SPECULAR = 0.06
_KEY_WEIGHT = np.float32(0.80)  # key light share; the fill light gets the rest
_OUTLINE_RGB = np.array([48.0, 48.0, 48.0], dtype=np.float32)
_OUTLINE_ALPHA = np.float32(0.85)


def _shading_mesh(v: np.ndarray, f: np.ndarray, crease_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, normals and faces for shading, with normals smoothed across edges below ``crease_deg``.

    Around every vertex, corners whose faces are joined by edges with a dihedral angle below
    ``crease_deg`` form one smoothing group that shares one output vertex and one (area-weighted)
    normal; sharp edges split vertices. ``crease_deg <= 0`` gives flat shading.
    """
    tri = v[f]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(fn, axis=1)
    n = np.zeros_like(fn)
    ok = area2 > 0
    n[ok] = fn[ok] / area2[ok, None]
    m = len(f)
    if crease_deg <= 0 or not m:
        return tri.reshape(-1, 3), np.repeat(n, 3, axis=0), np.arange(3 * m).reshape(-1, 3)
    # weld equal positions so triangle soups smooth too
    uv, vid = np.unique(v, axis=0, return_inverse=True)
    fw = vid.ravel()[f]
    corner = np.arange(3 * m).reshape(-1, 3)
    # face edges k -> k+1, keyed by their welded end points
    e0, e1 = fw.ravel(), fw[:, [1, 2, 0]].ravel()
    c0, c1 = corner.ravel(), corner[:, [1, 2, 0]].ravel()
    lo = np.minimum(e0, e1)
    key = lo * np.int64(len(uv)) + np.maximum(e0, e1)
    c_lo, c_hi = np.where(e0 == lo, c0, c1), np.where(e0 == lo, c1, c0)
    o = np.argsort(key, kind="stable")
    i, j = o[:-1], o[1:]
    shared = key[i] == key[j]
    i, j = i[shared], j[shared]
    fi, fj = i // 3, j // 3
    smooth = np.einsum("ij,ij->i", n[fi], n[fj]) >= np.cos(np.radians(crease_deg))
    i, j = i[smooth], j[smooth]
    rows = np.concatenate([c_lo[i], c_hi[i]])
    cols = np.concatenate([c_lo[j], c_hi[j]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(3 * m, 3 * m))
    n_groups, group = connected_components(graph, directed=False)
    wn = np.repeat(fn, 3, axis=0)  # area-weighted face normal per corner
    acc = np.stack([np.bincount(group, weights=wn[:, k], minlength=n_groups) for k in range(3)], axis=1)
    norm = np.linalg.norm(acc, axis=1)
    acc[norm > 0] /= norm[norm > 0, None]
    acc[norm <= 0] = (0.0, 0.0, 1.0)
    pos = np.empty((n_groups, 3))
    pos[group] = uv[fw.ravel()]
    return pos, acc, group.reshape(-1, 3)


def _bounding_sphere(pieces: Sequence[Piece]) -> tuple[np.ndarray, float]:
    pts = np.concatenate([pc.vertices[np.unique(pc.faces)] for pc in pieces if len(pc.faces)])
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    return center, float(np.linalg.norm(pts - center, axis=1).max())


# ----------------------------------------------------------------------------------------------
# pybullet client

_LOCK = threading.RLock()
_CLIENT: dict[str, int | None] = {"id": None, "pid": None}


def _client() -> int:
    """The module's private DIRECT client (reconnected after a fork or a lost connection)."""
    cid, pid = _CLIENT["id"], _CLIENT["pid"]
    if cid is None or pid != os.getpid() or not p.isConnected(physicsClientId=cid):
        cid = p.connect(p.DIRECT)
        if cid < 0:
            raise RuntimeError("could not start a pybullet DIRECT client")
        _CLIENT["id"], _CLIENT["pid"] = cid, os.getpid()
    return int(cid)


_decref = ctypes.pythonapi.Py_DecRef
_decref.argtypes = [ctypes.py_object]
_decref.restype = None


def _mesh_visual_shape(cid: int, verts: np.ndarray, normals: np.ndarray, indices: np.ndarray, rgba: np.ndarray) -> int:
    """``p.createVisualShape`` for a mesh, without pybullet's reference leak.

    pybullet 3.2.7 keeps two references to each list it is given and to every row of ``vertices``
    and ``normals`` (measured with ``sys.getrefcount``), so the lists would never be freed (about
    1.7 kB per vertex per call). The excess is measured on this call and given back.
    """
    vl, nl, il = verts.tolist(), normals.tolist(), indices.tolist()
    before = (sys.getrefcount(vl), sys.getrefcount(nl), sys.getrefcount(il))
    rows_before = (sys.getrefcount(vl[0]), sys.getrefcount(nl[0]))
    vs = p.createVisualShape(
        p.GEOM_MESH,
        vertices=vl,
        indices=il,
        normals=nl,
        rgbaColor=[float(c) for c in rgba[:3]] + [1.0],
        specularColor=[0.4, 0.4, 0.4],
        physicsClientId=cid,
    )
    after = (sys.getrefcount(vl), sys.getrefcount(nl), sys.getrefcount(il))
    rows_after = (sys.getrefcount(vl[0]), sys.getrefcount(nl[0]))
    for obj, b, a in zip((vl, nl, il), before, after):
        for _ in range(a - b):
            _decref(obj)
    for rows, b, a in zip((vl, nl), rows_before, rows_after):
        for _ in range(a - b):
            deque(map(_decref, rows), maxlen=0)
    return int(vs)


def _add_piece(
    cid: int, verts: np.ndarray, normals: np.ndarray, faces: np.ndarray, rgba: np.ndarray, double_sided: bool
) -> list[int]:
    """Create the bodies for one piece (split to fit pybullet's per-shape limits); returns their ids."""
    uids = []
    for s in range(0, len(faces), _MAX_FACES_PER_SHAPE):
        f = faces[s : s + _MAX_FACES_PER_SHAPE]
        if len(faces) > _MAX_FACES_PER_SHAPE:
            used, inv = np.unique(f, return_inverse=True)
            cv, cn, f = verts[used], normals[used], inv.reshape(-1, 3)
        else:
            cv, cn = verts, normals
        idx = f.ravel()
        if double_sided:
            k = len(cv)
            cv, cn = np.concatenate([cv, cv]), np.concatenate([cn, -cn])
            idx = np.concatenate([idx, k + f[:, ::-1].ravel()])
        vs = _mesh_visual_shape(cid, cv, cn, idx, rgba)
        if vs < 0:
            raise RuntimeError("pybullet refused a visual shape")
        uids.append(p.createMultiBody(baseMass=0, baseVisualShapeIndex=vs, physicsClientId=cid))
    return uids


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


# ----------------------------------------------------------------------------------------------
# rendering


@dataclass(frozen=True, kw_only=True)
class Camera:
    """Where a picture is taken from and how the pieces are fitted into it.

    Attributes:
        view: one of :data:`VIEWS` ("iso", "front", "side", "top", ...).
        azimuth: degrees about +z from +x to the camera; overrides the view's.
        elevation: degrees of the camera above the xy plane; overrides the view's.
        fov: vertical field of view, degrees.
        margin: bounding-sphere scale for the fit (1 = touching the frame).
        center: fit centre, metres, instead of the bounding sphere's (e.g. fixed across frames).
        radius: fit radius, metres, instead of the bounding sphere's.
    """

    view: str = "iso"
    azimuth: float | None = None
    elevation: float | None = None
    fov: float = 30.0
    margin: float = 1.1
    center: Sequence[float] | np.ndarray | None = None
    radius: float | None = None


@dataclass(frozen=True, kw_only=True)
class Style:
    """How a picture is drawn.

    Attributes:
        supersample: render at this factor and box-filter down (1 = no anti-aliasing).
        outline: draw dark lines at silhouettes, part boundaries and depth jumps.
        smooth_angle: crease angle, degrees, below which normals are averaged (0 = flat shading).
        double_sided: add reversed faces so the inside of open meshes is lit, not culled.
        shadow: let TinyRenderer cast shadows from the key light.
    """

    supersample: int = 2
    outline: bool = True
    smooth_angle: float = 35.0
    double_sided: bool = True
    shadow: bool = False


def render(
    pieces: Sequence[Piece],
    width: int = 256,
    height: int = 256,
    camera: Camera | str = "iso",
    style: Style = Style(),
) -> np.ndarray:
    """Render pieces with a z-buffer on a white background.

    The camera looks at the centre of the pieces' bounding sphere from a distance at which the sphere
    (times ``margin``) just fits the frame. Alpha is ignored (everything is opaque).

    Args:
        pieces: what to draw.
        width: image width in pixels.
        height: image height in pixels.
        camera: a :class:`Camera`, or the name of one of :data:`VIEWS` ("iso", "front", "side", "top", ...).
        style: how to draw (:class:`Style`).

    Returns:
        ``(height, width, 3)`` uint8 RGB image.
    """
    cam = Camera(view=camera) if isinstance(camera, str) else camera
    view, azimuth, elevation, fov, margin = cam.view, cam.azimuth, cam.elevation, cam.fov, cam.margin
    center, radius = cam.center, cam.radius
    supersample, outline, smooth_angle = style.supersample, style.outline, style.smooth_angle
    double_sided, shadow = style.double_sided, style.shadow
    if width < 1 or height < 1 or supersample < 1:
        raise ValueError("width, height and supersample must be positive")
    az0, el0 = VIEWS[view] if view in VIEWS else (None, None)
    az_deg = az0 if azimuth is None else azimuth
    el_deg = el0 if elevation is None else elevation
    if az_deg is None or el_deg is None:  # an unknown view without both angles
        raise ValueError(f"unknown view {view!r}; use one of {sorted(VIEWS)} or give azimuth and elevation")
    az = np.radians(az_deg)
    el = np.radians(el_deg)
    drawn = [pc for pc in pieces if len(pc.faces)]
    if not drawn:
        return np.full((height, width, 3), 255, dtype=np.uint8)

    c0, r0 = _bounding_sphere(drawn)
    c = np.asarray(center, dtype=float) if center is not None else c0
    r = max(float(radius) if radius is not None else r0, 1e-6)
    ww, hh = width * supersample, height * supersample
    aspect = ww / hh
    half = np.radians(fov) / 2.0
    half_min = min(half, np.arctan(np.tan(half) * aspect))
    dist = r * margin / np.sin(half_min)
    back = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # target -> eye
    up = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    right = np.cross(-back, up)
    eye = c + dist * back
    reach = 1.5 * max(r * margin, r0 + float(np.linalg.norm(c - c0)))
    near, far = max(dist - reach, dist * 1e-3), dist + reach
    key = _unit(back + 1.3 * up - 1.0 * right)  # upper left of the camera
    fill = _unit(back - 0.4 * up + 0.6 * right)  # lower right

    prepared = [(_shading_mesh(pc.vertices, pc.faces, smooth_angle), pc.rgba) for pc in drawn]
    with _LOCK:
        cid = _client()
        p.resetSimulation(physicsClientId=cid)
        try:
            owner: dict[int, int] = {}
            for k, ((sv, sn, sf), rgba) in enumerate(prepared):
                for uid in _add_piece(cid, sv, sn, sf, rgba, double_sided):
                    owner[uid] = k
            vm = p.computeViewMatrix(eye.tolist(), c.tolist(), up.tolist(), physicsClientId=cid)
            pm = p.computeProjectionMatrixFOV(fov, aspect, near, far, physicsClientId=cid)
            shots = []
            for i, light in enumerate((key, fill)):
                _, _, rgb, depth, seg = p.getCameraImage(
                    ww,
                    hh,
                    vm,
                    pm,
                    renderer=p.ER_TINY_RENDERER,
                    lightDirection=light.tolist(),
                    lightColor=[1.0, 1.0, 1.0],
                    lightDistance=float(dist * 2),
                    shadow=int(shadow and i == 0),
                    lightAmbientCoeff=_AMBIENT,
                    lightDiffuseCoeff=_DIFFUSE,
                    lightSpecularCoeff=_SPECULAR,
                    flags=0 if i == 0 else p.ER_NO_SEGMENTATION_MASK,
                    physicsClientId=cid,
                )
                shots.append(np.asarray(rgb).reshape(hh, ww, 4)[:, :, :3].astype(np.float32))
                if i == 0:
                    z = np.asarray(depth, dtype=np.float64).reshape(hh, ww)
                    sg = np.asarray(seg).reshape(hh, ww)
        finally:
            p.resetSimulation(physicsClientId=cid)

    img = _KEY_WEIGHT * shots[0] + np.float32(1.0 - _KEY_WEIGHT) * shots[1]
    lut = np.full(max(owner) + 2, -1, dtype=np.int32)  # body id -> piece index; last entry: background
    for uid, k in owner.items():
        lut[uid] = k
    part = lut[np.where(sg >= 0, sg, -1)]
    background = part < 0
    img[background] = 255.0
    if outline:
        zl = (far * near / (far - (far - near) * z)).astype(np.float32)  # linear depth, metres
        edge = np.zeros((hh, ww), dtype=bool)
        jump = np.float32(0.06 * r)
        for a, b in (
            ((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
            ((slice(1, None), slice(None)), (slice(None, -1), slice(None))),
        ):
            d = (part[a] != part[b]) | ((np.abs(zl[a] - zl[b]) > jump) & ~background[a] & ~background[b])
            edge[a] |= d
            edge[b] |= d
        img[edge] = (1 - _OUTLINE_ALPHA) * img[edge] + _OUTLINE_ALPHA * _OUTLINE_RGB
    if supersample > 1:
        img = img.reshape(height, supersample, width, supersample, 3).mean(axis=(1, 3))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
