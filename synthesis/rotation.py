"""Rotations in one place: quaternions and matrices (scipy), the 6-D representation and SO(3) exp (torch).

Conventions used everywhere in ccfg: quaternions are ``(w, x, y, z)`` (scalar first, as MuJoCo and the
Grasp JSON write them; scipy's default is scalar last, so every conversion here says
``scalar_first=True``), canonical with ``w >= 0``; matrices rotate column vectors (``x' = R @ x``); the
6-D representation is the first two *rows* of the matrix (pytorch3d's convention). The quaternion and
Euler conversions are :class:`scipy.spatial.transform.Rotation`'s; what stays our own is the torch
code the optimiser differentiates through: :func:`rotation_6d_to_matrix` with a hand-written backward
(about a third of autograd's cost at batch 1) and :func:`so3_exp`, smooth at 0.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial.transform import Rotation
from torch import Tensor

__all__ = [
    "homogeneous",
    "matrix_to_quat_wxyz",
    "matrix_to_rotation_6d",
    "quat_wxyz_to_matrix",
    "rotation_6d_to_matrix",
    "so3_exp",
    "urdf_rpy",
]


def quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix ``[..., 3, 3]`` of quaternions ``[..., 4]`` in ``(w, x, y, z)`` order (normalised first)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    mats = Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix()
    return mats.reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat_wxyz(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix ``[..., 3, 3]``."""
    m = np.asarray(rot, dtype=np.float64)
    q = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat(canonical=True, scalar_first=True)
    return q.reshape(*m.shape[:-2], 4)


def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """``4x4`` transform from a ``3x3`` rotation and a translation."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def urdf_rpy(quat_wxyz: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw ``(r, p, y)`` with ``R = Rz(y) Ry(p) Rx(r)`` of a wxyz quaternion."""
    return Rotation.from_quat(np.asarray(quat_wxyz, dtype=np.float64), scalar_first=True).as_euler("xyz")


def rotation_6d_to_matrix(d6: Tensor, analytic_grad: bool = True) -> Tensor:
    """Rotation matrices ``[..., 3, 3]`` from the 6-D representation ``[..., 6]`` (Zhou et al. 2019).

    The 6 numbers are the first two *rows* of the matrix (Gram-Schmidt), the convention of pytorch3d
    and ``pytorch_kinematics.transforms.rotation_6d_to_matrix``. ``analytic_grad`` uses a hand-written
    backward (:class:`_Rotation6d`, about a third of the autograd cost at batch 1; no double backward).
    """
    if analytic_grad:
        return _Rotation6d.apply(d6)
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    return torch.stack((b1, b2, torch.linalg.cross(b1, b2, dim=-1)), dim=-2)


def _dot(a: Tensor, b: Tensor) -> Tensor:
    return (a * b).sum(-1, keepdim=True)


class _Rotation6d(torch.autograd.Function):
    """Gram-Schmidt of :func:`rotation_6d_to_matrix` with its vector-Jacobian product written out."""

    @staticmethod
    def forward(ctx, d6):  # noqa: D102
        a1, a2 = d6[..., :3], d6[..., 3:]
        n1 = a1.norm(dim=-1, keepdim=True)
        b1 = a1 / n1
        u = a2 - _dot(b1, a2) * b1
        n2 = u.norm(dim=-1, keepdim=True)
        b2 = u / n2
        ctx.save_for_backward(a2, b1, b2, n1, n2)
        return torch.stack((b1, b2, torch.linalg.cross(b1, b2, dim=-1)), dim=-2)

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        a2, b1, b2, n1, n2 = ctx.saved_tensors
        g1, g2, g3 = grad.unbind(-2)
        g_b1 = g1 + torch.linalg.cross(b2, g3, dim=-1)
        g_b2 = g2 + torch.linalg.cross(g3, b1, dim=-1)
        g_u = (g_b2 - _dot(g_b2, b2) * b2) / n2
        g_ub1 = _dot(g_u, b1)
        g_a2 = g_u - g_ub1 * b1
        g_b1 = g_b1 - g_ub1 * a2 - _dot(b1, a2) * g_u
        g_a1 = (g_b1 - _dot(g_b1, b1) * b1) / n1
        return torch.cat((g_a1, g_a2), -1)


def matrix_to_rotation_6d(matrix: Tensor) -> Tensor:
    """Inverse of :func:`rotation_6d_to_matrix`: the first two rows, ``[..., 6]``."""
    return matrix[..., :2, :].reshape(*matrix.shape[:-2], 6)


def so3_exp(w: Tensor) -> Tensor:
    """Rotation matrices ``[B, 3, 3]`` of axis-angle vectors ``[B, 3]`` (Rodrigues, smooth at 0)."""
    theta2 = w.square().sum(-1, keepdim=True) + 1e-12
    theta = torch.sqrt(theta2)
    a = (torch.sin(theta) / theta)[..., None]
    b = ((1.0 - torch.cos(theta)) / theta2)[..., None]
    x, y, z = w.unbind(-1)
    o = torch.zeros_like(x)
    k = torch.stack((o, -z, y, z, o, -x, -y, x, o), -1).view(-1, 3, 3)
    eye = torch.eye(3, dtype=w.dtype, device=w.device)
    return eye + a * k + b * torch.bmm(k, k)
