import numpy as np
import trimesh

from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.mesh.sampling import farthest_point_order, load_samples, sample_surface, save_samples


def _two_box_mesh():
    a = trimesh.creation.box((0.1, 0.02, 0.02))
    b = trimesh.creation.box((0.02, 0.02, 0.04))
    b.apply_translation((0.06, 0, 0))
    mesh = trimesh.util.concatenate([a, b])
    labels = np.r_[np.zeros(len(a.faces), int), np.ones(len(b.faces), int)]
    return LabelledMesh(mesh, labels, ["handle", "head"])


def test_fps_prefix_is_spread():
    rng = np.random.default_rng(0)
    pts = rng.random((2000, 3))
    order = farthest_point_order(pts, 64)
    assert len(set(order.tolist())) == 64
    prefix = pts[order[:64]]
    d = np.linalg.norm(prefix[:, None] - prefix[None], axis=-1) + np.eye(64) * 9
    rand = pts[:64]
    dr = np.linalg.norm(rand[:, None] - rand[None], axis=-1) + np.eye(64) * 9
    assert d.min() > 2 * dr.min()  # FPS keeps points apart, a random subset does not


def test_samples_lie_on_surface_and_carry_labels(tmp_path):
    lm = _two_box_mesh()
    s = sample_surface(lm, [0xFFFF, 0], n=512, seed=3)
    assert s["xyz"].shape == (512, 3) and s["xyz"].dtype == np.float32
    assert s["part"].dtype == np.int16 and s["touch_code"].dtype == np.uint16
    x = s["xyz"].astype(float)
    in_a = (np.abs(x) <= [0.05 + 1e-7, 0.01 + 1e-7, 0.01 + 1e-7]).all(1)
    on_a = in_a & np.isclose(np.abs(x), [0.05, 0.01, 0.01], atol=1e-7).any(1)
    rel = x - [0.06, 0, 0]
    in_b = (np.abs(rel) <= [0.01 + 1e-7, 0.01 + 1e-7, 0.02 + 1e-7]).all(1)
    on_b = in_b & np.isclose(np.abs(rel), [0.01, 0.01, 0.02], atol=1e-7).any(1)
    assert (on_a | on_b).all()  # every sample lies on a box face
    head = s["xyz"][:, 0] > 0.05 + 1e-6
    assert (s["part"][head] == 1).all() and (s["touch_code"][s["part"] == 0] == 0xFFFF).all()
    np.testing.assert_allclose(np.linalg.norm(s["normal"], axis=1), 1, atol=1e-5)
    save_samples(tmp_path / "x.npz", s)
    half = load_samples(tmp_path / "x.npz", n=256)
    np.testing.assert_array_equal(half["xyz"], s["xyz"][:256])


def test_samples_are_deterministic():
    lm = _two_box_mesh()
    a = sample_surface(lm, [1, 2], n=128, seed=7)
    b = sample_surface(lm, [1, 2], n=128, seed=7)
    c = sample_surface(lm, [1, 2], n=128, seed=8)
    np.testing.assert_array_equal(a["xyz"], b["xyz"])
    assert not np.array_equal(a["xyz"], c["xyz"])
