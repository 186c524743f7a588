"""Raising the auto-encoder's ceiling (issue 21, Build 3): a larger auto-encoder, its ``autoencoder_oracle``
beside the served one's, on the same test objects in one run.

The oracle decodes every test object with its *own* ``z'`` (encoded from its labels): the best any GAT could do
with that decoder (``reports/touch_codes.json`` ``autoencoder_oracle``). The candidate widens the per-point
features, the code encoder and the decoder (``point_dim`` 64 -> 96, ``code_hidden`` and ``dec_hidden``
128 -> 256) and reads 1024 code points instead of 512, trained with ``ccfg train``'s settings on the same
training objects. Run: ``CCFG_HOME=/work/home .venv/bin/python reports/touch_codes_ae/capacity.py`` (writes
``capacity.json`` beside it and the candidate's checkpoint under ``$CCFG_HOME/transfer/ae_capacity/``; about
40 minutes on 2 busy cores). The candidate is not served: serving it means retraining the classifiers and
every GAT on it.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import torch

from ccfg.kg.machine import describe_text
from ccfg.kg.settings import get_settings
from ccfg.kg.store.db import make_engine, session_scope
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.autoencoder import AEConfig
from ccfg.models.transfer.codebook import Codebook
from ccfg.models.transfer.data import load_batch
from ccfg.models.transfer.evaluate.table1 import load_classifiers, oracle, test_nodes
from ccfg.models.transfer.evaluate.testset import encode_test_set
from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.models.transfer.train.ae import AETrainConfig, train_autoencoder
from ccfg.models.transfer.train.pipeline import training_nodes

HERE = Path(__file__).resolve().parent
CANDIDATE = AEConfig(point_dim=96, code_hidden=256, dec_hidden=256, code_points=1024)


def main() -> None:
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    engine, home = make_engine(), get_settings().home
    weights = Path("models/weights")
    predictor = TouchCodePredictor(engine, home, weights, register=False)
    nodes = training_nodes(engine)
    with session_scope(engine) as s:
        data = load_batch(s, home, nodes)
        codebook = Codebook.from_store(s)
    out = home / "transfer" / "ae_capacity" / ck.SERVED["autoencoder"]
    if out.is_file():
        ae = ck.build(ck.load(out, "autoencoder"))
        train_s = None
    else:
        t = time.perf_counter()
        ae, m = train_autoencoder(data, codebook.codes, AETrainConfig(), CANDIDATE)
        train_s = time.perf_counter() - t
        ck.save(out, "autoencoder", ae.config.to_dict(), ae, ck.Provenance(m, None, {}, "capacity.py"))
    test = test_nodes(engine)
    classifiers = load_classifiers(weights, ("pointnet2",))
    result = {}
    for name, model in (("served", predictor.ae), ("candidate", ae)):
        predictor.ae = model  # the oracle needs only the auto-encoder
        with session_scope(engine) as s:
            ts = encode_test_set(predictor, s, test, classifiers)
        o = oracle(predictor, ts)
        result[name] = {"seen_avg": o["seen_avg"], "unseen_avg": o["unseen_avg"],
                        "config": asdict(model.config)}
        print(name, round(o["seen_avg"], 4), round(o["unseen_avg"], 4), flush=True)
    report = {"command": "CCFG_HOME=... .venv/bin/python reports/touch_codes_ae/capacity.py",
              "machine": describe_text(), "train_seconds": train_s, "seconds": round(time.perf_counter() - t0, 1),
              "test_objects": len(test), "oracle": result}
    (HERE / "capacity.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
