"""Scan-like corruption of a known object's samples: what a real scan does to a surface the catalog samples
perfectly.

A YCB scan is not a procedural mesh sampled evenly: it has holes where the scanner saw nothing, often an
open bottom (the side on the turntable), a density that falls off away from the cameras, and noise. Training
on copies corrupted so teaches the encoder that these change nothing about the parts. :func:`corrupt_samples`
works on the metric sample file (``xyz``, ``normal``, ``part``, in farthest-point order) and returns one of the
same size and order, so the copy goes through the same normalisation and indexing as a stored object
(:func:`~ccfg.models.transfer.geometry.cache.compute_geometry`); :func:`corrupted_geometries` makes one copy
per object, deterministic by seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.progress import ProgressFn
from ccfg.models.transfer.geometry.cache import ObjectGeometry, compute_geometry
from ccfg.models.transfer.geometry.neighbours import fps_reorder


@dataclass(frozen=True)
class ScanCorruption:
    """How much damage a corrupted copy gets (lengths as shares of the object's longest extent).

    Attributes:
        holes: most holes cut (0 to ``holes``, uniform), each a ball around a random surface point.
        hole_radius: radius of a hole.
        open_end: probability of cutting one end off along a random principal axis (an open bottom).
        open_share: length of that end, as a share of the object's length along the axis.
        uneven: density ``exp(uneven * t)`` with ``t`` in [-1, 1] along a random direction (0: even).
        noise: standard deviation of Gaussian noise on every point.
        min_kept: the share of the surface always left (damage that would leave less is not applied).
    """

    holes: int = 3
    hole_radius: float = 0.1
    open_end: float = 0.5
    open_share: float = 0.08
    uneven: float = 1.5
    noise: float = 0.004
    min_kept: float = 0.5


def corrupt_samples(samples: dict[str, np.ndarray], rng: np.random.Generator,
                    cfg: ScanCorruption = ScanCorruption()) -> dict[str, np.ndarray]:
    """A scan-like copy of ``samples`` (metres): as many points, in farthest-point order, each a noisy copy of a
    surviving original point with its normal and part."""
    xyz = np.asarray(samples["xyz"], dtype=np.float64)
    n = len(xyz)
    extent = float(np.ptp(xyz, axis=0).max())
    keep = np.ones(n, dtype=bool)
    for _ in range(int(rng.integers(0, cfg.holes + 1))):
        centre = xyz[int(rng.integers(n))]
        hole = np.linalg.norm(xyz - centre, axis=1) < cfg.hole_radius * extent
        if (keep & ~hole).mean() >= cfg.min_kept:
            keep &= ~hole
    if rng.random() < cfg.open_end:
        centred = xyz - xyz.mean(0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][int(rng.integers(3))] * rng.choice([-1.0, 1.0])
        t = centred @ axis
        end = t > t.max() - cfg.open_share * float(np.ptp(t))
        if (keep & ~end).mean() >= cfg.min_kept:
            keep &= ~end
    alive = np.flatnonzero(keep)
    direction = rng.normal(size=3)
    t = xyz[alive] @ (direction / np.linalg.norm(direction))
    t = 2 * (t - t.min()) / max(float(np.ptp(t)), 1e-12) - 1
    w = np.exp(cfg.uneven * t)
    pick = rng.choice(alive, size=n, replace=len(alive) < n, p=w / w.sum())
    out_xyz = xyz[pick] + rng.normal(scale=cfg.noise * extent, size=(n, 3))
    order = fps_reorder(torch.from_numpy(out_xyz)).numpy()
    return {"xyz": out_xyz[order], "normal": np.asarray(samples["normal"])[pick][order],
            "part": np.asarray(samples["part"])[pick][order]}


def corrupted_geometries(home: Path, keys: Sequence[str], seed: int = 0, cfg: ScanCorruption = ScanCorruption(),
                         progress: ProgressFn | None = None) -> list[ObjectGeometry]:
    """One corrupted copy of each stored object ``keys`` (its sample file under ``home``), normalised and
    indexed as a stored object is; object ``i`` is corrupted by the generator seeded ``(seed, i)``."""
    out = []
    for i, key in enumerate(keys):
        samples = load_samples(samples_path(home, key))
        out.append(compute_geometry(key, corrupt_samples(samples, np.random.default_rng([seed, i]), cfg)))
        if progress:
            progress(i + 1, len(keys), key)
    return out
