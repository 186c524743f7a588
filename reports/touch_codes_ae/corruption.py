"""Scan-like corruption in auto-encoder training (issue 21, Builds 1 and 3): an auto-encoder trained on every
training object and one scan-like corrupted copy of each (``models/transfer/train/corruption.py``: holes, an open
end, uneven density, noise), its ``autoencoder_oracle`` beside the served one's on the test objects as they are
and on corrupted copies of them (another seed), in one run.

The candidate has the served configuration and as many optimiser steps (30 epochs over twice the objects). Run:
``CCFG_HOME=/work/home .venv/bin/python reports/touch_codes_ae/corruption.py`` (writes ``corruption.json`` beside
it and the checkpoint under ``$CCFG_HOME/transfer/ae_corruption/``; about 35 minutes on 2 busy cores). Not served:
serving it means retraining the classifiers and every GAT on it.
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
from ccfg.models.transfer.codebook import Codebook
from ccfg.models.transfer.data import load_batch, stack_batch
from ccfg.models.transfer.evaluate.table1 import load_classifiers, oracle, test_nodes
from ccfg.models.transfer.evaluate.testset import encode_test_set
from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.models.transfer.train.ae import AETrainConfig, train_autoencoder
from ccfg.models.transfer.train.corruption import ScanCorruption, corrupted_geometries
from ccfg.models.transfer.train.pipeline import training_nodes

HERE = Path(__file__).resolve().parent
CORRUPTION = ScanCorruption()


def main() -> None:
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    engine, home = make_engine(), get_settings().home
    weights = Path("models/weights")
    predictor = TouchCodePredictor(engine, home, weights, register=False)
    nodes = training_nodes(engine)
    out = home / "transfer" / "ae_corruption" / ck.SERVED["autoencoder"]
    train_s = None
    if out.is_file():
        ae = ck.build(ck.load(out, "autoencoder"))
    else:
        with session_scope(engine) as s:
            clean = load_batch(s, home, nodes)
            both = stack_batch(s, nodes + nodes, clean.geometry + corrupted_geometries(
                home, [n.key for n in nodes], seed=0, cfg=CORRUPTION))
            codebook = Codebook.from_store(s)
        t = time.perf_counter()
        cfg = AETrainConfig(epochs=AETrainConfig().epochs // 2)
        ae, m = train_autoencoder(both, codebook.codes, cfg, predictor.ae.config)
        train_s = time.perf_counter() - t
        ck.save(out, "autoencoder", ae.config.to_dict(), ae, ck.Provenance(m, None, {}, "corruption.py"))
    test = test_nodes(engine)
    classifiers = load_classifiers(weights, ("pointnet2",))
    with session_scope(engine) as s:
        corrupt_test = stack_batch(s, test, corrupted_geometries(home, [n.key for n in test], seed=1, cfg=CORRUPTION))
    result: dict = {}
    for name, model in (("served", predictor.ae), ("candidate", ae)):
        predictor.ae = model  # the oracle needs only the auto-encoder
        for split, batch in (("clean", None), ("corrupted", corrupt_test)):
            with session_scope(engine) as s:
                ts = encode_test_set(predictor, s, test, classifiers, batch=batch)
            o = oracle(predictor, ts)
            result.setdefault(name, {})[split] = {"seen_avg": o["seen_avg"], "unseen_avg": o["unseen_avg"]}
            print(name, split, round(o["seen_avg"], 4), round(o["unseen_avg"], 4), flush=True)
    report = {"command": "CCFG_HOME=... .venv/bin/python reports/touch_codes_ae/corruption.py",
              "machine": describe_text(), "train_seconds": train_s, "seconds": round(time.perf_counter() - t0, 1),
              "test_objects": len(test), "corruption": asdict(CORRUPTION), "oracle": result}
    (HERE / "corruption.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
