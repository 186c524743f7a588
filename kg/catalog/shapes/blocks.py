"""Shape building blocks for the procedural catalog: solids, sweeps, lathes, plates and a labelled assembly.

Everything here works on :class:`manifold3d.Manifold` solids (alias :data:`Solid`), in metres. Solids are
always closed and oriented, so boolean unions and differences of them stay watertight. A generator builds
each part of an object from these blocks, hands the parts to an :class:`Assembly` under their part names,
and :meth:`Assembly.build` unions everything into ONE watertight mesh whose every face carries the index
of the part it came from (labels survive the booleans through manifold3d's original-ID mechanism).

How to write a generator (see ``hand_tools.py`` for many examples)::

    import numpy as np
    from ccfg.kg.catalog.shapes import blocks as b
    from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator

    @generator("hammer")
    def hammer(rng: np.random.Generator) -> Generated:
        '''Frame: handle along z, head at +z, striking face toward +x; origin at the bbox centre.'''
        p = Params(rng)                                   # records every sampled parameter
        length = p.uniform("length", 0.27, 0.36)          # keep the longest extent inside size_m
        r = p.uniform("handle_radius", 0.013, 0.017)
        double_face = p.bool("double_face", 0.4)          # structural variation: a recorded flag
        asm = b.Assembly("hammer")                        # the category's part list, YAML order
        asm.add("handle", b.handle((0, 0, 0), (0, 0, length), r))
        asm.add("head", b.cylinder(0.016, 0.11, axis="x", center=(0, 0, length)))
        return finish(asm, p)       # build, fit to size_m, record p["fit_scale"], wrap in Generated

Rules every generator follows:

* signature ``fn(rng) -> Generated``; draw every random number from ``rng`` (through :class:`Params` so
  each draw is recorded in ``params``; JSON scalars only). Same rng state -> identical mesh bytes.
* sizes are real, in metres; the longest bounding-box extent must lie inside the category's ``size_m``
  (``generate`` checks it). Sample the overall length inside the range; where the longest extent is a
  sum of several sampled sizes, ``finish`` scales a result that falls outside to just inside the nearer
  bound (``fit_scale`` in params; :func:`~ccfg.kg.catalog.shapes.registry.fit_size`), or pass
  ``finish(asm, p, longest=...)`` to scale to a sampled size exactly. Every generator ends with
  ``finish``: it is the one place sizes are fitted.
* vary at least four continuous parameters, and the structure where real objects do (optional parts
  of the YAML present in about half the objects: ``p.bool("has_battery", 0.5)`` and add the part or not).
* frame (``generate`` recentres at the bounding-box centre afterwards, so build wherever is convenient):
  - long handled tools (hammer, knife, spoon, screwdriver, ...): handle/long axis along z, working end
    toward +z; the working direction (striking face, cutting edge, bowl opening, teeth) toward +x,
    flat objects thin along y. Where a tool also has a thumb control on a top edge, the control faces +x
    and the edge faces -x (utility knife).
  - vessels (mug, teapot, pan, pitcher, glass, bottle): standing upright along +z, handle on -x,
    spout toward +x.
  - pistols (drill, glue gun, spray gun): barrel along x, muzzle/chuck toward +x, grip down (-z),
    trigger in front (+x) of the grip under the barrel.
  - pivot levers (pliers, scissors): long axis z, jaws/blades toward +z, handles toward -z, the two
    levers spread along x (handle_a / thumb ring on -x), thin along y.
  Write the frame in the generator's docstring.
* every required part must be present with >= 2 % (better >= 4 %) of the surface area: make triggers,
  switches and buttons real size (a trigger is ~2 x 1.5 cm), and give them some relief above the body.
* parts must overlap (not merely touch) so the union is one connected body; ``build`` refuses
  disconnected results. Keep sweeps free of self-intersection (bend radius > tube radius).
* aim for 2k-8k faces: the ``seg`` arguments below default to sensible counts (:data:`SEG`).

Blocks (all return a :data:`Solid`; angles in degrees):

* primitives: :func:`box`, :func:`rounded_box`, :func:`cylinder`, :func:`sphere`, :func:`ellipsoid`,
  :func:`capsule` (tapered, between two points), :func:`handle` / :func:`grip` (a grip along a line or
  path, formed by a :class:`GripShape`: swelling, taper, knob and oval section), :func:`torus`,
  :func:`ring` (elliptical loop), :func:`hull`.
* revolved profiles: :func:`lathe` (closed (r, z) polygon or open profile from the axis to the axis),
  :func:`solid_of_revolution`, :func:`vessel` (hollow body from an outer profile and a wall thickness,
  rounded rim) and :func:`vessel_cavity` (its inside, to cut again after adding handles/spouts),
  :func:`smooth_profile` (Catmull-Rom through control points). Build along z, then :func:`frame_to`.
* sweeps: :func:`sweep` (any 2-D section along a 3-D polyline, optional per-station scale, open or
  closed), :func:`tube` (circular sweep), sections :func:`circle`, :func:`ellipse`,
  :func:`rounded_rect`, :func:`superellipse`, :func:`lobed`, and paths :func:`arc_path`, :func:`bezier`,
  :func:`loop_handle`.
* plates: :func:`plate` (a 2-D outline extruded into a plate lying in the x-z plane, thin along y),
  :func:`round_outline` (round the corners of an outline).
* transforms: :func:`move`, :func:`rotate`, :func:`scale`, :func:`mirror`, :func:`transform`,
  :func:`frame_to`; booleans :func:`union`, :func:`difference`, :func:`intersection`, and
  :func:`split` (cut by a plane into two pieces that re-union cleanly: label regions of one body).
* labels on a region of one solid: prefer :func:`split` (exact boundary); :meth:`Assembly.paint`
  relabels whole faces by their centroid (fine where the mesh is fine, jagged across long triangles).

Long (about 900 lines) by design: the shared geometric building blocks every generator composes
(profiles, sweeps, plates, booleans) sit in one module so that each generator module reads as a recipe;
splitting them by primitive would scatter one vocabulary over many files.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TypeAlias

import manifold3d as mf
import numpy as np
import trimesh

from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.mesh.labelled import LabelledMesh

#: manifold3d ships no type stubs, so mypy sees ``Solid`` as ``Any`` (``ignore_missing_imports``).
Solid: TypeAlias = mf.Manifold
#: a point, size or direction: three numbers, as a sequence or an array (:func:`_vec` reads either).
Vec: TypeAlias = Sequence[float] | np.ndarray
#: a direction: a :data:`Vec` or an axis name ``'x'``, ``'y'``, ``'z'``.
Axis: TypeAlias = Vec | str
#: a list of points (each a :data:`Vec`) or an (n, k) array of them.
Points: TypeAlias = Sequence[Vec] | np.ndarray
#: default circular segments for round solids (handles, shafts); lathes use :data:`LATHE_SEG`.
SEG = 24
LATHE_SEG = 48

_AXES = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


class ShapeError(ValueError):
    """Raised when a block gets impossible input or an assembly cannot be built."""


# ----------------------------------------------------------------------------------------- transforms


def _vec(v: Axis) -> np.ndarray:
    if isinstance(v, str):
        return _AXES[v].copy()
    a = np.asarray(v, dtype=float).reshape(3)
    return a


def rotation_matrix(axis: Axis, degrees: float) -> np.ndarray:
    """3x3 rotation about ``axis`` (a vector or 'x'/'y'/'z') by ``degrees`` (right hand)."""
    a = _vec(axis)
    a = a / ex.norm(a)
    t = np.radians(degrees)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + ex.sin(t) * k + (1 - ex.cos(t)) * ex.matmul(k, k)


def align_matrix(src: Axis, dst: Axis) -> np.ndarray:
    """The smallest rotation taking direction ``src`` to direction ``dst``."""
    s = _vec(src) / ex.norm(_vec(src))
    d = _vec(dst) / ex.norm(_vec(dst))
    c = float(ex.dot(s, d))
    v = np.cross(s, d)
    if ex.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(s, [1.0, 0, 0])
        if ex.norm(perp) < 1e-6:
            perp = np.cross(s, [0, 1.0, 0])
        return rotation_matrix(perp, 180.0)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + ex.matmul(k, k) * (1.0 / (1.0 + c))


def transform(s: Solid, matrix: np.ndarray) -> Solid:
    """Apply a 4x4 (or 3x4) affine matrix."""
    m = np.asarray(matrix, dtype=float)
    return s.transform(m[:3, :4])


def move(s: Solid, offset: Vec) -> Solid:
    """Translate by ``offset`` (x, y, z)."""
    o = _vec(offset)
    return s.translate((float(o[0]), float(o[1]), float(o[2])))


def rotate(s: Solid, axis: Axis, degrees: float, about: Vec = (0, 0, 0)) -> Solid:
    """Rotate about ``axis`` through point ``about``."""
    r = rotation_matrix(axis, degrees)
    c = _vec(about)
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = c - ex.matmul(r, c)
    return transform(s, m)


def scale(s: Solid, factors: float | Vec) -> Solid:
    """Scale about the origin (uniform or per axis)."""
    f = np.broadcast_to(np.asarray(factors, dtype=float), (3,))
    return s.scale((float(f[0]), float(f[1]), float(f[2])))


def mirror(s: Solid, normal: Axis) -> Solid:
    """Mirror in the plane through the origin with ``normal``."""
    n = _vec(normal)
    return s.mirror((float(n[0]), float(n[1]), float(n[2])))


def frame_to(
    s: Solid, origin: Vec, z_axis: Axis, x_hint: Axis = "x"
) -> Solid:
    """Place a solid built along local +z so local z points along ``z_axis`` and local x toward ``x_hint``."""
    z = _vec(z_axis)
    z = z / ex.norm(z)
    x = _vec(x_hint)
    x = x - ex.dot(x, z) * z
    if ex.norm(x) < 1e-9:
        x = np.cross(z, [0, 1.0, 0]) if abs(z[1]) < 0.9 else np.cross(z, [1.0, 0, 0])
    x = x / ex.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = x, y, z
    m[:3, 3] = _vec(origin)
    return transform(s, m)


# ------------------------------------------------------------------------------------------- booleans


def union(*solids: Solid | Iterable[Solid]) -> Solid:
    """Boolean union of solids (accepts solids or iterables of solids)."""
    flat = _flatten(solids)
    if not flat:
        return Solid()
    if len(flat) == 1:
        return flat[0]
    return Solid.batch_boolean(flat, mf.OpType.Add)


def difference(a: Solid, *cutters: Solid | Iterable[Solid]) -> Solid:
    """``a`` minus every cutter."""
    flat = _flatten(cutters)
    if not flat:
        return a
    return Solid.batch_boolean([a, *flat], mf.OpType.Subtract)


def intersection(*solids: Solid | Iterable[Solid]) -> Solid:
    """Boolean intersection."""
    return Solid.batch_boolean(_flatten(solids), mf.OpType.Intersect)


def split(s: Solid, normal: Axis, offset: float) -> tuple[Solid, Solid]:
    """Cut a solid by the plane ``normal . x = offset`` into (the side the normal points to, the other).

    The two pieces share their cut faces exactly, so adding them to an Assembly under different part
    names unions them back into one clean body with a sharp label boundary along the plane (a cup's rim
    band, a bottle's neck)."""
    n = _vec(normal)
    n = n / ex.norm(n)
    a, c = s.split_by_plane((float(n[0]), float(n[1]), float(n[2])), float(offset))
    return a, c


def hull(*solids: Solid | Iterable[Solid]) -> Solid:
    """Convex hull of solids (cheap way to make wedges, tapered bars, rounded slabs)."""
    return Solid.batch_hull(_flatten(solids))


def hull_points(points: np.ndarray) -> Solid:
    """Convex hull of a point cloud."""
    return Solid.hull_points(np.asarray(points, dtype=float))


def _flatten(items: Iterable) -> list[Solid]:
    out: list[Solid] = []
    for it in items:
        if isinstance(it, mf.Manifold):  # not the Solid alias: mypy refuses isinstance() with an Any alias
            out.append(it)
        elif isinstance(it, trimesh.Trimesh):
            out.append(from_trimesh(it))
        else:
            out.extend(_flatten(it))
    return out


# --------------------------------------------------------------------------------- mesh conversion


def from_arrays(vertices: np.ndarray, faces: np.ndarray) -> Solid:
    """A solid from a closed, consistently oriented triangle mesh (flipped if inside out)."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    tri = v[f]
    vol = ex.dot(tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()
    if vol < 0:
        f = np.ascontiguousarray(f[:, ::-1])
    s = Solid(mf.Mesh64(vert_properties=v, tri_verts=f.astype(np.uint64)))
    if s.status() != mf.Error.NoError:
        raise ShapeError(f"mesh is not a closed oriented 2-manifold ({s.status()})")
    return s


def from_trimesh(mesh: trimesh.Trimesh) -> Solid:
    """A solid from a watertight trimesh (e.g. ``trimesh.creation.*``)."""
    return from_arrays(mesh.vertices, mesh.faces)


def to_arrays(s: Solid) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64, faces (m, 3) int64) of a solid."""
    g = s.to_mesh64()
    v = np.asarray(g.vert_properties, dtype=np.float64)[:, :3]
    return v, np.asarray(g.tri_verts, dtype=np.int64)


def to_trimesh(s: Solid) -> trimesh.Trimesh:
    v, f = to_arrays(s)
    return trimesh.Trimesh(v, f, process=False)


# --------------------------------------------------------------------------------------- primitives


def box(size: Vec, center: Vec = (0, 0, 0)) -> Solid:
    """Axis-aligned box of ``size`` (x, y, z) centred at ``center``."""
    sz = _vec(size)
    return move(Solid.cube(tuple(float(x) for x in sz), True), center)


def sphere(r: float, center: Vec = (0, 0, 0), seg: int = SEG) -> Solid:
    return move(Solid.sphere(float(r), int(seg)), center)


def ellipsoid(radii: Vec, center: Vec = (0, 0, 0), seg: int = SEG) -> Solid:
    return move(scale(Solid.sphere(1.0, int(seg)), radii), center)


def rounded_box(size: Vec, radius: float, center: Vec = (0, 0, 0), seg: int = 12) -> Solid:
    """Box with all edges rounded by ``radius`` (hull of eight corner spheres)."""
    sz = _vec(size)
    r = float(min(radius, sz.min() / 2 * 0.999))
    h = sz / 2 - r
    corners = [
        sphere(r, (sx * h[0], sy * h[1], sz_ * h[2]), seg) for sx in (-1, 1) for sy in (-1, 1) for sz_ in (-1, 1)
    ]
    return move(hull(corners), center)


def cylinder(
    r: float, h: float, axis: Axis = "z", center: Vec = (0, 0, 0),
    r_top: float | None = None, seg: int = SEG,
) -> Solid:
    """Cylinder (or cone frustum with ``r_top``) of height ``h`` along ``axis``, centred at ``center``."""
    c = Solid.cylinder(float(h), float(r), float(r if r_top is None else r_top), int(seg), True)
    a = _vec(axis)
    m = np.eye(4)
    m[:3, :3] = align_matrix("z", a)
    m[:3, 3] = _vec(center)
    return transform(c, m)


def capsule(p0: Vec, p1: Vec, r0: float, r1: float | None = None, seg: int = SEG) -> Solid:
    """Rounded rod from ``p0`` to ``p1``; tapered when ``r1`` differs from ``r0`` (hull of two spheres)."""
    return hull(sphere(r0, p0, seg), sphere(r0 if r1 is None else r1, p1, seg))


def torus(major: float, minor: float, center: Vec = (0, 0, 0), axis: Axis = "z",
          seg: tuple[int, int] = (32, 12), section_scale: tuple[float, float] = (1.0, 1.0)) -> Solid:
    """Ring of centre radius ``major`` and tube radius ``minor`` round ``axis`` (e.g. scissor rings).

    ``seg`` is (segments along the centre line, segments round the tube); ``section_scale`` stretches the
    tube's section (u, v) into an oval.
    """
    path = arc_path(major, (0, 360), seg[0], closed=True)
    sec = ellipse(minor * section_scale[0], minor * section_scale[1], seg[1])
    s = sweep(path, sec, closed=True, up="z")
    m = np.eye(4)
    m[:3, :3] = align_matrix("z", axis)
    m[:3, 3] = _vec(center)
    return transform(s, m)


@dataclass(frozen=True, kw_only=True)
class GripShape:
    """The form of a :func:`grip` besides its path and radius: its profile along the path and its section.

    Attributes:
        swell: bulge, a fraction of the radius (0 = none).
        swell_at: where the bulge peaks, 0..1 of the length.
        swell_width: the bulge's width (Gaussian scale), 0..1 of the length.
        taper: radius scale at the end (linear from 1 at the start).
        knob: flare at the start, a fraction of the radius.
        oval: section radius ratio along ``x_hint`` / across.
        x_hint: the direction the section's u axis follows.
        seg: points round the section.
        round_ends: round the (start, end) or both ends.
        section: a unit section (scaled by the radius) instead of the ellipse.
    """

    swell: float = 0.0
    swell_at: float = 0.5
    swell_width: float = 0.28
    taper: float = 1.0
    knob: float = 0.0
    oval: float = 1.0
    x_hint: Axis = "x"
    seg: int = SEG
    round_ends: bool | tuple[bool, bool] = True
    section: np.ndarray | None = None


def handle(p0: Vec, p1: Vec, radius: float, shape: GripShape = GripShape(), stations: int = 14) -> Solid:
    """A straight grip from ``p0`` to ``p1`` through ``stations`` points; ``shape`` as :func:`grip`."""
    p0, p1 = _vec(p0), _vec(p1)
    t = np.linspace(0.0, 1.0, int(stations))[:, None]
    return grip(p0[None] + (p1 - p0)[None] * t, radius, shape)


def grip(path: np.ndarray, radius: float, shape: GripShape = GripShape()) -> Solid:
    """A handle along ``path`` (n, 3) of radius ``radius`` at the start, formed by ``shape``.

    The section is an oval (``oval`` = radius ratio along ``x_hint`` / across) or ``section``; the radius
    scales linearly to ``taper`` x at the end, bulges by ``swell`` (fraction) round ``swell_at`` (0..1 of the
    length), flares by ``knob`` (fraction) at the start, and the ends are rounded as ``round_ends`` says.
    """
    swell, swell_at, swell_width = shape.swell, shape.swell_at, shape.swell_width
    taper, knob, oval, x_hint, seg = shape.taper, shape.knob, shape.oval, shape.x_hint, shape.seg
    round_ends, section = shape.round_ends, shape.section
    P = np.asarray(path, dtype=float)
    seglen = ex.norm(np.diff(P, axis=0), axis=1)
    t = np.r_[0, np.cumsum(seglen)] / seglen.sum()
    prof = (1 + (taper - 1) * t) * (1 + swell * ex.exp(-((t - swell_at) / swell_width) ** 2))
    prof = prof + knob * ex.exp(-((t / 0.07) ** 2))
    sec = ellipse(radius * oval, radius, seg) if section is None else np.asarray(section, float) * radius
    r_sec = float(np.sqrt(np.abs(sec).max(axis=0).prod()))  # a typical section radius
    ends = (round_ends, round_ends) if isinstance(round_ends, bool) else round_ends
    k = 3
    ang = np.linspace(0, np.pi / 2, k + 1)[1:]
    if ends[0]:
        d = P[0] - P[1]
        d /= ex.norm(d)
        cap = r_sec * prof[0] * 0.45
        P = np.vstack([[P[0] + d * cap * ex.sin(a) for a in ang[::-1]], P])
        prof = np.r_[[max(prof[0] * ex.power(ex.cos(a), 0.7), 0.3 * prof[0]) for a in ang[::-1]], prof]
    if ends[1]:
        d = P[-1] - P[-2]
        d /= ex.norm(d)
        cap = r_sec * prof[-1] * 0.45
        P = np.vstack([P, [P[-1] + d * cap * ex.sin(a) for a in ang]])
        prof = np.r_[prof, [max(prof[-1] * ex.power(ex.cos(a), 0.7), 0.3 * prof[-1]) for a in ang]]
    return sweep(P, sec, scale=prof, up=x_hint)


def ring(axes: tuple[float, float], tube: float, center: Vec = (0, 0, 0), plane: str = "xz",
         seg: tuple[int, int] = (32, 12), thickness: float | None = None) -> Solid:
    """Elliptical ring (scissor/handle loop): centre-line semi-axes ``axes`` (along the first plane axis, the
    second), tube radius ``tube`` in the plane and ``thickness`` / 2 across it (default round); ``seg`` is
    (segments along the centre line, segments round the tube)."""
    a, b = axes
    n, tube_seg = seg
    path = arc_path(1.0, (0, 360), n, plane=plane, closed=True) * _plane_scale(plane, a, b)
    half = tube if thickness is None else thickness / 2
    normal = {"xy": "z", "xz": "y", "yz": "x"}[plane]
    # u follows the plane normal (across the ring), v lies in the plane
    sec = ellipse(half, tube, tube_seg)
    return move(sweep(path, sec, closed=True, up=normal), center)


def _plane_scale(plane: str, a: float, b: float) -> np.ndarray:
    return {"xy": np.array([a, b, 1.0]), "xz": np.array([a, 1.0, b]), "yz": np.array([1.0, a, b])}[plane]


# ----------------------------------------------------------------------------------------- sections


def circle(r: float, n: int = SEG) -> np.ndarray:
    """Closed CCW circle section (n, 2)."""
    return ellipse(r, r, n)


def ellipse(a: float, b: float, n: int = SEG) -> np.ndarray:
    """Closed CCW ellipse section with semi-axes ``a`` (u) and ``b`` (v)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([a * ex.cos(t), b * ex.sin(t)])


def rounded_rect(w: float, h: float, r: float, n_corner: int = 4) -> np.ndarray:
    """Closed CCW rounded rectangle section, ``w`` along u, ``h`` along v, corner radius ``r``."""
    r = min(r, w / 2 * 0.999, h / 2 * 0.999)
    cx, cy = w / 2 - r, h / 2 - r
    corner_pts: list[tuple[float, float]] = []
    for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        a0 = k * np.pi / 2
        for a in np.linspace(a0, a0 + np.pi / 2, n_corner + 1):
            corner_pts.append((sx * cx + r * ex.cos(a), sy * cy + r * ex.sin(a)))
    pts = np.array(corner_pts)
    keep = np.r_[True, ex.norm(np.diff(pts, axis=0), axis=1) > 1e-12]
    return pts[keep]


def lobed(r: float, lobes: int, depth: float, n: int = 36) -> np.ndarray:
    """Closed CCW section with ``lobes`` rounded ribs (screwdriver grips): r(t) = r (1 + depth cos(lobes t))."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rr = r * (1 + depth * ex.cos(lobes * t))
    return np.column_stack([rr * ex.cos(t), rr * ex.sin(t)])


def superellipse(a: float, b: float, power: float = 4.0, n: int = SEG) -> np.ndarray:
    """Closed CCW superellipse |u/a|^p + |v/b|^p = 1 (p=2 ellipse, large p a rounded rectangle)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    c, s = ex.cos(t), ex.sin(t)
    e = 2.0 / power
    return np.column_stack([a * np.sign(c) * ex.power(np.abs(c), e), b * np.sign(s) * ex.power(np.abs(s), e)])


# -------------------------------------------------------------------------------------------- paths


def arc_path(radius: float, span_deg: tuple[float, float], n: int = 16, center: Vec = (0, 0, 0),
             plane: str = "xy", closed: bool = False) -> np.ndarray:
    """Points on a circular arc in ``plane`` ('xy', 'xz' or 'yz') from ``span_deg[0]`` to ``span_deg[1]``
    degrees, angles from the plane's first axis."""
    ang = np.radians(np.linspace(span_deg[0], span_deg[1], n, endpoint=not closed))
    u, v = radius * ex.cos(ang), radius * ex.sin(ang)
    z = np.zeros_like(u)
    pts = {"xy": (u, v, z), "xz": (u, z, v), "yz": (z, u, v)}[plane]
    return np.column_stack(pts) + _vec(center)


def bezier(control: Points, n: int = 16) -> np.ndarray:
    """Points on a Bezier curve through the given control points (any degree), ends included."""
    c = np.asarray(control, dtype=float)
    t = np.linspace(0.0, 1.0, n)[:, None, None]
    work = np.repeat(c[None], n, axis=0)  # de Casteljau, all parameters at once
    for _ in range(len(c) - 1):
        work = (1 - t) * work[:, :-1] + t * work[:, 1:]
    return work[:, 0]


def loop_handle(top: Vec, bottom: Vec, reach: float, shape: str = "round",
                n: int = 20, direction: Axis = (-1, 0, 0)) -> np.ndarray:
    """Path of a side handle (mug, teapot, pitcher) from attachment ``top`` to ``bottom`` bulging ``reach``
    metres out along ``direction``: 'round' (C-shaped arc), 'square' (D with flat back) or 'ear' (tall oval,
    wider at the top). The path starts at ``top`` and ends at ``bottom`` with its ends normal to the wall:
    give attachment points just inside the body's wall (e.g. half a wall thickness deep) so the union holds
    and nothing pokes into a hollow body."""
    top, bot = _vec(top), _vec(bottom)
    d = _vec(direction)
    d = d / ex.norm(d)
    if shape == "round":
        ctrl = [top, top + d * reach * 1.33, bot + d * reach * 1.33, bot]
    elif shape == "square":
        mid_t = top + d * reach
        mid_b = bot + d * reach
        ctrl = [
            top,
            top + d * reach * 0.3,
            top + d * reach * 0.7,
            mid_t + (bot - top) * 0.05,
            mid_t + (bot - top) * 0.5,
            mid_b + (top - bot) * 0.05,
            bot + d * reach * 0.7,
            bot + d * reach * 0.3,
            bot,
        ]
        pts = _polyline_round(np.array(ctrl), n)
        return pts
    elif shape == "ear":
        ctrl = [top, top + d * reach * 1.6 + (top - bot) * 0.15, bot + d * reach * 1.0, bot]
    else:
        raise ShapeError(f"unknown handle shape {shape!r}")
    return bezier(ctrl, n)


def _polyline_round(ctrl: np.ndarray, n: int) -> np.ndarray:
    """A smooth curve near a control polyline (uniform B-spline-like chaikin smoothing), ends kept."""
    pts = ctrl
    for _ in range(3):
        q = 0.75 * pts[:-1] + 0.25 * pts[1:]
        r = 0.25 * pts[:-1] + 0.75 * pts[1:]
        mid = np.empty((2 * (len(pts) - 1), pts.shape[1]))
        mid[0::2], mid[1::2] = q, r
        pts = np.vstack([ctrl[:1], mid, ctrl[-1:]])
    return resample(pts, n)


def resample(path: np.ndarray, n: int) -> np.ndarray:
    """``n`` points evenly spaced by arc length along a polyline."""
    p = np.asarray(path, dtype=float)
    seg = ex.norm(np.diff(p, axis=0), axis=1)
    s = np.r_[0, np.cumsum(seg)]
    t = np.linspace(0, s[-1], n)
    return np.column_stack([np.interp(t, s, p[:, k]) for k in range(p.shape[1])])


# -------------------------------------------------------------------------------------------- sweeps


def sweep(path: np.ndarray, section: np.ndarray, scale: np.ndarray | Sequence[float] | None = None,
          closed: bool = False, up: Axis = "z", twist_deg: float = 0.0) -> Solid:
    """Sweep the closed 2-D ``section`` (m, 2) along a 3-D polyline ``path`` (n, 3).

    The section's u axis follows ``up`` projected normal to the path at the start (then parallel transport
    along the path: no spurious twist), v = tangent x u. ``scale`` is (n,) or (n, 2) per-station factors.
    Open sweeps get flat caps; ``closed`` joins the last station to the first (rings). Keep the bend
    radius larger than the section so the tube does not fold through itself.
    """
    P = np.asarray(path, dtype=float)
    S = np.asarray(section, dtype=float)
    n, m = len(P), len(S)
    if n < 2 or m < 3:
        raise ShapeError("sweep needs >= 2 path points and >= 3 section points")
    if _signed_area(S) < 0:
        S = S[::-1]
    if closed:
        T = np.roll(P, -1, 0) - np.roll(P, 1, 0)
    else:
        T = np.empty_like(P)
        T[1:-1] = P[2:] - P[:-2]
        T[0] = P[1] - P[0]
        T[-1] = P[-1] - P[-2]
    T /= ex.norm(T, axis=1, keepdims=True)
    u0 = _vec(up)
    u0 = u0 - ex.dot(u0, T[0]) * T[0]
    if ex.norm(u0) < 1e-6:
        alt = np.array([1.0, 0, 0]) if abs(T[0][0]) < 0.9 else np.array([0, 1.0, 0])
        u0 = alt - ex.dot(alt, T[0]) * T[0]
    N = np.empty_like(P)
    N[0] = u0 / ex.norm(u0)
    for i in range(1, n):
        N[i] = ex.matmul(align_matrix(T[i - 1], T[i]), N[i - 1]) if ex.dot(T[i - 1], T[i]) > -0.999 else N[i - 1]
        N[i] -= ex.dot(N[i], T[i]) * T[i]
        N[i] /= ex.norm(N[i])
    twist = np.radians(twist_deg) * np.linspace(0, 1, n)
    if closed:
        back = ex.matmul(align_matrix(T[-1], T[0]), N[-1])
        back -= ex.dot(back, T[0]) * T[0]
        ang = ex.arctan2(ex.dot(np.cross(back, N[0]), T[0]), ex.dot(back, N[0]))
        twist = twist + ang * np.arange(n) / n
    B = np.cross(T, N)
    if twist.any():
        c, s = ex.cos(twist)[:, None], ex.sin(twist)[:, None]
        N, B = c * N + s * B, -s * N + c * B
    if scale is None:
        sc = np.ones((n, 2))
    else:
        sc = np.asarray(scale, dtype=float)
        sc = np.column_stack([sc, sc]) if sc.ndim == 1 else sc
    V = (P[:, None, :] + (sc[:, None, 0:1] * S[None, :, 0:1]) * N[:, None, :]
         + (sc[:, None, 1:2] * S[None, :, 1:2]) * B[:, None, :]).reshape(-1, 3)
    i_ = np.arange(n if closed else n - 1)[:, None]  # station index (``i`` is the int loop variable above)
    j = np.arange(m)[None, :]
    a = (i_ * m + j)
    b_ = (i_ * m + (j + 1) % m)
    c_ = (((i_ + 1) % n) * m + (j + 1) % m)
    d = (((i_ + 1) % n) * m + j)
    faces = [np.stack([a, b_, c_], -1).reshape(-1, 3), np.stack([a, c_, d], -1).reshape(-1, 3)]
    verts = [V]
    if not closed:
        cap = np.asarray(mf.triangulate([S]), dtype=np.int64)  # CCW in (u, v): faces +T
        faces.append(cap[:, ::-1])
        faces.append(cap + (n - 1) * m)
    return from_arrays(np.vstack(verts), np.vstack(faces))


def tube(path: np.ndarray, radius: float | np.ndarray, seg: int = 16, closed: bool = False,
         up: Axis = "z", oval: float = 1.0) -> Solid:
    """Circular (or oval: u radius = ``oval`` x v radius) tube along ``path``; ``radius`` may vary per station."""
    r = np.broadcast_to(np.asarray(radius, dtype=float), (len(path),))
    return sweep(path, ellipse(oval, 1.0, seg), scale=r, closed=closed, up=up)


def _signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(ex.dot(x, np.roll(y, -1)) - ex.dot(np.roll(x, -1), y))


# -------------------------------------------------------------------------------------------- lathes


def lathe(profile: np.ndarray, seg: int = LATHE_SEG, degrees: float = 360.0) -> Solid:
    """Revolve an (r, z) profile round the z axis.

    ``profile`` is either a closed polygon with r >= 0 (a ring-shaped wall section, say), or an open
    polyline whose first and last points may lie on the axis (r = 0): it is closed along the axis.
    """
    pts = np.asarray(profile, dtype=float).copy()
    pts[:, 0] = np.maximum(pts[:, 0], 0.0)
    if _signed_area(pts) < 0:
        pts = pts[::-1]
    return Solid.revolve(mf.CrossSection([pts]), int(seg), float(degrees))


def _cs_sym(profile_rz: np.ndarray) -> mf.CrossSection:
    """Full cross-section (mirrored across the axis) of a solid of revolution bounded by ``profile_rz``
    (from the bottom, outside, up to the top), closed through the axis."""
    p = np.asarray(profile_rz, dtype=float)
    right = p
    left = p[::-1] * np.array([-1.0, 1.0])
    poly = np.vstack([right, left])
    if _signed_area(poly) < 0:
        poly = poly[::-1]
    return mf.CrossSection([poly])


def _vessel_sections(outer: np.ndarray, wall: float, round_rim: bool, bottom: float | None
                     ) -> tuple[mf.CrossSection, mf.CrossSection]:
    """(wall, cavity) half cross-sections (r >= 0) of :func:`vessel`; they share their common edges."""
    o = np.asarray(outer, dtype=float)
    z0 = o[0, 1]
    solid = _cs_sym(np.vstack([[o[0, 0] * 0.999, z0], o]))
    # extend above the rim so the offset cavity opens the top with the right wall thickness
    top = o[-1]
    ext_cs = _cs_sym(np.vstack([o, [top[0], top[1] + 4 * wall]]))
    cavity = ext_cs.offset(-wall, mf.JoinType.Miter, 2.0, 12)
    if bottom is not None and bottom > wall:
        cut = mf.CrossSection([np.array([[-1.0, z0 + bottom], [1.0, z0 + bottom], [1.0, 10.0], [-1.0, 10.0]])])
        cavity = cavity ^ cut
    half = mf.CrossSection([np.array([[0.0, -10.0], [10.0, -10.0], [10.0, 10.0], [0.0, 10.0]])])
    wall_cs = (solid - cavity) ^ half
    zt = float(top[1])
    if round_rim:
        # round only the rim: reshape a band at the top, leave every other vertex where it is
        e = wall * 0.45

        def band(z_lo: float) -> mf.CrossSection:
            return mf.CrossSection([np.array([[0.0, z_lo], [10.0, z_lo], [10.0, zt + 1.0], [0.0, zt + 1.0]])])

        upper = (
            (wall_cs ^ band(zt - 6 * wall)).offset(-e, mf.JoinType.Round, 2.0, 12).offset(e, mf.JoinType.Round, 2.0, 12)
        )
        wall_cs = (upper ^ band(zt - 3 * wall)) + (wall_cs - band(zt - 3 * wall))
    # drop near-duplicate vertices and stray slivers
    wall_cs = wall_cs.simplify(wall * 0.01)
    keep = [c for c in wall_cs.decompose() if c.area() > wall * wall]
    wall_cs = mf.CrossSection.batch_boolean(keep, mf.OpType.Add) if keep else wall_cs
    r_in = max(float(top[0]) - wall * 1.02, 0.0)
    clip = mf.CrossSection([np.array([[0.0, z0 - 1.0], [10.0, z0 - 1.0], [10.0, zt], [r_in, zt], [r_in, zt + 3 * wall],
                                      [0.0, zt + 3 * wall]])])
    cavity_cs = ((ext_cs ^ half) - wall_cs) ^ clip
    # keep only the inside region (drop slivers outside the wall, if any)
    pieces = [c for c in cavity_cs.decompose() if c.area() > wall * wall]
    cavity_cs = mf.CrossSection.batch_boolean(pieces, mf.OpType.Add) if pieces else cavity_cs
    return wall_cs, cavity_cs


def vessel(outer: np.ndarray, wall: float, seg: int = LATHE_SEG, round_rim: bool = True,
           bottom: float | None = None) -> Solid:
    """Hollow open-top body of revolution.

    ``outer``: the outside profile as (r, z) points from the bottom (r > 0, lowest z) up to the rim (last
    point); the body is closed at the bottom. ``wall``: wall thickness (uniform, measured normal to the
    wall); ``bottom``: thicker base (defaults to ``wall``). The rim is rounded when ``round_rim``.
    """
    wall_cs, _ = _vessel_sections(outer, wall, round_rim, bottom)
    return Solid.revolve(wall_cs, int(seg), 360.0)


def vessel_cavity(outer: np.ndarray, wall: float, seg: int = LATHE_SEG, round_rim: bool = True,
                  bottom: float | None = None, shrink: float | None = None) -> Solid:
    """The inside of :func:`vessel` (same arguments), extended a little above the rim: cut it after adding
    handles or spouts so nothing pokes into the vessel. It is shrunk by ``shrink`` (default a tenth of the
    wall) so its surface does not coincide with the vessel's inner wall (coincident surfaces would leave
    sliver faces); whatever pokes in less than that stays."""
    _, cavity_cs = _vessel_sections(outer, wall, round_rim, bottom)
    d = wall * 0.1 if shrink is None else shrink
    if d > 0:
        cavity_cs = cavity_cs.offset(-d, mf.JoinType.Miter, 2.0, 12)
    return Solid.revolve(cavity_cs, int(seg), 360.0)


def profile_radius(outer: np.ndarray, z: float) -> float:
    """Outer radius of an (r, z) profile (z increasing) at height ``z``, linearly interpolated."""
    o = np.asarray(outer, dtype=float)
    return float(np.interp(z, o[:, 1], o[:, 0]))


def smooth_profile(points: Points, n: int = 24) -> np.ndarray:
    """A smooth (r, z) profile through control points (Catmull-Rom), ``n`` points, ends kept."""
    c = np.asarray(points, dtype=float)
    if len(c) < 3:
        return resample(c, n)
    ext = np.vstack([2 * c[0] - c[1], c, 2 * c[-1] - c[-2]])
    out = []
    per = max(2, int(np.ceil(n / (len(c) - 1))))
    for i in range(1, len(ext) - 2):
        p0, p1, p2, p3 = ext[i - 1], ext[i], ext[i + 1], ext[i + 2]
        for t in np.linspace(0, 1, per, endpoint=False):
            t2, t3 = t * t, t * t * t
            out.append(
                0.5
                * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t2 + (-p0 + 3 * p1 - 3 * p2 + p3) * t3)
            )
    out.append(c[-1])
    return resample(np.array(out), n)


def solid_of_revolution(outer: np.ndarray, seg: int = LATHE_SEG) -> Solid:
    """Solid body of revolution from an outside (r, z) profile bottom -> top (closed through the axis)."""
    o = np.asarray(outer, dtype=float)
    pts = np.vstack([[0.0, o[0, 1]], o, [0.0, o[-1, 1]]])
    return lathe(pts, seg)


# -------------------------------------------------------------------------------------------- plates


def round_outline(outline: np.ndarray, radius: float, seg: int = 16) -> mf.CrossSection:
    """Round the corners of a 2-D outline (convex corners, then concave ones) by ``radius``."""
    cs = outline if isinstance(outline, mf.CrossSection) else _cs(outline)
    return (cs.offset(-radius, mf.JoinType.Round, 2.0, seg).offset(2 * radius, mf.JoinType.Round, 2.0, seg)
            .offset(-radius, mf.JoinType.Round, 2.0, seg))


def _cs(outline: np.ndarray | mf.CrossSection) -> mf.CrossSection:
    if isinstance(outline, mf.CrossSection):
        return outline
    pts = np.asarray(outline, dtype=float)
    if _signed_area(pts) < 0:
        pts = pts[::-1]
    return mf.CrossSection([pts])


def plate(outline: np.ndarray | mf.CrossSection, thickness: float, center_y: float = 0.0,
          plane: str = "xz", taper: tuple[float, float] | None = None) -> Solid:
    """Extrude a 2-D outline into a plate of ``thickness``.

    ``plane='xz'`` (default): the outline's (u, v) become world (x, z) and the plate is thin along y,
    centred at ``y = center_y``. ``plane='xy'``: outline in (x, y), thickness along z centred at z = 0.
    ``plane='yz'``: outline's (u, v) -> (y, z), thin along x.
    ``taper``: (sx, sy) scale of the far face (wedges); the plate is then NOT symmetric in thickness.
    """
    cs = _cs(outline)
    if taper is None:
        s = Solid.extrude(cs, float(thickness))
    else:
        s = Solid.extrude(cs, float(thickness), 0, 0.0, taper)
    s = move(s, (0, 0, -thickness / 2))
    if plane == "xy":
        return s
    if plane == "xz":
        m = np.array([[1.0, 0, 0, 0], [0, 0, -1, center_y], [0, 1, 0, 0], [0, 0, 0, 1]])
        return transform(s, m)
    if plane == "yz":
        m = np.array([[0, 0, -1.0, center_y], [1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
        return transform(s, m)
    raise ShapeError(f"unknown plane {plane!r}")


def bevel_plate(outline: np.ndarray | mf.CrossSection, thickness: float, edge_inset: float,
                plane: str = "xz") -> Solid:
    """A plate whose rim is bevelled to a thin edge (blades): hull-free, as the union of a full-thickness
    core inset by ``edge_inset`` and a thin (30 %) plate of the full outline."""
    cs = _cs(outline)
    core = cs.offset(-edge_inset, mf.JoinType.Round, 2.0, 12)
    parts = [plate(cs, thickness * 0.3, plane=plane)]
    if not core.is_empty():
        parts.append(plate(core, thickness, plane=plane))
    return union(parts)


# ------------------------------------------------------------------------------------------ assembly


class Assembly:
    """Collects labelled solids and builds one watertight :class:`LabelledMesh`.

    ``Assembly(category)`` takes the category's part list from the ontology (or pass ``part_names``).
    ``add(part, solid)`` unions a solid under a part name; ``cut(solid, part)`` subtracts a solid from
    everything added so far, labelling the new cut surfaces ``part``; ``paint(part, where)`` relabels,
    after the union, every face whose centroid/normal satisfy ``where(centroids, normals) -> bool mask``
    (optionally only faces currently labelled one of ``only``). Operations run in call order.
    """

    def __init__(self, category: str | None = None, part_names: Sequence[str] | None = None) -> None:
        #: the category's ``size_m`` (lo, hi) that ``registry.finish`` fits the result to (None without one)
        self.size_range: tuple[float, float] | None = None
        if category is not None:
            from ccfg.kg.ontology import default_ontology

            cat = default_ontology().categories[category]
            self.size_range = cat.size_m
            if part_names is None:
                part_names = cat.part_names
        if part_names is None:
            raise ShapeError("Assembly needs a category or part_names")
        self.part_names = list(part_names)
        self._index = {n: i for i, n in enumerate(self.part_names)}
        self._ops: list[tuple] = []
        self._paint: list[tuple[int, Callable, set[int] | None]] = []

    def _part(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise ShapeError(f"unknown part {name!r}; parts are {self.part_names}") from None

    def add(self, part: str, *solids: Solid | trimesh.Trimesh | Iterable) -> Assembly:
        """Union ``solids`` into the object, labelled ``part``."""
        idx = self._part(part)
        for s in _flatten(solids):
            self._ops.append(("add", idx, s))
        return self

    def cut(self, solid: Solid | trimesh.Trimesh, part: str) -> Assembly:
        """Subtract ``solid`` from everything added so far; the new cut faces are labelled ``part``."""
        idx = self._part(part)
        for s in _flatten([solid]):
            self._ops.append(("cut", idx, s))
        return self

    def paint(self, part: str, where: Callable[[np.ndarray, np.ndarray], np.ndarray],
              only: Sequence[str] | None = None) -> Assembly:
        """After the booleans, relabel faces with ``where(centroids, normals)`` true as ``part``."""
        self._paint.append((self._part(part), where, None if only is None else {self._part(o) for o in only}))
        return self

    def solid(self) -> tuple[Solid, dict[int, int]]:
        """The boolean result and the map original-ID -> part index."""
        id_part: dict[int, int] = {}
        current: Solid | None = None
        pending: list[Solid] = []
        for op, idx, s in self._ops:
            tagged = s.as_original()
            id_part[tagged.original_id()] = idx
            if op == "add":
                pending.append(tagged)
            else:
                base = union(([current] if current is not None else []) + pending)
                pending = []
                current = difference(base, tagged)
        if pending:
            current = union(([current] if current is not None else []) + pending)
        if current is None:
            raise ShapeError("empty assembly")
        return current, id_part

    def build(self, single: bool = True) -> LabelledMesh:
        """Union everything into one watertight labelled mesh (``single``: refuse disconnected pieces), in
        the coordinates the solids were built in: size fitting is
        :func:`~ccfg.kg.catalog.shapes.registry.finish`'s job (it uses :attr:`size_range`)."""
        s, id_part = self.solid()
        if s.is_empty():
            raise ShapeError("assembly is empty after booleans")
        if single:
            n = len(s.decompose())
            if n != 1:
                raise ShapeError(f"assembly falls apart into {n} pieces: parts must overlap")
        g = s.to_mesh64()
        v = np.asarray(g.vert_properties, dtype=np.float64)[:, :3]
        f = np.asarray(g.tri_verts, dtype=np.int64)
        run_index = np.asarray(g.run_index, dtype=np.int64) // 3
        run_ids = np.asarray(g.run_original_id, dtype=np.int64)
        labels = np.full(len(f), -1, dtype=np.int64)
        for k, oid in enumerate(run_ids):
            if int(oid) not in id_part:
                raise ShapeError(f"result face run with unknown original id {oid}")
            labels[run_index[k]:run_index[k + 1]] = id_part[int(oid)]
        if (labels < 0).any():
            raise ShapeError("some result faces carry no part label")
        if self._paint:
            tri = v[f]
            cen = tri.mean(axis=1)
            nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            nrm /= np.maximum(ex.norm(nrm, axis=1, keepdims=True), 1e-300)
            for idx, where, only in self._paint:
                mask = np.asarray(where(cen, nrm), dtype=bool)
                if only is not None:
                    mask &= np.isin(labels, list(only))
                labels[mask] = idx
        mesh = trimesh.Trimesh(v, f, process=False)
        return LabelledMesh(mesh, labels, list(self.part_names))
