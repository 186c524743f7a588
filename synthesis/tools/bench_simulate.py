"""Speed of one simulated trial: the full success protocol (gravity -z) per simulator, and the verify trial.

The best grasp of the first test object of each of :data:`BENCH_CATEGORIES` is synthesised first (not
timed), its object body built (decomposition cached, not timed); then each simulator runs the full
protocol ``runs`` times per object. ``p50_s`` is the median wall time of a
:func:`~ccfg.synthesis.physics.simulate` call (world build + trial), ``trial_p50_s`` the trial alone,
``cpu_p50_s`` the process CPU time of the call (the machine is shared: wall time depends on the other
jobs; the load average is recorded). ``verify`` times the verify trial the same way
(:func:`~ccfg.synthesis.physics.verify.verify_trial`: MuJoCo, one gravity axis, its coarse body and short
protocol; the world on the cached compiled model, as :func:`~ccfg.synthesis.physics.verify.verify_grasps`
builds it for every axis after the first), with ``first_call_s`` the first call per object (the compile).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ccfg.kg.machine import describe_text
from ccfg.synthesis.physics.protocol import PROTOCOL

if TYPE_CHECKING:
    from ccfg.synthesis.physics.simulate import Simulator

BENCH_CATEGORIES = ("bottle", "drill", "mug", "knife", "flashlight")


def _stats(xs: list[float]) -> dict[str, float]:
    return {"p50_s": statistics.median(xs), "min_s": min(xs), "max_s": max(xs), "n": len(xs)}


def bench_simulate(runs: int = 3, simulators: tuple[Simulator, ...] = ("pybullet", "mujoco"),
                   progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Time the protocol; returns ``{"p50_s": pybullet p50, simulator: {...}, "per_object": ...}``."""
    from ccfg.kg.catalog.build import first_objects
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics import verify
    from ccfg.synthesis.physics.simulate import object_body, simulate
    from ccfg.synthesis.synthesize import synthesize

    load = os.getloadavg()
    objects = []
    for key, _, _ in first_objects("test", 1, list(BENCH_CATEGORIES)):
        gi = from_store(key)
        mesh = gi.mesh_in_metres()
        best = synthesize(gi.target(), GraspOptions(k=8, seed=0, rotation_prior="default"))[0]
        objects.append((key, best, mesh, object_body(mesh), verify.verify_body(mesh, gi.target().mass_kg)))
    out: dict[str, Any] = {"per_object": {}}
    done, total = 0, len(objects) * (len(simulators) + 1)
    for sim in simulators:
        wall, trial, cpu = [], [], []
        for key, grasp, mesh, body, _ in objects:
            simulate(grasp, mesh, simulator=sim, body=body)  # warm-up (imports, URDF cache)
            per = []
            for _ in range(runs):
                c0, t0 = time.process_time(), time.perf_counter()
                res = simulate(grasp, mesh, simulator=sim, body=body)
                per.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                trial.append(res.trials[0].wall_s)
            wall += per
            out["per_object"].setdefault(key, {})[sim] = {"p50_s": statistics.median(per),
                                                         "success": res.success}
            done += 1
            if progress:
                progress(done, total, f"{sim} {key}")
        out[sim] = _stats(wall) | {"trial_p50_s": statistics.median(trial), "cpu_p50_s": statistics.median(cpu)}
    wall, cpu, first = [], [], []
    for key, grasp, mesh, _, vbody in objects:
        t0 = time.perf_counter()
        verify.verify_trial(grasp, mesh, vbody, "-z")
        first.append(time.perf_counter() - t0)
        per = []
        for _ in range(runs):
            c0, t0 = time.process_time(), time.perf_counter()
            v = verify.verify_trial(grasp, mesh, vbody, "-z")
            per.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        wall += per
        out["per_object"].setdefault(key, {})["verify"] = {"p50_s": statistics.median(per), "held": v.held,
                                                           "pieces": len(vbody.pieces)}
        done += 1
        if progress:
            progress(done, total, f"verify {key}")
    out["verify"] = _stats(wall) | {"cpu_p50_s": statistics.median(cpu), "first_call_p50_s": statistics.median(first),
                                    "simulator": verify.SIMULATOR, "gravity_axes": ["-z"],
                                    "simulated_s": verify.VERIFY_PROTOCOL.duration_s, "settings": verify.settings()}
    out["p50_s"] = out[simulators[0]]["p50_s"]
    out["settings"] = {"runs_per_object": runs, "objects": [o[0] for o in objects], "gravity_axes": ["-z"],
                       "simulated_s": PROTOCOL.duration_s, "protocol": PROTOCOL.as_dict()}
    out["machine"] = describe_text()
    out["load_average"] = [round(x, 2) for x in load]
    return out
