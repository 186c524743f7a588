"""Choosing how codes are made on a validation split of training objects, never on the test split.

The split: :data:`HOLDOUT_CATEGORIES` seen categories, drawn with the seed, stand in for unseen ones. The
group classifier and the S+L+G GATs (:data:`GATS`) are trained again without them
(``ccfg train``'s own code and settings on the served auto-encoder, cached under
``$CCFG_HOME/transfer/validation/``: about 8 minutes once), and their retrieval library leaves them out.
Queries: up to :data:`PER_HOLDOUT` training objects of each held-out category (``unseen``), and one training
object of every other seen category (``seen``, which retrieves from every known object but itself and is
attached to the graph as a stranger, never its own neighbour).

Every candidate is scored on the same queries: the GAT alone (the paper's graph; with the embedding
relation, whose neighbours leave the held-out categories out, also with top-2 groups when unsure; the paper's
z-only nodes; the embedding GAT and the z-only one as an ensemble), retrieval alone and fused with a GAT at
several retrieval shares, each with ``k`` voting objects from :data:`K_GRID`. The choice maximises the mean of
the ``seen`` and ``unseen`` averages (per category first). A caveat the figures carry: the served auto-encoder was
trained on every seen category, so its ``z`` and decoder know the held-out categories' shapes and codes,
which flatters the GAT (its decoder) and the retrieval shortlist (``z``) alike; real unseen categories are
harder for both.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy.engine import Engine

from ccfg.kg.graph.nodes import first_per_category
from ccfg.kg.progress import ProgressFn
from ccfg.kg.store.db import session_scope
from ccfg.models.transfer.checkpoint import SERVED, SERVED_GAT
from ccfg.models.transfer.classifiers import group_names
from ccfg.models.transfer.evaluate.metrics import aggregate
from ccfg.models.transfer.evaluate.retrieval import code_probabilities, retrieve_row, score_probabilities
from ccfg.models.transfer.evaluate.table1 import load_classifiers
from ccfg.models.transfer.evaluate.testset import QueryPlan, TestSet, encode_test_set, score_row, transfer_rows
from ccfg.models.transfer.predictor import FUSION_WEIGHT, SERVED_METHOD, UNSURE, TouchCodePredictor
from ccfg.models.transfer.retrieval import (
    SCOPES,
    KnownLibrary,
    RetrievalConfig,
    Retrieved,
    fuse,
    in_scope,
    translate,
    vote,
)
from ccfg.models.transfer.train.pipeline import EMBEDDING_ROW, TrainOptions, train_all, training_nodes, variant_file

#: Why the served retrieval (all known objects, not fused) is served where another candidate scored a little higher
#: (see the issue 21 notes for the figures).
WHY_SERVED = ("over two folds (reports/touch_codes_validation/fold0.json, fold1.json) every candidate that "
              "retrieves from all known objects is within 0.4 points of the served retrieval on the mean of the "
              "two (62.1; the best, fused 0.5 with the embedding GAT, 62.5; noise at 24 stand-in objects a fold); "
              "the scopes by grasp type "
              "('gt2', up to 62.9) hide objects a curator imports after training whenever the classifier misplaces "
              "the query: the live import of tape measures moved nothing with 'gt2' and a lot with 'all' "
              "(reports/touch_codes.json live_import)")
HOLDOUT_CATEGORIES = 8
PER_HOLDOUT = 3
SHARES = (0.25, 0.5, 0.75)
#: Cheaper alignments of the served retrieval, scored and timed (``served``: its own constants, timed alike).
SPEEDS: dict[str, dict[str, Any]] = {"served": {}, "icp128x6": {"icp_points": 128, "icp_iterations": 6},
                                     "icp128x4 refine8": {"icp_points": 128, "icp_iterations": 4, "refine": 8}}
#: The GATs trained without the stand-ins: the paper's graph, with the embedding relation, the paper's z-only nodes.
GATS = ("S+L+G", EMBEDDING_ROW, "z_only")
#: Probabilities below which a predicted group also attaches through the second-likeliest (the served GAT).
UNSURE_GRID = (0.5, 0.75, 0.9)
K_GRID = (3, 5, 8)
BarFactory = Callable[[str], AbstractContextManager[ProgressFn]]


def holdout_categories(engine: Engine, seed: int = 0, n: int = HOLDOUT_CATEGORIES) -> list[str]:
    """The seen categories that stand in for unseen ones (seeded, sorted)."""
    seen = sorted({node.category for node in training_nodes(engine)})
    return sorted(np.random.default_rng(seed).choice(seen, size=min(n, len(seen)), replace=False).tolist())


def holdout_models(engine: Engine, home: Path, weights_dir: Path, categories: list[str], bar: BarFactory) -> Path:
    """A folder of served-like checkpoints trained without ``categories`` (built once, then reused; a GAT of
    :data:`GATS` missing from an earlier folder is trained into it on its auto-encoder and graphs)."""
    ae = Path(weights_dir) / SERVED["autoencoder"]
    tag = hashlib.sha256(json.dumps([categories, hashlib.sha256(ae.read_bytes()).hexdigest()]).encode())
    out = Path(home) / "transfer" / "validation" / tag.hexdigest()[:12]
    missing = tuple(r for r in GATS if not (out / variant_file(r)).is_file())
    if missing:
        first = not (out / SERVED["gat"]).is_file()
        opts = TrainOptions(out_dir=out, variants_dir=out, exclude_categories=tuple(categories), autoencoder=ae,
                            backbones=("pointnet2",), register=False, command="ccfg eval touch-codes (validation)",
                            gat_rows=GATS, only_gats=() if first else missing)
        train_all(engine, home, opts, bar)
    return out


def _score(rows: dict[int, float], test: TestSet, unseen: set[int]) -> dict[str, Any]:
    seen_part = aggregate((test.nodes[i].category, v) for i, v in rows.items() if i not in unseen)
    unseen_part = aggregate((test.nodes[i].category, v) for i, v in rows.items() if i in unseen)
    s, u = seen_part["seen_avg"], unseen_part["seen_avg"]  # every query is of a seen category
    return {"seen": s, "unseen": u, "mean": (s + u) / 2 if s is not None and u is not None else None,
            "unseen_per_category": unseen_part["per_category"]}


def run_validation(engine: Engine, home: Path, weights_dir: Path, bar: BarFactory, seed: int = 0,
                   config: RetrievalConfig | None = None) -> dict[str, Any]:
    """Score every candidate on the validation split; ``{"holdout", "queries", "candidates", "choice",
    "served", "served_is_choice"}`` (see the module docstring)."""
    config = config or RetrievalConfig()
    held = holdout_categories(engine, seed)
    models = holdout_models(engine, home, weights_dir, held, bar)
    predictor = TouchCodePredictor(engine, home, models, gat_path=models / SERVED["gat"], m_per_kind=0,
                                   register=False)
    predictor.unknown_categories = frozenset(held)
    queries = first_per_category(training_nodes(engine), lambda c: PER_HOLDOUT if c in held else 1)
    plan = QueryPlan("pointnet2", np.zeros(len(queries), dtype=np.int64))
    with session_scope(engine) as s, bar("validation queries") as p:
        test = encode_test_set(predictor, s, queries, load_classifiers(models, ("pointnet2",)), progress=p)
        library = predictor.known_library(s)
        zps = transfer_rows(predictor, s, test, list(range(len(queries))), plan)
        predictor.use_gat(models / SERVED["gat_embedding"])
        zps_embedding = transfer_rows(predictor, s, test, list(range(len(queries))), plan)
        zps_top2 = {u: transfer_rows(predictor, s, test, list(range(len(queries))), replace(plan, unsure=u))
                    for u in UNSURE_GRID}
        predictor.use_gat(models / variant_file("z_only"))
        zps_z = transfer_rows(predictor, s, test, list(range(len(queries))), plan)
    unseen = {i for i, n in enumerate(queries) if n.category in held}
    without_held = library.without(categories=held)
    scores: dict[str, dict[int, float]] = {"gat": {}, "gat embedding": {}, "gat z_only": {},
                                           "gat embedding + z_only": {}}
    big = replace(config, k=max(K_GRID))
    names = group_names("grasp_type")
    seconds: dict[str, list[float]] = {}
    with bar("validation candidates") as p:
        for i, n in enumerate(queries):
            lib = without_held if i in unseen else library.without(object_ids=[n.object_id])
            scores["gat"][i] = score_row(predictor, test, i, zps[i])[1]
            scores["gat embedding"][i] = score_row(predictor, test, i, zps_embedding[i])[1]
            scores["gat z_only"][i] = score_row(predictor, test, i, zps_z[i])[1]  # the paper's node features
            scores["gat embedding + z_only"][i] = score_row(predictor, test, i, zps_embedding[i] + zps_z[i])[1]
            probs = code_probabilities(predictor, test, i, zps[i])
            probs_embedding = code_probabilities(predictor, test, i, zps_embedding[i])
            probs_top2 = {}
            for u, zp in zps_top2.items():
                scores.setdefault(f"gat embedding top2 {u}", {})[i] = score_row(predictor, test, i, zp[i])[1]
                probs_top2[u] = code_probabilities(predictor, test, i, zp[i])
            ranked = [names[j] for j in np.argsort(-test.probs["pointnet2"]["grasp_type"][i])]
            gp = test.probs["pointnet2"]["grasp_type"][i]
            vocab = {"": None, " v1": {ranked[0]: 1.0},
                     " v2": {g: float(gp[names.index(g)]) for g in ranked[:2]}}
            for tag, changes in SPEEDS.items():  # cheaper alignments (fewer ICP points and steps), timed
                t0 = time.perf_counter()
                found = retrieve_row(test, i, lib, replace(config, **changes), in_scope(lib, config.scope, ranked))
                seconds.setdefault(tag, []).append(time.perf_counter() - t0)
                scores.setdefault(f"retrieval {config.scope} k{config.k} {tag}", {})[i] = score_probabilities(
                    predictor, test, i, found.votes)[1]
            for scope in SCOPES:
                found = retrieve_row(test, i, lib, big, in_scope(lib, scope, ranked))
                for k in K_GRID:
                    raw = _revote(lib, found, test, i, replace(config, k=k))
                    for tag, types in vocab.items():
                        votes = raw if types is None else translate(raw, lib, types)
                        for w in (*SHARES, 1.0):
                            name = (f"retrieval {scope}{tag} k{k}" if w == 1.0 else f"fused {w} {scope}{tag} k{k}")
                            scores.setdefault(name, {})[i] = score_probabilities(predictor, test, i,
                                                                                 fuse(probs, votes, w))[1]
                            if w < 1.0 and not tag:  # the fusion with the embedding GAT
                                scores.setdefault(f"fused embedding {w} {scope} k{k}", {})[i] = score_probabilities(
                                    predictor, test, i, fuse(probs_embedding, votes, w))[1]
                            if w < 1.0 and not tag and scope == "all" and k == config.k:
                                for u, pu in probs_top2.items():
                                    scores.setdefault(f"fused embedding top2 {u} {w} all k{k}", {})[i] = \
                                        score_probabilities(predictor, test, i, fuse(pu, votes, w))[1]
            p(i + 1, len(queries), n.key)
    candidates = {name: _score(v, test, unseen) for name, v in scores.items()}
    choice = max(candidates, key=lambda c: candidates[c]["mean"] or -1.0)
    scope = config.scope
    gat = ("gat embedding" if SERVED_GAT == "gat_embedding" else "gat") + (f" top2 {UNSURE}" if UNSURE else "")
    served = {"gat": gat, "retrieval": f"retrieval {scope} k{config.k}",
              "fused": f"fused{gat[3:]} {FUSION_WEIGHT} {scope} k{config.k}"}[SERVED_METHOD]
    gats = [c for c in candidates if c.startswith("gat")]
    gat_choice = max(gats, key=lambda c: candidates[c]["mean"] or -1.0)
    accuracy = test.accuracy("pointnet2", sorted(unseen))
    return {"holdout": held, "queries": {"seen": len(queries) - len(unseen), "unseen": len(unseen)},
            "holdout_classifier_accuracy_unseen": accuracy,
            "models": str(models.relative_to(home)) if models.is_relative_to(home) else str(models),
            "gat_store_draws": 0, "fusion_weight": FUSION_WEIGHT, "retrieval": asdict(config),
            "candidates": candidates, "choice": choice, "served": served, "gat_choice": gat_choice, "gat_served": gat,
            "retrieval_p50_s": {tag: float(np.median(v)) for tag, v in seconds.items()},
            "served_is_choice": served == choice, "why_not_the_choice": None if served == choice else WHY_SERVED}


def _revote(library: KnownLibrary, found: Retrieved, test: TestSet, i: int, config: RetrievalConfig) -> np.ndarray:
    """The votes of the ``config.k`` best-fitting objects of a retrieval made with more."""
    return vote(library, found.alignments[: config.k], test.batch.xyz[i].numpy().astype(np.float64), config)[0]
