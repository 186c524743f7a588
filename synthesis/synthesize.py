"""The public grasp-synthesis API: :func:`synthesize`, and :func:`synthesize_many` for several
requests (different objects) in one optimiser batch.

::

    from ccfg.synthesis.synthesize import GraspRequest, synthesize, synthesize_many
    grasps = synthesize(lm, part_codes, "drill", k=8, seed=0, frame="canonical")
    best = grasps[0]            # successes first (see rank_grasps), then by final energy
    best.palm_pose.matrix      # robot0:palm in the caller's frame, metres
    best.to_json()
    per_request = synthesize_many([GraspRequest(lm, part_codes, "drill", k=1),
                                   GraspRequest(mug, mug_codes, "mug", k=1, support_plane_z=0.0)])

A request goes through :func:`prepare` (object model, candidate ranking, jitter scales) and
:func:`synthesize_prepared` (the optimisation, the evaluation, the :class:`Grasp` answers);
:func:`synthesize` is the one-request case, :func:`synthesize_many` runs all candidates of all its
requests as one batch and gives each request what it would get alone.

Objects: a :class:`~ccfg.kg.mesh.labelled.LabelledMesh` with one touch code per part (a list in
``part_names`` order or a ``{part: code}`` dict), an :class:`~ccfg.synthesis.object_model.ObjectModel`
(already normalised; ``touch_codes`` is ignored), or ``(points (N, 3), normals (N, 3), codes (N,))``
in the caller's frame (a :class:`PointSet`). Frames (``frame=``, a :data:`FrameChoice`): ``"pca"`` (the
default) puts a mesh or point set from elsewhere in its PCA frame (:func:`~ccfg.kg.mesh.frame.pca_frame`),
``"canonical"`` keeps the caller's axes and origin as they are (catalog objects; lengths still scaled by
``units``), an :class:`~ccfg.kg.mesh.frame.ObjectFrame` is used as given.
Every pose comes back in the caller's original frame, in metres.

Rotation candidates (``rotation_prior=``, a :data:`RotationPriorChoice`, resolved once by
:func:`resolve_rotation_prior`): with ``"none"`` the 24 axis-aligned palm rotations are ranked by
:meth:`~ccfg.synthesis.optimizer.GraspOptimizer.score_candidates` (each candidate's pre-grasp placed
rigidly in front of the touched parts and slid in along its approach axis; the lowest energy along
the slide, ~8 ms for all 24); ``"default"`` uses the committed checkpoint ``rotation_prior.pt`` of
:mod:`ccfg.models.weights` when it exists (else the heuristic, noted in ``rotation_candidate.source``),
for single-candidate requests; a path or a loaded
:class:`~ccfg.models.rotation_prior.model.RotationPrior` is used directly. With a prior, R0 is the prior's
first choice and the other K - 1 candidates follow the heuristic's ranking (:func:`prior_first`). With a
support plane, candidates approaching from below the table go last.

Over 500 lines because it is the whole public synthesis API (one request, many requests in one batch,
the deferred form the service batches with) and its typed inputs.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, TypeAlias

import numpy as np
import torch

from ccfg.kg import touch_code as tc
from ccfg.kg.mesh.frame import ObjectFrame, ObjectFrameError, pca_frame
from ccfg.kg.mesh.labelled import UNIT_SCALE, LabelledMesh
from ccfg.models.rotation_prior.model import RotationPrior, candidate_rotations, describe_candidate
from ccfg.models.weights import weight_path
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
)

#: Where the rotation-prior checkpoint lives when one has been trained and committed.
DEFAULT_PRIOR_PATH = weight_path("rotation_prior.pt")
#: A candidate whose approach axis points this much into the support plane's normal goes last.
BELOW_TABLE_COS = -0.5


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
#: Which rotation prior ranks the 24 candidates: the committed one, none (geometric heuristic), a
#: checkpoint file or a loaded model.
RotationPriorChoice: TypeAlias = Literal["default", "none"] | Path | RotationPrior
#: Touch codes of a labelled mesh: one per part in ``part_names`` order, or ``{part: code}``.
PartCodes: TypeAlias = Sequence[int] | Mapping[str, int]
#: What ``success`` means (:mod:`ccfg.synthesis.grasp_types`): ``"holding"`` (the default): every
#: required link within 1 cm, penetration <= 5 mm, the grasp type's geometric criterion and the
#: holding measure (:mod:`ccfg.synthesis.grasp_quality`), and wrap types' candidate rotations with the
#: handle across the palm first; ``"contact"``: the synthesiser as it was before them (contact and
#: penetration only, candidates by the heuristic alone), kept for comparisons and benchmarks.
SuccessChoice: TypeAlias = Literal["holding", "contact"]
SUCCESS_CHOICES: tuple[str, ...] = ("holding", "contact")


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


def resolve_rotation_prior(choice: RotationPriorChoice, k: int = 1) -> ResolvedPrior:
    """Resolve ``choice`` for a request of ``k`` candidates.

    ``"default"`` uses the committed prior where it was measured to help: for a single candidate
    (its first pick succeeds more often, 72 % vs 56 %); a batch (``k > 1``) keeps the heuristic's
    top-K, which gave the better best-of-8 (contact 93.2 % vs 88.4 % with the prior's R0 first on 147
    test objects, seed 0; 92.5 % vs 90.5 % at seed 1). An explicit prior is always used for R0.
    """
    if isinstance(choice, RotationPrior):
        return ResolvedPrior(choice, "rotation_prior (R0) + heuristic")
    if isinstance(choice, Path):
        if not choice.is_file():
            raise SynthesisError(f"no rotation-prior checkpoint at {choice}")
        return ResolvedPrior(_load_prior(str(choice)), "rotation_prior (R0) + heuristic")
    if choice == "none":
        return ResolvedPrior(None, "heuristic")
    if choice == "default":
        if not DEFAULT_PRIOR_PATH.is_file():
            return ResolvedPrior(None, "heuristic (no rotation-prior checkpoint)")
        if k > 1:
            return ResolvedPrior(None, "heuristic (batch; the default prior picks R0 for single-candidate requests)")
        return ResolvedPrior(_load_prior(str(DEFAULT_PRIOR_PATH)), "rotation_prior (R0) + heuristic")
    raise SynthesisError(f"rotation_prior must be 'default', 'none', a checkpoint Path or a RotationPrior, "
                         f"got {choice!r}")


def parse_rotation_prior(text: str) -> RotationPriorChoice:
    """A rotation-prior choice from text (command line, API): ``"default"``, ``"none"`` or a checkpoint path."""
    return text if text in ("default", "none") else Path(text)  # type: ignore[return-value]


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
        return ObjectModel.from_points(pts, obj.normals, obj.codes, part=obj.part, frame=fr, n_points=n_points)
    raise SynthesisError("the object must be a LabelledMesh, an ObjectModel or a PointSet")


def _support_plane(obj: ObjectModel, z) -> tuple[np.ndarray, float] | None:
    """The plane ``z = support_plane_z`` of the caller's frame (caller units) in the normalised frame."""
    if z is None:
        return None
    fr = obj.frame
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
        below = {k for k in range(24) if candidate_rotations()[k][:, 1] @ plane[0] < BELOW_TABLE_COS}
        order = [k for k in order if k not in below] + [k for k in order if k in below]
    return order, score, resolved.source


def heuristic_order(obj: ObjectInput, touch_codes: PartCodes | None, grasp_type: str, *,
                    frame: FrameChoice = "pca", units: str = "m", seed: int = 0,
                    hand: ShadowHand | None = None) -> list[int]:
    """The 24 candidate rotations best first by the geometric heuristic alone (no prior, no plane)."""
    hand = default_hand() if hand is None else hand
    model = object_model(obj, touch_codes, frame=frame, units=units, seed=seed)
    opt = GraspOptimizer(hand, model, OptimizerConfig(), None)
    order, _, _ = _rank_candidates(opt, _pregrasp(hand, grasp_type), model, grasp_type,
                                   ResolvedPrior(None, "heuristic"), None)
    return order


def _pregrasp(hand: ShadowHand, grasp_type: str) -> torch.Tensor:
    from ccfg.synthesis.pregrasp import pregrasp_q

    return pregrasp_q(hand, grasp_type)


@dataclass(frozen=True, eq=False)
class GraspRequest:
    """One object's grasp request for :func:`synthesize_many`: the arguments of :func:`synthesize`
    (see there), with the same defaults."""

    obj: ObjectInput
    touch_codes: PartCodes | None = None
    grasp_type: str | None = None
    k: int = 8
    seed: int = 0
    frame: FrameChoice = "pca"
    units: str = "m"
    rotation_prior: RotationPriorChoice = "none"
    support_plane_z: float | None = None
    steps: int | tuple[int, int] | None = None
    hand: ShadowHand | None = None
    pregrasp: torch.Tensor | None = None
    config: OptimizerConfig | None = None
    candidates: list[int] | None = None
    success: SuccessChoice = "holding"
    mass_kg: float | None = None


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
        mass_kg: the mass the holding measure uses (the request's, else the grasp type's typical mass).
    """

    request: GraspRequest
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


def across_first(order: list[int], obj: ObjectModel, grasp_type: str) -> list[int]:
    """For a wrap type (:data:`~ccfg.synthesis.grasp_types.WRAP_TYPES`), the candidates whose finger
    direction is at least 60 deg from the handle axis first, the others after (each group in ``order``)."""
    from ccfg.synthesis.grasp_types import ACROSS_MIN_DEG, across_palm_deg, grip_axis

    axis = grip_axis(grasp_type, obj.points.numpy().astype(np.float64), obj.bits.numpy())
    if axis is None:
        return order
    rots = candidate_rotations()
    across = {k for k in order if across_palm_deg(axis, np.asarray(rots[k], dtype=np.float64)) >= ACROSS_MIN_DEG}
    return [k for k in order if k in across] + [k for k in order if k not in across]


def prepare(request: GraspRequest) -> PreparedRequest:
    """Check a request, build its object model and rank its rotation candidates (its input errors
    raise here: :class:`SynthesisError` and the other ``ValueError`` subclasses)."""
    r = request
    t0 = time.perf_counter()
    torch.set_num_threads(1)
    if r.grasp_type is None:
        raise SynthesisError("grasp_type is required (one of the nine grasp types)")
    if r.k < 1:
        raise SynthesisError(f"k must be >= 1, got {r.k}")
    if r.success not in SUCCESS_CHOICES:
        raise SynthesisError(f"success must be one of {', '.join(SUCCESS_CHOICES)}, got {r.success!r}")
    if r.mass_kg is not None and not 0 < r.mass_kg <= 50:
        raise SynthesisError(f"mass_kg must be in (0, 50] kg, got {r.mass_kg!r}")
    hand = default_hand() if r.hand is None else r.hand
    model = object_model(r.obj, r.touch_codes, frame=r.frame, units=r.units, seed=r.seed)
    if not bool(model.required.any()):
        raise SynthesisError("no hand part touches the object: every touch code is 0")
    plane = _support_plane(model, r.support_plane_z)
    cfg = (r.config or OptimizerConfig()).with_steps(r.steps)
    opt = GraspOptimizer(hand, model, cfg, plane)
    q_pre = (_pregrasp(hand, r.grasp_type) if r.pregrasp is None else torch.as_tensor(r.pregrasp)).to(hand.lower.dtype)
    t1 = time.perf_counter()
    if r.candidates is not None:
        cands = [int(c) for c in r.candidates]
        if not cands or any(not 0 <= c < 24 for c in cands):
            raise SynthesisError("candidates must be indices 0..23")
        score, source = np.zeros(24), "given"
    else:
        resolved = resolve_rotation_prior(r.rotation_prior, r.k)
        order, score, source = _rank_candidates(opt, q_pre, model, r.grasp_type, resolved, plane)
        if r.success == "holding":
            order = across_first(order, model, r.grasp_type)
        cands = [order[i % len(order)] for i in range(r.k)]
    jitter = torch.full((len(cands),), cfg.jitter_rotation)
    jitter[0] = 0.0
    for i in range(len(cands)):  # repeats of a rotation get a stronger turn
        if cands[i] in cands[:i]:
            jitter[i] = 2.5 * cfg.jitter_rotation
    t2 = time.perf_counter()
    from ccfg.synthesis.grasp_types import typical_mass

    mass = float(r.mass_kg) if r.mass_kg is not None else typical_mass(r.grasp_type)
    return PreparedRequest(r, hand, cfg, model, plane, opt, q_pre, cands, jitter, score, source,
                           {"object": t1 - t0, "rank": t2 - t1}, mass)


def synthesize_prepared(prepared: Sequence[PreparedRequest]) -> list[list[Grasp]]:
    """Optimise prepared requests together: one optimiser batch (both stages) and one evaluation for
    all their candidates (per hand model and optimiser config; requests that differ there run as
    separate batches). Returns each request's grasps, ranked as :func:`synthesize` ranks them."""
    out: list[list[Grasp]] = [[] for _ in prepared]
    groups: dict[tuple[int, OptimizerConfig], list[int]] = {}
    for i, p in enumerate(prepared):
        groups.setdefault((id(p.hand), p.config), []).append(i)
    for idx in groups.values():
        for i, grasps in zip(idx, _optimise([prepared[i] for i in idx]), strict=True):
            out[i] = grasps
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
    res = opt.run(q_start, cands, seed=[p.request.seed for p in group], jitter=jitter, obj=obj,
                  across=_across_rows(group))
    t3 = time.perf_counter()
    ev = opt.evaluate(res.q, res.rotation, res.translation, obj)
    judged = _assess(group, hand, res, ev)
    t4 = time.perf_counter()
    shared = {"stage1": res.timings["stage1"], "stage2": res.timings["stage2"], "evaluate": t4 - t3}
    if len(group) > 1:
        shared["batch_requests"] = float(len(group))
    results = []
    row = 0
    for p, n in zip(group, sizes, strict=True):
        r = p.request
        grasps = [_grasp(hand, p.model, opt, res, ev, b, str(r.grasp_type), r.seed, p.score, p.source, judged[b])
                  for b in range(row, row + n)]
        row += n
        ranked = rank_grasps(grasps)
        total = p.timings["object"] + p.timings["rank"] + time.perf_counter() - t2
        for g in ranked:
            g.timings = {"total": total, **p.timings, **shared}
        results.append(ranked)
    return results


def _across_rows(group: list[PreparedRequest]) -> torch.Tensor | None:
    """``[B, 3]`` the handle axis of each row of a ``success="holding"`` wrap-type request (zero
    elsewhere), or ``None`` when no row has one."""
    from ccfg.synthesis.grasp_types import grip_axis

    rows, any_axis = [], False
    for p in group:
        axis = None
        if p.request.success == "holding":
            axis = grip_axis(str(p.request.grasp_type), p.model.points.numpy().astype(np.float64), p.model.bits.numpy())
        any_axis |= axis is not None
        rows += [np.zeros(3) if axis is None else axis] * len(p.candidates)
    return torch.tensor(np.stack(rows), dtype=torch.float32) if any_axis else None


def _assess(group: list[PreparedRequest], hand: ShadowHand, res, ev) -> list:
    """Each row's :class:`~ccfg.synthesis.grasp_types.Assessment`, for rows of ``success="holding"``
    requests that pass contact and penetration (``None`` for the others: they fail anyway)."""
    from ccfg.synthesis.grasp_types import assess

    rows = [(b, p) for b, p in enumerate(p for p in group for _ in p.candidates)]
    todo = [(b, p) for b, p in rows if p.request.success == "holding" and bool(ev.success[b])]
    out: list = [None] * len(rows)
    if not todo:
        return out
    idx = torch.tensor([b for b, _ in todo])
    with torch.no_grad():
        pts_t, nrm_t = hand.surface_points(res.q[idx], res.translation[idx], res.rotation[idx], with_normals=True)
    pts, nrm = pts_t.double().numpy(), nrm_t.double().numpy()
    for i, (b, p) in enumerate(todo):
        out[b] = assess(pts[i], nrm[i], res.rotation[b].double().numpy(), p.model, str(p.request.grasp_type),
                        p.mass_kg)
    return out


def synthesize_many(requests: Sequence[GraspRequest]) -> list[list[Grasp]]:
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


#: Within :func:`deferred_synthesis`: where :func:`synthesize` hands its prepared request.
_DEFERRED: ContextVar[Callable[[PreparedRequest], list[Grasp]] | None] = ContextVar("ccfg_deferred_synthesis",
                                                                                     default=None)


@contextmanager
def deferred_synthesis(run: Callable[[PreparedRequest], list[Grasp]]) -> Iterator[None]:
    """Within this context (this thread's), :func:`synthesize` prepares its request as always (input
    errors raise in the caller) but returns ``run(prepared)`` instead of optimising it alone.

    For a caller that runs several tasks, each in a thread of its own, and wants their syntheses
    in one batch: ``run`` collects the prepared requests, runs them with :func:`synthesize_prepared`
    and hands each its grasps (the service's in-process worker, :mod:`ccfg.service.workers.backends`).
    """
    token = _DEFERRED.set(run)
    try:
        yield
    finally:
        _DEFERRED.reset(token)


def synthesize(obj: ObjectInput, touch_codes: PartCodes | None = None, grasp_type: str | None = None,
               k: int = 8, seed: int = 0, *, frame: FrameChoice = "pca", units: str = "m",
               rotation_prior: RotationPriorChoice = "none", support_plane_z: float | None = None,
               steps: int | tuple[int, int] | None = None, hand: ShadowHand | None = None,
               pregrasp: torch.Tensor | None = None, config: OptimizerConfig | None = None,
               candidates: list[int] | None = None, success: SuccessChoice = "holding",
               mass_kg: float | None = None) -> list[Grasp]:
    """Synthesise ``k`` functional grasps, best first (:func:`rank_grasps`: successes first, then by final energy).

    The one-request case of :func:`synthesize_many`.

    Args:
        obj: a LabelledMesh, an ObjectModel or a PointSet (see the module docstring).
        touch_codes: for a LabelledMesh, one code per part (list in part order, or ``{part: code}``).
        grasp_type: one of the nine grasp types (selects the pre-grasp).
        k: candidates optimised together (the top ``k`` rotations; beyond 24 they repeat, jittered).
        seed: seeds jitter and sampling (same inputs and seed, same grasps).
        frame: ``"pca"``, ``"canonical"``, or an ObjectFrame (caller -> normalised).
        units: ``"m"`` or ``"mm"``, the caller's length unit.
        rotation_prior: ``"none"`` (geometric heuristic), ``"default"``, a checkpoint Path or a RotationPrior.
        support_plane_z: the object rests on the plane ``z = support_plane_z`` of the caller's frame
            (caller units); no hand point goes below it.
        steps: ``(stage1, stage2)`` steps, or a total split 1:2; default the config's.
        hand: the hand model (default: a shared float32 one).
        pregrasp: ``[22]`` pre-grasp joints overriding the grasp type's.
        config: optimiser settings.
        candidates: explicit rotation candidates (0..23) instead of the ranked top ``k``.
        success: what ``success`` means (:data:`SuccessChoice`): ``"holding"`` or ``"contact"`` (as before).
        mass_kg: the object's mass for the holding measure (default: the grasp type's typical mass).

    Returns:
        ``k`` (or ``len(candidates)``) :class:`Grasp` objects; ``success`` is false, with a
        ``reason``, for those missing the contact, penetration, grasp-type or holding test (the best
        attempt still comes back).
    """
    prepared = prepare(GraspRequest(obj, touch_codes, grasp_type, k, seed, frame, units, rotation_prior,
                                    support_plane_z, steps, hand, pregrasp, config, candidates, success, mass_kg))
    deferred = _DEFERRED.get()
    if deferred is not None:
        return deferred(prepared)
    return synthesize_prepared([prepared])[0]


def _grasp(hand, obj: ObjectModel, opt: GraspOptimizer, res, ev, b: int, grasp_type: str, seed: int,
           score: np.ndarray, source: str, judged=None) -> Grasp:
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
    terms = {k: float(v[b]) for k, v in res.terms.items()}
    energy = {k: w[k] * v for k, v in terms.items()}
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
    k = int(res.candidate[b])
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
        energy=energy, energy_terms=terms, energy_weights={k2: float(v) for k2, v in w.items()},
        link_distances=links, touch_satisfaction=float(ev.touch_satisfaction[b]),
        penetration_m=float(ev.penetration[b]),
        rotation_candidate={"index": k, "description": describe_candidate(k), "source": source,
                            "score": float(score[k])},
        criterion=None if judged is None else judged.criterion.as_dict(),
        holding=None if judged is None else judged.holding.as_dict(),
        timings={},
    ))
