"""Scan-like corruption: copies of the same size and order whose points are (noisy) surviving originals with
their parts; holes and open ends remove surface; deterministic by seed; stored like any object."""

import numpy as np
import pytest

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.mesh.sampling import load_samples
from ccfg.models.transfer.train.corruption import ScanCorruption, corrupt_samples, corrupted_geometries


def _samples(n=1200, seed=0):
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-1, 1, size=(n, 3)) * [0.02, 0.03, 0.1]
    return {"xyz": xyz, "normal": np.tile([0.0, 0.0, 1.0], (n, 1)), "part": (xyz[:, 2] > 0).astype(np.int16)}


def test_a_corrupted_copy_keeps_size_and_parts_of_the_points_it_keeps():
    s = _samples()
    out = corrupt_samples(s, np.random.default_rng(1), ScanCorruption(noise=0.0))
    assert out["xyz"].shape == s["xyz"].shape and len(out["part"]) == len(out["normal"]) == len(s["part"])
    d = np.linalg.norm(out["xyz"][:, None] - s["xyz"][None], axis=-1)
    src = d.argmin(1)
    assert np.allclose(d.min(1), 0) and (out["part"] == s["part"][src]).all()  # every point is an original
    again = corrupt_samples(s, np.random.default_rng(1), ScanCorruption(noise=0.0))
    assert np.array_equal(again["xyz"], out["xyz"])  # deterministic by seed
    noisy = corrupt_samples(s, np.random.default_rng(1), ScanCorruption(noise=0.01))  # sigma 1 % of 0.2 m
    off = np.linalg.norm(noisy["xyz"][:, None] - s["xyz"][None], axis=-1).min(1)
    assert 0 < np.median(off) < 0.002 * 3 and off.max() < 0.002 * 6


def test_holes_and_an_open_end_remove_surface_never_more_than_allowed():
    s = _samples()
    cut = ScanCorruption(holes=0, open_end=1.0, open_share=0.3, uneven=0.0, noise=0.0)
    out = corrupt_samples(s, np.random.default_rng(0), cut)
    lost = len(s["xyz"]) - len({tuple(p) for p in np.round(out["xyz"], 12)})
    assert lost > 0.1 * len(s["xyz"])  # an end of the object is gone
    greedy = ScanCorruption(holes=8, hole_radius=0.6, open_end=1.0, open_share=0.9, noise=0.0, min_kept=0.5)
    kept = corrupt_samples(s, np.random.default_rng(3), greedy)
    assert len({tuple(p) for p in np.round(kept["xyz"], 12)}) >= 0.3 * len(s["xyz"])  # the floor holds


def test_corrupted_copies_of_stored_objects_are_indexed_like_them(tiny):
    _, home = tiny
    keys = ["mug/0000", "hammer/0001"]
    geoms = corrupted_geometries(home, keys, seed=0)
    for key, g in zip(keys, geoms):
        clean = load_samples(samples_path(home, key))
        assert g.key == key and g.cloud.xyz.shape == clean["xyz"].shape and len(g.part) == len(clean["part"])
        assert set(np.unique(g.part)) <= set(np.unique(clean["part"]))
        assert np.abs(np.linalg.norm(g.cloud.xyz, axis=1).max() - 1.0) < 1e-5  # normalised as any object
    with pytest.raises(FileNotFoundError):
        corrupted_geometries(home, ["mug/9999"])
