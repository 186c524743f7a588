"""Two-stage grasp optimiser (paper Sec. III-D), batched over K candidates, on one CPU thread.

One batch may hold the candidates of several objects (requests): every row carries an object index,
and the per-object state (nearest-sample field, required-link masks and weights, contact centroid,
extent, support plane, random generator) is stacked ``[O, ...]`` and read per row, so that a row's
result does not depend on the other rows (:class:`GraspOptimizer`; used by
:func:`~ccfg.synthesis.synthesize.synthesize_many`).

Parameterisation
----------------
* Pose: the palm rotation ``R`` (kept as a matrix, re-based after every step: ``R <- R exp(w)``
  with the Adam step ``w`` an axis-angle residual in the palm frame) and the position ``c`` of a
  *pivot*: the weighted centroid of the required links' points in the pre-grasp, palm frame, so
  ``T = c - R pivot``. Rotating about the contact region instead of the palm origin (fingertips are
  0.19 m away) decouples rotation from translation. ``R`` starts at the candidate rotation ``R0``
  (the rotation prior's or the geometric heuristic's pick), ``c`` at the object's weighted contact
  centroid backed off along the approach axis by the object's extent there (within a 3 cm tube)
  plus a 1 cm gap between it and the palm.
* Joints: the 18 free joints as fractions ``u`` of their ranges (``free_lower/free_upper``),
  ``q = expand_free(lo + (hi - lo) u)`` (each J0 follows its J1 at the tendon band's centre);
  projected onto ``[0, 1]`` after every step, so the joints never leave their limits and the
  coupling bands, and the final clamp/projection changes nothing.
* Gradients are written out, not traced: the energy's analytic ``dE/dx`` for the hand points
  (:class:`~ccfg.synthesis.losses.GraspEnergy`), the kinematics' analytic backward for
  ``dE/dq, dE/dR, dE/dT``, then by hand to ``(c, w, u)``. Stage 1 keeps the fingers fixed: the hand
  points are computed once in the palm frame and only moved rigidly (no FK in the loop).

Stages, steps and rates (Adam, betas 0.9/0.99; Adam moves a parameter by about its rate per step;
cosine decay to 10 % over each stage)

===========================  ==========================  ==========================================
                             paper                       here (:class:`OptimizerConfig` defaults)
===========================  ==========================  ==========================================
stage 1: pose only           100 steps, lr 1e-3          60 steps; translation 6 mm, rotation 0.06 rad
stage 2: joints + pose       200 steps, lr 1e-3 joints,  150 steps; joints 0.03 of their range
                             1e-4 translation/rotation   (~0.05 rad), translation 1.5 mm,
                                                         rotation 0.015 rad
===========================  ==========================  ==========================================

The paper's rates cannot close a hand in these units: 1e-3 rad per step moves a joint 0.2 rad in
200 steps, 1e-4 m per step the palm 2 cm. Fewer steps than the paper's held the quality on the
catalog at 30 % less time: success of the best of 8 on 204 generated objects (4 of each of the 51
categories, ground-truth codes, no rotation prior): 100 + 200 steps 91.7 %, 60 + 150 steps 90.7 %
(every required link within 1 cm: 92.2 %; 98.7 % of all required links), 50 + 100 steps 84 % (51
objects).

Speed (2 shared CPU cores, one torch thread, float32; ``ccfg bench grasp --rotation-prior none``:
whole :func:`~ccfg.synthesis.synthesize.synthesize` calls on 10 bench objects x 5 runs, the object
model prebuilt): one grasp p50 0.25 s (p90 0.26), a batch of 8 p50 0.39 s (p90 0.49); the
optimiser alone 0.23 s / 0.36 s (paper's 100 + 200 steps: 0.35 s / 0.48 s). Building the object model
costs another ~0.02 s of sampling plus 0.03-0.12 s for the nearest-sample grid (cached on the
:class:`~ccfg.synthesis.object_model.ObjectModel`). A stage-2 step at batch 1 / 8: kinematics
forward 0.23 / 0.35 ms, energy with gradient 0.3-0.47 / 0.6-0.76 ms (look-up 55 / 130 us,
penetration 85 / 110, self-collision 35 / 120, attraction 50 / 55, repulsion 20 / 25, plane 20 / 40),
kinematics backward 0.28 / 0.45 ms, chain rule and Adam 0.25 / 0.3 ms; a stage-1 step skips the
kinematics (0.45 / 0.75 ms). A ``[B, H, N]`` distance matrix (the obvious nearest neighbour) alone cost
0.5 / 3.4 ms for 340 hand points against just 512 object points, hence the grid.

Loss weights (:class:`~ccfg.synthesis.losses.EnergyWeights`): attraction 1 (per link: thumb 1.0,
index 0.8, middle 0.5, ring 0.2, little 0.2, palm 0.5; ``d + d^2 / 1 mm``), repulsion 0.5 (1 cm
margin), penetration 5 (``p + p^2 / 3 mm``), self-collision 5, support plane 10; joint limits 10
(reported; the projection keeps them at 0).

Wrench-aware stage 2
--------------------
Stage 2 also minimises the wrench (force-closure) term and, for the precision types, the pinch term
(:mod:`ccfg.synthesis.losses`; :data:`PINCH_WEIGHTS`, given per row as :attr:`OptimRows.pinch`). Both
need the hand's outward surface normals and their gradient: each surface point of the links required
somewhere in the batch gets a *normal tip* one metre out along its link-frame normal, carried through
the same forward-kinematics pass (``normal = tip - point``; :meth:`HandLayout.with_normal_tips`). Like
a friction-cone QP re-solved every few iterations with its forces held (BODex), the terms and their
gradient w.r.t. the contact points and normals are evaluated every :attr:`OptimizerConfig.wrench_every`
(4) steps and held in between; the tips carry the held gradient to the joints and pose at every step.
The staged contact distance (:meth:`OptimizerConfig.offset_at`) keeps the hand
:attr:`~OptimizerConfig.contact_offset_m` off the surface at the start of stage 2, going linearly to
:attr:`~OptimizerConfig.contact_offset_final_m` at :attr:`~OptimizerConfig.contact_offset_until` of the
stage: the penetration term counts the surface that much further out and the attraction forgives it,
so the sparse optimiser points (12 per link) stay a little off the surface and the dense one between
them (the mesh measure's 256 points per link) does not reach into the mesh.

Cost (K = 8, generated hammer, pen and key, 5 interleaved repeats, ``reports/wrench/stage2_time.py``, 2
shared AMD EPYC cores): stage 2 p50 0.410 s without the terms, 0.494 s with the wrench term held
every 4 steps (0.473 s with the pinch term too; 0.561 s re-evaluated every step); the tips' larger
kinematics pass is most of it.

Candidates
----------
``K`` candidates run as one batch: the top-``K`` rotations, the first unjittered, the others with
their pre-grasp jittered (joints 4 % of range, rotation 0.06 rad, translation 5 mm; repeats of a
rotation 2.5x), all from one seeded ``torch.Generator``. :meth:`GraspOptimizer.evaluate` measures
the result exactly (64 points per link, every object sample, KD-trees): the contact criterion is
every required link within 1 cm of its region; success adds penetration <= 5 mm.

Over 500 lines because the two-stage optimiser's state, its per-object batching and its evaluation share
the same tensors; splitting them would pass that state across modules.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TypeAlias

import numpy as np
import torch
from torch import Tensor

from ccfg.models.rotation_prior.model import candidate_rotations
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.losses import (
    LINK_ATTRACTION_WEIGHTS,
    POINTS_PER_LINK,
    REPULSION_MARGIN_M,
    TERMS,
    EnergyWeights,
    GraspEnergy,
    HandLayout,
    Plane,
    joint_limits,
    signed_distance,
)
from ccfg.synthesis.object_model import REPEL_EXCLUSION_M, FieldStack, ObjectModel
from ccfg.synthesis.rotation import so3_exp

#: A required link counts as touching when it is this close (m) to its region.
CONTACT_TOL_M = 0.01
#: Deepest penetration (m) a grasp may have to count as a success.
PENETRATION_TOL_M = 0.005
#: A forbidden link counts as clear when at least this far (m) from its repulsion set.
CLEAR_TOL_M = 0.005
#: Gap (m) between the palm and the object's extent at the start.
BACKOFF_GAP_M = 0.01
#: Radius (m) of the tube around the approach line in which the object's extent is measured.
EXTENT_TUBE_M = 0.03
#: Slides (m) along the approach axis at which :meth:`GraspOptimizer.score_candidates` scores.
SLIDE_STEPS_M: tuple[float, ...] = (-0.06, -0.045, -0.03, -0.015, 0.0, 0.015, 0.03, 0.045, 0.06)
#: Back-off (m) of the approach pose along the palm normal.
APPROACH_OFFSET_M = 0.06


@dataclass(frozen=True)
class OptimizerConfig:
    """Steps, Adam rates (per step: Adam moves a parameter by about its rate) and jitter.

    Translation in metres, rotation residual in radians (axis-angle about the pivot), joints as the
    fraction ``u`` of each free joint's range.
    """

    steps1: int = 60
    steps2: int = 150
    lr_translation1: float = 0.006
    lr_rotation1: float = 0.06
    lr_joints2: float = 0.03
    lr_translation2: float = 0.0015
    lr_rotation2: float = 0.015
    final_lr_fraction: float = 0.1
    betas: tuple[float, float] = (0.9, 0.99)
    points_per_link: int = POINTS_PER_LINK
    weights: EnergyWeights = field(default_factory=EnergyWeights)
    margin: float = REPULSION_MARGIN_M
    jitter_joints: float = 0.04
    jitter_rotation: float = 0.06
    jitter_translation: float = 0.005
    contact_offset_m: float = 0.0
    contact_offset_until: float = 0.6
    contact_offset_final_m: float = 0.0
    wrench_every: int = 4

    def offset_at(self, i: int) -> float:
        """The staged contact distance (m) at stage-2 step ``i``: :attr:`contact_offset_m` at the first
        step, going linearly to :attr:`contact_offset_final_m` at :attr:`contact_offset_until` of the
        stage, that after (the final one keeps the sparse optimiser points a little off the surface, so
        the dense surface between them does not reach into the mesh)."""
        end = self.contact_offset_until * self.steps2
        if i >= end:
            return self.contact_offset_final_m
        return self.contact_offset_final_m + (self.contact_offset_m - self.contact_offset_final_m) * (1.0 - i / end)

    def with_steps(self, steps: int | tuple[int, int] | None) -> OptimizerConfig:
        """``steps``: ``(stage1, stage2)``, or a total split 1:2 like the paper's 100 + 200."""
        if steps is None:
            return self
        if isinstance(steps, int):
            s1 = max(1, round(steps / 3))
            return replace(self, steps1=s1, steps2=max(1, steps - s1))
        s1, s2 = steps
        return replace(self, steps1=int(s1), steps2=int(s2))


def _random_rotations(n: int, sigma: float, gen: torch.Generator) -> Tensor:
    return so3_exp(torch.randn(n, 3, generator=gen) * sigma)


# --------------------------------------------------------------------------------- Adam
class _Adam:
    """Adam on one ``[B, D]`` tensor with a per-column rate ``[D]`` (a few in-place ops per step)."""

    def __init__(self, x: Tensor, lr: Tensor, betas: tuple[float, float], eps: float = 1e-8) -> None:
        self.x, self.lr, self.betas, self.eps = x, lr, betas, eps
        self.m, self.v = torch.zeros_like(x), torch.zeros_like(x)
        self.t = 0

    def step(self, grad: Tensor, scale: float) -> None:
        b1, b2 = self.betas
        self.t += 1
        self.m.mul_(b1).add_(grad, alpha=1 - b1)
        self.v.mul_(b2).addcmul_(grad, grad, value=1 - b2)
        denom = (self.v / (1 - b2**self.t)).sqrt_().add_(self.eps)
        self.x.sub_(self.m / denom * (self.lr * (scale / (1 - b1**self.t))))


def _cosine(i: int, n: int, final: float) -> float:
    return final + (1.0 - final) * 0.5 * (1.0 + math.cos(math.pi * i / max(1, n)))


# ------------------------------------------------------------------------------ inputs
@dataclass(frozen=True)
class OptimRows:
    """The rows of one :meth:`GraspOptimizer.run`: one candidate each, in batch order.

    Attributes:
        q_start: ``[B, 22]`` pre-grasps.
        candidates: ``[B]`` rotation candidate (0..23) of each row.
        jitter: ``[B]`` rotation jitter scale (rad) of each row (default: the config's for all but
            each object's first row, which also keeps its joints and translation unjittered).
        obj: ``[B]`` each row's object (needed with several objects).
        across: ``[B, 3]`` a handle axis per row (zero rows: none) that the palm's finger direction
            is kept across, by :func:`across_grad` (wrap grasp types, :mod:`ccfg.synthesis.grasp_types`).
        pinch: ``[B, 16]`` pinch weights per row (zero rows: none) for the pinch term of the precision
            types (:func:`pinch_rows`, :class:`~ccfg.synthesis.losses.GraspEnergy`).
    """

    q_start: Tensor
    candidates: list[int]
    jitter: Tensor | None = None
    obj: Tensor | Sequence[int] | None = None
    across: Tensor | None = None
    pinch: Tensor | None = None


# ------------------------------------------------------------------------------ results
@dataclass
class OptimResult:
    """Final state of every candidate (normalised frame), in input order.

    Attributes:
        q: ``[B, 22]`` joints (inside the limits and the tendon bands exactly).
        rotation ``[B, 3, 3]``, translation ``[B, 3]``: palm pose.
        q_start, rotation_start, translation_start: the (jittered) pre-grasp each candidate started
            from, placed at its initial pose.
        terms: ``{name: [B]}`` final unweighted terms; ``energy [B]`` the weighted total.
        candidate: ``[B]`` index (0..23) of each candidate's rotation.
        timings: seconds for ``prepare``, ``stage1``, ``stage2``.
        history: ``[B]`` total energy after every step (with ``record``).
        obj: ``[B]`` each candidate's object (an index into the optimiser's objects).
    """

    q: Tensor
    rotation: Tensor
    translation: Tensor
    q_start: Tensor
    rotation_start: Tensor
    translation_start: Tensor
    terms: dict[str, Tensor]
    energy: Tensor
    candidate: list[int]
    timings: dict[str, float]
    history: list[Tensor] = field(default_factory=list)
    obj: Tensor | None = None


@dataclass
class Evaluation:
    """Exact measurements of the final grasps (all 64 surface points per link, all object samples).

    Attributes:
        link_distance: ``[B, 16]`` distance (m) of each link to its required region (``nan``: none).
        clear_distance: ``[B, 16]`` distance (m) of each link to its repulsion set (``nan``: empty).
        penetration: ``[B]`` deepest hand point or sphere inside the object (m).
        contact_ok: ``[B]`` every required link within :data:`CONTACT_TOL_M`.
        success: ``[B]`` contact_ok and penetration <= :data:`PENETRATION_TOL_M`.
        touch_satisfaction: ``[B]`` fraction of required links touching and forbidden links clear.
        surface_points, surface_normals: ``[B, 16, P, 3]`` the touch links' surface points and outward
            unit normals at the final pose, as ``hand.surface_points(..., with_normals=True)`` gives them
            (from the same link transforms as the measured points; the points may differ from those by
            float32 round-off), for the grasp-type assessment; ``None`` from :meth:`GraspOptimizer._measure`.
    """

    link_distance: np.ndarray
    clear_distance: np.ndarray
    penetration: np.ndarray
    contact_ok: np.ndarray
    success: np.ndarray
    touch_satisfaction: np.ndarray
    surface_points: np.ndarray | None = None
    surface_normals: np.ndarray | None = None


# ---------------------------------------------------------------------------- optimiser
#: A support plane as the optimiser takes it: ``(normal [3], offset)`` in the normalised frame.
PlaneInput: TypeAlias = tuple[np.ndarray, float]
#: Rows of each object in a batch: ``(object, row indices [B_o])``; ``None`` rows: all (one object).
_Groups: TypeAlias = list[tuple[int, Tensor | None]]


def _randn(n: int, d: int, gens: Sequence[torch.Generator], groups: _Groups) -> Tensor:
    """``[n, d]`` standard normal draws, the rows of object ``o`` from ``gens[o]`` (in row order), so a
    request's draws do not depend on what else is in the batch."""
    out = torch.empty(n, d)
    for o, rows in groups:
        if rows is None:
            return torch.randn(n, d, generator=gens[o])
        out[rows] = torch.randn(len(rows), d, generator=gens[o])
    return out


class GraspOptimizer:
    """Optimises K candidate grasps of one object, or the candidates of ``O`` objects in one batch
    (see the module docstring).

    With several objects every row carries an object index (``obj [B]``): the energy reads that
    object's field, masks, weights and support plane (:class:`~ccfg.synthesis.losses.GraspEnergy`),
    the start pose its contact centroid and extent, the random draws its own generator (one seed per
    object), and :meth:`evaluate` its samples; a row's result does not depend on the other rows. An
    object may be given more than once (several requests for one object; its buffers are shared).

    Args:
        hand: the hand model (float32).
        obj: the object (normalised frame), or a sequence of ``O`` objects.
        config: steps, rates, weights (one for the whole batch).
        plane: optional support plane ``(normal [3], offset)`` in the normalised frame (for every
            object), or one plane (or ``None``) per object.
    """

    def __init__(self, hand: ShadowHand, obj: ObjectModel | Sequence[ObjectModel],
                 config: OptimizerConfig | None = None,
                 plane: PlaneInput | Sequence[PlaneInput | None] | None = None) -> None:
        self.hand = hand
        self.objects: tuple[ObjectModel, ...] = (obj,) if isinstance(obj, ObjectModel) else tuple(obj)
        if not self.objects:
            raise ValueError("GraspOptimizer needs at least one object")
        self.obj = self.objects[0]  # the object, when there is one
        self.config = config or OptimizerConfig()
        self.layout = HandLayout.from_hand(hand, self.config.points_per_link)
        self.field = FieldStack.of([o.field(exclusion=REPEL_EXCLUSION_M) for o in self.objects])
        self.planes: list[Plane | None] = [
            None if pl is None else (torch.as_tensor(pl[0], dtype=torch.float32), float(pl[1]))
            for pl in _plane_list(plane, len(self.objects))]
        self.plane = self.planes[0] if len(self.objects) == 1 else None
        self.energy = GraspEnergy(self.field, self.layout, self.config.weights, self.config.margin, self.planes)
        link_w, target = [], []
        for o in self.objects:
            w = torch.tensor(LINK_ATTRACTION_WEIGHTS) * o.required.float()
            w = w / w.sum()
            link_w.append(w)
            target.append((w[:, None] * o.region_centroid).sum(0))  # weighted contact centroid
        self._link_w = torch.stack(link_w)  # [O, 16]
        self._target = torch.stack(target)  # [O, 3]
        self._palm_front = float(-hand.surface_points_local[-1, :, 1].min())
        self._ratio = torch.as_tensor(hand.coupling.ratio, dtype=hand.lower.dtype)

    @property
    def n_objects(self) -> int:
        return len(self.objects)

    # ------------------------------------------------------------------------ set-up
    def _obj_index(self, obj: Tensor | Sequence[int] | None, n: int) -> Tensor | None:
        """``obj`` as ``[n]`` int64 (``None``: one object, every row)."""
        if obj is None:
            if self.n_objects > 1:
                raise ValueError(f"an optimiser of {self.n_objects} objects needs each row's object index")
            return None
        t = torch.as_tensor(obj, dtype=torch.long)
        if t.shape != (n,) or (n and (int(t.min()) < 0 or int(t.max()) >= self.n_objects)):
            raise ValueError(f"object index {tuple(t.shape)} for {n} rows of {self.n_objects} objects")
        return t

    def _groups(self, obj: Tensor | None) -> _Groups:
        if obj is None:
            return [(0, None)]
        return [(o, rows) for o in range(self.n_objects) if len(rows := torch.nonzero(obj == o)[:, 0])]

    def _rows(self, t: Tensor, obj: Tensor | None) -> Tensor:
        """Per-object state ``t [O, ...]`` for each row (``[1, ...]`` for one object)."""
        return t[:1] if obj is None else t.index_select(0, obj)

    def _pivot(self, local: Tensor, obj: Tensor | None = None) -> Tensor:
        """``[B, 3]`` weighted centroid (palm frame) of the required links' points."""
        surf, _ = self.layout.split(local)
        return (self._rows(self._link_w, obj)[:, :, None] * surf.mean(2)).sum(1)

    def _extent_along(self, axis: Tensor, obj: Tensor | None = None) -> Tensor:
        """``[B]`` how far each row's object reaches from its contact centroid along each axis ``[B, 3]``,
        measured among the points within :data:`EXTENT_TUBE_M` of the line (all points if none)."""
        out = axis.new_empty(axis.shape[0])
        for o, rows in self._groups(obj):
            a = axis if rows is None else axis[rows]
            rel = self.objects[o].points - self._target[o]  # [N, 3]
            along = rel @ a.t()  # [N, B_o]
            lateral = (rel.square().sum(-1, keepdim=True) - along.square()).clamp_min(0).sqrt()
            in_tube = lateral < EXTENT_TUBE_M
            far = torch.where(in_tube, along, torch.full_like(along, -1.0)).amax(0)
            ext = torch.where(in_tube.any(0), far, along.amax(0))
            if rows is None:
                return ext
            out[rows] = ext
        return out

    def start(self, q_start: Tensor, candidates: list[int], gen: torch.Generator | Sequence[torch.Generator],
              jitter: Tensor, obj: Tensor | Sequence[int] | None = None) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Initial ``(R0 [B,3,3], c0 [B,3], pivot [B,3], local [B,H,3])`` for pre-grasps ``q_start``.

        ``R0`` is the candidate rotation (turned by a random rotation of ``jitter [B]`` rad scale);
        the pivot (centroid of the required links) is aligned with the object's contact centroid and
        the palm backed off along the approach axis to the object's extent there plus a gap.
        ``gen``: the generator, or one per object (``obj [B]``: each row's object).
        """
        cfg = self.config
        n = len(candidates)
        obj_t = self._obj_index(obj, n)
        groups = self._groups(obj_t)
        gens = [gen] * self.n_objects if isinstance(gen, torch.Generator) else list(gen)
        rot = torch.as_tensor(candidate_rotations(np.float32))[candidates]
        noise = _randn(n, 3, gens, groups) * jitter[:, None]
        rot = torch.bmm(rot, so3_exp(noise))
        with torch.no_grad():
            local = self.hand.points(q_start, self.layout.points_local, self.layout.link)
        pivot = self._pivot(local, obj_t)
        approach = rot[:, :, 1]
        backoff = self._extent_along(approach, obj_t) + BACKOFF_GAP_M + self._palm_front + pivot[:, 1]
        shift = _randn(n, 3, gens, groups) * cfg.jitter_translation * (jitter > 0)[:, None]
        centre = self._rows(self._target, obj_t) + approach * backoff[:, None] + shift
        return rot, centre, pivot, local

    def score_candidates(self, q_pre: Tensor, candidates: list[int] | None = None,
                         slide: tuple[float, ...] = SLIDE_STEPS_M, penetration_weight: float = 1.0,
                         obj: int = 0) -> Tensor:
        """Cheap geometric score ``[len(candidates)]`` (lower is better) of candidate rotations for
        object ``obj`` (an index into the optimiser's objects).

        Each candidate's pre-grasp ``q_pre [22]`` is placed rigidly at its start pose and slid in along
        the approach axis by each of ``slide`` (m); the score is the lowest weighted energy
        (attraction, repulsion, penetration, support plane) along that line. One batched no-grad
        energy evaluation of ``len(candidates) * len(slide)`` placements, no optimisation.
        """
        cands = list(range(24)) if candidates is None else list(candidates)
        n, m = len(cands), len(slide)
        q = q_pre.reshape(1, -1).expand(n, -1)
        one = self.n_objects == 1
        rows_obj = None if one else torch.full((n,), int(obj), dtype=torch.long)
        rot, centre, pivot, local = self.start(q, cands, torch.Generator().manual_seed(0), torch.zeros(n), rows_obj)
        steps = torch.tensor(slide, dtype=centre.dtype)
        centre = (centre[:, None, :] - rot[:, None, :, 1] * steps[None, :, None]).reshape(n * m, 3)
        rel = (local - pivot[:, None, :]).repeat_interleave(m, 0)
        world = torch.baddbmm(centre[:, None, :], rel, rot.repeat_interleave(m, 0).transpose(1, 2))
        rows = self.energy.rows(None if one else torch.full((n * m,), int(obj), dtype=torch.long))
        terms, _ = self.energy.evaluate(world, hand_terms=False, need_grad=False, rows=rows)
        terms["penetration"] = terms["penetration"] * penetration_weight
        return self.energy.total(terms).view(n, m).amin(1)

    # -------------------------------------------------------------------------- stages
    def _q(self, u: Tensor) -> Tensor:
        lo, hi = self.hand.free_lower, self.hand.free_upper
        return self.hand.expand_free(lo + (hi - lo) * u)

    def _free_grad(self, g22: Tensor, q: Tensor) -> Tensor:
        """``dE/du [B, 18]`` from ``dE/dq [B, 22]`` through :meth:`_q` (each follower J0 = ratio * J1,
        clamped to its limits)."""
        hand = self.hand
        g = g22[:, hand.free_joint_index]
        follower = hand._c_follower
        qf = q[:, follower]
        free = (qf > hand.lower[follower]) & (qf < hand.upper[follower])
        g = g.index_add(1, hand._c_driver_free, g22[:, follower] * self._ratio * free)
        return g * (hand.free_upper - hand.free_lower)

    @staticmethod
    def _rotation_grad(rot: Tensor, g_rot: Tensor) -> Tensor:
        """``dE/dw [B, 3]`` at ``w = 0`` of ``E(R exp(w))`` from ``dE/dR [B, 3, 3]``."""
        m = torch.bmm(rot.transpose(1, 2), g_rot)
        return torch.stack((m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]), -1)

    def run(self, rows: OptimRows, seed: int | Sequence[int] = 0, record: bool = False) -> OptimResult:
        """Optimise the candidates ``rows`` (pre-grasps, rotations 0..23 and per-row options).

        ``seed``: one per object (an int: the same for all); each object's rows draw their jitter
        from a generator of their own, in row order. ``record`` keeps the total energy after every
        step (``history``).
        """
        torch.set_num_threads(1)
        with torch.no_grad():
            return self._run(rows, seed, record)

    def _run(self, batch: OptimRows, seed: int | Sequence[int], record: bool) -> OptimResult:
        q_start, candidates, jitter = batch.q_start, batch.candidates, batch.jitter
        obj, across = batch.obj, batch.across
        cfg, hand, energy = self.config, self.hand, self.energy
        t0 = time.perf_counter()
        n = len(candidates)
        obj_t = self._obj_index(obj, n)
        groups = self._groups(obj_t)
        seeds = [int(seed)] * self.n_objects if isinstance(seed, int) else [int(s) for s in seed]
        if len(seeds) != self.n_objects:
            raise ValueError(f"{len(seeds)} seeds for {self.n_objects} objects")
        gens = [torch.Generator().manual_seed(s) for s in seeds]
        if jitter is None:
            jitter = torch.full((n,), cfg.jitter_rotation)
            for _, group in groups:
                jitter[0 if group is None else int(group[0])] = 0.0
        lo, hi = hand.free_lower, hand.free_upper
        u = (q_start[:, hand.free_joint_index] - lo) / (hi - lo)
        u = (u + _randn(n, u.shape[1], gens, groups) * cfg.jitter_joints * (jitter > 0)[:, None]).clamp(0, 1)
        q_start = self._q(u)
        rot, centre, pivot, local = self.start(q_start, candidates, gens, jitter, obj_t)
        rot_start, trans_start = rot.clone(), centre - torch.bmm(rot, pivot[:, :, None])[..., 0]
        rows = energy.with_pinch(energy.rows(obj_t), batch.pinch)  # each row's object state, gathered once
        history: list[Tensor] = []
        t1 = time.perf_counter()

        # stage 1: rigid (translation + rotation about the pivot), fingers fixed at the pre-grasp:
        # world = R (x - pivot) + c with the hand points x precomputed in the palm frame
        rel = local - pivot[:, None, :]
        x = torch.zeros(n, 6)  # [dc, dw]: Adam state lives here; R is re-based after every step
        lr = torch.tensor([cfg.lr_translation1] * 3 + [cfg.lr_rotation1] * 3)
        opt = _Adam(x, lr, cfg.betas)
        for i in range(cfg.steps1):
            world = torch.baddbmm(centre[:, None, :], rel, rot.transpose(1, 2))
            terms, g = energy.evaluate(world, hand_terms=False, rows=rows)
            g_rot = torch.bmm(g.transpose(1, 2), rel)
            if across is not None:
                g_rot = g_rot + across_grad(rot, across)
            grad = torch.cat((g.sum(1), self._rotation_grad(rot, g_rot)), 1)
            x.zero_()
            opt.step(grad, _cosine(i, cfg.steps1, cfg.final_lr_fraction))
            centre = centre + x[:, :3]
            rot = torch.bmm(rot, so3_exp(x[:, 3:]))
            if record:
                history.append(energy.total(terms))
        t2 = time.perf_counter()

        # stage 2: joints (fraction of each free joint's range) with pose refinement; the FK's
        # analytic backward gives dE/dq, dE/dR, dE/dT from the energy's dE/dx
        x = torch.cat((torch.zeros(n, 6), u), 1)
        lr = torch.tensor([cfg.lr_translation2] * 3 + [cfg.lr_rotation2] * 3 + [cfg.lr_joints2] * u.shape[1])
        opt = _Adam(x, lr, cfg.betas)
        layout = self.layout
        wrench_on = bool(cfg.weights.wrench or (cfg.weights.pinch and rows.pinch is not None))
        tip_links = rows.att_active.amax(0) > 0  # [16] links required in some row: only they push
        pts_n, link_n = layout.with_normal_tips(tip_links)
        tip_sel = layout._tip_index(tip_links)
        pts, link = (pts_n, link_n) if wrench_on else (layout.points_local, layout.link)
        n_s, n_h = layout.n_surface, layout.points_local.shape[0]
        held: tuple[dict[str, Tensor], Tensor, Tensor] | None = None
        for i in range(cfg.steps2):
            q = self._q(x[:, 6:])
            trans = centre - torch.bmm(rot, pivot[:, :, None])[..., 0]
            with torch.enable_grad():
                q_, r_, t_ = (v.detach().requires_grad_(True) for v in (q, rot, trans))
                world = hand.points(q_, pts, link, t_, r_)
                if wrench_on:
                    # the wrench terms' gradient w.r.t. the contact points and normals is re-evaluated
                    # every few steps and held in between; the normal tips carry it to the joints
                    w_pts = world.detach()[:, :n_h]  # the hand points; the tips after them
                    terms, g = energy.evaluate(w_pts, rows=rows, offset=cfg.offset_at(i))
                    if held is None or i % max(1, cfg.wrench_every) == 0:  # normals only when used
                        _, nrm = layout.normals_from(world.detach(), tip_links)
                        wt, g_x, g_n = energy.wrench_terms(w_pts[:, :n_s], nrm, rows)
                        assert g_x is not None and g_n is not None
                        g_n = g_n[:, tip_sel]
                        g_x[:, tip_sel] -= g_n  # d/d(tip - point): minus at the point
                        held = (wt, g_x, g_n)
                    terms.update(held[0])
                    g[:, :n_s] += held[1]
                    g = torch.cat((g, held[2]), 1)
                else:
                    terms, g = energy.evaluate(world.detach(), rows=rows, offset=cfg.offset_at(i))
                g_q, g_r, g_t = torch.autograd.grad(world, (q_, r_, t_), g)
            g_r = g_r - g_t[:, :, None] * pivot[:, None, :]  # T = c - R pivot
            if across is not None:
                g_r = g_r + across_grad(rot, across)
            grad = torch.cat((g_t, self._rotation_grad(rot, g_r), self._free_grad(g_q, q)), 1)
            x[:, :6].zero_()
            opt.step(grad, _cosine(i, cfg.steps2, cfg.final_lr_fraction))
            x[:, 6:].clamp_(0.0, 1.0)  # projected: the joints stay inside their limits
            centre = centre + x[:, :3]
            rot = torch.bmm(rot, so3_exp(x[:, 3:6]))
            if record:
                history.append(energy.total(terms))
        q = hand.project_coupling(hand.clamp(self._q(x[:, 6:])))
        trans = centre - torch.bmm(rot, pivot[:, :, None])[..., 0]
        w_pts, nrm = layout.normals_from(hand.points(q, pts_n, link_n, trans, rot), tip_links)
        terms, _ = energy.evaluate(w_pts, need_grad=False, rows=rows, normals=nrm)
        terms["joint_limits"] = joint_limits(q, hand.lower, hand.upper)
        total = energy.total(terms)
        t3 = time.perf_counter()
        return OptimResult(q, rot, trans, q_start, rot_start, trans_start,
                           {k: terms[k] for k in TERMS}, total, list(candidates),
                           {"prepare": t1 - t0, "stage1": t2 - t1, "stage2": t3 - t2}, history,
                           torch.zeros(n, dtype=torch.long) if obj_t is None else obj_t)

    # -------------------------------------------------------------------------- measure
    def evaluate(self, q: Tensor, rotation: Tensor, translation: Tensor,
                 obj: Tensor | Sequence[int] | None = None) -> Evaluation:
        """Exact contact, clearance and penetration figures of grasps (see :class:`Evaluation`), with the
        touch links' surface points and normals; ``obj [B]``: each row's object (needed with several objects)."""
        hand = self.hand
        with torch.no_grad():
            surf_t, pts_t, nrm_t = hand.surface_points_twice(q, translation, rotation)
            surf = surf_t.numpy().astype(np.float64)  # [B,16,P,3]
            spheres = hand.sphere_points(q, translation, rotation).numpy().astype(np.float64)
        b = surf.shape[0]
        obj_t = self._obj_index(obj, b)
        parts = [(rows, self._measure(self.objects[o], surf if rows is None else surf[rows.numpy()],
                                      spheres if rows is None else spheres[rows.numpy()]))
                 for o, rows in self._groups(obj_t)]
        normals = {"surface_points": pts_t.double().numpy(), "surface_normals": nrm_t.double().numpy()}
        if len(parts) == 1 and parts[0][0] is None:
            return replace(parts[0][1], **normals)
        out = Evaluation(np.full((b, 16), np.nan), np.full((b, 16), np.nan), np.zeros(b), np.zeros(b, bool),
                         np.zeros(b, bool), np.zeros(b), **normals)
        for rows, ev in parts:
            assert rows is not None
            r = rows.numpy()
            for name in ("link_distance", "clear_distance", "penetration", "contact_ok", "success",
                         "touch_satisfaction"):
                getattr(out, name)[r] = getattr(ev, name)
        return out

    def _measure(self, obj: ObjectModel, surf: np.ndarray, spheres: np.ndarray) -> Evaluation:
        """:meth:`evaluate` of hand surface points ``[B, 16, P, 3]`` and spheres ``[B, S, 3]`` on one object."""
        hand = self.hand
        b = surf.shape[0]
        attract, repel = obj.masks(REPEL_EXCLUSION_M)
        pts = obj.points.numpy().astype(np.float64)
        link_d = np.full((b, 16), np.nan)
        clear_d = np.full((b, 16), np.nan)
        for masks, out in ((attract.numpy(), link_d), (repel.numpy(), clear_d)):
            for link in range(16):
                if masks[link].any():
                    d, _ = obj.subset_tree(masks[link]).query(surf[:, link].reshape(-1, 3))
                    out[:, link] = d.reshape(b, -1).min(1)
        nrm = obj.normals.numpy().astype(np.float64)
        radius = np.concatenate((np.zeros(surf.shape[1] * surf.shape[2]), hand.sphere_radii.numpy()))
        allp = np.concatenate((surf.reshape(b, -1, 3), spheres), 1)
        _, idx = obj._tree.query(allp.reshape(-1, 3))
        idx = idx.reshape(b, -1)
        s = signed_distance(torch.as_tensor(allp), torch.as_tensor(pts[idx]), torch.as_tensor(nrm[idx]),
                            torch.as_tensor(radius)).numpy()
        depth = np.maximum(radius - s, 0.0).max(1)
        required = obj.required.numpy()
        forbidden = ~np.isnan(clear_d[0])
        touch = np.where(required, link_d <= CONTACT_TOL_M, False)
        clear = np.where(forbidden & ~required, clear_d >= CLEAR_TOL_M, False)
        n_checked = required.sum() + (forbidden & ~required).sum()
        contact_ok = touch.sum(1) == required.sum()
        sat = (touch.sum(1) + clear.sum(1)) / max(1, n_checked)
        return Evaluation(link_d, clear_d, depth, contact_ok, contact_ok & (depth <= PENETRATION_TOL_M), sat)


#: The finger direction is pushed away from a handle axis closer than this (65 deg: 5 deg inside the
#: criterion's 60, so the optimiser's last steps do not end on the edge).
ACROSS_TARGET_COS2 = math.cos(math.radians(65.0)) ** 2
#: Weight of the across-the-palm term ``w relu((a . z)^2 - cos^2 65 deg)``: at 45 deg it pulls like a
#: link 1 cm from its part.
ACROSS_WEIGHT = 1.0


def across_grad(rot: Tensor, axis: Tensor) -> Tensor:
    """``dE/dR [B, 3, 3]`` of ``E = w relu((a . R e_z)^2 - c)`` (:data:`ACROSS_WEIGHT`,
    :data:`ACROSS_TARGET_COS2`): zero for rows whose axis ``a [B, 3]`` is zero or already across."""
    dot = (axis * rot[:, :, 2]).sum(1)
    active = (dot * dot > ACROSS_TARGET_COS2).to(rot.dtype)
    g = torch.zeros_like(rot)
    g[:, :, 2] = (ACROSS_WEIGHT * 2.0 * active * dot)[:, None] * axis
    return g


#: Pinch weights (the minimum push of each link, :class:`~ccfg.synthesis.losses.GraspEnergy`'s pinch
#: term) of the precision grasp types: the thumb pad against the opposing finger(s) - a key's lateral
#: pinch (thumb pad against the index's middle segment), scissors (thumb against index and middle,
#: sharing one push), a pen's tripod (thumb, index and middle pads, equal pushes: balanced they lie
#: 120 deg apart round the shaft, where a flat pinch leaves a 180 deg gap). Only the links the touch
#: codes require count (:func:`~ccfg.synthesis.losses.pinch_mask`).
PINCH_WEIGHTS: dict[str, dict[str, float]] = {
    "key": {"thumb.distal": 1.0, "index.middle": 1.0},
    "scissors": {"thumb.distal": 1.0, "index.distal": 0.5, "middle.distal": 0.5},
    "pen": {"thumb.distal": 1.0, "index.distal": 1.0, "middle.distal": 1.0},
}


def pinch_weights(grasp_type: str) -> Tensor:
    """``[16]`` the pinch weights of ``grasp_type`` in bit order (zero for the other types)."""
    from ccfg.kg import touch_code as tc

    out = torch.zeros(16)
    for part, weight in PINCH_WEIGHTS.get(grasp_type, {}).items():
        out[tc.HAND_PARTS.index(part)] = weight
    return out


def pinch_rows(grasp_types: Sequence[str]) -> Tensor | None:
    """``[B, 16]`` the pinch weights of each row's grasp type (:data:`PINCH_WEIGHTS`), or ``None`` when no
    row is of a precision type (:attr:`OptimRows.pinch`)."""
    if not any(t in PINCH_WEIGHTS for t in grasp_types):
        return None
    return torch.stack([pinch_weights(t) for t in grasp_types])


def _plane_list(plane: PlaneInput | Sequence[PlaneInput | None] | None, n_obj: int) -> list[PlaneInput | None]:
    """One plane (or ``None``) per object from :class:`GraspOptimizer`'s ``plane`` argument."""
    if plane is None:
        return [None] * n_obj
    if isinstance(plane, tuple) and len(plane) == 2 and not isinstance(plane[0], tuple | type(None)):
        normal, offset = plane
        return [(np.asarray(normal), float(offset))] * n_obj
    planes = [pl for pl in plane if pl is None or isinstance(pl, tuple)]
    if len(planes) != n_obj:
        raise ValueError(f"{len(planes)} support planes for {n_obj} objects")
    return planes
