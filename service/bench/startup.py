"""How long the command line takes to start: ``ccfg --help`` and a cold ``ccfg grasp``.

Each run is a fresh process (nothing cached in memory; the operating system's file cache is warm
after the first run, which is what a user calling the CLI twice sees). For the grasp, the overhead is
the process's wall time minus the synthesis time the grasp JSON itself reports (``timings.total``):
imports, loading the hand model, the store look-up and the rotation prior. Medians of ``runs``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

from ccfg.kg.machine import describe_text
from ccfg.service.types import JsonObject


def _ccfg(*args: str) -> tuple[float, str]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ccfg.service.cli", *args], capture_output=True, text=True,
                       env=os.environ.copy())
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"ccfg {' '.join(args)} failed: {r.stderr.strip()[-300:]}")
    return wall, r.stdout


def bench_startup(key: str, runs: int = 5) -> JsonObject:
    """``{"help_s": {...}, "grasp": {"wall_s", "synthesis_s", "overhead_s"}, ...}``, medians over ``runs``."""
    help_s = [_ccfg("--help")[0] for _ in range(runs)]
    walls, synth = [], []
    for _ in range(runs):
        wall, out = _ccfg("grasp", "--object", key, "--candidates", "1", "--json")
        walls.append(wall)
        synth.append(float(json.loads(out)["grasps"][0]["timings"]["total"]))
    over = [w - s for w, s in zip(walls, synth)]
    return {
        "help_s": {"p50": statistics.median(help_s), "min": min(help_s)},
        "grasp": {"object": key, "candidates": 1, "wall_p50_s": statistics.median(walls),
                  "synthesis_p50_s": statistics.median(synth), "overhead_p50_s": statistics.median(over),
                  "overhead_min_s": min(over)},
        "runs": runs,
        "machine": describe_text(),
    }
