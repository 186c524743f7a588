"""The public grasp-synthesis API: :func:`synthesize` (one request) and :func:`synthesize_many` (several
requests, different objects, in one optimiser batch).

::

    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import GraspTarget, SynthesisRequest, synthesize, synthesize_many
    drill = GraspTarget(obj=lm, touch_codes=part_codes, grasp_type="drill", frame="canonical")
    grasps = synthesize(drill, GraspOptions(k=8, seed=0))
    best = grasps[0]            # successes first (see rank_grasps), then by final energy
    best.palm_pose.matrix      # robot0:palm in the caller's frame, metres
    best.to_json()
    per_request = synthesize_many([SynthesisRequest(drill, GraspOptions(k=1)),
                                   SynthesisRequest(mug, GraspOptions(k=1, support_plane_z=0.0))])

What is grasped is a :class:`GraspTarget`; how, a :class:`~ccfg.synthesis.options.GraspOptions` (the one
typed record of a request's options, from the route to here); research overrides of the hand model, the
pre-grasp or the optimiser settings are a :class:`Tuning`. A request goes through :func:`prepare` (object
model, candidate ranking, jitter scales, grip axis) and :func:`synthesize_prepared` (the optimisation,
the evaluation, the :class:`Grasp` answers, the mesh judge when asked); a caller that batches requests
as they arrive (the service's in-process worker) calls these two itself.

Objects: a :class:`~ccfg.kg.mesh.labelled.LabelledMesh` with one touch code per part (a list in
``part_names`` order or a ``{part: code}`` dict), an :class:`~ccfg.synthesis.object_model.ObjectModel`
(already normalised; ``touch_codes`` is ignored), or ``(points (N, 3), normals (N, 3), codes (N,))``
in the caller's frame (a :class:`PointSet`). Frames (``frame=``, a :data:`FrameChoice`): ``"pca"`` (the
default) puts a mesh or point set from elsewhere in its PCA frame (:func:`~ccfg.kg.mesh.frame.pca_frame`),
``"canonical"`` keeps the caller's axes and origin as they are (catalog objects; lengths still scaled by
``units``), an :class:`~ccfg.kg.mesh.frame.ObjectFrame` is used as given.
Every pose comes back in the caller's original frame, in metres.

Rotation candidates (``options.rotation_prior``, resolved once by :func:`resolve_rotation_prior`): with
``"none"`` the 24 axis-aligned palm rotations are ranked by
:meth:`~ccfg.synthesis.optimizer.GraspOptimizer.score_candidates` (each candidate's pre-grasp placed
rigidly in front of the touched parts and slid in along its approach axis; the lowest energy along
the slide, ~8 ms for all 24); ``"prior"`` uses the committed checkpoint ``rotation_prior.pt`` of
:mod:`ccfg.models.weights` when it exists (else the heuristic, noted in ``rotation_candidate.source``);
``"default"`` is ``"prior"`` for one candidate and ``"none"`` for more
(:func:`~ccfg.synthesis.options.rotation_prior_for`); a path or a loaded
:class:`~ccfg.models.rotation_prior.model.RotationPrior` is used directly. With a prior, R0 is the prior's
first choice and the other K - 1 candidates follow the heuristic's ranking (:func:`prior_first`). With a
support plane, candidates approaching from below the table go last.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TypeAlias

import numpy as np
import torch

from ccfg.kg import touch_code as tc
from ccfg.kg.mesh.frame import ObjectFrame, ObjectFrameError, pca_frame
from ccfg.kg.mesh.labelled import UNIT_SCALE, LabelledMesh
from ccfg.models.rotation_prior.model import RotationPrior, candidate_rotations, describe_candidate
from ccfg.models.weights import weight_path
from ccfg.synthesis.execution import execution_targets
from ccfg.synthesis.grasp import SCHEMA_VERSION, Grasp, pose_dict
from ccfg.synthesis.hand.shadow_hand import TOUCH_LINKS, ShadowHand
from ccfg.synthesis.object_model import N_MODEL_POINTS, ObjectModel, ObjectModelError
from ccfg.synthesis.optimizer import (
    APPROACH_OFFSET_M,
    CLEAR_TOL_M,
    CONTACT_TOL_M,
    PENETRATION_TOL_M,
    GraspOptimizer,
    OptimizerConfig,
    OptimRows,
)
from ccfg.synthesis.options import (
    SUCCESS_CHOICES,
    GraspOptions,
    RotationPriorChoice,
    SuccessChoice,
    parse_rotation_prior,
    rotation_prior_for,
)

__all__ = ["SUCCESS_CHOICES", "GraspOptions", "GraspTarget", "PointSet", "RotationPriorChoice", "SuccessChoice",
           "SynthesisError", "SynthesisRequest", "Tuning", "check_support_plane", "parse_rotation_prior", "prepare",
           "synthesize", "synthesize_many", "synthesize_prepared"]

#: Where the rotation-prior checkpoint lives when one has been trained and committed.
DEFAULT_PRIOR_PATH = weight_path("rotation_prior.pt")
#: A candidate whose approach axis points this much into the support plane's normal goes last.
BELOW_TABLE_COS = -0.5
#: Farthest a support plane may lie outside the object's extent along z (metres): a table farther away is
#: physically meaningless (the object cannot rest on it), and pushing the hand against it gives no grasp.
PLANE_SLACK_M = 0.05


class SynthesisError(ObjectModelError):
    """Bad input to :func:`synthesize`."""


@functools.lru_cache(maxsize=1)
def default_hand() -> ShadowHand:
    """The float32 hand model shared by all calls."""
    return ShadowHand()


@functools.lru_cache(maxsize=4)
def _load_prior(path: str) -> RotationPrior:
    return RotationPrior.load(path)


#: How the caller's frame becomes the normalised frame grasps are made in (see the module docstring).
FrameChoice: TypeAlias = Literal["pca", "canonical"] | ObjectFrame
#: Touch codes of a labelled mesh: one per part in ``part_names`` order, or ``{part: code}``.
PartCodes: TypeAlias = Sequence[int] | Mapping[str, int]


@dataclass(frozen=True)
class PointSet:
    """Points with normals and a touch code per point, in the caller's frame and units.

    Attributes:
        points: ``(N, 3)`` positions.
        normals: ``(N, 3)`` outward unit normals.
        codes: ``(N,)`` 16-bit touch codes.
        part: optional ``(N,)`` part index per point.
    """

    points: np.ndarray
    normals: np.ndarray
    codes: np.ndarray
    part: np.ndarray | None = None


#: What :func:`synthesize` grasps.
ObjectInput: TypeAlias = LabelledMesh | ObjectModel | PointSet


@dataclass(frozen=True, kw_only=True, eq=False)
class GraspTarget:
    """What to grasp: the object, how its touch codes and frame are read, and what it weighs.

    Attributes:
        obj: a LabelledMesh, an ObjectModel or a PointSet (see the module docstring).
        grasp_type: one of the nine grasp types (selects the pre-grasp and the criterion).
        touch_codes: for a LabelledMesh, one code per part (list in part order, or ``{part: code}``).
        frame: ``"pca"``, ``"canonical"``, or an ObjectFrame (caller -> normalised).
        units: ``"m"`` or ``"mm"``, the caller's length unit.
        mass_kg: the object's own mass for the holding measure (a stored or labelled object's category
            mass by its size); ``options.mass_kg`` overrides it; neither: the grasp type's typical mass.
        mesh: the object's mesh in the caller's frame, in metres, for ``penetration="mesh"`` (default: a
            LabelledMesh ``obj`` scaled to metres; a point set has none).
    """

    obj: ObjectInput
    grasp_type: str
    touch_codes: PartCodes | None = None
    frame: FrameChoice = "pca"
    units: str = "m"
    mass_kg: float | None = None
    mesh: Any = None  # a trimesh.Trimesh or LabelledMesh, metres

    def judge_mesh(self) -> Any:
        """The mesh (metres) the mesh judge measures, or ``None``."""
        if self.mesh is not None:
            return self.mesh
        if isinstance(self.obj, LabelledMesh) and self.units in UNIT_SCALE:
            import trimesh

            scaled = trimesh.Trimesh(self.obj.mesh.vertices * UNIT_SCALE[self.units], self.obj.mesh.faces,
                                     process=False)
            return LabelledMesh(scaled, self.obj.face_part, self.obj.part_names)
        return None


@dataclass(frozen=True, eq=False)
class Tuning:
    """Research overrides of a request (default: the shared hand, the grasp type's pre-grasp, the optimiser's
    own settings).

    Attributes:
        hand: the hand model.
        pregrasp: ``[22]`` pre-grasp joints overriding the grasp type's.
        config: optimiser settings.
    """

    hand: ShadowHand | None = None
    pregrasp: torch.Tensor | None = None
    config: OptimizerConfig | None = None


def _default_config(success: str) -> OptimizerConfig:
    """The optimiser's settings when a request's tuning gives none: its defaults; for ``success="contact"``
    (the synthesiser before grasp types) without the wrench term, which came later."""
    cfg = OptimizerConfig()
    return replace(cfg, weights=replace(cfg.weights, wrench=0.0)) if success == "contact" else cfg


@dataclass(frozen=True, eq=False)
class SynthesisRequest:
    """One object's request for :func:`prepare` / :func:`synthesize_many`: what, how, and any overrides."""

    target: GraspTarget
    options: GraspOptions = field(default_factory=GraspOptions)
    tuning: Tuning = field(default_factory=Tuning)


@dataclass(frozen=True)
class ResolvedPrior:
    """A :data:`RotationPriorChoice` resolved: the model to rank with (``None``: the heuristic) and why."""

    prior: RotationPrior | None
    source: str


def resolve_frame(frame: FrameChoice, units: str, points: np.ndarray,
                  weights: np.ndarray | None = None) -> ObjectFrame:
    """The :class:`ObjectFrame` of ``frame`` for points in the caller's ``units``."""
    if units not in UNIT_SCALE:
        raise ObjectFrameError(f"units must be 'm' or 'mm', got {units!r}")
    if isinstance(frame, ObjectFrame):
        return frame
    if frame == "pca":
        return pca_frame(points, units, weights)
    if frame == "canonical":
        return ObjectFrame(UNIT_SCALE[units], np.eye(3), np.zeros(3))
    raise SynthesisError(f"frame must be 'pca', 'canonical' or an ObjectFrame, got {frame!r}")


def resolve_rotation_prior(options: GraspOptions) -> ResolvedPrior:
    """The model ``options.rotation_prior`` ranks with (``None``: the heuristic) and the source each grasp
    records (which prior, and why: ``"default"`` is made explicit by
    :func:`~ccfg.synthesis.options.rotation_prior_for`)."""
    choice, why = rotation_prior_for(options)
    with_prior = "rotation_prior (R0) + heuristic"
    if isinstance(choice, RotationPrior):
        return ResolvedPrior(choice, f"{with_prior} ({why})")
    if isinstance(choice, Path):
        if not choice.is_file():
            raise SynthesisError(f"no rotation-prior checkpoint at {choice}")
        return ResolvedPrior(_load_prior(str(choice)), f"{with_prior} ({why})")
    if choice == "none":
        return ResolvedPrior(None, f"heuristic ({why})")
    if not DEFAULT_PRIOR_PATH.is_file():
        return ResolvedPrior(None, f"heuristic ({why}; no rotation-prior checkpoint)")
    return ResolvedPrior(_load_prior(str(DEFAULT_PRIOR_PATH)), f"{with_prior} ({why})")


def object_model(obj: ObjectInput, touch_codes: PartCodes | None = None, *, frame: FrameChoice = "pca",
                 units: str = "m", seed: int = 0, n_points: int = N_MODEL_POINTS) -> ObjectModel:
    """The :class:`ObjectModel` :func:`synthesize` builds from its first arguments (see the module
    docstring); useful to build once and synthesise many times."""
    if isinstance(obj, ObjectModel):
        return obj
    if isinstance(obj, LabelledMesh):
        if touch_codes is None:
            raise SynthesisError("a LabelledMesh needs touch_codes: one per part, or {part: code}")
        tri = obj.mesh.vertices[obj.mesh.faces]
        fr = resolve_frame(frame, units, tri.mean(1), obj.mesh.area_faces)
        return ObjectModel.from_mesh(obj, touch_codes, n_points=n_points, seed=seed, frame=fr)
    if isinstance(obj, PointSet):
        pts = np.asarray(obj.points, dtype=np.float64)
        fr = resolve_frame(frame, units, pts)
        # a PointSet's part indices come without names: its parts are its distinct codes (as before)
        return ObjectModel.from_points(pts, obj.normals, obj.codes, frame=fr, n_points=n_points)
    raise SynthesisError("the object must be a LabelledMesh, an ObjectModel or a PointSet")


def check_support_plane(z: float, heights_m: np.ndarray, scale: float) -> None:
    """Refuse (:class:`SynthesisError`) a support plane ``z`` (caller units) more than :data:`PLANE_SLACK_M`
    outside the object's extent along z (``heights_m``: the z of its points in the caller's frame, metres;
    ``scale``: caller units to metres). The message names the plane and the extent in the caller's units."""
    lo, hi = float(np.min(heights_m)), float(np.max(heights_m))
    plane = scale * float(z)
    if np.isfinite(plane) and lo - PLANE_SLACK_M <= plane <= hi + PLANE_SLACK_M:
        return
    unit = next((u for u, s in UNIT_SCALE.items() if s == scale), "m")
    per = 1.0 / UNIT_SCALE[unit]
    raise SynthesisError(f"support plane z={float(z):g} {unit} is more than {PLANE_SLACK_M * 100:g} cm outside the "
                         f"object's extent along z ({lo * per:.4g} to {hi * per:.4g} {unit}, in the object's frame): "
                         "the object cannot rest on it")


def _support_plane(obj: ObjectModel, z) -> tuple[np.ndarray, float] | None:
    """The plane ``z = support_plane_z`` of the caller's frame (caller units) in the normalised frame
    (checked by :func:`check_support_plane` first)."""
    if z is None:
        return None
    fr = obj.frame
    check_support_plane(z, fr.to_original(obj.points.numpy())[:, 2], fr.scale)
    normal = fr.rotation @ np.array([0.0, 0.0, 1.0])
    point = fr.to_normalised(np.array([[0.0, 0.0, float(z)]]))[0]
    return normal, float(normal @ point)


def prior_first(prior_order: list[int], heuristic_order: list[int]) -> list[int]:
    """R0 = the prior's first choice, then the geometric heuristic's ranking.

    Measured on 147 catalog test objects (best of 8, contact criterion): heuristic order 93.2 %,
    prior order 89.8 %, the two interleaved 89.8 %; the prior's *first* pick succeeds more often than
    the heuristic's (72 % vs 56 % on the rotation-label validation set, models/weights/README.md).
    """
    return [prior_order[0]] + [c for c in heuristic_order if c != prior_order[0]]


def _rank_candidates(opt: GraspOptimizer, q_pre: torch.Tensor, obj: ObjectModel, grasp_type: str,
                     resolved: ResolvedPrior, plane: tuple[np.ndarray, float] | None
                     ) -> tuple[list[int], np.ndarray, str]:
    """``(order best first, score per candidate, source)``."""
    score = opt.score_candidates(q_pre).numpy().astype(np.float64)
    order = [int(i) for i in np.argsort(score, kind="stable")]
    prior = resolved.prior
    if prior is not None:
        normal = obj.normals.numpy() if prior.config.use_normals else None
        prior_order, probs = prior.rank(obj.points.numpy(), obj.codes.numpy(), grasp_type, normal)
        order = prior_first(prior_order, order)
        score = -np.asarray(probs)
    if plane is not None:
        below = {c for c in range(24) if candidate_rotations()[c][:, 1] @ plane[0] < BELOW_TABLE_COS}
        order = [c for c in order if c not in below] + [c for c in order if c in below]
    return order, score, resolved.source


def heuristic_order(target: GraspTarget, seed: int = 0, hand: ShadowHand | None = None) -> list[int]:
    """The 24 candidate rotations best first by the geometric heuristic alone (no prior, no plane)."""
    hand = default_hand() if hand is None else hand
    model = object_model(target.obj, target.touch_codes, frame=target.frame, units=target.units, seed=seed)
    opt = GraspOptimizer(hand, model, OptimizerConfig(), None)
    order, _, _ = _rank_candidates(opt, _pregrasp(hand, target.grasp_type), model, target.grasp_type,
                                   ResolvedPrior(None, "heuristic"), None)
    return order


def _pregrasp(hand: ShadowHand, grasp_type: str) -> torch.Tensor:
    from ccfg.synthesis.pregrasp import pregrasp_q

    return pregrasp_q(hand, grasp_type)


@dataclass(eq=False)
class PreparedRequest:
    """A request made ready to optimise (:func:`prepare`): everything but the optimisation.

    Attributes:
        request: the request.
        hand, config: the hand model and the optimiser settings (steps applied).
        model: the object model; plane: its support plane in the normalised frame (or ``None``).
        opt: a one-object optimiser of it (ranked the candidates; runs a batch of this request alone).
        q_pre: ``[22]`` pre-grasp joints.
        candidates: ``[K]`` rotation candidate of each row; jitter: ``[K]`` their rotation jitter (rad).
        score: ``[24]`` the ranking's score per candidate; source: how they were ranked.
        timings: seconds for ``object`` and ``rank``.
        mass_kg: the mass the holding measure uses (the options', else the target's, else the grasp type's
            typical mass).
        grip_axis: ``[3]`` the handle axis of a ``success="holding"`` wrap-type request, in the normalised
            frame (:func:`~ccfg.synthesis.grasp_types.grip_axis`), else ``None``; computed once, used to
            order the candidates and by the across-the-palm term.
        judge_mesh: the mesh (metres) the mesh judge measures and verify simulates, for ``penetration="mesh"``
            or ``verify`` (else ``None``; ``None`` too for a target of points only).
    """

    request: SynthesisRequest
    hand: ShadowHand
    config: OptimizerConfig
    model: ObjectModel
    plane: tuple[np.ndarray, float] | None
    opt: GraspOptimizer
    q_pre: torch.Tensor
    candidates: list[int]
    jitter: torch.Tensor
    score: np.ndarray
    source: str
    timings: dict[str, float]
    mass_kg: float = 0.0
    grip_axis: np.ndarray | None = None
    judge_mesh: Any = None

    @property
    def options(self) -> GraspOptions:
        return self.request.options

    @property
    def grasp_type(self) -> str:
        return self.request.target.grasp_type


def across_first(order: list[int], axis: np.ndarray | None) -> list[int]:
    """For a wrap type's handle ``axis`` (:func:`~ccfg.synthesis.grasp_types.grip_axis`; ``None``: no
    change), the candidates whose finger direction is at least 60 deg from it first, the others after
    (each group in ``order``)."""
    from ccfg.synthesis.grasp_types import ACROSS_MIN_DEG, across_palm_deg

    if axis is None:
        return order
    rots = candidate_rotations()
    across = {c for c in order if across_palm_deg(axis, np.asarray(rots[c], dtype=np.float64)) >= ACROSS_MIN_DEG}
    return [c for c in order if c in across] + [c for c in order if c not in across]


def prepare(request: SynthesisRequest) -> PreparedRequest:
    """Check a request, build its object model and rank its rotation candidates (its input errors
    raise here: :class:`SynthesisError` and the other ``ValueError`` subclasses). Codes that touch nothing
    (every one 0) are replaced by the grasp type's default code on the object's largest graspable region
    (:func:`~ccfg.synthesis.fallback.apply_fallback`; the model's ``fallback`` record says so)."""
    from ccfg.synthesis.fallback import apply_fallback
    from ccfg.synthesis.grasp_types import grip_axis, typical_mass

    target, opts, tuning = request.target, request.options, request.tuning
    t0 = time.perf_counter()
    torch.set_num_threads(1)
    if not target.grasp_type:
        raise SynthesisError("grasp_type is required (one of the nine grasp types)")
    judge_mesh = target.judge_mesh() if opts.penetration == "mesh" or opts.verify else None
    if opts.penetration == "mesh" and judge_mesh is None:
        raise SynthesisError("penetration=mesh needs a mesh; this request gives points only")
    hand = default_hand() if tuning.hand is None else tuning.hand
    model = object_model(target.obj, target.touch_codes, frame=target.frame, units=target.units, seed=opts.seed)
    if model.touches_nothing:  # the codes touch nothing: the grasp type's default code on a region
        model = apply_fallback(model, target.grasp_type)
    plane = _support_plane(model, opts.support_plane_z)
    cfg = (tuning.config or _default_config(opts.success)).with_steps(opts.steps)
    opt = GraspOptimizer(hand, model, cfg, plane)
    q_pre = (_pregrasp(hand, target.grasp_type) if tuning.pregrasp is None
             else torch.as_tensor(tuning.pregrasp)).to(hand.lower.dtype)
    axis = (grip_axis(target.grasp_type, model.points.numpy().astype(np.float64), model.bits.numpy())
            if opts.success == "holding" else None)
    t1 = time.perf_counter()
    if opts.candidates is not None:
        cands = list(opts.candidates)
        score, source = np.zeros(24), "given"
    else:
        resolved = resolve_rotation_prior(opts)
        order, score, source = _rank_candidates(opt, q_pre, model, target.grasp_type, resolved, plane)
        order = across_first(order, axis)
        cands = [order[i % len(order)] for i in range(opts.k)]
    jitter = torch.full((len(cands),), cfg.jitter_rotation)
    jitter[0] = 0.0
    for i in range(len(cands)):  # repeats of a rotation get a stronger turn
        if cands[i] in cands[:i]:
            jitter[i] = 2.5 * cfg.jitter_rotation
    t2 = time.perf_counter()
    mass = opts.mass_kg if opts.mass_kg is not None else target.mass_kg
    if mass is None:
        mass = typical_mass(target.grasp_type)
    return PreparedRequest(request, hand, cfg, model, plane, opt, q_pre, cands, jitter, score, source,
                           {"object": t1 - t0, "rank": t2 - t1}, float(mass), axis, judge_mesh)


def synthesize_prepared(prepared: Sequence[PreparedRequest]) -> list[list[Grasp]]:
    """Optimise prepared requests together: one optimiser batch (both stages) and one evaluation for
    all their candidates (per hand model and optimiser config; requests that differ there run as
    separate batches). Returns each request's grasps, ranked as :func:`synthesize` ranks them, judged
    by the mesh too where ``options.penetration == "mesh"``, and checked in simulation where
    ``options.verify`` (:func:`~ccfg.synthesis.physics.verify.verify_grasps`: held ones first)."""
    out: list[list[Grasp]] = [[] for _ in prepared]
    groups: dict[tuple[int, OptimizerConfig], list[int]] = {}
    for i, p in enumerate(prepared):
        groups.setdefault((id(p.hand), p.config), []).append(i)
    for idx in groups.values():
        for i, grasps in zip(idx, _optimise([prepared[i] for i in idx]), strict=True):
            out[i] = grasps
    for i, p in enumerate(prepared):
        if p.options.penetration == "mesh":
            from ccfg.synthesis.physics.penetration import judge_by_mesh

            out[i] = judge_by_mesh(out[i], p.judge_mesh)
        if p.options.verify:  # physics in the loop: held candidates first, `verified` set
            from ccfg.synthesis.options import verify_budget_s
            from ccfg.synthesis.physics.verify import mark_no_mesh, verify_grasps

            out[i] = (mark_no_mesh(out[i]) if p.judge_mesh is None else
                      verify_grasps(out[i], p.judge_mesh, mass_kg=p.mass_kg, budget_s=verify_budget_s(p.options)))
    return out


def rank_grasps(grasps: Sequence[Grasp]) -> list[Grasp]:
    """One request's grasps best first — successes first; among the others those that meet their grasp
    type's criterion, then those that hold; then by final energy (a stable sort) — with ``rank`` set
    to their place. (Grasps not assessed, ``success="contact"`` ones, go by success and energy.)"""
    def key(g: Grasp) -> tuple[bool, bool, bool, float]:
        met = g.criterion is not None and g.criterion.met
        holds = g.holding is not None and g.holding.holds
        return (not g.success, not met, not holds, g.energy["total"])

    ranked = sorted(grasps, key=key)
    for rank, g in enumerate(ranked):
        g.rank = rank
    return ranked


@dataclass(frozen=True, eq=False)
class _Batch:
    """One optimiser batch's outcome: the optimiser, its result and its evaluation."""

    hand: ShadowHand
    opt: GraspOptimizer
    res: Any  # OptimResult
    ev: Any  # Evaluation


def _optimise(group: list[PreparedRequest]) -> list[list[Grasp]]:
    """One optimiser batch of ``B = sum K`` rows for requests sharing a hand and a config."""
    t2 = time.perf_counter()
    first = group[0]
    hand, cfg = first.hand, first.config
    sizes = [len(p.candidates) for p in group]
    if len(group) == 1:
        opt, obj = first.opt, None
        q_start = first.q_pre[None].expand(sizes[0], -1)
    else:
        opt = GraspOptimizer(hand, [p.model for p in group], cfg, [p.plane for p in group])
        obj = torch.repeat_interleave(torch.arange(len(group)), torch.tensor(sizes))  # [B] row -> request
        q_start = torch.cat([p.q_pre[None].expand(n, -1) for p, n in zip(group, sizes, strict=True)])
    cands = [c for p in group for c in p.candidates]
    jitter = torch.cat([p.jitter for p in group])
    res = opt.run(OptimRows(q_start, cands, jitter=jitter, obj=obj, across=_across_rows(group)),
                  seed=[p.options.seed for p in group])
    t3 = time.perf_counter()
    ev = opt.evaluate(res.q, res.rotation, res.translation, obj)
    judged = _assess(group, res, ev)
    t4 = time.perf_counter()
    shared = {"stage1": res.timings["stage1"], "stage2": res.timings["stage2"], "evaluate": t4 - t3}
    if len(group) > 1:
        shared["batch_requests"] = float(len(group))
    batch = _Batch(hand, opt, res, ev)
    results = []
    row = 0
    for p, n in zip(group, sizes, strict=True):
        grasps = [_grasp(p, batch, b, judged[b]) for b in range(row, row + n)]
        row += n
        ranked = rank_grasps(grasps)
        total = p.timings["object"] + p.timings["rank"] + time.perf_counter() - t2
        for g in ranked:
            g.timings = {"total": total, **p.timings, **shared}
        results.append(ranked)
    return results


def _across_rows(group: list[PreparedRequest]) -> torch.Tensor | None:
    """``[B, 3]`` the handle axis of each row of a ``success="holding"`` wrap-type request (zero
    elsewhere), or ``None`` when no row has one (the axis :func:`prepare` kept)."""
    rows = [np.zeros(3) if p.grip_axis is None else p.grip_axis for p in group for _ in p.candidates]
    if all(p.grip_axis is None for p in group):
        return None
    return torch.tensor(np.stack(rows), dtype=torch.float32)


def _assess(group: list[PreparedRequest], res, ev) -> list:
    """Each row's :class:`~ccfg.synthesis.grasp_types.Assessment`, for rows of ``success="holding"``
    requests that pass contact and penetration (``None`` for the others: they fail anyway), from the
    surface points and normals the evaluation ``ev`` computed."""
    from ccfg.synthesis.grasp_types import assess

    rows = [(b, p) for b, p in enumerate(p for p in group for _ in p.candidates)]
    out: list = [None] * len(rows)
    for b, p in rows:
        if p.options.success == "holding" and bool(ev.success[b]):
            out[b] = assess(ev.surface_points[b], ev.surface_normals[b], res.rotation[b].double().numpy(), p.model,
                            p.grasp_type, p.mass_kg)
    return out


def synthesize_many(requests: Sequence[SynthesisRequest]) -> list[list[Grasp]]:
    """Synthesise the grasps of several requests (different objects, grasp types, ``k``, seeds,
    frames, planes) in one optimiser batch; returns each request's grasps as :func:`synthesize`
    would (the same grasps up to float round-off: each request keeps its own random generator).

    Each request's object model is built and its candidates ranked (:func:`prepare`), then all
    candidates run as one batch of ``B = sum k`` rows with an object index per row, both stages
    and one evaluation (:func:`synthesize_prepared`), and the results are split back per request.
    A request's input error raises here (before any optimisation).

    Measured (catalog shapes hammer, drill, mug, scissors, pen, mouse, key,
    lotion_pump, seed 0, canonical frame, object models prebuilt, default 60 + 150 steps, no rotation
    prior, one torch thread, niced) on a 2-core Intel Xeon @ 2.00 GHz shared with other developers'
    jobs (load average 7-9 during the runs), p50 of 3 repeats: 8 requests of different objects with
    ``k=1``: back to back 33.9 s, one batch 6.9 s (4.9x); 4 requests with ``k=8``: 27.2 s vs 13.0 s
    (2.1x). At small batches per-op overhead dominates a step, so one batch of ``B`` rows costs little
    more than one request; under contention every op waits for the CPU, which widens the gap.
    """
    return synthesize_prepared([prepare(r) for r in requests])


def synthesize(target: GraspTarget, options: GraspOptions | None = None, tuning: Tuning | None = None
               ) -> list[Grasp]:
    """Synthesise ``options.k`` functional grasps of ``target``, best first (:func:`rank_grasps`:
    successes first, then by final energy): the one-request case of :func:`synthesize_many`.

    Args:
        target: what to grasp (:class:`GraspTarget`).
        options: how (:class:`~ccfg.synthesis.options.GraspOptions`; default ``GraspOptions()``).
        tuning: research overrides (:class:`Tuning`).

    Returns:
        ``k`` (or ``len(options.candidates)``) :class:`Grasp` objects; ``success`` is false, with a
        ``reason``, for those missing the contact, penetration, grasp-type or holding test (the best
        attempt still comes back).
    """
    request = SynthesisRequest(target, options or GraspOptions(), tuning or Tuning())
    return synthesize_prepared([prepare(request)])[0]


def _grasp(p: PreparedRequest, batch: _Batch, b: int, judged: Any = None) -> Grasp:
    """Row ``b`` of ``batch`` as request ``p``'s :class:`Grasp` (``judged``: its grasp-type assessment)."""
    hand, opt, res, ev, obj = batch.hand, batch.opt, batch.res, batch.ev, p.model
    grasp_type, seed, score, source = p.grasp_type, p.options.seed, p.score, p.source
    q = res.q[b : b + 1]
    fr = obj.frame
    pose_n = np.eye(4)
    pose_n[:3, :3], pose_n[:3, 3] = res.rotation[b].double().numpy(), res.translation[b].double().numpy()
    approach_n = pose_n.copy()
    approach_n[:3, 3] += APPROACH_OFFSET_M * pose_n[:3, 1]  # back along the palm normal (-y)
    frame_info = {"link": "robot0:palm", "units": "m"}
    caller = {**frame_info, "frame": "caller: the input's own frame, lengths in metres",
              "object_frame": fr.to_json()}
    w = opt.config.weights.as_dict()
    terms = {name: float(v[b]) for name, v in res.terms.items()}
    energy = {name: w[name] * v for name, v in terms.items()}
    energy["total"] = float(res.energy[b])
    required = obj.required.numpy()
    parts_with = [[n for n, c in zip(obj.part_names, obj.part_codes) if (c >> l) & 1] for l in range(16)]
    links = []
    far = []
    for l in range(16):
        d = ev.link_distance[b, l]
        cl = ev.clear_distance[b, l]
        req = bool(required[l])
        links.append({
            "link": TOUCH_LINKS[l], "hand_part": tc.HAND_PARTS[l], "bit": l, "required": req,
            "parts": parts_with[l],
            "distance_m": float(d) if req else None,
            "touching": bool(d <= CONTACT_TOL_M) if req else None,
            "clearance_m": None if np.isnan(cl) else float(cl),
            "clear": None if np.isnan(cl) else bool(cl >= CLEAR_TOL_M),
        })
        if req and d > CONTACT_TOL_M:
            far.append(f"{tc.HAND_PARTS[l]} {d * 1000:.0f} mm")
    reasons = []
    if far:
        reasons.append(f"required links farther than {CONTACT_TOL_M * 1000:.0f} mm from their parts: " + ", ".join(far))
    if ev.penetration[b] > PENETRATION_TOL_M:
        reasons.append(f"penetration {ev.penetration[b] * 1000:.1f} mm > {PENETRATION_TOL_M * 1000:.0f} mm")
    success = bool(ev.success[b])
    if judged is not None:
        reasons += judged.reasons()
        success = success and judged.ok
    cand = int(res.candidate[b])
    with torch.no_grad():
        act = hand.actuator_targets(q)[0].tolist()
        act_real = hand.actuator_targets(q, real=True)[0].tolist()
    # validated from plain data: the poses, link distances and rotation candidate are given as dicts
    return Grasp.model_validate(dict(
        schema_version=SCHEMA_VERSION, grasp_type=grasp_type, seed=int(seed), rank=0,
        success=success, reason="; ".join(reasons) or None,
        joint_names=list(hand.joint_names), joint_positions=[float(v) for v in res.q[b].double()],
        real_joint_names=list(hand.real_joint_names),
        actuator_names=list(hand.actuator_names), actuator_targets=[float(v) for v in act],
        real_actuator_names=list(hand.real_actuator_names), real_actuator_targets=[float(v) for v in act_real],
        palm_pose=pose_dict(fr.pose_to_original(pose_n), **caller),
        palm_pose_normalised=pose_dict(pose_n, **frame_info, frame="normalised object frame"),
        approach_pose=pose_dict(fr.pose_to_original(approach_n), **caller, offset_m=APPROACH_OFFSET_M,
                                joint_positions=[float(v) for v in res.q_start[b].double()]),
        energy=energy, energy_terms=terms, energy_weights={name: float(v) for name, v in w.items()},
        link_distances=links, touch_satisfaction=float(ev.touch_satisfaction[b]),
        penetration_m=float(ev.penetration[b]),
        rotation_candidate={"index": cand, "description": describe_candidate(cand), "source": source,
                            "score": float(score[cand])},
        criterion=None if judged is None else judged.criterion.as_dict(),
        holding=None if judged is None else judged.holding.as_dict(),
        timings={},
        execution=execution_targets(res.q[b].double().numpy(), hand),
        fallback=obj.fallback,
    ))
