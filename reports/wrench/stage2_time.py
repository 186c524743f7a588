"""Stage-2 cost of the wrench terms: K=8 candidates of generated objects, wrench/pinch off vs on, interleaved.

Prints JSON per variant: the p50 of the optimiser's stage-2 wall seconds and of the whole run's CPU seconds
(``time.process_time``; stage 1 is the same in every variant, so differences are stage 2's), which the other
jobs on a shared machine disturb less than the wall time.

Run: ``nice -n 5 .venv/bin/python reports/wrench/stage2_time.py``
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import torch

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.synthesis.hand.shadow_hand import ShadowHand
from ccfg.synthesis.losses import EnergyWeights
from ccfg.synthesis.object_model import ObjectModel
from ccfg.synthesis.optimizer import GraspOptimizer, OptimizerConfig, OptimRows, pinch_rows
from ccfg.synthesis.pregrasp import pregrasp_q

VARIANTS = {
    "off": OptimizerConfig(),
    "wrench (every 4)": OptimizerConfig(weights=EnergyWeights(wrench=10.0)),
    "wrench (every 1)": OptimizerConfig(weights=EnergyWeights(wrench=10.0), wrench_every=1),
    "wrench+pinch (every 4)": OptimizerConfig(weights=EnergyWeights(wrench=10.0, pinch=5.0)),
}


def main(repeats: int = 5) -> None:
    torch.set_num_threads(1)
    hand = ShadowHand()
    onto = default_ontology()
    times: dict[str, list[float]] = {k: [] for k in VARIANTS}
    cpu: dict[str, list[float]] = {k: [] for k in VARIANTS}
    for cat in ("hammer", "pen", "key"):
        lm = generate(cat, 0).mesh
        c = onto.categories[cat]
        model = ObjectModel.from_mesh(lm, [c.part(n).touch_code for n in lm.part_names])
        q = pregrasp_q(hand, c.grasp_type)[None].expand(8, -1)
        for _ in range(repeats):
            for name, w in VARIANTS.items():
                opt = GraspOptimizer(hand, model, w)
                t0 = time.process_time()
                res = opt.run(OptimRows(q, list(range(8)), pinch=pinch_rows([c.grasp_type] * 8)))
                cpu[name].append(time.process_time() - t0)
                times[name].append(res.timings["stage2"])
    out = {k: {"stage2_wall_p50_s": statistics.median(v), "stage2_wall_min_s": min(v),
               "run_cpu_p50_s": statistics.median(cpu[k]), "run_cpu_min_s": min(cpu[k]), "n": len(v)}
           for k, v in times.items()}
    json.dump(out, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
