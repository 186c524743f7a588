"""Another validation fold (issue 21): the validation split of ``ccfg eval touch-codes`` with other seeds, so the
method choice is not one draw of 8 stand-in categories. Run:
``CCFG_HOME=/work/home .venv/bin/python reports/touch_codes_validation/fold.py SEED`` (writes ``fold<SEED>.json``
beside it; about 7 minutes on 2 cores, most of it retraining the classifier and GAT without the stand-ins once).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch

from ccfg.kg.machine import describe_text
from ccfg.kg.progress import progress_bar
from ccfg.kg.settings import get_settings
from ccfg.kg.store.db import make_engine
from ccfg.models.transfer.evaluate.validation import run_validation

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    torch.set_num_threads(1)
    r = run_validation(make_engine(), get_settings().home, Path("models/weights"), progress_bar, seed=seed)
    r |= {"command": f"CCFG_HOME=... .venv/bin/python reports/touch_codes_validation/fold.py {seed}",
          "machine": describe_text(), "seed": seed}
    (HERE / f"fold{seed}.json").write_text(json.dumps(r, indent=1) + "\n")
    c = r["candidates"]
    for k in ("gat", "gat embedding", "gat z_only", "gat embedding + z_only", "retrieval all k3", "retrieval gt2 k3", "fused 0.75 all k3",
              "fused embedding 0.75 all k3", "fused embedding 0.5 all k3", "retrieval all v2 k3",
              *(f"gat embedding top2 {u}" for u in (0.5, 0.75, 0.9)),
              *(f"fused embedding top2 {u} 0.75 all k3" for u in (0.5, 0.75, 0.9))):
        print(k, {m: round(100 * c[k][m], 1) for m in ("seen", "unseen", "mean")})
    print("choice", r["choice"], "served", r["served"])
