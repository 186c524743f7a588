"""The embedding_attach row the report run measured but dropped (report.py kept only the twelve Table 1 rows):
measured again exactly as evaluate_table1 does (same test set, same seeded graph per object), put into
reports/touch_codes.json, and the Markdown regenerated."""

import json
from pathlib import Path

import numpy as np
import torch

from ccfg.kg.progress import progress_bar
from ccfg.kg.settings import get_settings
from ccfg.kg.store.db import make_engine, session_scope
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.evaluate import report as rep
from ccfg.models.transfer.evaluate.table1 import _rows_result, load_classifiers, test_nodes
from ccfg.models.transfer.evaluate.testset import QueryPlan, encode_test_set, predict_rows
from ccfg.models.transfer.predictor import TouchCodePredictor

torch.set_num_threads(1)
engine, home = make_engine(), get_settings().home
w = Path("models/weights")
predictor = TouchCodePredictor(engine, home, w, gat_path=w / ck.SERVED["gat"])
nodes = test_nodes(engine)
with session_scope(engine) as s:
    test = encode_test_set(predictor, s, nodes, load_classifiers(w))
graph_of = np.random.default_rng(0).integers(0, predictor.n_graphs, size=len(test.nodes))
predictor.use_gat(w / ck.SERVED["gat_embedding"])
with session_scope(engine) as s, progress_bar("row embedding_attach") as p:
    row = _rows_result(
        test,
        predict_rows(predictor, s, test, list(range(len(test.nodes))), QueryPlan("pointnet2", graph_of), progress=p),
    )
r = json.loads(Path("reports/touch_codes.json").read_text())
# check: the same test set and graphs give the committed PointNet++ row
predictor.use_gat(w / ck.SERVED["gat"])
with session_scope(engine) as s:
    check = _rows_result(
        test, predict_rows(predictor, s, test, list(range(len(test.nodes))), QueryPlan("pointnet2", graph_of))
    )
print(
    "PointNet++ again",
    check["seen_avg"],
    check["unseen_avg"],
    "report",
    r["rows"]["PointNet++"]["seen_avg"],
    r["rows"]["PointNet++"]["unseen_avg"],
)
rows = {}
for k, v in r["rows"].items():
    rows[k] = v
    if k == "ensemble":
        rows["embedding_attach"] = row
r["rows"] = rows
r.setdefault("missing_rows", [])
r["missing_rows"] = [m for m in r["missing_rows"] if m != "embedding_attach"]
Path("reports/touch_codes.json").write_text(json.dumps(r, indent=1) + "\n")
Path("reports/touch_codes.md").write_text(rep.markdown(r))
print("embedding_attach", row["seen_avg"], row["unseen_avg"])
