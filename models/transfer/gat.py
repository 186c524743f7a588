"""The transfer GAT: known objects pass touch information to a query along relation edges.

Nodes enter as ``[z, z' * known, known]`` (our default: known objects carry what we know of them, a
query only its geometry ``z``), or as ``z`` alone (``node_features="z"``, the paper's variant). Two or
three GATv2 layers (Brody et al. 2022) with the edge's relation kinds as edge features, each with a
residual connection and layer norm, then a readout MLP on ``[h, z]`` gives ``z'``.

The GAT reads a graph as a PyG ``Data`` (:func:`ccfg.models.transfer.graph.graph_data`): ``edge_attr``
holds the graph's :data:`~ccfg.kg.graph.relations.EDGE_COLUMNS` (shared shape/layout/grasp-type, admin
link). The convolutions' edges carry :data:`CONV_EDGE_DIM` features: those, a self-loop flag (every node
receiving from itself along a flagged loop that :func:`conv_edges` appends after the graph's edges, as
PyG's ``add_self_loops`` does, with our own fill) and the **embedding** relation's column. That relation
is computed, never stored or admin-linked: with ``GATConfig.embedding = k`` a query also receives from its
``k`` nearest known objects by the cosine of their ``z`` (RAM / Robo-ABC-style retrieval as a graph
relation), the similarity as the edge's feature; a known object it already shares a group with keeps the
one edge, with the similarity added. A GAT without it (``k = 0``, the paper's graph and the Table 1 rows)
reads the columns before it (:attr:`GATConfig.edge_dim`), so checkpoints trained before it load as they were.

Every layer is written bipartite (:meth:`TransferGAT.layer`: sources and targets apart) so inference
can run the layers for new nodes only, over cached states of a graph's known nodes; on a whole graph
it is the same function with sources = targets.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import torch
from torch import nn
from torch.nn import functional as F
from torch_geometric.nn import GATv2Conv

from ccfg.kg.graph.relations import EDGE_DIM, KINDS
from ccfg.models.transfer.encoders.layers import mlp

if TYPE_CHECKING:
    from torch_geometric.data import Data

NODE_FEATURES = ("z+z'", "z")
#: The computed relation kind (see the module docstring), as named in explanations.
EMBEDDING = "embedding"
#: The convolutions' edge features: the graph's, then the self-loop flag, then the embedding similarity.
SELF_COLUMN = EDGE_DIM
EMBEDDING_COLUMN = EDGE_DIM + 1
CONV_EDGE_DIM = EDGE_DIM + 2


def conv_edge_attr(edge_attr: torch.Tensor) -> torch.Tensor:
    """Graph edge features (E, EDGE_DIM) as the convolutions' (E, CONV_EDGE_DIM): self loop and similarity 0."""
    return F.pad(edge_attr, (0, CONV_EDGE_DIM - EDGE_DIM))


def embedding_feature(cosine: torch.Tensor) -> torch.Tensor:
    """The embedding relation's edge feature from the cosine of two ``z``: the cosine, at least 0.001 (a joined
    pair always marks its column)."""
    return cosine.clamp_min(1e-3)


def conv_edges(edge_index: torch.Tensor, edge_attr: torch.Tensor, n_dst: int, src_offset: int = 0
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """The convolutions' edges: the graph's ``edge_index`` (2, E) with :func:`conv_edge_attr`, then one
    flagged self loop per target ``i`` (from source ``src_offset + i``), in target order."""
    loop = torch.arange(n_dst)
    self_attr = torch.zeros(n_dst, CONV_EDGE_DIM)
    self_attr[:, SELF_COLUMN] = 1.0
    return (torch.cat([edge_index, torch.stack([loop + src_offset, loop])], 1),
            torch.cat([conv_edge_attr(edge_attr), self_attr]))


@dataclass(frozen=True)
class GATConfig:
    """Shape of the GAT and what it is trained for.

    Attributes:
        z_dim: size of z and z'.
        hidden: node state size (``heads`` x ``hidden // heads``).
        heads: attention heads.
        layers: GATv2 layers.
        kinds: enabled relation kinds (a Table 1 row).
        node_features: ``"z+z'"`` (known nodes carry z') or ``"z"`` (the paper's nodes).
        embedding: a query's nearest known objects by ``z`` joined by the embedding relation (0: none).
    """

    z_dim: int = 128
    hidden: int = 128
    heads: int = 4
    layers: int = 2
    kinds: tuple[str, ...] = field(default=KINDS)
    node_features: str = "z+z'"
    embedding: int = 0

    def __post_init__(self) -> None:
        if self.node_features not in NODE_FEATURES:
            raise ValueError(f"node_features must be one of {NODE_FEATURES}")
        if self.embedding < 0:
            raise ValueError("embedding must be >= 0")
        if self.hidden % self.heads:
            raise ValueError("hidden must be a multiple of heads")

    @property
    def uses_known(self) -> bool:
        return self.node_features == "z+z'"

    @property
    def edge_dim(self) -> int:
        """Edge features the convolutions read: :data:`CONV_EDGE_DIM`, less the embedding column without it."""
        return CONV_EDGE_DIM if self.embedding else EMBEDDING_COLUMN

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["kinds"] = list(self.kinds)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GATConfig:
        return cls(**{**d, "kinds": tuple(d["kinds"])})


class TransferGAT(nn.Module):
    """See the module docstring."""

    def __init__(self, config: GATConfig = GATConfig()) -> None:
        super().__init__()
        c = self.config = config
        in_dim = 2 * c.z_dim + 1 if c.uses_known else c.z_dim
        self.inp = mlp((in_dim, c.hidden))
        self.convs = nn.ModuleList(
            GATv2Conv(c.hidden, c.hidden // c.heads, heads=c.heads, edge_dim=c.edge_dim,
                      add_self_loops=False)
            for _ in range(c.layers)
        )
        self.norms = nn.ModuleList(nn.LayerNorm(c.hidden) for _ in range(c.layers))
        self.out = mlp((c.hidden + c.z_dim, 256, c.z_dim), last_relu=False)

    def node_input(self, z: torch.Tensor, z_prime: torch.Tensor | None, known: torch.Tensor) -> torch.Tensor:
        """Layer-0 states (N, hidden) of nodes with ``z`` (N, z_dim), ``z'`` (N, z_dim) and ``known`` (N,)."""
        if not self.config.uses_known:
            return self.inp(z)
        k = known.to(z.dtype).view(-1, 1)
        zp = torch.zeros_like(z) if z_prime is None else z_prime
        return self.inp(torch.cat([z, zp * k, k], -1))

    def layer(self, i: int, x_src: torch.Tensor, x_dst: torch.Tensor, edge_index: torch.Tensor,
              edge_attr: torch.Tensor, attention: bool = False
              ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Layer ``i`` for targets ``x_dst`` receiving from ``x_src`` along the convolutions' edges (2, E) (row 0
        into ``x_src``, row 1 into ``x_dst``); returns the new target states and, if asked, the attention (E, heads)."""
        alpha = None
        edge_attr = edge_attr[:, : self.config.edge_dim]
        if attention:
            out, (_, alpha) = self.convs[i]((x_src, x_dst), edge_index, edge_attr, return_attention_weights=True)
        else:
            out = self.convs[i]((x_src, x_dst), edge_index, edge_attr)
        return self.norms[i](x_dst + F.elu(out)), alpha

    def forward(self, x0: torch.Tensor, data: Data) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """All layers on the graph ``data`` (its nodes' layer-0 states ``x0``, rows as ``data.object_id``):
        ``(final states (N, hidden), [states before each layer])``."""
        return self.layers(x0, *conv_edges(data.edge_index, data.edge_attr, len(x0)))

    def layers(self, x0: torch.Tensor, edge_index: torch.Tensor, edge_attr: torch.Tensor
               ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """:meth:`forward` on the convolutions' edges (:func:`conv_edges`, self loops included)."""
        states = [x0]
        h = x0
        for i in range(self.config.layers):
            h, _ = self.layer(i, h, h, edge_index, edge_attr)
            states.append(h)
        return h, states[:-1]

    def readout(self, h: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``z'`` (N, z_dim) from final states and the nodes' own ``z``."""
        return self.out(torch.cat([h, z], -1))
