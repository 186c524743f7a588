"""Grasp energy terms, batched over ``B`` candidates, in the normalised object frame (metres, radians).

Two implementations of the same terms:

* the *reference* functions (:func:`attraction`, :func:`repulsion`, :func:`penetration`,
  :func:`self_collision`, :func:`joint_limits`, :func:`support_plane`): plain autograd, one term each,
  each returning ``[B]`` (unweighted); readable and used by the tests;
* :class:`GraspEnergy`, the optimiser's fast path: every term and the analytic gradient of the
  weighted total with respect to the hand points in one no-grad pass (~70 small tensor ops, no
  autograd graph), sharing one nearest-sample look-up among attraction, repulsion and penetration;
  its rows may belong to different objects (each row reads its own object's field, masks, weights
  and support plane; see :meth:`GraspEnergy.rows`). The tests check it against the reference
  functions, values and gradients, one object and several.

Nearest samples come from the object's :class:`~ccfg.synthesis.object_model.NearestField` (a grid
of precomputed nearest-sample indices, one channel per distinct sample subset), so a look-up costs
O(1) per query point instead of a ``[B, H, N]`` distance matrix (which cost 0.5 ms at batch 1 and
3.5 ms at batch 8 for 340 hand points and only 512 object points here); the distance to the sample
found is then computed exactly and differentiably (the index itself carries no gradient).

Terms (distances in metres; "hand points" = :class:`HandLayout`: ``P`` surface samples per touch
link, plus the self-collision spheres):

* **attraction** ``sum_l w_l f(d_l)``, ``f(d) = d + d^2 / s`` (``s`` = ``attraction_scale``, 1 mm),
  over the links ``l`` with a required region (some object point carries bit ``l``); ``d_l`` is the
  min over the link's points of ``relu(|x - q| - a)``, ``q`` the nearest region sample and ``a`` the
  sampling spacing (a point that sits between samples counts as touching). The quadratic part makes
  the farthest links dominate, which is what "every required link within 1 cm" needs (with a
  linear ``f`` the links already touching held the hand where one link stayed 2-4 cm away). ``w_l``
  by finger after the lineage (thumb 10, index 8, middle 5, ring 2, little 2; palm 5), divided by 10
  (:data:`LINK_ATTRACTION_WEIGHTS`).
* **repulsion** ``sum relu(margin - |x - q|)`` over the links' points, ``q`` the nearest sample of
  the link's *repulsion set*: the points without the link's bit that lie more than 1 cm from the
  link's own required region (:meth:`ObjectModel.masks`; the whole object for a link required
  nowhere). The 1 cm exclusion band lets a link required on part A sit at the seam with part B; the
  margin is 1 cm (:data:`REPULSION_MARGIN_M`).
* **penetration** ``sum g(depth)``, ``g(p) = p + p^2 / s_p`` (``penetration_scale``, 3 mm), by the
  oriented nearest-sample inside test: a surface point at ``x`` with nearest sample ``q`` (outward
  normal ``n``) is ``depth = relu(-(x - q).n)`` inside; a sphere of radius ``r`` at ``c`` has
  ``depth = relu(r - sign((c - q).n) |c - q|)``. Only outward normals are needed, so open scans work
  too; a wall thinner than about a grid cell can give the wrong sign.
* **self_collision** ``sum relu(r_i + r_j - |c_i - c_j|)`` over the hand's sphere pairs
  (``ShadowHand.self_collision_pairs``).
* **joint_limits** ``sum relu(q - upper) + relu(lower - q)`` (rad).
* **support_plane** ``sum relu(r - (n.x - offset))`` over the hand points (spheres of radius ``r``,
  surface points ``r = 0``): nothing below the plane ``n.x = offset`` the object rests on.
* **wrench** (stage 2 only, needs the hand's surface normals): a force-closure residual in the spirit
  of DexGraspNet's ``E_fc = ||G n||^2`` (``grasp_generation/utils/energy.py``: the grasp matrix of the
  contact points times their normals, i.e. the net wrench of equal unit pushes), with friction slack.
  Contact candidates are the required links, each at its point nearest its region (the attraction's
  point); each pushes the object with a unit force (shared by the finger's required segments, see
  :func:`contact_weights`) along the *hand's* outward surface normal there ``n_l`` - where the link
  touches, the object's inward normal, and unlike the object's nearest-sample normal (piecewise
  constant) it turns with the joints, so the term has a gradient. With ``F = sum w_l n_l``,
  ``T = sum w_l (x_l - c) x n_l / rho`` (``c`` the samples' centroid, ``rho`` the object's radius),
  ``S = sum w_l``, ``S_t = sum w_l |x_l - c| / rho``:
  ``E = (relu(|F| - mu S)^2 + relu(|T| - mu S_t)^2) / S^2`` with a conservative ``mu`` =
  :data:`WRENCH_MU` (0.3; the holding measure uses 0.5, the simulators 1.0): zero when friction of
  ``mu`` can take up what the equal pushes leave unbalanced, and at most about 2 (every push one way).
  Why not a QP over linearised friction cones re-solved every few steps (BODex's ``DFCEnergy`` /
  grasp-matrix QP, the NumPy version in DexGraspBench): with the forces held, its gradient reaches the
  hand only through the contact points' lever arms, because the cone directions (object normals) are
  piecewise constant in the nearest-sample field; the pushes' directions, which decide whether the
  fingers oppose, would get no gradient at all. The closed form costs a few tensor ops per step.
* **pinch** (precision types; rows given pinch weights ``p_l`` on the thumb and its opposing links,
  :data:`~ccfg.synthesis.optimizer.PINCH_WEIGHTS`): ``relu(|sum p_l n_l| - mu_p sum p_l)^2 / (sum p_l)^2``
  (``mu_p`` = :data:`PINCH_MU`, 0.1) over the required pinch links - the thumb and the opposing
  finger(s) each pushing with at least its minimum force ``p_l`` (BODex's minimum per-finger
  pressure) must balance among themselves nearly without friction: thumb against index for a key,
  thumb against index and middle for scissors, the three tripod pads 120 deg apart for a pen. Zero
  for rows without it or whose thumb is not required.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Literal, TypeAlias, overload

import torch
from torch import Tensor

from ccfg.kg import touch_code as tc
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.object_model import FieldStack, GridRows, NearestField

#: Attraction weight of each finger (lineage: thumb 10, index 8, middle 5, ring 2, little 2) and of
#: the palm, divided by 10.
FINGER_ATTRACTION: dict[str, float] = {"thumb": 1.0, "index": 0.8, "middle": 0.5, "ring": 0.2, "little": 0.2,
                                       "palm": 0.5}
#: ``[16]`` attraction weight per touch link (bit order).
LINK_ATTRACTION_WEIGHTS: tuple[float, ...] = tuple(FINGER_ATTRACTION[p.split(".")[0]] for p in tc.HAND_PARTS)
#: Repulsion margin (m): links stay this far from their repulsion set.
REPULSION_MARGIN_M = 0.01
#: Surface points per touch link used by the distance terms (a farthest-point prefix of the 64;
#: the palm gets a grid on its front face instead, see :meth:`HandLayout.from_hand`).
POINTS_PER_LINK = 12
#: The energy terms in report order.
TERMS: tuple[str, ...] = ("attraction", "repulsion", "penetration", "self_collision", "joint_limits", "support_plane",
                          "wrench", "pinch")
#: Friction coefficient of the wrench and pinch terms: conservative, below the holding measure's 0.5
#: (:data:`~ccfg.synthesis.grasp_quality.MU`) and the simulators' 1.0.
WRENCH_MU = 0.3
#: Friction slack of the pinch term: the minimum pushes of the thumb and its opposing finger(s) must
#: balance among themselves nearly without friction (the friction is kept for the load); with 0.3 a
#: flat pinch's three equal pushes (thumb against index and middle side by side) would pass.
PINCH_MU = 0.1
_EPS = 1e-12


@dataclass(frozen=True)
class EnergyWeights:
    """Weights of the terms in the total energy, the scales of the two quadratic terms (m), and the
    wrench term's friction slack ``wrench_mu`` (:data:`WRENCH_MU`)."""

    attraction: float = 1.0
    repulsion: float = 0.5
    penetration: float = 5.0
    self_collision: float = 5.0
    joint_limits: float = 10.0
    support_plane: float = 10.0
    #: 1.0, chosen on training objects (``reports/wrench/weights.json``): best grasp held in MuJoCo
    #: 19 / 36 (2 per category of 18, run4) and 30 / 54 (3 per category, run5) against 16 / 36 and 26 / 54
    #: with 0 (penetration on the mesh <= 1 mm for 46 % of them against 50 %; a 1 mm clearance gets 87 % but
    #: holds 24 / 54);
    #: 10 was no better (19 / 36), 0.05-0.2 gained less (run1).
    wrench: float = 1.0
    #: 0: the pinch term added nothing held on the training objects (wrench 1 + pinch 1: 7 / 18 as
    #: wrench 1 alone, run2; + pinch 5 with 1 mm clearance: 8 / 18 as without, run3).
    pinch: float = 0.0
    wrench_mu: float = WRENCH_MU
    attraction_scale: float = 0.001
    penetration_scale: float = 0.003

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _quad(d: Tensor, scale: float) -> Tensor:
    return d + d.square() / scale if scale else d


# ------------------------------------------------------------------- reference terms (autograd)
def sample_distance(x: Tensor, q: Tensor, allowance: float = 0.0) -> Tensor:
    """``relu(|x - q| - allowance)``, ``[...]``: distance to a sample, forgiving ``allowance``."""
    return torch.relu(torch.sqrt((x - q).square().sum(-1) + _EPS) - allowance)


def signed_distance(x: Tensor, q: Tensor, n: Tensor, radius: Tensor | None = None) -> Tensor:
    """Signed distance (outside positive) of ``x`` to the oriented sample ``q, n``, ``[...]``.

    Where ``radius`` is 0 (or ``None``): point-to-plane ``(x - q).n``; where positive (sphere
    centres): ``sign((x - q).n) * |x - q|``.
    """
    diff = x - q
    dn = (diff * n).sum(-1)
    if radius is None:
        return dn
    euclid = torch.sqrt(diff.square().sum(-1) + _EPS)
    return torch.where(radius > 0, torch.copysign(euclid, dn), dn)


def attraction(field: NearestField, link_points: Tensor, weights: Tensor | None = None,
               scale: float = EnergyWeights.attraction_scale) -> tuple[Tensor, Tensor]:
    """``(energy [B], distance [B, 16])`` of the links' points ``[B, 16, P, 3]`` to their regions.

    ``distance`` is set for the links with a required region (``field.attract_channel >= 0``), 0
    elsewhere; ``weights [16]`` default to :data:`LINK_ATTRACTION_WEIGHTS`.
    """
    ch = field.attract_channel
    active = ch >= 0
    idx = field.nearest(link_points, ch.clamp_min(0)[:, None])
    d = sample_distance(link_points, field.points[idx], field.spacing).amin(-1)
    d = torch.where(active, d, torch.zeros_like(d))
    w = link_points.new_tensor(LINK_ATTRACTION_WEIGHTS) if weights is None else weights
    return (_quad(d, scale) * w).sum(-1), d


def repulsion(field: NearestField, link_points: Tensor, margin: float = REPULSION_MARGIN_M) -> Tensor:
    """``[B]``: sum over the links' points ``[B, 16, P, 3]`` of ``relu(margin - d)`` to their repulsion sets."""
    ch = field.repel_channel
    idx = field.nearest(link_points, ch.clamp_min(0)[:, None])
    d = sample_distance(link_points, field.points[idx])
    return (torch.relu(margin - d) * (ch >= 0)[:, None]).sum((-1, -2))


def penetration(field: NearestField, points: Tensor, radius: Tensor | None = None,
                scale: float = EnergyWeights.penetration_scale) -> tuple[Tensor, Tensor]:
    """``(energy [B], depth [B, M])`` of hand points ``[B, M, 3]`` (sphere radii ``[M]``, 0 for surface
    points) inside the object, by the oriented nearest-sample test."""
    idx = field.nearest(points, 0)
    s = signed_distance(points, field.points[idx], field.normals[idx], radius)
    depth = torch.relu(-s if radius is None else radius - s)
    return _quad(depth, scale).sum(-1), depth


def self_collision(centres: Tensor, radii: Tensor, pairs: Tensor) -> Tensor:
    """``[B]``: overlap of the sphere pairs ``pairs [K, 2]`` (centres ``[B, S, 3]``, radii ``[S]``)."""
    a, b = pairs[:, 0], pairs[:, 1]
    d = torch.sqrt((centres[:, a] - centres[:, b]).square().sum(-1) + _EPS)
    return torch.relu(radii[a] + radii[b] - d).sum(-1)


def joint_limits(q: Tensor, lower: Tensor, upper: Tensor) -> Tensor:
    """``[B]``: how far (rad, summed) the joints ``q [B, J]`` lie outside ``[lower, upper]``."""
    return (torch.relu(q - upper) + torch.relu(lower - q)).sum(-1)


def support_plane(points: Tensor, normal: Tensor, offset: float, radius: Tensor | None = None) -> Tensor:
    """``[B]``: how far hand points ``[B, M, 3]`` (spheres of ``radius [M]``) reach below ``n.x = offset``."""
    height = (points * normal).sum(-1) - offset
    return torch.relu((0.0 if radius is None else radius) - height).sum(-1)


#: Finger of each touch link (bit order): "thumb", ..., "little", "palm".
LINK_FINGER: tuple[str, ...] = tuple(p.split(".")[0] for p in tc.HAND_PARTS)
_FINGER_ID = {f: i for i, f in enumerate(dict.fromkeys(LINK_FINGER))}
#: ``[16, 6]`` one-hot finger (5 fingers and the palm) of each touch link.
_LINK_FINGER_ONEHOT = torch.nn.functional.one_hot(torch.tensor([_FINGER_ID[f] for f in LINK_FINGER]), 6)


def contact_weights(active: Tensor) -> Tensor:
    """``[B, 16]`` push of each required link (``active [B, 16]``, 1/0) in the wrench term: every finger
    with a required link pushes with one unit in all, shared equally by its required segments (a
    finger's torque is shared by the segments that touch), the palm with one unit."""
    onehot = _LINK_FINGER_ONEHOT.to(active.dtype)  # [16, 6]
    per_finger = active @ onehot  # [B, 6] required segments per finger
    share = (per_finger.clamp_min(1.0).reciprocal() @ onehot.t())  # [B, 16]
    return active * share


def contact_pick(field: NearestField, link_points: Tensor) -> Tensor:
    """``[B, 16]`` index (0..P-1) of each link's point nearest its required region (its contact
    candidate in the wrench terms; 0 for links required nowhere)."""
    ch = field.attract_channel
    idx = field.nearest(link_points, ch.clamp_min(0)[:, None])
    return torch.sqrt((link_points - field.points[idx]).square().sum(-1) + _EPS).argmin(-1)


def _gather_links(t: Tensor, pick: Tensor) -> Tensor:
    """``[B, 16, 3]`` the rows ``pick [B, 16]`` of ``t [B, 16, P, 3]``."""
    return t.gather(2, pick[..., None, None].expand(-1, -1, 1, 3)).squeeze(2)


def wrench(link_points: Tensor, link_normals: Tensor, pick: Tensor, weights: Tensor, com: Tensor, rho: Tensor,
           mu: float = WRENCH_MU) -> Tensor:
    """``[B]``: the wrench term (module docstring) of pushes ``weights [B, 16]`` at the points ``pick
    [B, 16]`` of the links' points ``[B, 16, P, 3]`` along their outward unit normals ``[B, 16, P, 3]``,
    torques about ``com [B, 3]`` over ``rho [B]`` (m)."""
    x, n = _gather_links(link_points, pick), _gather_links(link_normals, pick)
    r = x - com[:, None, :]
    rho_ = rho[:, None]
    force = (weights[..., None] * n).sum(1)
    torque = (weights[..., None] * torch.cross(r, n, dim=-1)).sum(1) / rho_
    s = weights.sum(-1)
    s_t = (weights * torch.sqrt(r.square().sum(-1) + _EPS)).sum(-1) / rho_[:, 0]
    fn = torch.sqrt(force.square().sum(-1) + _EPS)
    tn = torch.sqrt(torque.square().sum(-1) + _EPS)
    e = torch.relu(fn - mu * s).square() + torch.relu(tn - mu * s_t).square()
    return torch.where(s > 0, e / s.clamp_min(_EPS).square(), torch.zeros_like(e))


def pinch(link_normals: Tensor, pick: Tensor, weights: Tensor, mu: float = PINCH_MU) -> Tensor:
    """``[B]``: the pinch term (module docstring) of minimum pushes ``weights [B, 16]`` (already masked to
    the required pinch links) along the links' outward unit normals ``[B, 16, P, 3]`` at ``pick [B, 16]``."""
    n = _gather_links(link_normals, pick)
    force = (weights[..., None] * n).sum(1)
    s = weights.sum(-1)
    fn = torch.sqrt(force.square().sum(-1) + _EPS)
    e = torch.relu(fn - mu * s).square()
    return torch.where(s > 0, e / s.clamp_min(_EPS).square(), torch.zeros_like(e))


def pinch_mask(pinch_weights: Tensor, active: Tensor) -> Tensor:
    """``[B, 16]`` the pinch weights ``[B, 16]`` on the required links (``active``) of rows whose thumb is
    required among them and that keep at least two pinch links; zero elsewhere."""
    p = pinch_weights * active
    thumb = torch.tensor([f == "thumb" for f in LINK_FINGER])
    ok = (p[:, thumb].sum(-1) > 0) & ((p > 0).sum(-1) >= 2)
    return p * ok[:, None].to(p.dtype)


# ---------------------------------------------------------------------------- hand layout
def palm_front_grid(hand: ShadowHand, n: int, inset: float = 0.005) -> Tensor:
    """``[n, 3]`` points on a regular grid over the palm's front face (palm frame, normal -y)."""
    pts, nrm = hand.surface_points_local[-1], hand.surface_normals_local[-1]
    front = pts[nrm[:, 1] < -0.9]
    lo, hi = front.min(0).values, front.max(0).values
    nx = max(1, int(round((n * float(hi[0] - lo[0]) / float(hi[2] - lo[2])) ** 0.5)))
    nz = -(-n // nx)
    xs = torch.linspace(float(lo[0]) + inset, float(hi[0]) - inset, nx)
    zs = torch.linspace(float(lo[2]) + inset, float(hi[2]) - inset, nz)
    grid = torch.stack(torch.meshgrid(xs, zs, indexing="ij"), -1).reshape(-1, 2)[:n]
    if len(grid) < n:
        grid = torch.cat((grid, grid[: n - len(grid)]))
    y = torch.full((n, 1), float(front[:, 1].mean()))
    return torch.cat((grid[:, :1], y, grid[:, 1:]), 1).to(pts.dtype)


_PAIRS_CACHE: weakref.WeakKeyDictionary[ShadowHand, Tensor] = weakref.WeakKeyDictionary()
#: Self-collision pairs are kept if they come this close (m) in :data:`PAIR_SAMPLES` random poses.
PAIR_MARGIN_M, PAIR_SAMPLES = 0.02, 1024


def reachable_pairs(hand: ShadowHand) -> Tensor:
    """The self-collision sphere pairs that can come near each other: ``hand.self_collision_pairs``
    whose spheres get within :data:`PAIR_MARGIN_M` of touching in some of :data:`PAIR_SAMPLES`
    seeded random joint configurations (1046 of 2368; the others are kept apart by the kinematics).
    Cached per hand."""
    if hand not in _PAIRS_CACHE:
        pairs = hand.self_collision_pairs
        with torch.no_grad():
            q = hand.random_q(PAIR_SAMPLES, generator=torch.Generator().manual_seed(0))
            c = hand.sphere_points(q)
            gap = (c[:, pairs[:, 0]] - c[:, pairs[:, 1]]).norm(dim=-1) - hand.sphere_radii[pairs].sum(-1)
        _PAIRS_CACHE[hand] = pairs[gap.amin(0) < PAIR_MARGIN_M]
    return _PAIRS_CACHE[hand]


@dataclass(eq=False)
class HandLayout:
    """The hand points the energy uses: ``P`` surface points per touch link, then the spheres.

    Attributes:
        points_local: ``[H, 3]`` link-frame coordinates (``H = 16 P + S``).
        link: ``[H]`` index into ``hand.link_names`` of the link carrying each point.
        radius: ``[H]`` 0 for surface points, the sphere radius for sphere centres.
        n_per_link: ``P``; the first ``16 P`` rows are the surface points, link-major in bit order.
        pairs: ``[K, 2]`` self-collision sphere pairs, indices into the sphere block.
        normals_local: ``[16 P, 3]`` outward unit normals (link frames) of the surface points, for the
            wrench terms (``None``: not known; the terms are then not computed).
    """

    points_local: Tensor
    link: Tensor
    radius: Tensor
    n_per_link: int
    pairs: Tensor
    normals_local: Tensor | None = None

    @classmethod
    def from_hand(cls, hand: ShadowHand, n_per_link: int = POINTS_PER_LINK) -> HandLayout:
        """Finger links: the first ``P`` of their 64 farthest-point surface samples. Palm: a regular
        grid of ``P`` points on its front face (the face that touches; farthest-point samples of the
        whole box are mostly edges and corners), inset 5 mm from its edges."""
        surf = hand.surface_points_local[:, :n_per_link].clone()
        surf[-1] = palm_front_grid(hand, n_per_link)
        nrm = hand.surface_normals_local[:, :n_per_link].clone()
        nrm[-1] = nrm.new_tensor([0.0, -1.0, 0.0])  # the palm's front face
        n_links = surf.shape[0]
        points = torch.cat((surf.reshape(-1, 3), hand.sphere_centres_local))
        link = torch.cat((hand.touch_link_index.repeat_interleave(n_per_link), hand.sphere_link))
        radius = torch.cat((surf.new_zeros(n_links * n_per_link), hand.sphere_radii))
        return cls(points, link, radius, n_per_link, reachable_pairs(hand), nrm.reshape(-1, 3))

    @property
    def n_surface(self) -> int:
        return 16 * self.n_per_link

    def _tip_index(self, links: Tensor | None) -> Tensor:
        """``[T]`` the surface points (layout order) that get a normal tip: those of ``links [16]`` (bool;
        ``None``: every link)."""
        n_s = self.n_surface
        if links is None:
            return torch.arange(n_s)
        return torch.nonzero(torch.as_tensor(links, dtype=torch.bool).repeat_interleave(self.n_per_link))[:, 0]

    def with_normal_tips(self, links: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """``(points_local [H + T, 3], link [H + T])``: the layout's points followed by a *tip* one metre
        out along the outward normal of each surface point of ``links [16]`` (bool; ``None``: all, ``T =
        16 P``), on the same link. Forward kinematics of these gives the world normals as ``tip - point``
        exactly (the transform is rigid), with their gradient through the same kinematics pass
        (:meth:`normals_from`, :meth:`tip_grad`); tips only on the links the wrench terms can use (the
        required ones) keep that pass small."""
        if self.normals_local is None:
            raise ValueError("this HandLayout has no surface normals")
        sel = self._tip_index(links)
        tips = self.points_local[sel] + self.normals_local[sel]
        return torch.cat((self.points_local, tips)), torch.cat((self.link, self.link[sel]))

    def normals_from(self, world_tips: Tensor, links: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """``(world [B, H, 3], normals [B, 16 P, 3])`` from the world positions of :meth:`with_normal_tips`
        (zero normals on the links without tips)."""
        h = self.points_local.shape[0]
        sel = self._tip_index(links)
        world = world_tips[:, :h]
        if links is None:
            return world, world_tips[:, h:] - world[:, : self.n_surface]
        normals = world.new_zeros(world.shape[0], self.n_surface, 3)
        normals[:, sel] = world_tips[:, h:] - world[:, sel]
        return world, normals

    def tip_grad(self, grad: Tensor, links: Tensor | None = None) -> Tensor:
        """``[B, H + T, 3]``: the gradient w.r.t. the points of :meth:`with_normal_tips` of an energy
        whose gradient :meth:`GraspEnergy.evaluate` gave w.r.t. ``(world, normals)`` (``[B, H + 16 P, 3]``)."""
        h = self.points_local.shape[0]
        sel = self._tip_index(links)
        g_n = grad[:, h:][:, sel]
        out = torch.cat((grad[:, :h], g_n), 1)
        out[:, sel] -= g_n
        return out

    def split(self, world: Tensor) -> tuple[Tensor, Tensor]:
        """``(link points [B, 16, P, 3], sphere centres [B, S, 3])`` of world points ``[B, H, 3]``."""
        surf = world[:, : self.n_surface].reshape(world.shape[0], 16, self.n_per_link, 3)
        return surf, world[:, self.n_surface :]


# ---------------------------------------------------------------------------- fused energy
#: A support plane ``(normal [3], offset)``: the points ``x`` with ``normal . x >= offset`` are above it.
Plane: TypeAlias = tuple[Tensor, float]


@dataclass(frozen=True)
class EnergyRows:
    """The per-object state of a :class:`GraspEnergy` gathered for one batch layout: row ``b`` holds
    the state of its object. Made once per layout (:meth:`GraspEnergy.rows`), reused at every step;
    a leading size of 1 broadcasts over any batch (every row object 0).

    Attributes:
        grid: each row's grid (:class:`~ccfg.synthesis.object_model.GridRows`).
        att_off, rep_off: ``[B, 16 P]`` int64 offset in the stacked table of each surface point's
            attraction / repulsion channel (the object's table offset included).
        all_off: ``[B, 1]`` int64 offset of the all-samples channel (``None``: 0 for every row).
        spacing: ``[B, 1]`` the object's sample spacing (m).
        att_active, w_att: ``[B, 16]`` link required (1/0) and its attraction weight (0 if not).
        rep_active: ``[B, 16 P]`` point's link has a repulsion set (1/0).
        plane_normal ``[B, 1, 3]``, plane_offset ``[B, 1]``: the support plane (``None``: no row has one).
        plane_on: ``[B, 1]`` 1 where the row's object has a plane (``None``: every row has).
        w_contact: ``[B, 16]`` each required link's push in the wrench term (:func:`contact_weights`).
        com ``[B, 3]``, rho ``[B]``: the object's sample centroid and radius about it (m).
        pinch: ``[B, 16]`` the rows' pinch weights on their required pinch links (:func:`pinch_mask`;
            ``None``: no row has one); set with :meth:`GraspEnergy.with_pinch`.
    """

    grid: GridRows
    att_off: Tensor
    rep_off: Tensor
    all_off: Tensor | None
    spacing: Tensor
    att_active: Tensor
    w_att: Tensor
    rep_active: Tensor
    plane_normal: Tensor | None
    plane_offset: Tensor | None
    plane_on: Tensor | None
    w_contact: Tensor
    com: Tensor
    rho: Tensor
    pinch: Tensor | None = None


class GraspEnergy:
    """The weighted total of the terms for ``O`` objects (each with an optional support plane) and
    one hand layout, batched over rows that may belong to different objects.

    :meth:`evaluate` returns every term and the gradient of the weighted total with respect to the
    hand points, from one no-grad pass; :meth:`__call__` wraps it as an autograd function of the
    hand points. Joint limits are not part of it (they are a function of the joints, and the
    optimiser keeps the joints inside their limits by projection; see :func:`joint_limits`).

    The per-object state (channel offsets, link masks and weights, sample spacing, plane) is kept
    stacked ``[O, ...]`` and the fields in one :class:`~ccfg.synthesis.object_model.FieldStack`;
    :meth:`rows` gathers it for a batch's object index ``[B]`` once, and every look-up and term then
    reads its row's own object. A row's values do not depend on the other rows.

    Args:
        field: the object's nearest-sample field, or the fields of ``O`` objects (a sequence or a
            :class:`~ccfg.synthesis.object_model.FieldStack`).
        layout: the hand points.
        weights: term weights and scales.
        margin: repulsion margin (m).
        plane: optional ``(normal [3], offset)`` of the support plane in the normalised frame, for
            every object; or one plane (or ``None``) per object.
    """

    def __init__(self, field: NearestField | FieldStack | Sequence[NearestField], layout: HandLayout,
                 weights: EnergyWeights | None = None, margin: float = REPULSION_MARGIN_M,
                 plane: Plane | Sequence[Plane | None] | None = None) -> None:
        stack = field if isinstance(field, FieldStack) else FieldStack.of(field)
        self.field, self.layout = stack, layout
        self.weights = weights or EnergyWeights()
        self.margin = margin
        n_obj, p, dtype = stack.n_objects, layout.n_per_link, stack.points.dtype
        planes = _planes(plane, n_obj)
        self.planes = planes
        att, rep = stack.attract_channel, stack.repel_channel  # [O, 16]
        g, base = stack.n_nodes[:, None], stack.base[:, None]
        self.att_off = (base + att.clamp_min(0) * g).repeat_interleave(p, 1)  # [O, 16 P]
        self.rep_off = (base + rep.clamp_min(0) * g).repeat_interleave(p, 1)
        self.att_active = (att >= 0).to(dtype)  # [O, 16]
        self.w_att = torch.tensor(LINK_ATTRACTION_WEIGHTS, dtype=dtype) * self.att_active
        self.rep_active = (rep >= 0).to(dtype).repeat_interleave(p, 1)  # [O, 16 P]
        self.plane_on = torch.tensor([pl is not None for pl in planes], dtype=dtype)  # [O]
        self.plane_normal = torch.stack([torch.zeros(3, dtype=dtype) if pl is None else pl[0].to(dtype)
                                         for pl in planes])  # [O, 3]
        self.plane_offset = torch.tensor([0.0 if pl is None else float(pl[1]) for pl in planes], dtype=dtype)
        n_s = layout.n_surface
        self.sphere_radius = layout.radius[n_s:]
        self.pairs = layout.pairs + n_s
        self.pair_radius = layout.radius[self.pairs].sum(-1)
        self._arange_p = torch.arange(p)
        self._link_base = torch.arange(16) * p  # first surface point of each link
        self.com = torch.stack([f.points.mean(0) for f in stack.fields])  # [O, 3]
        self.rho = torch.stack([(f.points - c).norm(dim=-1).amax() for f, c in zip(stack.fields, self.com,
                                                                                      strict=True)])  # [O]
        self.w_contact = contact_weights(self.att_active)  # [O, 16]
        self.mu, self.pinch_mu = self.weights.wrench_mu, PINCH_MU
        self._rows1 = self.rows(None) if n_obj == 1 else None
        self.last_terms: dict[str, Tensor] = {}

    @property
    def n_objects(self) -> int:
        return self.field.n_objects

    @property
    def plane(self) -> Plane | None:
        """The support plane of a single-object energy (``None`` without one)."""
        if self.n_objects != 1:
            raise ValueError("a multi-object GraspEnergy has one plane per object: see .planes")
        return self.planes[0]

    def rows(self, obj: Tensor | None) -> EnergyRows:
        """The per-object state gathered for rows of objects ``obj [B]`` (``None``: a single-object
        energy, shaped to broadcast over any batch)."""
        if obj is None:
            if self.n_objects != 1:
                raise ValueError(f"an energy of {self.n_objects} objects needs each row's object index")
            sel = lambda t: t[:1]  # noqa: E731
        else:
            obj = torch.as_tensor(obj, dtype=torch.long)
            sel = lambda t: t.index_select(0, obj)  # noqa: E731
        f = self.field
        all_off = None if not bool(f.base.any()) else sel(f.base)[:, None]
        normal = offset = on = None
        if bool(self.plane_on.any()):
            normal, offset = sel(self.plane_normal)[:, None, :], sel(self.plane_offset)[:, None]
            on_rows = sel(self.plane_on)
            on = None if bool(on_rows.all()) else on_rows[:, None]
        return EnergyRows(f.grid_rows(obj), sel(self.att_off), sel(self.rep_off), all_off,
                          sel(f.spacing)[:, None], sel(self.att_active), sel(self.w_att), sel(self.rep_active),
                          normal, offset, on, sel(self.w_contact), sel(self.com), sel(self.rho))

    def with_pinch(self, rows: EnergyRows, pinch_weights: Tensor | None) -> EnergyRows:
        """``rows`` with the pinch weights ``[B, 16]`` of each row (``None`` or all zero: none), kept on
        the required links of rows whose thumb is required (:func:`pinch_mask`)."""
        if pinch_weights is None or not bool(pinch_weights.any()):
            return replace(rows, pinch=None)
        active = rows.att_active.expand(pinch_weights.shape[0], -1)
        return replace(rows, pinch=pinch_mask(pinch_weights.to(active.dtype), active))

    @overload
    def evaluate(self, world: Tensor, hand_terms: bool = ..., need_grad: Literal[True] = ...,
                 rows: EnergyRows | None = ..., normals: Tensor | None = ...,
                 offset: float = ...) -> tuple[dict[str, Tensor], Tensor]: ...

    @overload
    def evaluate(self, world: Tensor, hand_terms: bool = ..., *, need_grad: Literal[False],
                 rows: EnergyRows | None = ..., normals: Tensor | None = ...,
                 offset: float = ...) -> tuple[dict[str, Tensor], None]: ...

    @overload
    def evaluate(self, world: Tensor, hand_terms: bool = ..., need_grad: bool = ...,
                 rows: EnergyRows | None = ..., normals: Tensor | None = ...,
                 offset: float = ...) -> tuple[dict[str, Tensor], Tensor | None]: ...

    def evaluate(self, world: Tensor, hand_terms: bool = True, need_grad: bool = True,
                 rows: EnergyRows | None = None, normals: Tensor | None = None,
                 offset: float = 0.0) -> tuple[dict[str, Tensor], Tensor | None]:
        """``(terms, grad)``: the unweighted terms ``{name: [B]}`` (plus ``"link_distance" [B, 16]``
        and ``"depth" [B]``, the deepest penetration) for hand points ``world [B, H, 3]`` in layout
        order, and the gradient ``[B, H, 3]`` of the weighted total (``None`` without ``need_grad``).

        ``rows``: the batch's per-row state (:meth:`rows`; needed with several objects).
        ``hand_terms=False`` skips self-collision (constant while the fingers are fixed).
        ``joint_limits`` is reported as 0 (see the class docstring).

        ``normals``: ``[B, 16 P, 3]`` the outward unit normals of the surface points; with them the
        ``wrench`` and ``pinch`` terms are computed (else reported as 0) and the gradient is ``[B, H +
        16 P, 3]``: w.r.t. ``world`` and then w.r.t. ``normals`` (:meth:`HandLayout.tip_grad`).
        ``offset`` (m): the staged contact distance - the surface counts as ``offset`` further out for
        penetration, and the attraction forgives ``offset`` more, so the hand settles that far off it.
        """
        if rows is None:
            if self._rows1 is None:
                raise ValueError(f"an energy of {self.n_objects} objects needs rows=energy.rows(object index)")
            rows = self._rows1
        with torch.no_grad():
            return self._evaluate(world, hand_terms, need_grad, rows, normals, float(offset))

    def _evaluate(self, world: Tensor, hand_terms: bool, need_grad: bool, rows: EnergyRows,
                  normals: Tensor | None = None, offset: float = 0.0) -> tuple[dict[str, Tensor], Tensor | None]:
        f, w = self.field, self.weights
        b, n_s, p = world.shape[0], self.layout.n_surface, self.layout.n_per_link
        node = rows.grid.node(world)  # [B, H] within each row's grid
        ns = node[:, :n_s]
        node_all = node if rows.all_off is None else node + rows.all_off
        idx = f.table.index_select(0, torch.cat((ns + rows.att_off, ns + rows.rep_off, node_all), 1).view(-1))
        surf = world[:, :n_s]
        q_pts = f.points.index_select(0, idx).view(b, -1, 3)
        diff = torch.cat((surf, surf, world), 1) - q_pts  # [B, 2 n_s + H, 3]
        idx = idx.view(b, -1)
        r = torch.sqrt(diff.square().sum(-1) + _EPS)
        zero = world.new_zeros(b)
        terms = dict.fromkeys(TERMS, zero)

        # attraction: per link, min over its points of relu(|x - q| - spacing) to the region
        ra = r[:, :n_s]
        da = (ra - (rows.spacing + offset if offset else rows.spacing)).clamp_min(0.0)
        d, arg = da.view(b, 16, p).min(-1)
        d = d * rows.att_active
        sa = w.attraction_scale
        terms["attraction"] = (rows.w_att * (d + d.square() / sa if sa else d)).sum(-1)
        terms["link_distance"] = d
        # repulsion: relu(margin - |x - q|) to the nearest sample of the link's repulsion set
        rr = r[:, n_s : 2 * n_s]
        viol = (self.margin - rr).clamp_min(0.0) * rows.rep_active
        terms["repulsion"] = viol.sum(-1)
        # penetration: oriented nearest-sample test (surface points point-to-plane, spheres signed)
        dpen = diff[:, 2 * n_s :]
        nrm = f.normals.index_select(0, idx[:, 2 * n_s :].reshape(-1)).view(b, -1, 3)
        dn = (dpen * nrm).sum(-1)
        depth_s = (offset - dn[:, :n_s]).clamp_min(0.0)
        rc = r[:, 2 * n_s + n_s :]
        depth_c = (self.sphere_radius + offset - torch.copysign(rc, dn[:, n_s:])).clamp_min(0.0)
        sp = w.penetration_scale
        pen = depth_s.sum(-1) + depth_c.sum(-1)
        if sp:
            pen = pen + (depth_s.square().sum(-1) + depth_c.square().sum(-1)) / sp
        terms["penetration"] = pen
        terms["depth"] = torch.maximum(depth_s.amax(-1), depth_c.amax(-1))

        grad = None
        if need_grad:
            # attraction: only each link's nearest point moves
            coef = (w.attraction * rows.w_att) * (1.0 + (2.0 / sa) * d if sa else 1.0)  # [B, 16]
            pick = (self._arange_p == arg[..., None]) * torch.sign(da.view(b, 16, p)) * coef[..., None]
            ga = diff[:, :n_s] * (pick.view(b, n_s) / ra)[..., None]
            # repulsion
            gr = diff[:, n_s : 2 * n_s] * (torch.sign(viol) * (-w.repulsion) / rr)[..., None]
            grad = ga + gr
            # penetration
            cs = torch.sign(depth_s) * (-w.penetration)
            cc = torch.sign(depth_c) * (-w.penetration)
            if sp:
                cs = cs * (1.0 + (2.0 / sp) * depth_s)
                cc = cc * (1.0 + (2.0 / sp) * depth_c)
            gs = nrm[:, :n_s] * cs[..., None]
            gc = dpen[:, n_s:] * (torch.copysign(1.0 / rc, dn[:, n_s:]) * cc)[..., None]
            grad = torch.cat((grad + gs, gc), 1)
        if rows.plane_normal is not None and rows.plane_offset is not None:
            normal = rows.plane_normal  # [B, 1, 3]
            viol = (self.layout.radius - ((world * normal).sum(-1) - rows.plane_offset)).clamp_min(0.0)
            if rows.plane_on is not None:  # rows whose object has no plane
                viol = viol * rows.plane_on
            terms["support_plane"] = viol.sum(-1)
            if grad is not None:
                grad = grad - (torch.sign(viol) * w.support_plane)[..., None] * normal
        if hand_terms:
            dij = world.index_select(1, self.pairs[:, 0]) - world.index_select(1, self.pairs[:, 1])
            dist = torch.sqrt(dij.square().sum(-1) + _EPS)
            over = (self.pair_radius - dist).clamp_min(0.0)
            terms["self_collision"] = over.sum(-1)
            if grad is not None and bool(over.any()):  # few pairs overlap: scatter only those
                bi, k = torch.nonzero(over, as_tuple=True)
                g = dij[bi, k] * (-w.self_collision / dist[bi, k])[:, None]
                flat = grad.view(-1, 3)
                rows_ = bi * world.shape[1]
                flat.index_add_(0, rows_ + self.pairs[k, 0], g).index_add_(0, rows_ + self.pairs[k, 1], -g)
        if normals is not None:
            wt, g_x, g_n = self.wrench_terms(world[:, :n_s], normals, rows, need_grad, ra.view(b, 16, p))
            terms.update(wt)
            if grad is not None and g_x is not None and g_n is not None:
                grad[:, :n_s] += g_x
                grad = torch.cat((grad, g_n), 1)
        return terms, grad

    def wrench_terms(self, surf: Tensor, normals: Tensor, rows: EnergyRows | None = None, need_grad: bool = True,
                     region_distance: Tensor | None = None
                     ) -> tuple[dict[str, Tensor], Tensor | None, Tensor | None]:
        """``(terms, grad_points, grad_normals)``: the wrench and pinch terms (module docstring) ``{name:
        [B]}`` of the surface points ``surf [B, 16 P, 3]`` with outward unit normals ``normals [B, 16 P, 3]``,
        and the gradient of their weighted sum w.r.t. both (``[B, 16 P, 3]`` each; ``None`` without
        ``need_grad``). ``region_distance [B, 16, P]``: each point's distance to its link's region (as
        :meth:`evaluate` has it; else looked up here), which picks each link's contact candidate."""
        if rows is None:
            if self._rows1 is None:
                raise ValueError(f"an energy of {self.n_objects} objects needs rows=energy.rows(object index)")
            rows = self._rows1
        with torch.no_grad():
            b, p = surf.shape[0], self.layout.n_per_link
            if region_distance is None:
                f = self.field
                node = rows.grid.node(surf)
                q = f.points.index_select(0, f.table.index_select(0, (node + rows.att_off).view(-1))).view(b, -1, 3)
                region_distance = (surf - q).square().sum(-1).view(b, 16, p)  # squared: same argmin
            w, mu = self.weights, self.mu
            flat = (region_distance.argmin(-1) + self._link_base)[..., None].expand(-1, -1, 3)
            x, n = surf.gather(1, flat), normals.gather(1, flat)  # [B, 16, 3] contact candidates
            wc = rows.w_contact.expand(b, -1)
            inv_rho = rows.rho.reciprocal()[:, None].expand(b, 1)
            r = x - rows.com[:, None, :]
            rn = torch.sqrt(r.square().sum(-1) + _EPS)
            force = (wc[..., None] * n).sum(1)
            torque = (wc[..., None] * torch.linalg.cross(r, n)).sum(1) * inv_rho
            s = wc.sum(-1)
            s_t = (wc * rn).sum(-1) * inv_rho[:, 0]
            fn = torch.sqrt(force.square().sum(-1) + _EPS)
            tn = torch.sqrt(torque.square().sum(-1) + _EPS)
            ef, et = (fn - mu * s).clamp_min(0.0), (tn - mu * s_t).clamp_min(0.0)
            inv_s2 = torch.where(s > 0, s.clamp_min(_EPS).square().reciprocal(), torch.zeros_like(s))
            terms = {"wrench": (ef.square() + et.square()) * inv_s2, "pinch": surf.new_zeros(b)}
            pw = rows.pinch
            if pw is not None:
                pw = pw.expand(b, -1)
                fp = (pw[..., None] * n).sum(1)
                sp = pw.sum(-1)
                fpn = torch.sqrt(fp.square().sum(-1) + _EPS)
                ep = (fpn - self.pinch_mu * sp).clamp_min(0.0)
                inv_sp2 = torch.where(sp > 0, sp.clamp_min(_EPS).square().reciprocal(), torch.zeros_like(sp))
                terms["pinch"] = ep.square() * inv_sp2
            if not need_grad:
                return terms, None, None
            g_f = (w.wrench * 2.0 * ef * inv_s2 / fn)[:, None] * force  # dE/dF [B, 3]
            c_t = w.wrench * 2.0 * et * inv_s2
            g_t_rho = ((c_t / tn)[:, None] * torque * inv_rho)[:, None, :].expand_as(r)  # dE/dT / rho
            g_n = wc[..., None] * (g_f[:, None, :] + torch.linalg.cross(g_t_rho, r))
            g_x = wc[..., None] * (torch.linalg.cross(n, g_t_rho) - (c_t[:, None] * mu * inv_rho / rn)[..., None] * r)
            if pw is not None:
                g_p = (w.pinch * 2.0 * ep * inv_sp2 / fpn)[:, None] * fp
                g_n = g_n + pw[..., None] * g_p[:, None, :]
            return terms, surf.new_zeros(surf.shape).scatter_(1, flat, g_x), normals.new_zeros(normals.shape).scatter_(
                1, flat, g_n)

    def total(self, terms: dict[str, Tensor]) -> Tensor:
        """``[B]`` weighted sum of the terms."""
        w = self.weights
        return sum(getattr(w, name) * terms[name] for name in TERMS)

    def __call__(self, world: Tensor, hand_terms: bool = True, rows: EnergyRows | None = None) -> Tensor:
        """``[B]`` weighted total, differentiable in ``world`` (analytic gradient); the terms of the
        call are kept in ``self.last_terms``."""
        return _Energy.apply(world, self, hand_terms, rows)


def _planes(plane: Plane | Sequence[Plane | None] | None, n_obj: int) -> list[Plane | None]:
    """One plane (or ``None``) per object from :class:`GraspEnergy`'s ``plane`` argument."""
    if plane is None:
        return [None] * n_obj
    if isinstance(plane, tuple) and len(plane) == 2 and isinstance(plane[0], Tensor):
        normal, offset = plane
        return [(normal, float(offset))] * n_obj
    planes = [pl for pl in plane if pl is None or isinstance(pl, tuple)]
    if len(planes) != n_obj:
        raise ValueError(f"{len(planes)} planes for {n_obj} objects")
    return planes


class _Energy(torch.autograd.Function):
    @staticmethod
    def forward(ctx, world, energy: GraspEnergy, hand_terms: bool, rows: EnergyRows | None):  # noqa: D102
        terms, grad = energy.evaluate(world, hand_terms, need_grad=True, rows=rows)
        energy.last_terms = terms
        ctx.save_for_backward(grad)
        return energy.total(terms)

    @staticmethod
    def backward(ctx, grad_out):  # noqa: D102
        (grad,) = ctx.saved_tensors
        return grad * grad_out[:, None, None], None, None, None
