"""Training of the transfer GAT on training graphs of known objects (seen categories only).

Every step takes one training graph and creates the situation of a query: with ``z+z'`` nodes, a random
share of nodes *and every node of a few randomly chosen categories* (category hold-out) lose their
``z'`` and their outgoing edges (they only receive, as a query does), and the GAT must predict their
``z'``. With the hold-out the network has to transfer along shared groups from other categories instead
of copying from same-category neighbours. With ``z``-only nodes (the paper's variant) every node enters
with ``z`` and a random share is supervised. The loss is the frozen decoder's binary cross-entropy on
the hidden nodes' own points (from cached decoder point parts) plus an MSE to their true ``z'``.

A query's groups are predicted at inference, and classifiers err, so a hidden node is attached like a
query: its incoming edges are recomputed from its groups with each kind's group replaced by a wrong one
with probability ``group_noise`` (the GAT learns to weigh agreeing relations over a single one). With
the embedding relation (``GATConfig.embedding = k``) it also receives from its ``k`` nearest known nodes
of the graph by the cosine of their (noised) ``z``, as a query does from the known library at inference;
under the category hold-out those come from other categories, the situation of an unseen query.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import networkx as nx
import numpy as np
import torch
from torch.nn import functional as F

from ccfg.kg.graph.nodes import GraphNode, assert_seen_only
from ccfg.kg.graph.relations import edge_vector
from ccfg.kg.progress import ProgressFn
from ccfg.models.training import optimiser_step
from ccfg.models.transfer.autoencoder import TouchAutoEncoder
from ccfg.models.transfer.classifiers import group_names
from ccfg.models.transfer.gat import (
    EMBEDDING_COLUMN,
    SELF_COLUMN,
    GATConfig,
    TransferGAT,
    conv_edge_attr,
    conv_edges,
    embedding_feature,
)
from ccfg.models.transfer.graph import graph_data


@dataclass(frozen=True)
class GATTrainConfig:
    """GAT training settings."""

    epochs: int = 10
    lr: float = 1e-3
    weight_decay: float = 1e-4
    hidden_share: float = 0.15
    holdout_categories: int = 3
    group_noise: float = 0.2
    supervised_share: float = 0.5
    mse_weight: float = 0.5
    z_noise: float = 0.05
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class NodeTable:
    """What GAT training needs of every training object, rows aligned with ``nodes``.

    Attributes:
        nodes: the objects.
        z, z_prime: (n, z_dim).
        prepared: (n, Q, H) the frozen decoder's point parts at Q points of each object.
        bits: (n, Q, 16) the true bits there.
    """

    nodes: list[GraphNode]
    z: torch.Tensor
    z_prime: torch.Tensor
    prepared: torch.Tensor
    bits: torch.Tensor

    def rows_of(self, ids: Sequence[int]) -> torch.Tensor:
        pos = {n.object_id: i for i, n in enumerate(self.nodes)}
        return torch.tensor([pos[i] for i in ids], dtype=torch.long)


def train_gat(table: NodeTable, graphs: Sequence[nx.Graph], ae: TouchAutoEncoder, config: GATConfig,
              cfg: GATTrainConfig = GATTrainConfig(), progress: ProgressFn | None = None
              ) -> tuple[TransferGAT, dict[str, Any]]:
    """Train a :class:`TransferGAT` for ``config.kinds`` on ``graphs`` (all their nodes in ``table``)."""
    assert_seen_only(table.nodes, "GAT training data")
    for g in graphs:
        if tuple(g.graph["kinds"]) != tuple(config.kinds):
            raise ValueError(f"graph kinds {g.graph['kinds']} differ from the GAT's {config.kinds}")
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    gat = TransferGAT(config)
    for p in ae.parameters():
        p.requires_grad_(False)
    datas = [graph_data(g) for g in graphs]
    ids = [d.object_id.tolist() for d in datas]
    edges = [conv_edges(d.edge_index, d.edge_attr, len(i)) for d, i in zip(datas, ids)]
    rows = [table.rows_of(i) for i in ids]
    cats = [np.array([g.nodes[o]["node"].category for o in i]) for g, i in zip(graphs, ids)]
    vocab = {k: {name: j for j, name in enumerate(group_names(k))} for k in config.kinds}
    group_ids = [torch.tensor([[vocab[k][g.nodes[o]["node"].groups[k]] for k in config.kinds] for o in i],
                              dtype=torch.long).view(len(i), len(config.kinds)) for g, i in zip(graphs, ids)]
    sizes = torch.tensor([len(vocab[k]) for k in config.kinds], dtype=torch.long)
    edge_table = conv_edge_attr(torch.tensor([edge_vector([k for b, k in enumerate(config.kinds) if m >> b & 1])
                                              for m in range(1 << len(config.kinds))], dtype=torch.float32))
    opt = torch.optim.AdamW(gat.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total = cfg.epochs * len(graphs)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=total, pct_start=0.1)
    z_std = float(table.z.std())
    losses: list[float] = []
    t0 = time.perf_counter()
    step = 0
    gat.train()
    for epoch in range(cfg.epochs):
        run = 0.0
        for gi in torch.randperm(len(graphs), generator=gen).tolist():
            r = rows[gi]
            n = len(r)
            z = table.z[r] + torch.randn(n, table.z.shape[1], generator=gen) * cfg.z_noise * z_std
            zp = table.z_prime[r]
            ei, ea = edges[gi]
            if config.uses_known:
                hidden = torch.rand(n, generator=gen) < cfg.hidden_share
                present = np.unique(cats[gi])
                held = rng.choice(present, size=min(cfg.holdout_categories, len(present)), replace=False)
                hidden |= torch.from_numpy(np.isin(cats[gi], held))
                ei, ea = attach_hidden((ei, ea), hidden, (group_ids[gi], sizes), cfg.group_noise, edge_table, gen,
                                       (z, config.embedding))
                known, loss_rows = (~hidden).float(), hidden
            else:
                known = torch.zeros(n)
                loss_rows = torch.rand(n, generator=gen) < cfg.supervised_share
            if not bool(loss_rows.any()):
                continue
            h, _ = gat.layers(gat.node_input(z, zp, known), ei, ea)
            zhat = gat.readout(h[loss_rows], z[loss_rows])
            lr_rows = r[loss_rows]
            logits = ae.decode_prepared(table.prepared[lr_rows], zhat)
            loss = F.binary_cross_entropy_with_logits(logits, table.bits[lr_rows])
            loss = loss + cfg.mse_weight * F.mse_loss(zhat, zp[loss_rows])
            run += optimiser_step(opt, loss, sched)
            step += 1
            if progress:
                progress(step, total, f"epoch {epoch + 1} loss {run / max(1, step - epoch * len(graphs)):.4f}")
        losses.append(run / len(graphs))
    gat.eval()
    return gat, {"loss_per_epoch": losses, "seconds": time.perf_counter() - t0, "graphs": len(graphs),
                 "nodes_per_graph": int(np.mean([len(i) for i in ids])),
                 "edges_per_graph": int(np.mean([e[0].shape[1] for e in edges]))}


def attach_hidden(edges: tuple[torch.Tensor, torch.Tensor], hidden: torch.Tensor,
                  grouping: tuple[torch.Tensor, torch.Tensor], noise: float, table: torch.Tensor, gen: torch.Generator,
                  embedding: tuple[torch.Tensor, int] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The graph's edges with every hidden node turned into a query: it sends nothing, and receives from
    the known nodes sharing its groups, each kind's group replaced by a wrong one with probability ``noise``,
    and (with ``embedding``) from its nearest known nodes by ``z``.

    Args:
        edges: ``(edge_index, edge_attr)``, the convolutions' edges (:func:`~ccfg.models.transfer.gat.conv_edges`:
            both ways, self loops included).
        hidden: (n,) bool.
        grouping: ``(groups, sizes)``: (n, n_kinds) group index per enabled kind and (n_kinds,) groups per kind.
        noise: probability of a wrong group per hidden node and kind.
        table: (2 ** n_kinds, CONV_EDGE_DIM) edge features by shared-kind bit mask.
        gen: random generator.
        embedding: ``(z, k)``: the nodes' (n, z_dim) ``z`` and how many nearest known nodes join each hidden
            one by the embedding relation (cosine similarity in its column; none when ``k`` is 0).
    """
    (edge_index, edge_attr), (groups, sizes) = edges, grouping
    is_self = edge_attr[:, SELF_COLUMN] > 0
    keep = is_self | (~hidden[edge_index[0]] & ~hidden[edge_index[1]])
    ei, ea = edge_index[:, keep], edge_attr[keep]
    h = torch.nonzero(hidden).flatten()
    n_emb = 0 if embedding is None else min(embedding[1], int((~hidden).sum()))
    if not len(h) or (groups.shape[1] == 0 and not n_emb):
        return ei, ea
    g = groups[h].clone()
    flip = torch.rand(g.shape, generator=gen) < noise
    shift = 1 + (torch.rand(g.shape, generator=gen) * (sizes - 1).clamp_min(1)).long()
    g = torch.where(flip & (sizes > 1), (g + shift) % sizes, g)
    bits = torch.zeros(len(h), len(hidden), dtype=torch.long)
    for k in range(groups.shape[1]):
        bits |= (g[:, k : k + 1] == groups[:, k].unsqueeze(0)).long() << k
    bits[:, hidden] = 0  # hidden nodes never send
    sim = torch.zeros(bits.shape)
    if n_emb and embedding is not None:
        zn = F.normalize(embedding[0], dim=-1)
        top = (zn[h] @ zn.T).masked_fill(hidden.unsqueeze(0), -2.0).topk(n_emb, dim=1)
        sim.scatter_(1, top.indices, embedding_feature(top.values))
    dst, src = torch.nonzero((bits > 0) | (sim > 0), as_tuple=True)
    new_ei = torch.stack([src, h[dst]])
    new_ea = table[bits[dst, src]].clone()
    new_ea[:, EMBEDDING_COLUMN] = sim[dst, src]
    return torch.cat([ei, new_ei], 1), torch.cat([ea, new_ea])


@torch.no_grad()
def build_node_table(ae: TouchAutoEncoder, data: Any, embeddings: tuple[torch.Tensor, torch.Tensor],
                     points: int = 256, seed: int = 0, chunk: int = 32) -> NodeTable:
    """The :class:`NodeTable` of ``data`` (an :class:`~ccfg.models.transfer.data.ObjectBatch`) with its
    encoded ``embeddings`` ``(z, z')``: the frozen decoder's point parts at ``points`` random points of each
    object."""
    z, z_prime = embeddings
    from ccfg.models.transfer.data import code_bits

    gen = torch.Generator().manual_seed(seed)
    n_pts = data.xyz.shape[1]
    prepared, bits = [], []
    for s in range(0, len(data), chunk):
        rows = torch.arange(s, min(s + chunk, len(data)))
        query = torch.stack([torch.randperm(n_pts, generator=gen)[:points] for _ in rows])
        _, feats = ae.encode_geometry(data.xyz[rows], data.normals[rows], data.size[rows], data.index.rows(rows), query)
        prepared.append(ae.prepare_points(feats))
        bits.append(code_bits(data.codes[rows.view(-1, 1), query]))
    return NodeTable(list(data.nodes), z, z_prime, torch.cat(prepared), torch.cat(bits))
