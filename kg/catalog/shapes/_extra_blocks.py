"""Extra shape blocks used by the containers / electronics / personal-care / stationery generators.

Candidates for :mod:`ccfg.kg.catalog.shapes.blocks` (kept here so that module stays with its owner):

* :func:`loft` - a solid through a list of superellipse stations along a path (per-station half-axes,
  a separate half-height below the centre for flat-bottomed bodies, per-station exponent), flat caps.
  Together with :func:`round_ends` it makes rounded bodies (mouse, shaver, remote, pump head) that
  neither a lathe nor a constant-section sweep can.
* :func:`round_ends` - a 0..1 envelope that closes a loft smoothly at one or both ends.
* :func:`saddle` - a partial ring (switch housing) hugging a cylinder, centred on a given azimuth.
* :func:`grid_pins` - many small cylinders (bristles, buttons) unioned at once.
* :func:`inflate_patch` - a raised shell conforming to a body: the body made bigger, cut to a box region
  (mouse buttons, switch pads on curved handles).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

import numpy as np

from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex

Solid: TypeAlias = b.Solid
#: a per-station value of :func:`loft`: one number for every station, or one per station (sequence or array).
PerStation: TypeAlias = float | Sequence[float] | np.ndarray


def superellipse_uv(a: float, bp: float, bn: float, power: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) of a closed CCW superellipse ring: half-axis ``a`` along u, ``bp`` above / ``bn`` below v=0."""
    t = np.linspace(0, 2 * np.pi, m, endpoint=False)
    c, s = ex.cos(t), ex.sin(t)
    e = 2.0 / power
    u = a * np.sign(c) * ex.power(np.abs(c), e)
    v = np.where(s >= 0, bp, bn) * np.sign(s) * ex.power(np.abs(s), e)
    return u, v


def loft(centers: np.ndarray, half_axes: tuple[PerStation, PerStation] | tuple[PerStation, PerStation, PerStation],
         frame: tuple[b.Axis, b.Axis] = ("x", "y"), power: PerStation = 2.0, m: int = 32) -> Solid:
    """A solid through superellipse stations.

    ``centers`` (n, 3): station centres (the path); station i is the ring ``centers[i] + u*U + v*V``.
    ``half_axes`` is ``(a, bp)`` or ``(a, bp, bn)``: half-axis ``a[i]`` along ``frame[0]`` (u) and ``bp[i]``
    (v > 0) / ``bn[i]`` (v < 0, defaults to ``bp``) along ``frame[1]`` (v); ``power`` (scalar or per station)
    2 = ellipse, larger = boxier. The ``frame`` axes are fixed world directions (not transported), so keep
    the path roughly normal to them. Ends are capped flat; give the end stations small half-axes (see
    :func:`round_ends`) for a rounded closure.
    """
    a, bp = half_axes[0], half_axes[1]
    bn = half_axes[2] if len(half_axes) == 3 else None
    u_axis, v_axis = frame
    P = np.asarray(centers, dtype=float)
    n = len(P)
    A = np.broadcast_to(np.asarray(a, float), (n,))
    BP = np.broadcast_to(np.asarray(bp, float), (n,))
    BN = BP if bn is None else np.broadcast_to(np.asarray(bn, float), (n,))
    PW = np.broadcast_to(np.asarray(power, float), (n,))
    U = b._vec(u_axis) / ex.norm(b._vec(u_axis))
    V = b._vec(v_axis) / ex.norm(b._vec(v_axis))
    rings = []
    for i in range(n):
        u, v = superellipse_uv(max(A[i], 1e-5), max(BP[i], 1e-5), max(BN[i], 1e-5), PW[i], m)
        rings.append(P[i] + u[:, None] * U + v[:, None] * V)
    return rings_solid(rings)


def rings_solid(rings: Sequence[np.ndarray]) -> Solid:
    """Close a stack of rings (each (m, 3), same m, same winding) into a solid with flat end caps."""
    R = np.asarray(rings, dtype=float)
    n, m = R.shape[0], R.shape[1]
    V = R.reshape(-1, 3)
    i = np.arange(n - 1)[:, None]
    j = np.arange(m)[None, :]
    a = i * m + j
    b_ = i * m + (j + 1) % m
    c_ = (i + 1) * m + (j + 1) % m
    d = (i + 1) * m + j
    faces = [np.stack([a, b_, c_], -1).reshape(-1, 3), np.stack([a, c_, d], -1).reshape(-1, 3)]
    c0, c1 = len(V), len(V) + 1
    jj = np.arange(m)
    faces.append(np.column_stack([np.full(m, c0), (jj + 1) % m, jj]))
    faces.append(np.column_stack([np.full(m, c1), (n - 1) * m + jj, (n - 1) * m + (jj + 1) % m]))
    verts = np.vstack([V, R[0].mean(axis=0), R[-1].mean(axis=0)])
    return b.from_arrays(verts, np.vstack(faces))


def round_ends(t: np.ndarray, r0: float = 0.15, r1: float = 0.15, floor: float = 0.06) -> np.ndarray:
    """Envelope over t in [0, 1]: 1 in the middle, closing like a quarter ellipse over the first ``r0`` and
    the last ``r1`` of the length (0 = a square end), never below ``floor``."""
    t = np.asarray(t, float)
    f = np.ones_like(t)
    if r0 > 0:
        k = t < r0
        f[k] = np.sqrt(np.clip(1 - ((r0 - t[k]) / r0) ** 2, 0, 1))
    if r1 > 0:
        k = t > 1 - r1
        f[k] = np.minimum(f[k], np.sqrt(np.clip(1 - ((t[k] - (1 - r1)) / r1) ** 2, 0, 1)))
    return np.maximum(f, floor)


def end_stations(n: int, r0: float = 0.15, r1: float = 0.15) -> np.ndarray:
    """``n`` stations over [0, 1], denser inside the rounded ends (so the closure looks round)."""
    k0 = max(3, int(n * 0.25)) if r0 > 0 else 1
    k1 = max(3, int(n * 0.25)) if r1 > 0 else 1
    mid = n - k0 - k1
    parts = []
    if r0 > 0:
        parts.append(r0 * (1 - ex.cos(np.linspace(0, np.pi / 2, k0, endpoint=False))))
    else:
        parts.append(np.array([0.0]))
    parts.append(np.linspace(r0, 1 - r1, max(mid, 2), endpoint=False))
    if r1 > 0:
        parts.append(1 - r1 * ex.cos(np.linspace(0, np.pi / 2, k1)))
    else:
        parts.append(np.array([1.0]))
    t = np.concatenate(parts)
    return np.unique(np.round(t, 12))


def saddle(radii: tuple[float, float], heights: tuple[float, float], arc_deg: float, azimuth_deg: float = 0.0,
           seg: int = 12, edge: float = 0.0) -> Solid:
    """Partial ring between ``radii`` (inner, outer) and ``heights`` (z0, z1) round the z axis, spanning
    ``arc_deg`` centred on ``azimuth_deg`` (0 = +x); ``edge`` chamfers the outer corners."""
    (r_in, r_out), (z0, z1) = radii, heights
    e = min(edge, (r_out - r_in) * 0.8, (z1 - z0) * 0.3)
    prof = np.array([[r_in, z0], [r_out - e, z0], [r_out, z0 + e], [r_out, z1 - e], [r_out - e, z1], [r_in, z1]])
    s = b.lathe(prof, seg, arc_deg)
    return b.rotate(s, "z", azimuth_deg - arc_deg / 2)


def grid_pins(points: np.ndarray, directions: np.ndarray, length: float, radius: float, seg: int = 6,
              tip: float = 0.0) -> Solid:
    """Union of small cylinders starting at ``points`` along unit ``directions`` (bristles); ``tip`` > 0 adds
    a ball of that radius at the free end."""
    pins = []
    for p, d in zip(np.asarray(points, float), np.asarray(directions, float)):
        d = d / ex.norm(d)
        c = b.cylinder(radius, length, axis=d, center=p + d * length / 2, seg=seg)
        pins.append(c)
        if tip > 0:
            pins.append(b.sphere(tip, p + d * length, seg=4))
    return b.union(pins)


def inflate_patch(body: Solid, center: b.Vec, factor: float | b.Vec, region: Solid) -> Solid:
    """A raised shell that follows ``body``: the body scaled by ``factor`` about ``center``, cut to ``region``."""
    c = np.asarray(center, float)
    big = b.move(b.scale(b.move(body, -c), factor), c)
    return b.intersection(big, region)


def smooth_polyline(ctrl: np.ndarray, n: int, iters: int = 3) -> np.ndarray:
    """A smooth curve near a control polyline (Chaikin corner cutting, ends kept), ``n`` points evenly
    spaced by arc length (handles that follow a body's outline)."""
    pts = np.asarray(ctrl, dtype=float)
    for _ in range(iters):
        q = 0.75 * pts[:-1] + 0.25 * pts[1:]
        r = 0.25 * pts[:-1] + 0.75 * pts[1:]
        mid = np.empty((2 * (len(pts) - 1), pts.shape[1]))
        mid[0::2], mid[1::2] = q, r
        pts = np.vstack([pts[:1], mid, pts[-1:]])
    return b.resample(pts, n)
