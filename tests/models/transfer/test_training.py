"""A few steps lower each loss; no stage accepts unseen categories or test objects."""

import numpy as np
import pytest
import torch

from ccfg.kg.graph.assemble import GraphSpec, build_graph, draw_graphs
from ccfg.kg.graph.nodes import TrainingDataError, load_nodes
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.store import db
from ccfg.models.training import optimiser_step
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.autoencoder import AEConfig, TouchAutoEncoder
from ccfg.models.transfer.classifiers import ClassifierConfig
from ccfg.models.transfer.data import load_batch
from ccfg.models.transfer.embeddings import encode_objects
from ccfg.models.transfer.gat import GATConfig
from ccfg.models.transfer.train.ae import AETrainConfig, ae_step_loss, train_autoencoder
from ccfg.models.transfer.train.classifiers import ClassifierTrainConfig, train_classifier
from ccfg.models.transfer.train.gat import GATTrainConfig, build_node_table, train_gat
from ccfg.models.transfer.train.pipeline import SERVED, training_nodes


@pytest.fixture(scope="module")
def train_batch(tiny):
    engine, home = tiny
    nodes = training_nodes(engine)
    with db.session_scope(engine) as s:
        return load_batch(s, home, nodes)


def _fixed_loss(model, data, cfg, codebook):
    torch.manual_seed(0)
    with torch.no_grad():
        return float(ae_step_loss(model, data, torch.arange(len(data)), cfg, codebook,
                                  (torch.Generator().manual_seed(5), np.random.default_rng(5))))


def test_autoencoder_steps_lower_the_loss(train_batch):
    torch.manual_seed(0)
    cfg = AETrainConfig(decode_points=64, permute_p=0.0)
    model = TouchAutoEncoder(AEConfig(code_points=256))
    codebook = np.unique(train_batch.codes.numpy())
    before = _fixed_loss(model, train_batch, cfg, codebook)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    gen, rng = torch.Generator().manual_seed(1), np.random.default_rng(1)
    for _ in range(15):
        optimiser_step(opt, ae_step_loss(model, train_batch, torch.arange(len(train_batch)), cfg, codebook, (gen, rng)))
    assert _fixed_loss(model, train_batch, cfg, codebook) < 0.9 * before


def test_gat_and_classifier_training_lower_their_losses(train_batch, tiny_weights):
    torch.manual_seed(0)
    ae = ck.build(ck.load(tiny_weights[0] / SERVED["autoencoder"]))
    z, zp = encode_objects(ae, train_batch)
    table = build_node_table(ae, train_batch, (z, zp), points=64)
    graphs = [build_graph(ns, KINDS) for ns in draw_graphs(train_batch.nodes, GraphSpec(2, 12, seed=0))]
    cfg = GATTrainConfig(epochs=20, lr=3e-3, z_noise=0, mse_weight=20)
    _, m = train_gat(table, graphs, ae, GATConfig(hidden=32, heads=2), cfg)
    assert m["loss_per_epoch"][-1] < 0.8 * m["loss_per_epoch"][0]
    _, m = train_classifier(train_batch, ClassifierConfig(backbone="pointnet"),
                            ClassifierTrainConfig(epochs=12, batch=8, lr=3e-3))
    assert m["loss_per_epoch"][-1] < 0.8 * m["loss_per_epoch"][0]


def test_no_stage_trains_on_unseen_categories_or_test_objects(tiny, train_batch):
    engine, home = tiny
    with db.session_scope(engine) as s:
        everything = load_batch(s, home, load_nodes(s, split=None))
    assert {n.category for n in everything.nodes} >= {"mallet", "flashlight"}
    codebook = np.unique(everything.codes.numpy())
    with pytest.raises(TrainingDataError, match="unseen"):
        train_autoencoder(everything, codebook, AETrainConfig(epochs=1))
    with pytest.raises(TrainingDataError):
        train_classifier(everything, ClassifierConfig(), ClassifierTrainConfig(epochs=1))
    ae = TouchAutoEncoder().eval()
    z, zp = encode_objects(ae, everything)
    table = build_node_table(ae, everything, (z, zp), points=16)
    with pytest.raises(TrainingDataError):
        train_gat(table, [build_graph(everything.nodes, KINDS)], ae, GATConfig(), GATTrainConfig(epochs=1))
    assert all(n.category_split == "seen" and n.split == "train" for n in train_batch.nodes)


def test_one_served_gat_trains_again_on_the_served_autoencoder_alone(tiny, tiny_weights, tmp_path):
    """``ccfg train --gat S+L+G+embedding``: only that checkpoint is written (on the served auto-encoder and the
    served GAT's graphs), the others are left as they were, the training summary gains its time; a row that is
    not a served GAT is refused."""
    import json
    import shutil
    from contextlib import nullcontext

    from ccfg.models.transfer.train.pipeline import EMBEDDING_ROW, TrainOptions, train_all

    def no_bar(_label):
        return nullcontext(lambda done, total, desc: None)

    engine, home = tiny
    out = tmp_path / "weights"
    shutil.copytree(tiny_weights[0], out)
    before = {p.name: p.read_bytes() for p in out.glob("*.pt")}
    summary = train_all(engine, home, TrainOptions(out_dir=out, variants_dir=tmp_path / "v", quick=True,
                                                   only_gats=(EMBEDDING_ROW,)), no_bar)
    assert set(summary["files"]) == {f"gat {EMBEDDING_ROW}"}
    after = {p.name: p.read_bytes() for p in out.glob("*.pt")}
    assert {n for n in after if after[n] != before.get(n)} == {SERVED["gat_embedding"]}
    new = ck.load(out / SERVED["gat_embedding"], "gat")
    assert new.config["embedding"] > 0 and new.extra["graph_keys"] == ck.load(out / SERVED["gat"]).extra["graph_keys"]
    training = json.loads(ck.sidecar_path(out / SERVED["autoencoder"]).read_text())["training"]
    assert f"gat {EMBEDDING_ROW}" in training["seconds"] and "autoencoder" in training["seconds"]
    with pytest.raises(ck.CheckpointError, match="no served GAT"):
        train_all(engine, home, TrainOptions(out_dir=out, variants_dir=tmp_path / "v", quick=True, only_gats=("S",)),
                  no_bar)
