"""Batched differentiable forward kinematics for hinge-joint trees.

A :class:`KinematicTree` is read from a compiled MuJoCo model (:func:`tree_from_mjmodel`) and run by
:class:`ForwardKinematics`, a ``torch.nn.Module`` without Python per-link objects in the hot loop:

* every hinge's local transform is affine in ``(1, sin q, cos q)``, so ``L(q) = E0 + sin(q) E1 +
  cos(q) E2`` with the three ``4x4`` bases precomputed from the fixed parent offset, the axis and the
  anchor (Rodrigues: ``R = I + sin K + (1 - cos) K^2``);
* links are grouped by depth; each depth costs one batched ``[B, n, 4, 4]`` matmul against the parent
  depth (a view when the parents are contiguous, else one ``index_select``);
* the gradient is analytic (:class:`_AnalyticFK`, from the joints' world twists), so the forward pass
  records no autograd graph; surface points can be transformed inside the same pass.

Measured here (2 shared CPU cores, load ~1.2 from other jobs, torch 2.13 CPU, float32, one thread;
:func:`ccfg.synthesis.tools.bench.bench_fk` (``ccfg bench fk``), median of 7 runs of 200 steps; a step =
world positions of the 16 touch links x 64 surface points from a palm pose (translation + 6-D
rotation) and 22 joints, a scalar loss and ``backward``):

====================  ==============  ==============
backend               batch 1         batch 8
====================  ==============  ==============
this module           0.58-0.61 ms    0.76-0.80 ms
pytorch-kinematics    0.96-1.01 ms    1.33-1.42 ms
====================  ==============  ==============

The step is bound by per-op overhead (~3 us an op here): in CPU time, joints only cost 0.31 ms, a
rotation matrix instead of the 6-D form 0.38 ms. With torch's 2 threads this module stalled 5-30 ms
per step at batch 8 under load (small batched matmuls run a parallel loop), hence
:func:`limit_threads` inside the analytic pass; run the rest of an optimiser step single-threaded too.

Frames and units: metres, radians; homogeneous ``4x4`` transforms map link-local coordinates to the
parent (or world) frame. Quaternions are ``(w, x, y, z)`` as in MuJoCo.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import overload

import numpy as np
import torch
from torch import Tensor

from ccfg.synthesis.rotation import homogeneous, quat_wxyz_to_matrix, rotation_6d_to_matrix

OptTensor = Tensor | None
#: MuJoCo's ``mjJNT_HINGE`` (``mujoco.mjtJoint.mjJNT_HINGE``), kept as an int to avoid enum hashing.
MJ_JOINT_HINGE = 3


@dataclass(frozen=True)
class KinematicTree:
    """A tree of links, each attached to its parent by at most one hinge.

    Attributes:
        link_names: ``L`` link names, the root first, parents before children.
        parents: ``L`` parent indices (``-1`` for the root).
        joint_names: ``J`` joint names; the order of the joint vector ``q``.
        link_joint: ``L`` index into ``joint_names`` of the hinge moving each link (``-1``: fixed).
        offsets: ``[L, 4, 4]`` fixed transform parent frame -> link frame at ``q = 0``.
        axes: ``[L, 3]`` unit hinge axes in the link frame.
        anchors: ``[L, 3]`` hinge anchor points in the link frame.
        lower: ``[J]`` lower joint limits (rad).
        upper: ``[J]`` upper joint limits (rad).
    """

    link_names: tuple[str, ...]
    parents: tuple[int, ...]
    joint_names: tuple[str, ...]
    link_joint: tuple[int, ...]
    offsets: np.ndarray
    axes: np.ndarray
    anchors: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def depths(self) -> list[int]:
        """Depth of every link (root 0)."""
        out: list[int] = []
        for p in self.parents:
            out.append(0 if p < 0 else out[p] + 1)
        return out


@contextmanager
def limit_threads(n: int | None) -> Iterator[None]:
    """Run the block with at most ``n`` torch intra-op threads (``None``: unchanged), then restore.

    The FK's ops are tiny; torch runs small batched matmuls with a parallel loop of grain 1, and on a
    shared 2-core CPU such loops stalled for 5-30 ms per step when a thread was preempted (measured
    here at batch 8 with 2 threads) against a steady 0.6 ms with one thread. Toggling costs ~0.2 us.
    """
    prev = torch.get_num_threads()
    if n is None or prev <= n:
        yield
        return
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(prev)


def tree_from_mjmodel(model, root: str) -> KinematicTree:
    """The subtree of a compiled ``mujoco.MjModel`` below body ``root`` (which becomes the origin).

    Bodies keep MuJoCo's (depth-first) order; each may carry at most one hinge. Joints below the root
    are ordered as in the model.

    Raises:
        ValueError: if a body below the root has a non-hinge joint or more than one joint.
    """
    root_id = model.body(root).id
    ids = [root_id]
    for b in range(root_id + 1, model.nbody):
        if model.body_parentid[b] in ids:
            ids.append(b)
    index = {b: i for i, b in enumerate(ids)}
    joints: list[int] = []
    link_joint, offsets, axes, anchors = [], [], [], []
    for b in ids:
        nj = int(model.body_jntnum[b])
        if b == root_id:
            link_joint.append(-1)
            offsets.append(np.eye(4))
            axes.append(np.zeros(3))
            anchors.append(np.zeros(3))
            continue
        if nj > 1:
            raise ValueError(f"body {model.body(b).name!r} has {nj} joints; one hinge at most is supported")
        offsets.append(homogeneous(quat_wxyz_to_matrix(model.body_quat[b]), model.body_pos[b]))
        if nj == 0:
            link_joint.append(-1)
            axes.append(np.zeros(3))
            anchors.append(np.zeros(3))
            continue
        j = int(model.body_jntadr[b])
        if int(model.jnt_type[j]) != MJ_JOINT_HINGE:
            raise ValueError(f"joint {model.joint(j).name!r} is not a hinge")
        link_joint.append(len(joints))
        joints.append(j)
        axes.append(np.array(model.jnt_axis[j], dtype=np.float64))
        anchors.append(np.array(model.jnt_pos[j], dtype=np.float64))
    return KinematicTree(
        link_names=tuple(model.body(b).name for b in ids),
        parents=tuple(-1 if b == root_id else index[int(model.body_parentid[b])] for b in ids),
        joint_names=tuple(model.joint(j).name for j in joints),
        link_joint=tuple(link_joint),
        offsets=np.stack(offsets),
        axes=np.stack(axes),
        anchors=np.stack(anchors),
        lower=np.array([model.jnt_range[j][0] for j in joints]),
        upper=np.array([model.jnt_range[j][1] for j in joints]),
    )


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def hinge_bases(offset: np.ndarray, axis: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """``[3, 4, 4]`` bases with ``offset @ T_hinge(q) = E0 + sin(q) E1 + cos(q) E2``.

    ``T_hinge(q)`` rotates by ``q`` about ``axis`` through ``anchor`` (both in the link frame).
    """
    k = _skew(axis)
    k2 = k @ k
    e0, e1, e2 = np.zeros((3, 4, 4))
    e0[:3, :3], e0[:3, 3], e0[3, 3] = np.eye(3) + k2, -k2 @ anchor, 1.0
    e1[:3, :3], e1[:3, 3] = k, -k @ anchor
    e2[:3, :3], e2[:3, 3] = -k2, k2 @ anchor
    return np.stack([offset @ e for e in (e0, e1, e2)])


@overload
def pose_matrix(translation: Tensor, rotation: OptTensor) -> Tensor: ...


@overload
def pose_matrix(translation: None, rotation: Tensor) -> Tensor: ...


@overload
def pose_matrix(translation: None, rotation: None) -> None: ...


@overload
def pose_matrix(translation: OptTensor, rotation: OptTensor) -> OptTensor: ...


def pose_matrix(translation: OptTensor, rotation: OptTensor) -> OptTensor:
    """``[B, 4, 4]`` transform from ``translation [B, 3]`` and ``rotation [B, 3, 3]`` or 6-D ``[B, 6]``.

    Either may be ``None`` (zero / identity); both ``None`` gives ``None`` (the identity, skipped).
    """
    if translation is not None:
        ref = translation
    elif rotation is not None:
        ref = rotation
    else:
        return None
    batch = ref.shape[0]
    if rotation is None:
        rotation = torch.eye(3, dtype=ref.dtype, device=ref.device).expand(batch, 3, 3)
    elif rotation.shape[-1] == 6:
        rotation = rotation_6d_to_matrix(rotation)
    if translation is None:
        translation = torch.zeros(batch, 3, dtype=ref.dtype, device=ref.device)
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=ref.dtype, device=ref.device).expand(batch, 1, 4)
    return torch.cat((torch.cat((rotation, translation.unsqueeze(-1)), -1), bottom), -2)


class ForwardKinematics(torch.nn.Module):
    """Batched FK of a :class:`KinematicTree`: ``q [B, J]`` -> link transforms ``[B, L, 4, 4]``.

    By default the gradient is analytic (:class:`_AnalyticFK`: the forward pass records no autograd
    graph and the backward uses the world twists of the joints), which is what makes a step cheap on a
    CPU; ``analytic_grad=False`` uses plain autograd (needed for higher-order gradients).

    Args:
        tree: the kinematic tree.
        dtype: floating dtype of the buffers (cast the module with ``.to`` later as usual).
        max_threads: torch threads inside the analytic forward and backward (see
            :func:`limit_threads`); ``None`` keeps torch's setting (large batches on many cores).
    """

    # buffers, registered in __init__ (declared here for the type checker; ``_parents{d}`` are looked up by name)
    _joint_of: Tensor
    _bases: Tensor
    _to_depth_order: Tensor
    _descendants: Tensor
    _hinges: Tensor
    _vee: Tensor
    _joint_slot: Tensor

    def __init__(self, tree: KinematicTree, dtype: torch.dtype = torch.float32, max_threads: int | None = 1) -> None:
        super().__init__()
        self.tree = tree
        self.max_threads = max_threads
        depths = tree.depths
        # Non-root links in (depth, index) order; the depth-order slot of link i is pos[i] (root: 0).
        order = sorted(range(1, len(depths)), key=lambda i: (depths[i], i))
        pos = {0: 0} | {i: k + 1 for k, i in enumerate(order)}
        # Per depth: the slice of ``local`` and the parents' places in the previous depth's output.
        self._levels: list[tuple[slice, slice | None]] = []
        prev_first = 0
        for d in range(1, max(depths) + 1):
            members = [i for i in order if depths[i] == d]
            first = pos[members[0]]
            rel = [pos[tree.parents[i]] - prev_first for i in members]
            self._levels.append((slice(first - 1, first - 1 + len(members)), _as_slice(rel)))
            if _as_slice(rel) is None:
                self.register_buffer(f"_parents{d}", torch.tensor(rel), persistent=False)
            prev_first = first
        bases = np.stack([hinge_bases(tree.offsets[i], tree.axes[i], tree.anchors[i]) for i in order])
        fixed = [tree.link_joint[i] < 0 for i in order]
        bases[fixed, 1:] = 0.0  # a fixed link keeps its offset whatever the (dummy) angle
        self._n_joints = len(tree.joint_names)
        joint_of = [tree.link_joint[i] if tree.link_joint[i] >= 0 else self._n_joints for i in order]
        self._pad = any(fixed)
        self.register_buffer("_joint_of", torch.tensor(joint_of), persistent=False)
        self.register_buffer("_bases", torch.tensor(bases, dtype=dtype), persistent=False)
        self.register_buffer("_to_depth_order", torch.tensor([pos[i] for i in range(len(depths))]), persistent=False)
        # For the analytic backward, per non-root depth slot: descendants (incl. itself), the hinge
        # as [[axis, anchor], [0, 1]] (zero axis for a fixed link) and, per joint, its link's slot - 1.
        desc = np.zeros((len(order), len(depths)))
        for r, link in enumerate(order):
            for k in range(len(depths)):
                a = k
                while a >= 0 and a != link:
                    a = tree.parents[a]
                desc[r, pos[k]] = a == link
        hinge = np.zeros((len(order), 4, 2))
        hinge[:, :3, 0] = [tree.axes[i] if tree.link_joint[i] >= 0 else np.zeros(3) for i in order]
        hinge[:, :3, 1] = tree.anchors[order]
        hinge[:, 3, 1] = 1.0
        # [3, 4] -> (vee(M - M^T), column 3) of G T^T, flattened row-major
        vee = np.zeros((12, 6))
        for out, (plus, minus) in enumerate((((2, 1), (1, 2)), ((0, 2), (2, 0)), ((1, 0), (0, 1)))):
            vee[plus[0] * 4 + plus[1], out], vee[minus[0] * 4 + minus[1], out] = 1.0, -1.0
        for m in range(3):
            vee[m * 4 + 3, 3 + m] = 1.0
        self.register_buffer("_descendants", torch.tensor(desc, dtype=dtype), persistent=False)
        self.register_buffer("_hinges", torch.tensor(hinge, dtype=dtype), persistent=False)
        self.register_buffer("_vee", torch.tensor(vee, dtype=dtype), persistent=False)
        slots = [order.index(tree.link_joint.index(j)) for j in range(self._n_joints)]
        self.register_buffer("_joint_slot", torch.tensor(slots), persistent=False)

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return self._n_joints

    @property
    def link_names(self) -> tuple[str, ...]:
        """Link names in output order."""
        return self.tree.link_names

    def local_transforms(self, q: Tensor) -> Tensor:
        """Parent -> link transforms ``[B, L-1, 4, 4]`` of the non-root links, in depth order."""
        if self._pad:
            q = torch.cat((q, q.new_zeros(q.shape[0], 1)), -1)
        q = q.index_select(-1, self._joint_of)
        s, c = torch.sin(q)[..., None, None], torch.cos(q)[..., None, None]
        return torch.addcmul(torch.addcmul(self._bases[:, 0], s, self._bases[:, 1]), c, self._bases[:, 2])

    def chain(self, q: Tensor) -> Tensor:
        """Root-frame transforms ``[B, L, 4, 4]`` in depth order (slot 0 the root), autograd ops only."""
        local = self.local_transforms(q)
        out = [torch.eye(4, dtype=local.dtype, device=local.device).expand(q.shape[0], 1, 4, 4)]
        for d, (cols, parents) in enumerate(self._levels, start=1):
            if d == 1:
                cur = local[:, cols]
            else:
                prev = out[-1]
                par = prev[:, parents] if parents is not None else prev.index_select(1, getattr(self, f"_parents{d}"))
                cur = torch.matmul(par, local[:, cols])
            out.append(cur)
        return torch.cat(out, 1)

    def forward(
        self, q: Tensor, translation: OptTensor = None, rotation: OptTensor = None, links: OptTensor = None,
        analytic_grad: bool = True,
    ) -> Tensor:
        """Link transforms in the world frame.

        Args:
            q: ``[B, J]`` joint angles (rad) in ``tree.joint_names`` order.
            translation: ``[B, 3]`` world position of the root, default zero.
            rotation: ``[B, 3, 3]`` world rotation of the root or its 6-D form ``[B, 6]``, default identity.
            links: optional ``[K]`` indices into ``tree.link_names`` to return (default all).
            analytic_grad: analytic backward (default) or plain autograd.

        Returns:
            ``[B, K, 4, 4]`` transforms (``K = L`` and ``tree.link_names`` order without ``links``).
        """
        return self._run(q, translation, rotation, links, None, analytic_grad)

    def points(
        self, q: Tensor, points: Tensor, links: Tensor, translation: OptTensor = None, rotation: OptTensor = None,
        analytic_grad: bool = True,
    ) -> Tensor:
        """World positions ``[B, K, P, 3]`` of link-local points ``[K, P, 3]`` fixed to links ``links [K]``.

        Same arguments as :meth:`forward`; a link may appear more than once in ``links``. ``points``
        may also be homogeneous ``[K, P, 4]`` (last coordinate 1), which saves a concatenation.
        """
        return self._run(q, translation, rotation, links, points, analytic_grad)

    def _run(self, q, translation, rotation, links, points, analytic_grad):
        if rotation is not None and rotation.shape[-1] == 6:
            rotation = rotation_6d_to_matrix(rotation, analytic_grad)
        select = self._to_depth_order if links is None else self._to_depth_order[links]
        if analytic_grad:
            return _AnalyticFK.apply(q, rotation, translation, _FKQuery(self, select, points))
        tf = self.chain(q).index_select(1, select)
        base = pose_matrix(translation, rotation)
        tf = tf if base is None else torch.matmul(base.unsqueeze(1), tf)
        return tf if points is None else transform_points(tf, points[..., :3])


@dataclass(frozen=True, eq=False)
class _FKQuery:
    """What :class:`_AnalyticFK` computes: the transforms of the links ``select`` (indices in ``fk``'s
    depth order), or the positions of link-local ``points`` ``[K, P, 3 or 4]`` fixed to them."""

    fk: ForwardKinematics
    select: Tensor
    points: Tensor | None


class _AnalyticFK(torch.autograd.Function):
    """FK with the backward from joint twists: ``dT_k/dq_j = S_j T_k`` for links ``k`` below joint ``j``.

    ``S_j = [[w^, o x w], [0, 0]]`` with world axis ``w`` and anchor ``o``, so ``dL/dq_j = <S_j, sum_k
    G_k T_k^T>``; the root pose gets ``dL/d[R t] = sum_k G_k (T_k^root)^T``. No double backward.
    """

    @staticmethod
    def forward(ctx, q, rotation, translation, query: _FKQuery):  # noqa: D102
        with limit_threads(query.fk.max_threads):
            return _AnalyticFK._forward(ctx, q, rotation, translation, query)

    @staticmethod
    def _forward(ctx, q, rotation, translation, query: _FKQuery):
        fk, select, points = query.fk, query.select, query.points
        rel = fk.chain(q)
        if rotation is None and translation is None:
            world = rel
        else:
            world = torch.matmul(pose_matrix(translation, rotation).unsqueeze(1), rel)
        ctx.fk, ctx.has_rot, ctx.has_trans = fk, rotation is not None, translation is not None
        tf = world.index_select(1, select)
        if points is None:
            ctx.save_for_backward(rel, world, select)
            return tf
        if points.shape[-1] == 3:
            points = torch.cat((points, torch.ones_like(points[..., :1])), -1)  # homogeneous [K, P, 4]
        points_h = points
        ctx.save_for_backward(rel, world, select, points_h)
        return _points_matmul(points_h, tf)

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        with limit_threads(ctx.fk.max_threads):
            return _AnalyticFK._backward(ctx, grad)

    @staticmethod
    def _backward(ctx, grad):
        rel, world, select, *points_h = ctx.saved_tensors
        fk: ForwardKinematics = ctx.fk
        # dL/dT of the selected links (top 3 rows), scattered to all links: [B, L, 3, 4]
        g_sel = _points_matmul_grad(grad, points_h[0]) if points_h else grad[..., :3, :]
        g = world.new_zeros(world.shape[0], world.shape[1], 3, 4).index_add_(1, select, g_sel)
        grad_q = grad_rot = grad_trans = None
        if ctx.needs_input_grad[0]:
            batch, n_links = world.shape[:2]
            acc = torch.matmul(g, world.transpose(-1, -2)).transpose(0, 1).reshape(n_links, batch * 12)  # G_k T_k^T
            acc = torch.matmul(torch.mm(fk._descendants, acc).view(n_links - 1, batch, 12), fk._vee)  # vee(M), v
            axis_anchor = torch.matmul(world[:, 1:, :3, :], fk._hinges)  # world w, o: [B, L-1, 3, 2]
            w, o = axis_anchor[..., 0], axis_anchor[..., 1]
            screw = torch.cat((w, torch.linalg.cross(o, w, dim=-1)), -1)  # [B, L-1, 6]
            grad_q = torch.linalg.vecdot(screw.transpose(0, 1), acc).t().index_select(1, fk._joint_slot)
        if ctx.has_rot or ctx.has_trans:
            pose_grad = torch.matmul(g, rel.transpose(-1, -2)).sum(1)  # [B, 3, 4]
            grad_rot = pose_grad[..., :3] if ctx.has_rot and ctx.needs_input_grad[1] else None
            grad_trans = pose_grad[..., 3] if ctx.has_trans and ctx.needs_input_grad[2] else None
        return grad_q, grad_rot, grad_trans, None


def _points_matmul(points_h: Tensor, tf: Tensor) -> Tensor:
    """``[B, K, P, 3]`` = ``tf [B, K, 4, 4]`` applied to ``points_h [K, P, 4]``, one GEMM per link."""
    batch, k = tf.shape[:2]
    rows = tf[..., :3, :].permute(1, 3, 0, 2).reshape(k, 4, batch * 3)
    return torch.bmm(points_h, rows).view(k, -1, batch, 3).permute(2, 0, 1, 3)


def _points_matmul_grad(grad: Tensor, points_h: Tensor) -> Tensor:
    """``dL/dtf[..., :3, :]`` ``[B, K, 3, 4]`` of :func:`_points_matmul` given ``grad [B, K, P, 3]``."""
    batch, k, p = grad.shape[:3]
    cols = grad.permute(1, 0, 3, 2).reshape(k, batch * 3, p)
    return torch.bmm(cols, points_h).view(k, batch, 3, 4).transpose(0, 1)


def _as_slice(idx: Sequence[int]) -> slice | None:
    """``slice`` equal to a contiguous ascending index list, else ``None``."""
    if len(idx) and list(idx) == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return None


def transform_points(transforms: Tensor, points: Tensor) -> Tensor:
    """Apply per-link transforms ``[B, K, 4, 4]`` to link-local points ``[K, P, 3]`` -> ``[B, K, P, 3]``."""
    rot, trans = transforms[..., :3, :3], transforms[..., :3, 3]
    return torch.matmul(points, rot.transpose(-1, -2)) + trans.unsqueeze(-2)
