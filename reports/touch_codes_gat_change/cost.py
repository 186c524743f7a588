"""The cost of the embedding relation and top-2 groups in one prediction (issue 21), side by side: the GAT of
the paper's graph with argmax groups (``touch_gat.pt``) against the served one (``touch_gat_embedding.pt``, top-2
groups below 0.75), the same 10 catalog test objects in random poses, alternating, 3 passes, methods ``gat`` and
``retrieval``. Run: ``CCFG_HOME=/work/home .venv/bin/python reports/touch_codes_gat_change/cost.py`` (writes
``cost.json`` beside it; about a minute).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.machine import describe_text
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.settings import get_settings
from ccfg.models.transfer.evaluate.bench import _random_pose
from ccfg.models.transfer.evaluate.table1 import test_nodes
from ccfg.models.transfer.predictor import PredictOptions, TouchCodePredictor

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    torch.set_num_threads(1)
    home = get_settings().home
    old = TouchCodePredictor.from_settings(gat_path=Path("models/weights/touch_gat.pt"))
    old.unsure = None
    new = TouchCodePredictor.from_settings()
    nodes = test_nodes(new.engine)
    keys = [n.key for n in nodes[:: len(nodes) // 10]][:10]
    rng = np.random.default_rng(0)
    clouds = []
    for k in keys:
        s = load_samples(samples_path(home, k))
        rot, shift = _random_pose(rng)
        clouds.append((s["xyz"] @ rot.T + shift, s["normal"] @ rot.T))
    out: dict = {"objects": keys}
    for method in ("gat", "retrieval"):
        for p in (old, new):  # warm
            p.predict(points=clouds[0][0], normals=clouds[0][1], options=PredictOptions(method=method))
        stages: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
        for _ in range(3):
            for pts, nrm in clouds:
                for name, p in (("old", old), ("new", new)):
                    stages[name].append(
                        p.predict(points=pts, normals=nrm, options=PredictOptions(method=method)).timings
                    )
        out[method] = {n: {k: 1000 * float(np.median([s[k] for s in v])) for k in v[0]} for n, v in stages.items()}
    out["units"] = "ms, p50 per stage"
    out["machine"] = describe_text()
    (HERE / "cost.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
