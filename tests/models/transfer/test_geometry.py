import math

import numpy as np
import pytest
import torch

from ccfg.kg.mesh.frame import ObjectFrameError
from ccfg.models.transfer.geometry.neighbours import (
    K1,
    R1,
    S1,
    S2,
    ball_query,
    build_index,
    farthest_point_sample,
    fps_reorder,
    interpolate,
    take,
)
from ccfg.models.transfer.geometry.normalise import augment, estimate_normals, normalise


def _cloud(n=600, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3)) * [0.02, 0.03, 0.1]  # an elongated blob, metres
    return x


def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_normalise_is_the_same_in_any_frame_and_unit():
    x = _cloud()
    a = normalise(x, None, "m")
    b = normalise((x @ _rotation(1).T + [0.3, -1, 2]) * 1000, None, "mm")
    assert a.radius_m == pytest.approx(b.radius_m, rel=1e-6)
    assert np.abs(np.linalg.norm(a.xyz, axis=1).max() - 1) < 1e-6
    # the same points up to the sign ambiguity PCA leaves (proper flips of its axes)
    flips = np.sign((a.xyz * b.xyz).sum(0))
    assert np.allclose(a.xyz * flips, b.xyz, atol=1e-5)
    # the frame maps back to the caller's frame in metres
    assert np.allclose(b.frame.to_original(b.points_m()), (x @ _rotation(1).T + [0.3, -1, 2]), atol=1e-9)
    assert a.size_feature == pytest.approx(math.log(a.extent_m / 0.2))


def test_normalise_refuses_impossible_sizes():
    with pytest.raises(ObjectFrameError, match="--units mm"):
        normalise(_cloud() * 1000, None, "m")


def test_estimated_normals_point_outward_on_a_sphere():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(500, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    n = estimate_normals(p * 0.05)
    assert (np.einsum("ij,ij->i", n, p) > 0.95).mean() > 0.95


def test_augment_keeps_rigid_structure_up_to_the_scale_jitter():
    c = normalise(_cloud(), None, "m")
    xyz = torch.from_numpy(c.xyz)[None].repeat(4, 1, 1)
    nrm = torch.from_numpy(c.normals)[None].repeat(4, 1, 1)
    out, n_out, log_scale = augment(xyz, nrm, torch.from_numpy(c.spread)[None].repeat(4, 1),
                                    torch.Generator().manual_seed(0), scale_jitter=0.0)
    def dist(p):
        return (p[:, None] - p[None]).norm(dim=-1)

    d0 = dist(xyz[0])
    for b in range(4):
        assert torch.allclose(dist(out[b]), d0, atol=1e-5)
    assert torch.allclose(n_out.norm(dim=-1), torch.ones(4, len(c.xyz)), atol=1e-5)
    assert torch.allclose(log_scale, torch.zeros(4))


def test_fps_prefix_and_ball_query():
    x = torch.from_numpy(_cloud(400)).float()
    order = farthest_point_sample(x, 50)
    assert len(set(order.tolist())) == 50
    assert torch.equal(farthest_point_sample(x, 20), order[:20])  # a prefix of an FPS is an FPS
    idx = ball_query(x[:10], x, 0.01, 8)
    d = (x[idx] - x[:10, None]).norm(dim=-1)
    assert (d <= 0.01 + 1e-7).all()
    assert (idx[:, 0] == torch.arange(10)).all()  # each centre is its own nearest point


def test_index_is_invariant_to_rotation():
    c = normalise(_cloud(800), None, "m")
    x = torch.from_numpy(c.xyz)
    x = x[fps_reorder(x)]
    r = torch.from_numpy(_rotation(3)).float()
    a, b = build_index(x), build_index(x @ r.T)  # radii are in units of the object's radius: normalised input
    assert torch.equal(a.sa1, b.sa1) and torch.equal(a.up1, b.up1) and torch.equal(a.up2, b.up2)
    assert a.sa1.shape == (S1, K1) and a.up2.max() < S2 and R1 > 0
    assert torch.allclose(a.w1.sum(-1), torch.ones(len(x)))


def test_take_and_interpolate_match_plain_indexing():
    v = torch.randn(2, 5, 3, requires_grad=True)
    idx = torch.tensor([[[0, 4, 4]], [[1, 2, 3]]])
    w = torch.tensor([[[0.2, 0.3, 0.5]], [[1.0, 0.0, 0.0]]])
    assert torch.allclose(take(v, idx), torch.stack([v[0][idx[0]], v[1][idx[1]]]))
    expected = torch.stack([(v[b][idx[b]] * w[b][..., None]).sum(-2) for b in range(2)])
    assert torch.allclose(interpolate(v, idx, w), expected)


def test_frame_candidates_are_the_pca_frames_24_proper_axis_permutations():
    from ccfg.kg.mesh.frame import pca_frame
    from ccfg.models.transfer.geometry.normalise import frame_candidates, signed_permutations

    s = signed_permutations()
    assert s.shape == (24, 3, 3) and np.allclose(s[0], np.eye(3)) and len({m.tobytes() for m in s}) == 24
    assert all(np.isclose(np.linalg.det(m), 1.0) and np.allclose(m @ m.T, np.eye(3)) for m in s)
    assert all(np.allclose(np.abs(m), np.eye(3)) for m in s[:4]) and not np.allclose(np.abs(s[4]), np.eye(3))
    pts = np.random.default_rng(0).normal(size=(500, 3)) * [0.01, 0.03, 0.08]
    fr, cands = pca_frame(pts), frame_candidates(pts)
    assert np.allclose(cands[0].rotation, fr.rotation)
    for k in (0, 5, 17):
        assert np.allclose(cands[k].to_normalised(pts), fr.to_normalised(pts) @ s[k].T)
