"""``ccfg bench grasp``: how long one grasp and a batch of 8 take, on a fixed set of test objects.

Ten catalog test objects of different categories and grasp types are generated from their
generators (no store needed). Per object, building the optimiser's object model (sampling, frame
and the nearest-sample grid the energy looks points up in: "preprocessing") is timed apart; then, after one warm-up, each object is synthesised
``runs`` times with one candidate and with eight, and every run is timed whole (ranking the
rotation candidates, both optimisation stages, evaluation). Reported: medians (p50) and p90 over
all runs, and per object.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch

from ccfg.kg.catalog.build import plan_tasks
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology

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


def bench_grasp(runs: int = 5, rotation_prior: str | None = "default",
                progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Time the synthesis of the bench objects; returns the JSON-able result."""
    from ccfg.synthesis.optimizer import GraspOptimizer
    from ccfg.synthesis.synthesize import default_hand, object_model, synthesize

    torch.set_num_threads(1)
    hand = default_hand()  # built once, outside the timings
    objects = bench_objects()
    pre, single, batch8 = [], [], []
    per_object: dict[str, Any] = {}
    for i, (key, lm, codes, grasp_type) in enumerate(objects):
        t0 = time.perf_counter()
        obj = object_model(lm, codes, frame="canonical")
        GraspOptimizer(hand, obj)  # builds and caches the object's nearest-sample grid
        pre.append(time.perf_counter() - t0)
        times: dict[int, list[float]] = {1: [], 8: []}
        for k in (1, 8):
            synthesize(obj, grasp_type=grasp_type, k=k, seed=0, rotation_prior=rotation_prior)  # warm-up
            for r in range(runs):
                t0 = time.perf_counter()
                synthesize(obj, grasp_type=grasp_type, k=k, seed=r, rotation_prior=rotation_prior)
                times[k].append(time.perf_counter() - t0)
        single += times[1]
        batch8 += times[8]
        per_object[key] = {"grasp_type": grasp_type, "preprocess_s": pre[-1],
                           "single_p50_s": statistics.median(times[1]), "batch8_p50_s": statistics.median(times[8])}
        if progress:
            progress(i + 1, len(objects), key)
    return {
        "single": _stats(single), "batch8": _stats(batch8), "preprocess": _stats(pre),
        "per_object": per_object,
        "settings": {"runs_per_object": runs, "warmup_runs": 1, "rotation_prior": rotation_prior,
                     "torch_threads": torch.get_num_threads()},
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, torch {torch.__version__}",
    }
