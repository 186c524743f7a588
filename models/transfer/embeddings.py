"""z and z' of known objects, cached in the store per object and auto-encoder checkpoint.

:func:`ensure_embeddings` returns both vectors for a set of stored objects: rows of
``object_embeddings`` whose checkpoint and label digest match are read back; the others (objects added
after training, relabelled ones, a new checkpoint) are encoded in batches and written, so an object
added to the store joins the inference graphs at once, without retraining.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import sqlalchemy as sa
import torch
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.graph.nodes import GraphNode
from ccfg.kg.progress import ProgressFn
from ccfg.models.transfer.autoencoder import TouchAutoEncoder
from ccfg.models.transfer.data import ObjectBatch, code_bits, label_digests, load_batch


def _to_bytes(v: torch.Tensor) -> bytes:
    return v.detach().numpy().astype("<f4").tobytes()


def _from_bytes(b: bytes) -> torch.Tensor:
    return torch.from_numpy(np.frombuffer(b, dtype="<f4").copy())


@torch.no_grad()
def encode_objects(ae: TouchAutoEncoder, batch: ObjectBatch, chunk: int = 32) -> tuple[torch.Tensor, torch.Tensor]:
    """``(z, z')`` (B, z_dim) of objects with their true (store) codes, no augmentation."""
    zs, zps = [], []
    m = ae.config.code_points
    for s in range(0, len(batch), chunk):
        rows = torch.arange(s, min(s + chunk, len(batch)))
        n = min(m, batch.xyz.shape[1])
        query = torch.arange(n).expand(len(rows), n)
        z, feats = ae.encode_geometry(batch.xyz[rows], batch.normals[rows], batch.size[rows],
                                      batch.index.rows(rows), query)
        zps.append(ae.encode_codes(feats, code_bits(batch.codes[rows, :n])))
        zs.append(z)
    return torch.cat(zs), torch.cat(zps)


def ensure_embeddings(session: Session, home: Path, ae: TouchAutoEncoder, ae_sha256: str,
                      nodes: Sequence[GraphNode], progress: ProgressFn | None = None
                      ) -> dict[int, tuple[torch.Tensor, torch.Tensor]]:
    """``{object id: (z, z')}`` of ``nodes`` under the auto-encoder ``ae_sha256``, encoding what is missing."""
    ids = [n.object_id for n in nodes]
    digests = label_digests(session, ids)
    out: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}
    stale_ids: list[int] = []
    e = store.ObjectEmbedding
    for chunk in (ids[i : i + 500] for i in range(0, len(ids), 500)):  # plain rows: no ORM object per embedding
        for oid, label, zb, zpb in session.execute(sa.select(e.object_id, e.label_sha256, e.z, e.z_prime).where(
                e.checkpoint_sha256 == ae_sha256, e.object_id.in_(chunk))):
            if label == digests[oid]:
                out[oid] = (_from_bytes(zb), _from_bytes(zpb))
            else:
                stale_ids.append(oid)
    stale: dict[int, store.ObjectEmbedding] = {} if not stale_ids else {
        row.object_id: row for row in session.scalars(sa.select(e).where(e.checkpoint_sha256 == ae_sha256,
                                                                            e.object_id.in_(stale_ids)))}
    todo = [n for n in nodes if n.object_id not in out]
    if todo:
        batch = load_batch(session, home, todo, progress=progress)
        z, zp = encode_objects(ae, batch)
        for i, n in enumerate(todo):
            emb = stale.get(n.object_id)
            if emb is None:
                emb = store.ObjectEmbedding(object_id=n.object_id, checkpoint_sha256=ae_sha256)
                session.add(emb)
            emb.label_sha256, emb.dim = digests[n.object_id], int(z.shape[1])
            emb.z, emb.z_prime, emb.created_at = _to_bytes(z[i]), _to_bytes(zp[i]), store.utcnow()
            out[n.object_id] = (z[i], zp[i])
        session.flush()
    return out
