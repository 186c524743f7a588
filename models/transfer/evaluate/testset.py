"""The test objects encoded once, and batched predictions over them for any GAT variant.

:func:`encode_test_set` runs the auto-encoder and both classifiers over the stored test objects (their
sample points, already in farthest-point order) once; :func:`predict_rows` then attaches every object to
its training graph (or graphs, for an ensemble), answers all queries of a graph in one GAT batch, decodes
at the object's own points, snaps to the codebook, smooths and segments exactly as
:meth:`TouchCodePredictor.predict` does, and scores the result (:func:`~.metrics.object_miou`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from sqlalchemy.orm import Session

from ccfg.kg.graph.attach import Neighbour
from ccfg.kg.graph.nodes import GraphNode
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.progress import ProgressFn
from ccfg.models.transfer.classifiers import GroupClassifier, group_names
from ccfg.models.transfer.codebook import knn_graph, segment, smooth_decode
from ccfg.models.transfer.data import ObjectBatch, load_batch
from ccfg.models.transfer.engine import Query
from ccfg.models.transfer.evaluate.metrics import object_miou
from ccfg.models.transfer.predictor import TouchCodePredictor, second_groups

#: Where a query's groups come from: the ontology, or a classifier.
GROUP_SOURCES = ("true", "pointnet2", "pointnet")


@dataclass
class TestSet:
    """Encoded test objects (rows aligned with ``nodes``)."""

    nodes: list[GraphNode]
    batch: ObjectBatch
    z: torch.Tensor
    feats: torch.Tensor
    knn: np.ndarray
    probs: dict[str, dict[str, np.ndarray]]

    def groups(self, i: int, source: str) -> dict[str, str]:
        """Groups of object ``i`` from ``source`` (:data:`GROUP_SOURCES`)."""
        if source == "true":
            return dict(self.nodes[i].groups)
        return {k: group_names(k)[int(self.probs[source][k][i].argmax())] for k in KINDS}

    def accuracy(self, source: str, rows: Sequence[int] | None = None) -> dict[str, float]:
        """Share of objects whose predicted group of each kind is right."""
        rows = range(len(self.nodes)) if rows is None else rows
        out = {}
        for k in KINDS:
            names = group_names(k)
            hits = [names[int(self.probs[source][k][i].argmax())] == self.nodes[i].groups[k] for i in rows]
            out[k] = float(np.mean(hits)) if hits else float("nan")
        return out


@torch.no_grad()
def encode_test_set(predictor: TouchCodePredictor, session: Session, nodes: Sequence[GraphNode],
                    classifiers: Mapping[str, GroupClassifier], chunk: int = 16,
                    progress: ProgressFn | None = None, batch: ObjectBatch | None = None) -> TestSet:
    """Encode ``nodes`` (their samples under the predictor's home, or ``batch``: other geometry of them) with the
    predictor's auto-encoder and run ``classifiers`` on them."""
    batch = load_batch(session, predictor.home, nodes) if batch is None else batch
    zs, feats = [], []
    probs: dict[str, dict[str, list[np.ndarray]]] = {name: {k: [] for k in KINDS} for name in classifiers}
    for s in range(0, len(batch), chunk):
        rows = torch.arange(s, min(s + chunk, len(batch)))
        ix = batch.index.rows(rows)
        z, f = predictor.ae.encode_geometry(batch.xyz[rows], batch.normals[rows], batch.size[rows], ix)
        zs.append(z)
        feats.append(f)
        for name, cls in classifiers.items():
            for k, v in cls.probabilities(batch.xyz[rows], batch.normals[rows], batch.size[rows], ix).items():
                probs[name][k].append(v.numpy())
        if progress:
            progress(int(rows[-1]) + 1, len(batch), "encode")
    knn = np.stack([knn_graph(g.cloud.xyz) for g in batch.geometry])
    return TestSet(list(nodes), batch, torch.cat(zs), torch.cat(feats), knn,
                   {n: {k: np.concatenate(v) for k, v in d.items()} for n, d in probs.items()})


def randomise(neighbours: Sequence[Neighbour], graph_nodes: Sequence[GraphNode], rng: np.random.Generator
              ) -> list[Neighbour]:
    """The same number of neighbours and edge features, on graph nodes drawn at random (Ablation II)."""
    k = min(len(neighbours), len(graph_nodes))
    picks = rng.choice(len(graph_nodes), size=k, replace=False)
    kinds = [nb.kinds for nb in neighbours]
    rng.shuffle(kinds)
    return [Neighbour(graph_nodes[p], kinds[j], False, True) for j, p in enumerate(picks)]


@dataclass(frozen=True)
class QueryPlan:
    """How :func:`predict_rows` queries each test object: its groups' source and the graphs it attaches to.

    Attributes:
        source: where groups come from (:data:`GROUP_SOURCES`).
        graph_of: (len(test),) the training graph of each object; an ensemble also uses the next
            ``ensemble - 1`` graphs.
        ensemble: graphs per object.
        random_links: attach to random graph nodes instead (Ablation II).
        seed: seeds the random links.
        unsure: predicted groups below this probability also attach through the second-likeliest
            (:func:`~ccfg.models.transfer.predictor.second_groups`); ``None``: the likeliest only.
    """

    source: str
    graph_of: np.ndarray
    ensemble: int = 1
    random_links: bool = False
    seed: int = 0
    unsure: float | None = None


def predict_rows(predictor: TouchCodePredictor, session: Session, test: TestSet, rows: Sequence[int],
                 plan: QueryPlan, progress: ProgressFn | None = None) -> dict[int, tuple[np.ndarray, float]]:
    """``{row: (predicted codes (N,), mIoU)}`` of test objects ``rows``.

    Args:
        predictor: holds the auto-encoder and the GAT variant to measure.
        session: a store session.
        test: the encoded test set.
        rows: which test objects.
        plan: the groups' source and the graphs each object attaches to.
        progress: called after each graph.
    """
    zps = transfer_rows(predictor, session, test, rows, plan, progress)
    return {i: score_row(predictor, test, i, zps[i]) for i in rows}


def transfer_rows(predictor: TouchCodePredictor, session: Session, test: TestSet, rows: Sequence[int],
                  plan: QueryPlan, progress: ProgressFn | None = None) -> dict[int, list[torch.Tensor]]:
    """``{row: [z' per graph]}`` of test objects ``rows`` (arguments as :func:`predict_rows`): every query of a
    graph answered in one GAT batch."""
    source, graph_of, ensemble = plan.source, plan.graph_of, plan.ensemble
    random_links, seed = plan.random_links, plan.seed
    rng = np.random.default_rng(seed)
    predictor.refresh(session)
    n = predictor.n_graphs
    by_graph: dict[int, list[tuple[int, Query]]] = {}
    for i in rows:
        groups = test.groups(i, source)
        second = {} if source == "true" else second_groups(
            {k: dict(zip(group_names(k), test.probs[source][k][i].tolist())) for k in KINDS}, plan.unsure)
        for e in range(ensemble):
            g = int(graph_of[i] + e) % n
            nbs = predictor.neighbours(session, g, groups, object_id=test.nodes[i].object_id, z=test.z[i],
                                       second=second)
            if random_links:
                nbs = randomise(nbs, predictor.graph_nodes[g], rng)
            by_graph.setdefault(g, []).append((i, Query(test.z[i], nbs)))
    zps: dict[int, list[torch.Tensor]] = {i: [] for i in rows}
    for done, (g, items) in enumerate(sorted(by_graph.items())):
        outs = predictor.transfer(session, g, [q for _, q in items])
        for (i, _), o in zip(items, outs):
            zps[i].append(o.z_prime)
        if progress:
            progress(done + 1, len(by_graph), f"graph {g}")
    return zps


def score_row(predictor: TouchCodePredictor, test: TestSet, i: int, z_primes: Sequence[torch.Tensor]
              ) -> tuple[np.ndarray, float]:
    """Decode, snap, smooth and segment object ``i`` from its ``z'`` (one or an ensemble); its mIoU."""
    logits = predictor.decode(test.feats[i], z_primes)
    codes = smooth_decode(predictor.codebook, logits, test.knn[i])
    codes, _, _ = segment(codes, test.knn[i])
    return codes, object_miou(test.batch.codes[i].numpy(), codes)
