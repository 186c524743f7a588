"""Per-object geometry cache under ``$CCFG_HOME/transfer/geometry/<key>.npz``.

For every stored object the transfer models need its sample points normalised (:mod:`.normalise`)
and their neighbour indices (:mod:`.neighbours`). Both are deterministic functions of the sample file
``$CCFG_HOME/catalog/samples/<key>.npz``, so they are computed once and cached, keyed by the SHA-256
of that file: a resampled object is recomputed, anything else is read back. A sample file that is missing or
cannot be read raises :class:`~ccfg.models.transfer.files.ObjectFilesError` naming the key and the file relative
to the home (never a server path).
"""

from __future__ import annotations

import hashlib
import os
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.mesh.frame import ObjectFrame
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.progress import ProgressFn
from ccfg.models.transfer.files import ObjectFilesError, relative
from ccfg.models.transfer.geometry.neighbours import PointIndex, build_index, build_index_batch
from ccfg.models.transfer.geometry.normalise import NormalisedCloud, normalise

CACHE_VERSION = 3
#: What reading a truncated or corrupt ``.npz`` raises (numpy's zip reader, its header parser, short reads).
UNREADABLE = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile)


@dataclass
class ObjectGeometry:
    """A stored object's normalised samples and neighbour indices.

    Attributes:
        key: object key.
        cloud: the normalised points (in sample order, i.e. farthest-point order).
        part: (N,) part index of every point (into the category's part list).
        index: neighbour indices.
        sample_sha256: digest of the sample file this was computed from.
    """

    key: str
    cloud: NormalisedCloud
    part: np.ndarray
    index: PointIndex
    sample_sha256: str


def cache_path(home: Path, key: str) -> Path:
    return Path(home) / "transfer" / "geometry" / f"{key}.npz"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def compute_geometry(key: str, samples: dict[str, np.ndarray], sample_sha256: str = "") -> ObjectGeometry:
    """Normalise one object's samples (metres, any frame, farthest-point order) and index them."""
    cloud = normalise(samples["xyz"], samples["normal"], "m")
    index = build_index(torch.from_numpy(cloud.xyz))
    return ObjectGeometry(key, cloud, np.asarray(samples["part"], dtype=np.int16), index, sample_sha256)


def _save(path: Path, g: ObjectGeometry) -> None:
    fr = g.cloud.frame
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp.npz")  # one per writer
    np.savez(tmp, **{  # type: ignore[arg-type]  # numpy's stub: savez(file, *args, allow_pickle, **kwds)
        "version": np.array(CACHE_VERSION), "sample_sha256": np.array(g.sample_sha256),
        "xyz": g.cloud.xyz, "normal": g.cloud.normals, "part": g.part,
        "radius_m": np.array(g.cloud.radius_m), "extent_m": np.array(g.cloud.extent_m), "spread": g.cloud.spread,
        "frame_scale": np.array(fr.scale), "frame_rotation": fr.rotation, "frame_centre": fr.centre,
        **g.index.as_arrays(),
    })
    tmp.replace(path)


def _load(path: Path, key: str) -> tuple[int, str, ObjectGeometry]:
    with np.load(path) as z:
        d = {k: z[k] for k in z.files}
    fr = ObjectFrame(float(d["frame_scale"]), d["frame_rotation"], d["frame_centre"])
    cloud = NormalisedCloud(fr, d["xyz"], d["normal"], float(d["radius_m"]), float(d["extent_m"]), d["spread"])
    sha = str(d["sample_sha256"])
    return int(d["version"]), sha, ObjectGeometry(key, cloud, d["part"], PointIndex.from_arrays(d), sha)


def _cached(home: Path, key: str) -> tuple[ObjectGeometry | None, str]:
    """The cached geometry of ``key`` if it is current (else ``None``), and the sample file's digest."""
    src = samples_path(home, key)
    if not src.is_file():
        raise ObjectFilesError(key, f"no sample cache {relative(home, src)}: build or import the object first")
    try:
        sha = _sha(src)
    except OSError as exc:
        raise ObjectFilesError(key, f"its sample file {relative(home, src)} cannot be read ({exc.strerror})") from None
    path = cache_path(home, key)
    if path.is_file():
        try:
            version, cached_sha, g = _load(path, key)
            if version == CACHE_VERSION and cached_sha == sha:
                return g, sha
        except UNREADABLE:
            pass  # unreadable or old cache: recompute
    return None, sha


def _samples(home: Path, key: str) -> dict[str, np.ndarray]:
    """The sample file of ``key`` (:class:`ObjectFilesError` when it cannot be read: truncated, not an npz)."""
    src = samples_path(home, key)
    try:
        return load_samples(src)
    except UNREADABLE as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise ObjectFilesError(key, f"its sample file {relative(home, src)} cannot be read ({why})") from None


def object_geometry(home: Path, key: str) -> ObjectGeometry:
    """The cached geometry of stored object ``key``, computed (and cached) when missing or stale."""
    return object_geometries(home, [key])[0]


def object_geometries(home: Path, keys: list[str], batch: int = 64,
                      progress: ProgressFn | None = None) -> list[ObjectGeometry]:
    """:func:`object_geometry` of many objects; missing ones are indexed in batches (much faster).

    Raises:
        ObjectFilesError: an object's sample file is missing or cannot be read (the first one met).
    """
    out: list[ObjectGeometry | None] = []
    todo: list[tuple[int, str]] = []
    for i, key in enumerate(keys):
        g, sha = _cached(home, key)
        out.append(g)
        if g is None:
            todo.append((i, sha))
        if progress and (i % 100 == 0 or i == len(keys) - 1):
            progress(i + 1, len(keys), "geometry cache")
    for start in range(0, len(todo), batch):
        chunk = todo[start : start + batch]
        clouds, parts = [], []
        for i, _sha_i in chunk:
            s = _samples(home, keys[i])
            clouds.append(normalise(s["xyz"], s["normal"], "m"))
            parts.append(np.asarray(s["part"], dtype=np.int16))
        if len({len(c.xyz) for c in clouds}) == 1:
            indices = build_index_batch(torch.from_numpy(np.stack([c.xyz for c in clouds])))
        else:
            indices = [build_index(torch.from_numpy(c.xyz)) for c in clouds]
        for (i, sha), cloud, part, index in zip(chunk, clouds, parts, indices):
            g = ObjectGeometry(keys[i], cloud, part, index, sha)
            _save(cache_path(home, keys[i]), g)
            out[i] = g
        if progress:
            progress(min(start + batch, len(todo)), len(todo), "indexing")
    return [g for g in out if g is not None]
