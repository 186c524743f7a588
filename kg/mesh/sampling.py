"""Surface point samples of labelled meshes, in farthest-point order.

The sample cache of an object holds ``xyz`` float32 (N, 3) metres in the object frame, ``normal``
float32 (N, 3) unit outward face normals, ``part`` int16 (index into the category's part list) and
``touch_code`` uint16, ordered by farthest-point sampling so that any prefix (e.g. the first 1024 of
2048 points) is itself an even subsample.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ccfg.kg.mesh.labelled import LabelledMesh

SAMPLE_POINTS = 2048
OVERSAMPLE = 1


def farthest_point_order(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Indices of ``k`` points picked greedily, each farthest from those already picked.

    Args:
        points: (N, 3) array.
        k: how many to pick (``k <= N``).
        start: index of the first pick.

    Returns:
        (k,) int64 indices in pick order.
    """
    n = len(points)
    if not 0 < k <= n:
        raise ValueError(f"cannot pick {k} of {n} points")
    x, y, z = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)
    order = np.empty(k, dtype=np.int64)
    dist = np.full(n, np.inf)
    d, tmp = np.empty(n), np.empty(n)
    j = start
    for i in range(k):
        order[i] = j
        np.subtract(x, x[j], out=d)
        np.multiply(d, d, out=d)
        np.subtract(y, y[j], out=tmp)
        d += tmp * tmp
        np.subtract(z, z[j], out=tmp)
        d += tmp * tmp
        np.minimum(dist, d, out=dist)
        j = int(np.argmax(dist))
    return order


def sample_surface(lm: LabelledMesh, part_codes: list[int], n: int = SAMPLE_POINTS, seed: int = 0,
                   oversample: int = OVERSAMPLE) -> dict[str, np.ndarray]:
    """Area-uniform surface samples of ``lm`` with labels, in farthest-point order.

    Args:
        lm: the labelled mesh.
        part_codes: touch code of each part, in ``lm.part_names`` order.
        n: number of points kept.
        seed: seeds the random draw (same seed, same samples).
        oversample: random candidates per kept point before farthest-point selection (1: draw
            ``n`` points, then order them all by farthest-point sampling).

    Returns:
        ``{"xyz", "normal", "part", "touch_code"}`` arrays as described in the module docstring.
    """
    if len(part_codes) != len(lm.part_names):
        raise ValueError(f"{len(part_codes)} touch codes for {len(lm.part_names)} parts")
    rng = np.random.default_rng(seed)
    mesh = lm.mesh
    tri = mesh.vertices[mesh.faces]
    area = mesh.area_faces
    if not np.isfinite(area).all() or area.sum() <= 0:
        raise ValueError("mesh has no surface area to sample")
    m = n * oversample
    face = rng.choice(len(area), size=m, p=area / area.sum())
    u, v = rng.random((2, m))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[face]
    xyz = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    order = farthest_point_order(xyz, n, start=int(rng.integers(m)))
    face = face[order]
    part = lm.face_part[face]
    codes = np.asarray(part_codes, dtype=np.uint16)
    return {
        "xyz": xyz[order].astype(np.float32),
        "normal": mesh.face_normals[face].astype(np.float32),
        "part": part.astype(np.int16),
        "touch_code": codes[part],
    }


def save_samples(path: Path, samples: dict[str, np.ndarray]) -> None:
    """Write a sample cache ``.npz`` atomically (a temp file renamed into place)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    # numpy's stubs check **kwargs against the allow_pickle: bool keyword too
    np.savez_compressed(tmp, **samples)  # type: ignore[arg-type]
    tmp.replace(path)


def load_samples(path: Path, n: int | None = None) -> dict[str, np.ndarray]:
    """Read a sample cache, optionally keeping only its first ``n`` (farthest-point) points."""
    with np.load(path) as z:
        return {k: (z[k][:n] if n else z[k]) for k in ("xyz", "normal", "part", "touch_code")}
