"""Do the served touch codes of Table 2's objects change with the served GAT (issue 21)? The served method is
retrieval, whose codes do not read the GAT but for the never-empty fallback (the GAT's most attended neighbours);
this predicts every object of ``ccfg eval grasps --per-category 2`` (98 catalog test objects and the YCB scans) as
that evaluation does, with ``touch_gat.pt`` and with the served ``touch_gat_embedding.pt``, and lists those whose
codes or grasp type differ. Run:
``CCFG_HOME=/work/home .venv/bin/python reports/touch_codes_gat_change/table2_codes.py``
(writes ``table2_codes.json`` beside it; about 3 minutes).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.synthesis.tools.eval_grasps import EvalConfig, select

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    torch.set_num_threads(1)
    old = TouchCodePredictor.from_settings(gat_path=Path("models/weights/touch_gat.pt"))
    old.unsure = None
    new = TouchCodePredictor.from_settings()
    items = select(EvalConfig(per_category=2))
    changed, fallbacks = [], []
    for it in items:
        mesh = it.load()[0]
        a, b = old.predict(mesh=mesh, units="m", seed=0), new.predict(mesh=mesh, units="m", seed=0)
        if a.codes != b.codes or a.grasp_type != b.grasp_type:
            changed.append([it.name, float(np.mean(np.asarray(a.codes) == np.asarray(b.codes)))])
        if a.fallback or b.fallback:
            fallbacks.append(it.name)
    out = {"objects": len(items), "changed": changed, "fallbacks": fallbacks, "served_gat": new.gat_ck.path.name}
    (HERE / "table2_codes.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out))
