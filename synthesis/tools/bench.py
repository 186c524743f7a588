"""``ccfg bench grasp`` and ``ccfg bench fk``: how long one grasp and a batch of 8 take on a fixed set
of test objects, and how fast the hand's forward kinematics is against pytorch-kinematics.

Ten catalog test objects of different categories and grasp types are generated from their
generators (no store needed). Per object, building the optimiser's object model (sampling, frame
and the nearest-sample grid the energy looks points up in: "preprocessing") is timed apart; then,
after one warm-up, each object is synthesised ``runs`` times with one candidate and with eight, and
every run is timed whole (ranking the rotation candidates, both optimisation stages, evaluation).
Reported: medians (p50) and p90 over all runs, and per object.

Both meanings of ``success`` are timed in the same run, each run of one beside the same run of the
other (:data:`~ccfg.synthesis.synthesize.SuccessChoice`): ``"holding"`` (the default: grasp-type
criteria, the across-the-palm term and the holding measure) is the top-level figure, ``"contact"``
(the synthesiser before them) is under ``contact`` with the ratio beside it.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import torch

from ccfg.kg.catalog.build import plan_tasks
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.machine import describe_text
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.hand.kinematics import pose_matrix, transform_points
from ccfg.synthesis.hand.shadow_hand import ROOT_BODY, ShadowHand, mjcf_xml
from ccfg.synthesis.rotation import matrix_to_rotation_6d
from ccfg.synthesis.synthesize import RotationPriorChoice, SuccessChoice

#: Ten categories spanning the nine grasp types, seen and unseen.
BENCH_CATEGORIES = ("hammer", "drill", "flashlight", "trigger_sprayer", "mug", "mouse", "pen", "scissors",
                    "key", "lotion_pump")


def bench_objects() -> list[tuple[str, Any, list[int], str]]:
    """``(key, labelled mesh, part codes, grasp type)`` of the first test object of each bench category."""
    onto = default_ontology()
    tasks: dict[str, Any] = {}
    for t in plan_tasks(onto):
        if t.split == "test":
            tasks.setdefault(t.category, t)
    out = []
    for cat in BENCH_CATEGORIES:
        t = tasks[cat]
        c = onto.categories[cat]
        out.append((t.key, generate(cat, t.seed).mesh, [p.touch_code for p in c.parts], c.grasp_type))
    return out


def _stats(times: list[float]) -> dict[str, float]:
    s = sorted(times)
    return {"p50_s": statistics.median(s), "p90_s": s[min(len(s) - 1, round(0.9 * (len(s) - 1)))],
            "min_s": s[0], "runs": len(s)}


def bench_grasp(runs: int = 5, rotation_prior: RotationPriorChoice = "default",
                progress: Callable[[int, int, str], None] | None = None,
                success: Sequence[SuccessChoice] = ("holding", "contact")) -> dict[str, Any]:
    """Time the synthesis of the bench objects under each ``success`` meaning; returns the JSON-able result."""
    from ccfg.synthesis.optimizer import GraspOptimizer
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import GraspTarget, default_hand, object_model, synthesize

    torch.set_num_threads(1)
    hand = default_hand()  # built once, outside the timings
    objects = bench_objects()
    pre: list[float] = []
    single: dict[str, list[float]] = {m: [] for m in success}
    batch8: dict[str, list[float]] = {m: [] for m in success}
    per_object: dict[str, Any] = {}
    for i, (key, lm, codes, grasp_type) in enumerate(objects):
        t0 = time.perf_counter()
        obj = object_model(lm, codes, frame="canonical")
        GraspOptimizer(hand, obj)  # builds and caches the object's nearest-sample grid
        target = GraspTarget(obj=obj, grasp_type=grasp_type)
        pre.append(time.perf_counter() - t0)
        times: dict[tuple[str, int], list[float]] = {(m, k): [] for m in success for k in (1, 8)}
        for k in (1, 8):
            for m in success:  # warm-up
                synthesize(target, GraspOptions(k=k, seed=0, rotation_prior=rotation_prior, success=m))
            for r in range(runs):
                for m in success:
                    t0 = time.perf_counter()
                    synthesize(target, GraspOptions(k=k, seed=r, rotation_prior=rotation_prior, success=m))
                    times[m, k].append(time.perf_counter() - t0)
        per_object[key] = {"grasp_type": grasp_type, "preprocess_s": pre[-1]}
        for m in success:
            single[m] += times[m, 1]
            batch8[m] += times[m, 8]
            suffix = "" if m == success[0] else f"_{m}"
            per_object[key] |= {f"single_p50_s{suffix}": statistics.median(times[m, 1]),
                                f"batch8_p50_s{suffix}": statistics.median(times[m, 8])}
        if progress:
            progress(i + 1, len(objects), key)
    first = success[0]
    others: dict[str, Any] = {m: {"single": _stats(single[m]), "batch8": _stats(batch8[m]),
                  "ratio_single": statistics.median(single[first]) / statistics.median(single[m]),
                  "ratio_batch8": statistics.median(batch8[first]) / statistics.median(batch8[m])}
              for m in success[1:]}
    return {
        "single": _stats(single[first]), "batch8": _stats(batch8[first]), "preprocess": _stats(pre),
        "success": first, **others,
        "per_object": per_object,
        "settings": {"runs_per_object": runs, "warmup_runs": 1, "rotation_prior": str(rotation_prior),
                     "torch_threads": torch.get_num_threads(), "success": list(success),
                     "ratios": f"{first} / other, p50 over all runs, measured side by side"},
        "machine": describe_text(),
    }


def build_pk_chain(mjcf_xml: str, root: str, dtype: torch.dtype = torch.float32):
    """A ``pytorch_kinematics`` chain of the MJCF string ``mjcf_xml`` rooted at body ``root``.

    pytorch-kinematics 0.10.0 keys its MuJoCo joint-type map by ``mjtJoint`` members, which the
    ``numpy.int32`` joint types of mujoco 4 do not compare equal to; the map is replaced by one keyed
    by plain ints first (idempotent). The root frame keeps its
    MJCF offset to its parent, so compare transforms relative to the root's.
    """
    import pytorch_kinematics as pk
    import pytorch_kinematics.mjcf as pk_mjcf

    pk_mjcf.JOINT_TYPE_MAP = {int(k): v for k, v in pk_mjcf.JOINT_TYPE_MAP.items()}
    return pk.build_chain_from_mjcf(mjcf_xml, body=root).to(dtype=dtype)


def median_step_ms(step: Callable[[], None], n_steps: int = 200, repeats: int = 7) -> float:
    """Median over ``repeats`` of the mean wall time (ms) of ``step`` over ``n_steps`` calls."""
    for _ in range(10):
        step()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_steps):
            step()
        times.append((time.perf_counter() - t0) / n_steps * 1e3)
    return statistics.median(times)


def bench_fk(batch_sizes: Sequence[int] = (1, 8), n_steps: int = 200, repeats: int = 7) -> dict[str, float]:
    """Time FK + backward of the Shadow hand's surface points for this module and pytorch-kinematics.

    Returns:
        ``{"native_b1": ms, "pk_b1": ms, ...}``: median ms per step.
    """
    hand = ShadowHand()
    chain = build_pk_chain(mjcf_xml(), ROOT_BODY)
    frames = [chain.frame_to_idx[n] for n in hand.touch_links]
    root_inv = torch.linalg.inv(chain.forward_kinematics_tensor(torch.zeros(1, 22))[chain.frame_to_idx[ROOT_BODY], 0])
    points = hand.surface_points_local
    out: dict[str, float] = {}
    for batch in batch_sizes:
        gen = torch.Generator().manual_seed(0)
        q = hand.random_q(batch, generator=gen).requires_grad_(True)
        t = torch.zeros(batch, 3, requires_grad=True)
        r6 = matrix_to_rotation_6d(torch.eye(3).expand(batch, 3, 3)).clone().requires_grad_(True)

        def native(q: torch.Tensor = q, t: torch.Tensor = t, r6: torch.Tensor = r6) -> None:
            hand.surface_points(q, t, r6).square().sum().backward()

        def reference(q: torch.Tensor = q, t: torch.Tensor = t, r6: torch.Tensor = r6) -> None:
            tf = chain.forward_kinematics_tensor(q)[frames].transpose(0, 1)  # [B, 16, 4, 4]
            world = torch.matmul(pose_matrix(t, r6).unsqueeze(1), root_inv @ tf)
            transform_points(world, points).square().sum().backward()

        out[f"native_b{batch}"] = median_step_ms(native, n_steps, repeats)
        out[f"pk_b{batch}"] = median_step_ms(reference, n_steps, repeats)
    return out
