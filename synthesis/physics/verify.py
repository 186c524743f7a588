"""Physics in the loop: the ranked grasp candidates checked by a fast simulated trial before answering.

:func:`verify_grasps` simulates the candidates in rank order with the *verify trial* on all six gravity
axes (:data:`~ccfg.synthesis.physics.protocol.SIX_AXES`; a candidate stops at its first axis that fails)
until one holds on all six or the time budget is spent. Every candidate simulated carries
``verified`` (:class:`~ccfg.synthesis.grasp.VerifiedRecord`), the others ``None``; the held ones rank
first, then those held on some axes (more first), then those not simulated, then those that failed
on the first axis (:func:`_standing`), and ``rank`` is renumbered. Many candidates filtered in simulation is how the
field's synthesisers get grasps that hold (DexGraspNet validates its candidates in Isaac Gym, each of
six gravity directions held for a while; Get a Grip keeps the grasps that survive its simulated shakes;
DexGraspBench runs pregrasp -> grasp -> squeeze then six external-force directions): here the check runs
per request, within a budget.

The verify trial (:func:`verify_trial`) is the success protocol of :mod:`ccfg.synthesis.physics.runner`
made cheap, chosen on training objects against the full protocol (``reports/verify/agreement.json``):

* MuJoCo (:data:`SIMULATOR`), stepping :data:`TIME_STEP_S` instead of 2 ms
  (:func:`~ccfg.synthesis.physics.mujoco_world.time_step`);
* a shorter protocol, :data:`VERIFY_PROTOCOL` (the lift and disturbance phases cut short, the
  disturbance direction redrawn more often), with its own disturbance seed :data:`VERIFY_SEED` (the
  evaluation's is 0: a grasp is never checked and then judged on the same pushes);
* a coarser collision shape made at once (:func:`verify_body`): the surface clustered into at most
  :data:`MAX_PIECES` convex hulls of at most :data:`MAX_VERTICES` vertices
  (:func:`~ccfg.synthesis.physics.assets.cluster_pieces`, ~0.1 s, where the full decomposition takes 1-15 s
  per new mesh), at the request's mass (uniform solid).

Verdicts are cached on disk under ``$CCFG_HOME/cache/physics/verify`` (the physics cache), one small
JSON file per grasp and axis, keyed by the grasp's joints, palm pose and execution targets, the mesh,
the mass, the verify protocol and settings and
:data:`~ccfg.synthesis.physics.simulate.PHYSICS_VERSION` -- never in stored answers (answers expire, a
verdict of the same grasp of the same object does not). Units: metres, seconds, degrees where named.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ccfg.synthesis.options import OptionsError
from ccfg.synthesis.physics.protocol import PROTOCOL, SIX_AXES, Protocol

if TYPE_CHECKING:
    from ccfg.synthesis.grasp import Grasp
    from ccfg.synthesis.physics.scene import ObjectBody
    from ccfg.synthesis.physics.simulate import Simulator

#: The simulator of the verify trial (the evaluation's Table 2 row is pybullet's: verify-on figures are
#: judged by pybullet, the simulator verify does not use).
SIMULATOR: Simulator = "mujoco"
#: The verify trial's MuJoCo time step (s); every phase of :data:`VERIFY_PROTOCOL` is a whole number of steps
#: (on the 96 training grasps of ``reports/verify/agreement.json`` 2 ms agreed with the full protocols one
#: grasp more often, at twice the cost).
TIME_STEP_S = 0.005
#: The verify trial: the full protocol's grasp and squeeze phases, then a 0.8 s lift (0.4 s ramp) and 1.0 s of
#: disturbances redrawn every 0.2 s (the full protocol: 5 s lift, 5 s of disturbances every 0.5 s), judged
#: stricter -- held if the object moved less than 1 cm and turned less than 15 deg (the full protocol: 2 cm,
#: 20 deg): a grasp that creeps in the short trial fails in the long one. Chosen on training grasps.
VERIFY_PROTOCOL = PROTOCOL.replace(lift_s=0.8, lift_ramp_s=0.4, disturb_s=1.0, disturb_period_s=0.2,
                                   max_translation_m=0.01, max_rotation_deg=15.0)
#: The verify trial's disturbance seed (the evaluation uses 0).
VERIFY_SEED = 1
#: The verify trial's collision shape: at most this many convex pieces, each of at most this many vertices,
#: made by clustering the surface at once (``"cluster"``) or by :func:`~ccfg.synthesis.physics.assets.coarse_pieces`
#: from the full decomposition (``"coarse"``: agrees better, 90.6 % with MuJoCo's full protocol on the training
#: grasps against 85.4 %, but its V-HACD and refinement take 1-15 s per new mesh, more than a request's budget).
MAX_PIECES, MAX_VERTICES, SHAPE = 12, 32, "cluster"
#: ``"cluster"``: the surface is cut into this many times :data:`MAX_PIECES` chunks, merged back by added volume.
OVERSAMPLE = 1
#: The axes a candidate must hold, in the order tried.
AXES: tuple[str, ...] = SIX_AXES
#: What a verified answer says when it has no mesh to simulate (a bare point cloud).
NEEDS_MESH = "verify needs a mesh: a point set has none, so no candidate was simulated"


def settings() -> dict[str, Any]:
    """Everything that decides a verify verdict besides the grasp, the object and its mass (for reports
    and the cache key)."""
    from ccfg.synthesis.physics import mujoco_world
    from ccfg.synthesis.physics.assets import CLUSTER_SAMPLES, VHACD_PARAMS, refine_params
    from ccfg.synthesis.physics.simulate import PHYSICS_VERSION

    with mujoco_world.time_step(TIME_STEP_S):
        sim = mujoco_world.settings()
    return {"simulator": SIMULATOR, "physics_version": PHYSICS_VERSION, "protocol": VERIFY_PROTOCOL.as_dict(),
            "seed": VERIFY_SEED, "shape": SHAPE, "oversample": OVERSAMPLE, "max_pieces": MAX_PIECES,
            "max_vertices": MAX_VERTICES,
            "cluster_samples": CLUSTER_SAMPLES, "mujoco": sim,
            "vhacd": VHACD_PARAMS, "refine": refine_params()}


def verify_body(mesh: Any, mass_kg: float | None, home: Path | None = None, *, max_pieces: int = MAX_PIECES,
                max_vertices: int = MAX_VERTICES, shape: str = SHAPE, oversample: int = OVERSAMPLE) -> ObjectBody:
    """The verify trial's rigid body: its convex pieces (cached; ``shape``: ``"cluster"``,
    :func:`~ccfg.synthesis.physics.assets.cluster_pieces`, or ``"coarse"``, the full decomposition merged
    by :func:`~ccfg.synthesis.physics.assets.coarse_pieces`) and a uniform solid of ``mass_kg`` kg (``None``:
    the default density). ``mesh``: trimesh or LabelledMesh, caller frame, metres."""
    from ccfg.synthesis.physics.assets import (
        as_trimesh,
        cluster_decomposition_file,
        coarse_decomposition_file,
        read_pieces,
    )
    from ccfg.synthesis.physics.mass import mass_properties
    from ccfg.synthesis.physics.scene import ObjectBody

    tm = as_trimesh(mesh)
    props = mass_properties(tm, mass=mass_kg) if mass_kg is not None else mass_properties(tm)
    if shape == "cluster":
        path = cluster_decomposition_file(tm, max_pieces, max_vertices, home, oversample)
    elif shape == "coarse":
        path = coarse_decomposition_file(tm, max_pieces, max_vertices, home)
    else:
        raise ValueError(f"unknown verify shape {shape!r}; use cluster or coarse")
    return ObjectBody(read_pieces(path), path, props)


@dataclass(frozen=True)
class AxisVerdict:
    """One verify trial: held or not under gravity along ``axis``, how far the object moved (m) and turned
    (deg) relative to the palm, why it failed, and its wall seconds (those of the original run when cached)."""

    axis: str
    held: bool
    drift_m: float
    rotation_deg: float
    reason: str | None
    wall_s: float
    cached: bool = False


def verify_trial(grasp: Any, mesh: Any, body: ObjectBody, axis: str, seed: int = VERIFY_SEED, *,
                 protocol: Protocol = VERIFY_PROTOCOL, dt: float = TIME_STEP_S) -> AxisVerdict:
    """Run the verify trial once (one gravity axis) on a :class:`~ccfg.synthesis.grasp.Grasp` or a
    :class:`~ccfg.synthesis.physics.scene.HandPose` (caller frame, metres), uncached (``protocol`` and
    ``dt``: the trial's, changed only to measure other settings)."""
    from ccfg.synthesis.physics import mujoco_world
    from ccfg.synthesis.physics.simulate import TrialSpec, simulate

    t0 = time.perf_counter()
    with mujoco_world.time_step(dt):
        res = simulate(grasp, mesh, simulator=SIMULATOR, body=body,
                       trials=TrialSpec(gravity_axes=(axis,), seed=seed, protocol=protocol))
    t = res.trials[0]
    return AxisVerdict(axis, bool(t.success), float(t.translation_m), float(t.rotation_deg), t.reason,
                       time.perf_counter() - t0)


# ------------------------------------------------------------------------------ the cache
def mesh_digest(mesh: Any) -> str:
    """sha256 of the mesh's vertices and faces (:func:`~ccfg.synthesis.physics.assets.mesh_key`)."""
    from ccfg.synthesis.physics.assets import as_trimesh, mesh_key

    tm = as_trimesh(mesh)
    return mesh_key(np.asarray(tm.vertices), np.asarray(tm.faces))


def grasp_digest(grasp: Any) -> str:
    """sha256 of what a trial executes: the joints, the palm pose and, on a schema-2 grasp, its
    execution targets (pre-grasp, grasp, squeeze)."""
    from ccfg.synthesis.physics.scene import HandPose

    if isinstance(grasp, HandPose):
        q, palm, execution = grasp.q, grasp.palm, grasp.execution
    else:
        q, palm, execution = grasp.joint_positions, grasp.palm_pose.matrix, grasp.execution
    h = hashlib.sha256(np.asarray(q, dtype="<f8").tobytes() + np.asarray(palm, dtype="<f8").tobytes())
    if execution is not None:
        h.update(json.dumps(execution.model_dump(), sort_keys=True).encode())
    return h.hexdigest()


class VerdictCache:
    """Verify verdicts on disk, one JSON file per (grasp, mesh, mass, axis, seed, settings) key.

    Writes go to a temporary file renamed into place (concurrent workers never read half a verdict); a
    file that cannot be read is a miss.
    """

    def __init__(self, home: Path | None = None):
        from ccfg.synthesis.physics.assets import cache_dir

        self.folder = cache_dir("verify", home)
        self._settings = hashlib.sha256(json.dumps(settings(), sort_keys=True, default=str).encode()).hexdigest()
        self.hits = self.misses = 0

    def key(self, grasp_key: str, mesh_key: str, mass_kg: float | None, axis: str, seed: int) -> str:
        text = json.dumps([grasp_key, mesh_key, None if mass_kg is None else repr(float(mass_kg)), axis, int(seed),
                           self._settings])
        return hashlib.sha256(text.encode()).hexdigest()

    def _path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key[2:34]}.json"

    def get(self, key: str) -> AxisVerdict | None:
        try:
            doc = json.loads(self._path(key).read_text())
            out = AxisVerdict(**doc, cached=True)
        except (OSError, ValueError, TypeError):
            self.misses += 1
            return None
        self.hits += 1
        return out

    def put(self, key: str, verdict: AxisVerdict) -> None:
        path = self._path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        doc = {k: v for k, v in verdict.__dict__.items() if k != "cached"}
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps(doc))
        os.replace(tmp, path)


# ------------------------------------------------------------------------------ verify
def _record(verdicts: list[AxisVerdict], seconds: float) -> dict[str, Any]:
    """A :class:`~ccfg.synthesis.grasp.VerifiedRecord`'s fields from one candidate's trials."""
    held = [v.axis for v in verdicts if v.held]
    return {"simulator": SIMULATOR, "axes_held": held, "axes_tried": [v.axis for v in verdicts],
            "held": len(held) == len(AXES), "drift_m": max(v.drift_m for v in verdicts),
            "rotation_deg": max(v.rotation_deg for v in verdicts), "seconds": round(seconds, 4),
            "cached": all(v.cached for v in verdicts)}


def _failure_note(verdicts: list[AxisVerdict]) -> str:
    """Why a tried candidate is not verified, in words."""
    bad = next((v for v in verdicts if not v.held), None)
    if bad is None:
        return (f"verify: held on {len(verdicts)} of {len(AXES)} gravity axes ({', '.join(v.axis for v in verdicts)}) "
                "before the budget ran out")
    return (f"verify: did not hold with gravity along {bad.axis} ({bad.reason}: drift {bad.drift_m * 1000:.0f} mm, "
            f"turn {bad.rotation_deg:.0f} deg)")


def _with_note(reason: str | None, note: str) -> str:
    return note if not reason else f"{reason}; {note}"


def _standing(record: tuple[dict[str, Any], list[AxisVerdict]] | None) -> tuple[int, int]:
    """Sort key of a candidate after the check (a stable sort keeps the old order within a class): held on
    every axis; held on some (more axes first: the axes are tried -z first, so these at least hold under
    the usual gravity); not simulated (the budget ran out: unknown); failed on the first axis (known bad)."""
    if record is None:
        return (2, 0)
    n = len(record[0]["axes_held"])
    if record[0]["held"]:
        return (0, 0)
    return (1, -n) if n else (3, 0)


def verify_grasps(grasps: list[Grasp], mesh_m: Any, *, mass_kg: float | None, budget_s: float,
                  seed: int = VERIFY_SEED, home: Path | None = None, trial: Any = None) -> list[Grasp]:
    """Check ranked candidates in simulation (see the module docstring); returns them re-ranked.

    Args:
        grasps: one request's candidates, best first (their ``rank`` order).
        mesh_m: the object (trimesh or LabelledMesh) in the grasps' caller frame, metres.
        mass_kg: the object's mass (kg) for the verify body; ``None``: the default density.
        budget_s: wall seconds for the whole check (body, trials); a trial started in time runs to its end.
        seed: the disturbance seed (default :data:`VERIFY_SEED`, never the evaluation's 0).
        home: the physics cache's home (default ``$CCFG_HOME``).
        trial: ``trial(grasp, mesh, body, axis, seed) -> AxisVerdict`` (default :func:`verify_trial`; tests).

    Returns:
        The same grasps: those held on all six axes first, then those held on some (more axes first),
        then those not simulated, then those that failed on the first axis (each class in its old
        order; :func:`_standing`), ``rank`` renumbered; each simulated one with ``verified`` set (and,
        when it did not hold, a note appended to its ``reason``), the others ``verified=None``;
        ``timings["verify"]``: the check's seconds. When none held, the first grasp's ``reason`` says so
        plainly (``"verify: none of the N candidates simulated held ..."``).
    """
    from ccfg.synthesis.grasp import VerifiedRecord

    if not budget_s > 0:
        raise OptionsError(f"the verify budget must be > 0 s, got {budget_s!r}")
    run = trial or verify_trial
    t0 = time.perf_counter()
    cache = VerdictCache(home)
    mk = mesh_digest(mesh_m)
    body: ObjectBody | None = None
    records: dict[int, tuple[dict[str, Any], list[AxisVerdict]]] = {}
    out_of_time = False
    for i, g in enumerate(grasps):
        if out_of_time:
            break
        gk, tried = grasp_digest(g), []
        t_c = time.perf_counter()
        for axis in AXES:
            if time.perf_counter() - t0 >= budget_s:
                out_of_time = True
                break
            key = cache.key(gk, mk, mass_kg, axis, seed)
            v = cache.get(key)
            if v is None:
                if body is None:
                    body = verify_body(mesh_m, mass_kg, home)
                v = run(g, mesh_m, body, axis, seed)
                cache.put(key, v)
            tried.append(v)
            if not v.held:
                break
        if tried:
            records[i] = (_record(tried, time.perf_counter() - t_c), tried)
        if tried and records[i][0]["held"]:
            break
    for i, g in enumerate(grasps):
        if i in records:
            rec, tried = records[i]
            g.verified = VerifiedRecord.model_validate(rec)
            if not rec["held"]:
                g.reason = _with_note(g.reason, _failure_note(tried))
        else:
            g.verified = None
    spent = time.perf_counter() - t0
    for g in grasps:
        g.timings["verify"] = spent
    held = [g for i, g in enumerate(grasps) if i in records and records[i][0]["held"]]
    ranked = [grasps[i] for i in sorted(range(len(grasps)), key=lambda i: _standing(records.get(i)))]
    for rank, g in enumerate(ranked):
        g.rank = rank
    if not held and ranked:
        untried = len(grasps) - len(records)
        note = (f"verify: none of the {len(records)} candidates simulated held on all {len(AXES)} gravity axes "
                f"({spent:.1f} s of the {budget_s:g} s budget"
                + (f"; {untried} not simulated: the budget ran out" if untried else "") + ")")
        ranked[0].reason = _with_note(ranked[0].reason, note)
    return ranked


def mark_no_mesh(grasps: list[Grasp]) -> list[Grasp]:
    """Verify asked for without a mesh: every ``verified`` stays ``None`` and each reason says why."""
    for g in grasps:
        g.verified = None
        g.reason = _with_note(g.reason, NEEDS_MESH)
    return grasps
