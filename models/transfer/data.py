"""Stored objects as tensors: normalised samples, neighbour indices and per-point touch codes.

Per-point codes come from the *store* (each object's parts and their touch codes, mapped through the
samples' part index), not from the codes frozen into the sample file, so relabelling an object in the
store changes what the models see of it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sqlalchemy as sa
import torch
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.graph.nodes import GraphNode
from ccfg.kg.ontology import default_ontology
from ccfg.kg.progress import ProgressFn
from ccfg.kg.touch_code import N_BITS
from ccfg.models.transfer.geometry.cache import ObjectGeometry, object_geometries
from ccfg.models.transfer.geometry.neighbours import PointIndex

_BIT_WEIGHTS = 1 << torch.arange(N_BITS)


def code_bits(codes: torch.Tensor) -> torch.Tensor:
    """16 float bits (..., 16) of integer touch codes (...)."""
    return ((codes.long().unsqueeze(-1) & _BIT_WEIGHTS) > 0).float()


def bits_to_codes(bits: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`code_bits` for 0/1 tensors (..., 16) -> (...) int64."""
    return (bits.long() * _BIT_WEIGHTS).sum(-1)


def part_codes(session: Session, object_ids: Sequence[int]) -> dict[int, dict[int, int]]:
    """``{object id: {part position: touch code}}`` from the store's object parts."""
    out: dict[int, dict[int, int]] = {int(i): {} for i in object_ids}
    ids = list(out)
    for chunk in (ids[i : i + 500] for i in range(0, len(ids), 500)):
        for oid, pos, code in session.execute(
            sa.select(store.ObjectPart.object_id, store.PartTemplate.position, store.ObjectPart.touch_code)
            .join(store.PartTemplate, store.PartTemplate.id == store.ObjectPart.part_template_id)
            .where(store.ObjectPart.object_id.in_(chunk))
        ):
            out[oid][pos] = code
    return out


def point_codes(node: GraphNode, part: np.ndarray, codes_by_part: dict[int, int]) -> np.ndarray:
    """Per-point codes (N,) uint16: the store's code of each point's part (the ontology's for a part the
    store does not list)."""
    template = [p.touch_code for p in default_ontology().categories[node.category].parts]
    table = np.array([codes_by_part.get(i, template[i]) for i in range(len(template))], dtype=np.uint16)
    return table[np.asarray(part, dtype=np.int64)]


def label_digest(mesh_sha256: str, codes_by_part: dict[int, int]) -> str:
    """Digest of what ``z'`` is encoded from: the mesh and the touch code of each of its parts."""
    text = mesh_sha256 + ";" + ",".join(f"{p}:{c}" for p, c in sorted(codes_by_part.items()))
    return hashlib.sha256(text.encode()).hexdigest()


def label_digests(session: Session, object_ids: Sequence[int]) -> dict[int, str]:
    """:func:`label_digest` of stored objects, from the store alone (no file is read)."""
    codes = part_codes(session, object_ids)
    ids = list(codes)
    mesh: dict[int, str] = {}
    for chunk in (ids[i : i + 500] for i in range(0, len(ids), 500)):
        mesh.update(session.execute(sa.select(store.Object.id, store.Object.mesh_sha256)
                                    .where(store.Object.id.in_(chunk))).all())
    return {i: label_digest(mesh[i], codes[i]) for i in ids}


@dataclass
class ObjectBatch:
    """Objects stacked as tensors (all with the same number of points N).

    Attributes:
        nodes: the objects.
        geometry: their cached geometry (frames, radii).
        xyz, normals: (B, N, 3) normalised.
        size: (B,) size feature.
        spread: (B, 3) variances along the PCA axes.
        index: batched neighbour indices.
        codes: (B, N) int64 per-point touch codes.
        digests: label digest of every object.
    """

    nodes: list[GraphNode]
    geometry: list[ObjectGeometry]
    xyz: torch.Tensor
    normals: torch.Tensor
    size: torch.Tensor
    spread: torch.Tensor
    index: PointIndex
    codes: torch.Tensor
    digests: list[str]

    def __len__(self) -> int:
        return len(self.nodes)

    def subset(self, rows: Sequence[int] | torch.Tensor) -> ObjectBatch:
        r = torch.as_tensor(rows, dtype=torch.long)
        return ObjectBatch([self.nodes[i] for i in r.tolist()], [self.geometry[i] for i in r.tolist()],
                           self.xyz[r], self.normals[r], self.size[r], self.spread[r], self.index.rows(r),
                           self.codes[r], [self.digests[i] for i in r.tolist()])


def load_batch(session: Session, home: Path, nodes: Sequence[GraphNode],
               progress: ProgressFn | None = None) -> ObjectBatch:
    """Geometry (cached under ``home``) and store codes of ``nodes``, stacked."""
    nodes = list(nodes)
    return stack_batch(session, nodes, object_geometries(home, [n.key for n in nodes], progress=progress))


def stack_batch(session: Session, nodes: Sequence[GraphNode], geoms: Sequence[ObjectGeometry]) -> ObjectBatch:
    """``nodes`` with their geometries ``geoms`` (cached, or made otherwise: corrupted copies) and store codes,
    stacked; an object may come more than once."""
    nodes, geoms = list(nodes), list(geoms)
    codes_by = part_codes(session, [n.object_id for n in nodes])
    codes = [point_codes(n, g.part, codes_by[n.object_id]) for n, g in zip(nodes, geoms)]
    by_id = label_digests(session, [n.object_id for n in nodes])
    digests = [by_id[n.object_id] for n in nodes]
    sizes = {len(g.cloud.xyz) for g in geoms}
    if len(sizes) > 1:
        raise ValueError(f"objects have different point counts {sorted(sizes)}")
    return ObjectBatch(
        nodes, geoms,
        torch.from_numpy(np.stack([g.cloud.xyz for g in geoms])),
        torch.from_numpy(np.stack([g.cloud.normals for g in geoms])),
        torch.tensor([g.cloud.size_feature for g in geoms], dtype=torch.float32),
        torch.from_numpy(np.stack([g.cloud.spread for g in geoms])),
        PointIndex.stack([g.index for g in geoms]),
        torch.from_numpy(np.stack(codes).astype(np.int64)),
        digests,
    )
