import numpy as np
import pytest
import torch

from ccfg.synthesis.rotation import (
    homogeneous,
    matrix_to_quat_wxyz,
    matrix_to_rotation_6d,
    quat_wxyz_to_matrix,
    rotation_6d_to_matrix,
    so3_exp,
    urdf_rpy,
)

# 90 degrees about +z: x -> y, y -> -x
RZ90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
QZ90 = np.array([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])  # (w, x, y, z)


def test_known_quaternion_is_scalar_first():
    np.testing.assert_allclose(quat_wxyz_to_matrix(QZ90), RZ90, atol=1e-15)
    np.testing.assert_allclose(matrix_to_quat_wxyz(RZ90), QZ90, atol=1e-15)


def test_quaternion_is_canonical_and_batched():
    q = matrix_to_quat_wxyz(np.diag([1.0, -1.0, -1.0]))  # 180 deg about x: w = 0, x = +-1
    np.testing.assert_allclose(np.abs(q), [0.0, 1.0, 0.0, 0.0], atol=1e-15)
    rng = np.random.default_rng(0)
    qs = rng.normal(size=(2, 5, 4))
    qs /= np.linalg.norm(qs, axis=-1, keepdims=True)
    mats = quat_wxyz_to_matrix(qs)
    assert mats.shape == (2, 5, 3, 3)
    back = matrix_to_quat_wxyz(mats)
    assert (back[..., 0] >= 0).all()
    np.testing.assert_allclose(back, qs * np.sign(qs[..., :1]), atol=1e-12)


def test_urdf_rpy_of_known_rotation():
    np.testing.assert_allclose(urdf_rpy(QZ90), [0.0, 0.0, np.pi / 2], atol=1e-15)


def test_homogeneous():
    m = homogeneous(RZ90, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(m @ [1.0, 0.0, 0.0, 1.0], [1.0, 3.0, 3.0, 1.0])


def test_rotation_6d_known_and_round_trip():
    d6 = torch.tensor([[0.0, -2.0, 0.0, 3.0, 0.5, 0.0]], dtype=torch.float64)  # rows (0,-1,0), (1,0,0)
    np.testing.assert_allclose(rotation_6d_to_matrix(d6)[0].numpy(), RZ90, atol=1e-15)
    r = torch.as_tensor(quat_wxyz_to_matrix(np.array([[0.5, 0.5, 0.5, 0.5]])))
    np.testing.assert_allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(r)).numpy(), r.numpy(), atol=1e-15)


@pytest.mark.parametrize("analytic", [True, False])
def test_rotation_6d_gradient(analytic):
    d6 = torch.randn(4, 6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: rotation_6d_to_matrix(x, analytic), (d6,))


def test_so3_exp_known_numbers():
    w = torch.tensor([[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]], dtype=torch.float64)
    r = so3_exp(w).numpy()
    np.testing.assert_allclose(r[0], RZ90, atol=1e-12)
    np.testing.assert_allclose(r[1], np.eye(3), atol=1e-12)
