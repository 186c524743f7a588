"""Speed of one simulated trial: the success protocol once (gravity -z, 10.5 s simulated) per simulator.

The best grasp of the first test object of each of :data:`BENCH_CATEGORIES` is synthesised first (not
timed), its object body built (decomposition cached, not timed); then each simulator runs the trial
``runs`` times per object. ``p50_s`` is the median wall time of a :func:`~ccfg.synthesis.physics.simulate`
call (world build + trial), ``trial_p50_s`` the trial alone, ``cpu_p50_s`` the process CPU time of the
call (the machine is shared: wall time depends on the other jobs; the load average is recorded).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ccfg.kg.machine import describe_text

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
    from ccfg.synthesis.physics.simulate import object_body, simulate
    from ccfg.synthesis.synthesize import synthesize

    load = os.getloadavg()
    objects = []
    for key, _, _ in first_objects("test", 1, list(BENCH_CATEGORIES)):
        gi = from_store(key)
        mesh = gi.mesh_in_metres()
        best = synthesize(gi.target(), GraspOptions(k=8, seed=0, rotation_prior="default"))[0]
        objects.append((key, best, mesh, object_body(mesh)))
    out: dict[str, Any] = {"per_object": {}}
    done, total = 0, len(objects) * len(simulators)
    for sim in simulators:
        wall, trial, cpu = [], [], []
        for key, grasp, mesh, body in objects:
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
    out["p50_s"] = out[simulators[0]]["p50_s"]
    out["settings"] = {"runs_per_object": runs, "objects": [o[0] for o in objects], "gravity_axes": ["-z"],
                       "simulated_s": 10.5}
    out["machine"] = describe_text()
    out["load_average"] = [round(x, 2) for x in load]
    return out
