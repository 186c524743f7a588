"""``ccfg train``: everything the touch-code service serves, and the other Table 1 variants.

Stages, each timed: load the training objects (catalog ``train`` split; seen categories asserted),
train the auto-encoder, cache every known object's ``z``/``z'`` in the store, train the PointNet++ and
PointNet group classifiers, then the S+L+G GAT with ``z+z'`` nodes and the same GAT with the computed
embedding relation (:data:`EMBEDDING_ROW`, ``embedding`` nearest known objects by ``z``; the served one,
:data:`~ccfg.models.transfer.checkpoint.SERVED_GAT`), on the same graphs. ``table1=True`` adds the
GATs of the other rows (No, S, L, G, S+L, S+G, L+G with ``z+z'`` nodes, and S+L+G with the paper's
``z``-only nodes). Served checkpoints go to ``out_dir`` (``models/weights`` ships them), the variants to
``variants_dir``; all are registered in the store's checkpoint registry with the catalog fingerprint.
``quick=True`` trains a small version for CI (a few objects per category, few epochs, small graphs).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.graph.assemble import GraphSpec, build_graph, draw_graphs
from ccfg.kg.graph.nodes import GraphNode, assert_seen_only, first_per_category, load_links, load_nodes
from ccfg.kg.graph.relations import parse_relations
from ccfg.kg.machine import describe
from ccfg.kg.progress import ProgressFn
from ccfg.kg.store.db import session_scope
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.autoencoder import AEConfig, TouchAutoEncoder
from ccfg.models.transfer.checkpoint import REGISTRY_PREFIX, SERVED
from ccfg.models.transfer.classifiers import ClassifierConfig
from ccfg.models.transfer.codebook import Codebook
from ccfg.models.transfer.data import load_batch
from ccfg.models.transfer.embeddings import ensure_embeddings
from ccfg.models.transfer.gat import GATConfig
from ccfg.models.transfer.train.ae import AETrainConfig, train_autoencoder
from ccfg.models.transfer.train.classifiers import ClassifierTrainConfig, train_classifier
from ccfg.models.transfer.train.gat import GATTrainConfig, build_node_table, train_gat

#: Table 1 GAT variants: row name -> (relation subset, node features). ``S+L+G`` is the served GAT.
VARIANTS: dict[str, tuple[str, str]] = {
    "No": ("No", "z+z'"), "S": ("S", "z+z'"), "L": ("L", "z+z'"), "G": ("G", "z+z'"), "S+L": ("S+L", "z+z'"),
    "S+G": ("S+G", "z+z'"), "L+G": ("L+G", "z+z'"), "S+L+G": ("S+L+G", "z+z'"), "z_only": ("S+L+G", "z"),
}
#: Where the training-time summaries go: the served run's into the auto-encoder's sidecar (key
#: :data:`TRAINING_KEY`), the Table 1 run's into this file beside the variants.
TRAINING_KEY = "training"
#: The served run's GAT with the embedding relation, and how many nearest known objects it joins.
EMBEDDING_ROW = "S+L+G+embedding"
EMBEDDING_K = 8
TRAINING_SUMMARY_TABLE1 = "touch_training_table1.json"

BarFactory = Callable[[str], AbstractContextManager[ProgressFn]]


def variant_file(row: str) -> str:
    """Checkpoint file of a Table 1 GAT variant (``S+L+G`` is the served :data:`SERVED` ``gat``)."""
    if row == "S+L+G":
        return SERVED["gat"]
    if row == EMBEDDING_ROW:
        return SERVED["gat_embedding"]
    return "touch_gat_" + row.replace("+", "").replace("z_only", "zonly").lower() + ".pt"


@dataclass
class TrainOptions:
    """What ``ccfg train`` does (see the module docstring)."""

    out_dir: Path
    variants_dir: Path
    quick: bool = False
    table1: bool = False
    seed: int = 0
    command: str = ""
    threads: int = 1
    ae: AETrainConfig = field(default_factory=AETrainConfig)
    classifier: ClassifierTrainConfig = field(default_factory=ClassifierTrainConfig)
    gat: GATTrainConfig = field(default_factory=GATTrainConfig)
    graphs: GraphSpec = field(default_factory=GraphSpec)
    quick_per_category: int = 4
    #: Served-model run only: categories left out of training (the validation split's stand-ins for unseen
    #: categories), an auto-encoder to reuse instead of training one (copied into ``out_dir``), the group
    #: classifiers to train, and whether the checkpoints enter the store's registry (not a validation run's).
    exclude_categories: tuple[str, ...] = ()
    autoencoder: Path | None = None
    backbones: tuple[str, ...] = ("pointnet2", "pointnet")
    register: bool = True
    #: Served run only: the GATs trained (``S+L+G``, :data:`EMBEDDING_ROW`) and the embedding relation's size.
    gat_rows: tuple[str, ...] = ("S+L+G", EMBEDDING_ROW)
    embedding: int = EMBEDDING_K
    #: Only these served GATs (of ``gat_rows``), on the served auto-encoder in ``out_dir`` and the served GAT's
    #: graphs (``ccfg train --gat ROW``); the auto-encoder sidecar's training summary gains their times.
    only_gats: tuple[str, ...] = ()

    def effective(self) -> TrainOptions:
        """The options with ``quick`` applied (few epochs, small graphs)."""
        if not self.quick:
            return self
        return TrainOptions(
            self.out_dir, self.variants_dir, True, self.table1, self.seed, self.command, self.threads,
            AETrainConfig(epochs=2, batch=8, decode_points=128, seed=self.seed),
            ClassifierTrainConfig(epochs=2, batch=16, seed=self.seed),
            GATTrainConfig(epochs=2, seed=self.seed), GraphSpec(n_graphs=4, n_nodes=60, seed=self.seed),
            self.quick_per_category, self.exclude_categories, self.autoencoder, self.backbones, self.register,
            self.gat_rows, self.embedding, self.only_gats)
    # (kept explicit rather than dataclasses.replace so the quick settings read in one place)


def training_nodes(engine: Engine, quick_per_category: int | None = None) -> list[GraphNode]:
    """The catalog training objects (seen categories, asserted), optionally the first few per category."""
    with session_scope(engine) as s:
        nodes = load_nodes(s, split="train", sources=["catalog"])
    if quick_per_category:
        nodes = first_per_category(nodes, quick_per_category)
    assert_seen_only(nodes, "touch-code training data")
    if not nodes:
        raise ck.CheckpointError("no catalog training objects in the store: run `ccfg catalog build` first")
    return nodes


def _fingerprint(engine: Engine) -> str | None:
    with session_scope(engine) as s:
        fp = store.get_meta(s, "catalog_fingerprint")
    return fp.get("sha256") if isinstance(fp, dict) else None


def _register(engine: Engine, name: str, c: ck.Checkpoint, register: bool = True) -> None:
    if not register:
        return
    with session_scope(engine) as s:
        ck.register(s, REGISTRY_PREFIX + name, c)


def _write_summary(path: Path, summary: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")


def train_all(engine: Engine, home: Path, options: TrainOptions, bar: BarFactory) -> dict[str, Any]:
    """Run the stages (see the module docstring); returns ``{"seconds": {stage: s}, "files": {...}, ...}``.

    Without ``table1``: the served models. With ``table1``: only the other Table 1 GATs, on the served
    auto-encoder in ``out_dir`` and the served GAT's training graphs (so every row shares them); with
    ``only_gats`` likewise those served GATs.
    """
    o = options.effective()
    unknown = set(o.only_gats) - set(o.gat_rows)
    if unknown:
        raise ck.CheckpointError(f"no served GAT {sorted(unknown)}: choose from {', '.join(o.gat_rows)}")
    reuse = o.table1 or bool(o.only_gats)
    torch.set_num_threads(max(1, o.threads))  # on a shared 2-core CPU a second thread mostly waits
    seconds: dict[str, float] = {}
    files: dict[str, str] = {}
    metrics: dict[str, Any] = {}
    fp = _fingerprint(engine)
    t = time.perf_counter()
    nodes = [n for n in training_nodes(engine, o.quick_per_category if o.quick else None)
             if n.category not in set(o.exclude_categories)]
    with session_scope(engine) as s, bar("objects") as p:
        data = load_batch(s, home, nodes, progress=p)
        codebook = Codebook.from_store(s)
        links = load_links(s)
    seconds["load"] = time.perf_counter() - t
    common = {"seed": o.seed, "quick": o.quick, "training_objects": len(nodes)}

    t = time.perf_counter()
    if reuse:
        ae_ck = ck.load(o.out_dir / SERVED["autoencoder"], "autoencoder")
        ae = ck.build(ae_ck)
        assert isinstance(ae, TouchAutoEncoder)
        served = ck.load(o.out_dir / SERVED["gat"], "gat")
        by_key = {n.key: n for n in nodes}
        keys = served.extra["graph_keys"]
        node_sets = [[by_key[keys[i]] for i in row if keys[i] in by_key] for row in served.extra["graphs"].tolist()]
    elif o.autoencoder is not None:  # reused as it is (a validation run): copied beside what is trained
        import shutil

        o.out_dir.mkdir(parents=True, exist_ok=True)
        for src in (o.autoencoder, o.autoencoder.with_suffix(".json")):
            shutil.copyfile(src, o.out_dir / (SERVED["autoencoder"] if src.suffix == ".pt" else src.name))
        ae_ck = ck.load(o.out_dir / SERVED["autoencoder"], "autoencoder")
        ae = ck.build(ae_ck)
        assert isinstance(ae, TouchAutoEncoder)
        node_sets = draw_graphs(nodes, o.graphs)
    else:
        with bar("auto-encoder") as p:
            ae, m = train_autoencoder(data, codebook.codes, o.ae, AEConfig(), p)
        ae_ck = ck.save(o.out_dir / SERVED["autoencoder"], "autoencoder", ae.config.to_dict(), ae,
                        ck.Provenance(m | common, fp, {"train": o.ae.to_dict()}, o.command))
        _register(engine, "autoencoder", ae_ck, o.register)
        files["autoencoder"] = str(ae_ck.path)
        seconds["autoencoder"] = time.perf_counter() - t
        node_sets = draw_graphs(nodes, o.graphs)

    t = time.perf_counter()
    with session_scope(engine) as s, bar("embeddings") as p:
        emb = ensure_embeddings(s, home, ae, ae_ck.sha256, nodes, progress=p)
    z = torch.stack([emb[n.object_id][0] for n in nodes])
    zp = torch.stack([emb[n.object_id][1] for n in nodes])
    table = build_node_table(ae, data, (z, zp), seed=o.seed)
    seconds["embeddings"] = time.perf_counter() - t

    if not reuse:
        for backbone in o.backbones:
            t = time.perf_counter()
            with bar(f"classifier {backbone}") as p:
                init = ae.backbone.state_dict() if backbone == "pointnet2" else None
                cls, m = train_classifier(data, ClassifierConfig(backbone=backbone), o.classifier, p, init)
            c = ck.save(o.out_dir / SERVED[backbone], "classifier", cls.config.to_dict(), cls,
                        ck.Provenance(m | common, fp, {"train": o.classifier.to_dict()}, o.command))
            _register(engine, f"classifier.{backbone}", c, o.register)
            files[backbone] = str(c.path)
            seconds[f"classifier_{backbone}"] = time.perf_counter() - t

    rows = [r for r in VARIANTS if r != "S+L+G"] if o.table1 else list(o.only_gats or o.gat_rows)
    key_list = sorted({n.key for ns in node_sets for n in ns})
    pos = {k: i for i, k in enumerate(key_list)}
    graph_index = torch.tensor(np.array([[pos[n.key] for n in ns] for ns in node_sets]), dtype=torch.int32)
    for row in rows:
        t = time.perf_counter()
        rel, feats = VARIANTS["S+L+G" if row == EMBEDDING_ROW else row]
        kinds = parse_relations(rel)
        graphs = [build_graph(ns, kinds, links) for ns in node_sets]
        config = GATConfig(z_dim=ae.config.z_dim, kinds=kinds, node_features=feats,
                           embedding=o.embedding if row == EMBEDDING_ROW else 0)
        with bar(f"GAT {row}") as p:
            gat, m = train_gat(table, graphs, ae, config, o.gat, p)
        extra = {"train": o.gat.to_dict(), "row": row, "autoencoder_sha256": ae_ck.sha256,
                 "graph_keys": key_list, "graphs": graph_index}
        where = o.variants_dir if o.table1 else o.out_dir
        provenance = ck.Provenance(m | common, fp, extra, o.command)
        c = ck.save(where / variant_file(row), "gat", config.to_dict(), gat, provenance)
        _register(engine, f"gat.{row}", c, o.register)
        files[f"gat {row}"] = str(c.path)
        seconds[f"gat {row}"] = time.perf_counter() - t
        metrics[row] = m
    summary = {"seconds": seconds, "total_seconds": sum(seconds.values()), "files": files,
               "catalog_fingerprint": fp, "quick": o.quick, "table1": o.table1, "command": o.command,
               "threads": o.threads, "machine": describe()}
    if o.table1:
        _write_summary(o.variants_dir / TRAINING_SUMMARY_TABLE1, summary)
    elif o.only_gats:
        side = ck.sidecar_path(o.out_dir / SERVED["autoencoder"])
        before = json.loads(side.read_text()).get(TRAINING_KEY, {}) if side.is_file() else {}
        trained = {k: v for k, v in seconds.items() if k.startswith("gat")}
        merged = before | {"seconds": before.get("seconds", {}) | trained}
        merged["served_seconds"] = merged["total_seconds"] = sum(merged["seconds"].values())
        ck.annotate_sidecar(o.out_dir / SERVED["autoencoder"], TRAINING_KEY, merged)
    else:
        summary["served_seconds"] = summary["total_seconds"]
        ck.annotate_sidecar(o.out_dir / SERVED["autoencoder"], TRAINING_KEY, summary)
    return summary | {"metrics": metrics}
