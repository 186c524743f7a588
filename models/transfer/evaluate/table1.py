"""Table 1 on our test split, the ensemble, the paper's z-only nodes, and Ablation II.

Every GAT row is measured with its own checkpoint (trained with its relation subset) and groups from the
ontology; ``PointNet``/``PointNet++`` are the S+L+G model with groups predicted by those classifiers;
``embedding_attach`` the S+L+G model with the computed embedding relation (a query also joined to its nearest
known objects by ``z``), groups by PointNet++; ``z_only`` the S+L+G GAT trained with the paper's z-only nodes;
``ensemble`` the S+L+G model averaged over several training graphs. Each test object is attached to one
training graph drawn at random (seeded), as in the paper. Ablation II: ``test_only`` predicts every test
object in graphs of test objects alone (nobody labelled: every node enters without z'), ``random_links``
attaches each test object to as many random training-graph nodes as it would have had, with the same edge
features.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sqlalchemy.engine import Engine

from ccfg.kg.graph.assemble import build_graph
from ccfg.kg.graph.nodes import first_per_category, load_nodes
from ccfg.kg.progress import ProgressFn
from ccfg.kg.store.db import session_scope
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.classifiers import GroupClassifier
from ccfg.models.transfer.codebook import segment, smooth_decode
from ccfg.models.transfer.data import code_bits
from ccfg.models.transfer.engine import run_full
from ccfg.models.transfer.evaluate.metrics import aggregate, object_miou
from ccfg.models.transfer.evaluate.testset import QueryPlan, TestSet, encode_test_set, predict_rows, score_row
from ccfg.models.transfer.graph import graph_data
from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.models.transfer.train.pipeline import VARIANTS, variant_file

ROWS = ("No", "S", "L", "G", "S+L", "S+G", "L+G", "S+L+G", "PointNet", "PointNet++", "z_only", "ensemble")
BarFactory = Callable[[str], AbstractContextManager[ProgressFn]]


@dataclass
class EvalOptions:
    """What ``ccfg eval touch-codes`` measures."""

    weights_dir: Path
    variants_dir: Path
    seed: int = 0
    ensemble: int = 5
    per_category: int | None = None
    test_graph_nodes: int = 360
    live_category: str = "auto"
    bench_runs: int = 20


def _rows_result(test: TestSet, res: dict[int, tuple[np.ndarray, float]]) -> dict[str, Any]:
    return aggregate((test.nodes[i].category, v[1]) for i, v in res.items())


def test_nodes(engine: Engine, per_category: int | None = None) -> list:
    with session_scope(engine) as s:
        nodes = load_nodes(s, split="test", sources=["catalog"])
    return first_per_category(nodes, per_category) if per_category else nodes


def load_classifiers(weights_dir: Path, names: Sequence[str] = ("pointnet2", "pointnet")
                     ) -> dict[str, GroupClassifier]:
    out = {}
    for name in names:
        m = ck.build(ck.load(weights_dir / ck.SERVED[name], "classifier"))
        assert isinstance(m, GroupClassifier)
        out[name] = m
    return out


def evaluate_table1(engine: Engine, home: Path, opts: EvalOptions, bar: BarFactory) -> dict[str, Any]:
    """Every row of Table 1, Ablation II, classifier accuracies and the decoder check."""
    predictor = TouchCodePredictor(engine, home, opts.weights_dir, gat_path=Path(opts.weights_dir) / ck.SERVED["gat"])
    nodes = test_nodes(engine, opts.per_category)
    with session_scope(engine) as s, bar("test set") as p:
        test = encode_test_set(predictor, s, nodes, load_classifiers(opts.weights_dir), progress=p)
    rng = np.random.default_rng(opts.seed)
    graph_of = rng.integers(0, predictor.n_graphs, size=len(test.nodes))
    rows_all = list(range(len(test.nodes)))
    rows: dict[str, Any] = {}
    missing: list[str] = []
    served_gat = predictor.gat_ck.path
    for row in VARIANTS:
        path = served_gat if row == "S+L+G" else opts.variants_dir / variant_file(row)
        if path is None or not Path(path).is_file():
            missing.append(row)
            continue
        predictor.use_gat(Path(path))
        with session_scope(engine) as s, bar(f"row {row}") as p:
            res = predict_rows(predictor, s, test, rows_all, QueryPlan("true", graph_of), progress=p)
        rows[row] = _rows_result(test, res)
    assert served_gat is not None
    predictor.use_gat(served_gat)
    with session_scope(engine) as s:
        for row, source in (("PointNet", "pointnet"), ("PointNet++", "pointnet2")):
            with bar(f"row {row}") as p:
                plan = QueryPlan(source, graph_of)
                rows[row] = _rows_result(test, predict_rows(predictor, s, test, rows_all, plan, progress=p))
        with bar("row ensemble") as p:
            plan = QueryPlan("true", graph_of, ensemble=opts.ensemble)
            rows["ensemble"] = _rows_result(test, predict_rows(predictor, s, test, rows_all, plan, progress=p))
        with bar("ensemble, PointNet++ groups") as p:
            plan = QueryPlan("pointnet2", graph_of, ensemble=opts.ensemble)
            ens_pred = _rows_result(test, predict_rows(predictor, s, test, rows_all, plan, progress=p))
        with bar("ablation II: random links") as p:
            plan = QueryPlan("true", graph_of, random_links=True, seed=opts.seed)
            random_links = _rows_result(test, predict_rows(predictor, s, test, rows_all, plan, progress=p))
    embedding = Path(opts.weights_dir) / ck.SERVED["gat_embedding"]
    if embedding.is_file():  # the S+L+G GAT with the computed embedding relation, groups by PointNet++ (as served)
        predictor.use_gat(embedding)
        with session_scope(engine) as s, bar("row embedding_attach") as p:
            plan = QueryPlan("pointnet2", graph_of)
            rows["embedding_attach"] = _rows_result(test, predict_rows(predictor, s, test, rows_all, plan, progress=p))
        predictor.use_gat(served_gat)
    else:
        missing.append("embedding_attach")
    ablation = {"test_only": test_only(predictor, test, opts.test_graph_nodes, opts.seed),
                "random_links": random_links}
    seen_rows = [i for i, n in enumerate(test.nodes) if n.category_split == "seen"]
    unseen_rows = [i for i, n in enumerate(test.nodes) if n.category_split != "seen"]
    accuracy = {name: {"seen": test.accuracy(name, seen_rows), "unseen": test.accuracy(name, unseen_rows)}
                for name in ("pointnet2", "pointnet")}
    return {"rows": rows, "ablation2": ablation, "missing_rows": missing, "classifier_accuracy": accuracy,
            "ensemble_graphs": opts.ensemble, "ensemble_pointnet2_groups": ens_pred,
            "decoder_check": decoder_check(predictor, test, opts.seed), "test_objects": len(test.nodes),
            "autoencoder_oracle": oracle(predictor, test), "_test": test, "_graph_of": graph_of}


def test_only(predictor: TouchCodePredictor, test: TestSet, n_nodes: int, seed: int) -> dict[str, Any]:
    """Ablation II (a): graphs of test objects only, every node without z' (every node sends)."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(test.nodes))
    n_graphs = max(1, int(np.ceil(len(order) / n_nodes)))
    res: dict[int, tuple[np.ndarray, float]] = {}
    for chunk in np.array_split(order, n_graphs):
        nodes = [test.nodes[i] for i in chunk]
        data = graph_data(build_graph(nodes, predictor.kinds))
        row_of = {n.object_id: int(i) for n, i in zip(nodes, chunk)}
        rows = torch.tensor([row_of[oid] for oid in data.object_id.tolist()])
        zp = run_full(predictor.gat, test.z[rows], None, torch.zeros(len(rows)), data)
        for j, r in enumerate(rows.tolist()):
            res[r] = score_row(predictor, test, r, [zp[j]])
    return _rows_result(test, res)


@torch.no_grad()
def _own_z_prime(predictor: TouchCodePredictor, test: TestSet, rows: Sequence[int]) -> torch.Tensor:
    m = predictor.ae.config.code_points
    feats = test.feats[list(rows), :m]
    return predictor.ae.encode_codes(feats, code_bits(test.batch.codes[list(rows), :m]))


def oracle(predictor: TouchCodePredictor, test: TestSet) -> dict[str, Any]:
    """The auto-encoder's own reconstruction (z' encoded from the true labels): the decoder's ceiling."""
    rows = list(range(len(test.nodes)))
    zp = torch.cat([_own_z_prime(predictor, test, rows[i : i + 64]) for i in range(0, len(rows), 64)])
    return _rows_result(test, {i: score_row(predictor, test, i, [zp[i]]) for i in rows})


def decoder_check(predictor: TouchCodePredictor, test: TestSet, seed: int) -> dict[str, Any]:
    """Does the decoder read z'? Decode every test object with the z' of an object of another category
    (same number of points) and compare with its own z'. If the decoder ignored z', both would agree."""
    rng = np.random.default_rng(seed)
    rows = list(range(len(test.nodes)))
    own = torch.cat([_own_z_prime(predictor, test, rows[i : i + 64]) for i in range(0, len(rows), 64)])
    cats = np.array([n.category for n in test.nodes])
    own_miou, swapped_miou, changed = [], [], []
    for i in rows:
        others = np.nonzero(cats != cats[i])[0]
        j = int(rng.choice(others)) if len(others) else i
        c_own, v_own = score_row(predictor, test, i, [own[i]])
        logits = predictor.decode(test.feats[i], [own[j]])
        c_sw, _, _ = segment(smooth_decode(predictor.codebook, logits, test.knn[i]), test.knn[i])
        own_miou.append(v_own)
        swapped_miou.append(object_miou(test.batch.codes[i].numpy(), c_sw))
        changed.append(float((c_sw != c_own).mean()))
    return {"own_z_prime_miou": float(np.mean(own_miou)), "swapped_z_prime_miou": float(np.mean(swapped_miou)),
            "points_changed_by_swap": float(np.mean(changed))}
