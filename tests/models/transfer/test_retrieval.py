"""Retrieval and alignment on small synthetic shapes: a known object in another axis order, flipped and
stretched, is found and aligned, and its codes come back; fusion mixes probabilities as it says."""

import numpy as np
import pytest

from ccfg.models.transfer.geometry.neighbours import fps_reorder
from ccfg.models.transfer.geometry.normalise import normalise, signed_permutations
from ccfg.models.transfer.retrieval import (
    KnownLibrary,
    RetrievalConfig,
    align,
    fuse,
    retrieve,
    shape_signature,
)

CODEBOOK = np.array([0, 3, 12, 48])


def _shape(kind: str, n: int = 600, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Normalised points in farthest-point order and their codes: a rod (handle 3 / head 12), a disc with a
    rim (rim 48), an L (long arm 3 / short arm 12)."""
    rng = np.random.default_rng(seed)
    if kind == "rod":
        z = rng.uniform(-0.1, 0.1, n)
        t = rng.uniform(0, 2 * np.pi, n)
        r = np.where(z > 0.05, 0.03, 0.012)
        pts = np.c_[r * np.cos(t), r * np.sin(t), z]
        codes = np.where(z > 0.05, 12, 3)
    elif kind == "disc":
        t, r = rng.uniform(0, 2 * np.pi, n), np.sqrt(rng.uniform(0, 1, n)) * 0.08
        pts = np.c_[r * np.cos(t), r * np.sin(t), rng.uniform(-0.004, 0.004, n)]
        codes = np.where(r > 0.06, 48, 0)
    else:
        a = rng.uniform(0, 1, n) < 0.7
        pts = np.where(a[:, None], np.c_[rng.uniform(0, 0.15, n), rng.uniform(0, 0.02, n), rng.uniform(0, 0.02, n)],
                       np.c_[rng.uniform(0, 0.02, n), rng.uniform(0, 0.08, n), rng.uniform(0, 0.02, n)])
        codes = np.where(a, 3, 12)
    cloud = normalise(pts)
    import torch

    order = fps_reorder(torch.from_numpy(cloud.xyz)).numpy()
    return cloud.xyz[order].astype(np.float64), codes[order], cloud.extent_m


def _library() -> KnownLibrary:
    shapes = [_shape(k) for k in ("rod", "disc", "ell")]
    xyz = np.stack([s[0] for s in shapes]).astype(np.float32)
    groups = [{"shape": "slender_rod"}, {"shape": "flat"}, {"shape": "bent"}]
    return KnownLibrary([1, 2, 3], ["rod/0", "disc/0", "ell/0"], ["rod", "disc", "ell"], groups, xyz,
                        np.stack([s[1] for s in shapes]), np.zeros((3, 4), np.float32),
                        np.stack([shape_signature(s[0], s[2]) for s in shapes]), CODEBOOK, ["a", "b", "c"])


def test_the_signature_does_not_change_with_the_pca_ambiguities():
    xyz, _, ext = _shape("ell")
    for m in signed_permutations():
        assert np.allclose(shape_signature(xyz @ m.T, ext), shape_signature(xyz, ext), atol=1e-5)


@pytest.mark.parametrize("kind,row", [("rod", 0), ("ell", 2)])
def test_a_known_shape_in_another_axis_order_flipped_and_stretched_is_found_and_aligned(kind, row):
    lib = _library()
    xyz, codes, ext = _shape(kind, seed=5)  # another sample of the same shape
    m = signed_permutations()[7]
    query = (xyz @ m.T) * np.array([1.1, 0.95, 1.0])
    found = retrieve(lib, query, None, ext, RetrievalConfig(k=1, shortlist=3))
    assert found.alignments[0].row == row
    fits = align(lib, [0, 1, 2], query, RetrievalConfig())
    assert fits[0].row == row and fits[0].distance < 0.7 * fits[1].distance  # the others fit far worse
    pred = CODEBOOK[found.votes.argmax(1)]
    assert np.mean(pred == codes) > 0.9
    assert np.allclose(found.votes.sum(1), 1) and found.weights.sum() == pytest.approx(1)


def test_alignment_distance_orders_the_fits():
    lib = _library()
    xyz, _, _ = _shape("disc", seed=3)
    fits = align(lib, [0, 1, 2], xyz, RetrievalConfig(refine=12))
    assert fits[0].row == 1 and [f.distance for f in fits] == sorted(f.distance for f in fits)
    assert fits[0].distance < fits[-1].distance / 2


def test_fuse_mixes_the_two_and_keeps_the_model_without_votes():
    probs = np.array([[0.8, 0.2], [0.4, 0.6]])
    votes = np.array([[0.0, 1.0], [1.0, 0.0]])
    assert np.allclose(fuse(probs, votes, 0.5), [[0.4, 0.6], [0.7, 0.3]])
    assert np.array_equal(fuse(probs, np.zeros_like(votes), 0.5), probs)
    assert np.allclose(fuse(probs, votes, 1.0), votes)
