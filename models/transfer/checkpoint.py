"""Checkpoints of the transfer models: one file format, a JSON sidecar, and the store's registry.

A checkpoint is a ``torch.save`` of plain data (loadable with ``weights_only=True``): format tag,
``kind`` (``autoencoder``, ``gat`` or ``classifier``), the model config, the ``state_dict``, metrics,
the catalog fingerprint of the data it was trained on, ``extra`` (e.g. the GAT's training graphs) and
the command that made it. The sidecar ``<name>.json`` repeats all but the weights, plus the SHA-256 of
the ``.pt``. :func:`register` records a checkpoint in the store's ``model_checkpoints`` table. The names
serving and training share (:data:`SERVED`, :data:`REGISTRY_PREFIX`) live here, so that serving never
imports a trainer.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import sqlalchemy as sa
import torch
from sqlalchemy.orm import Session
from torch import nn

from ccfg.kg import store
from ccfg.kg.errors import CcfgError

FORMAT = "ccfg-transfer-checkpoint/1"
KINDS = ("autoencoder", "gat", "classifier")
#: Files of the served checkpoints (``models/weights`` ships them, ``ccfg train`` writes them).
#: ``gat`` is the S+L+G GAT of the paper's graph (Table 1's row), ``gat_embedding`` the same with the computed
#: embedding relation; :data:`SERVED_GAT` names the one a predictor serves.
SERVED = {"autoencoder": "touch_ae.pt", "gat": "touch_gat.pt", "gat_embedding": "touch_gat_embedding.pt",
          "pointnet2": "touch_cls_pointnet2.pt", "pointnet": "touch_cls_pointnet.pt"}
#: The served GAT (chosen on the validation split, ``reports/touch_codes.json`` ``validation``); a folder
#: without it (checkpoints trained before the embedding relation) serves ``gat``.
SERVED_GAT = "gat_embedding"
#: Prefix of the touch-code models' names in the store's checkpoint registry.
REGISTRY_PREFIX = "touch_code."


class CheckpointError(CcfgError, ValueError):
    """A checkpoint that is missing, unreadable or of the wrong kind."""


@dataclass
class Checkpoint:
    """A loaded (or just written) checkpoint."""

    kind: str
    config: dict[str, Any]
    state_dict: dict[str, torch.Tensor]
    metrics: dict[str, Any] = field(default_factory=dict)
    catalog_fingerprint: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    command: str = ""
    sha256: str = ""
    path: Path | None = None


@dataclass(frozen=True)
class Provenance:
    """What a checkpoint records besides its weights: how well it did and where it came from.

    Attributes:
        metrics: training and validation metrics.
        catalog_fingerprint: the fingerprint of the catalog it was trained on.
        extra: further tensors and values (graph keys, the training options, ...).
        command: the command line that trained it.
    """

    metrics: dict[str, Any]
    catalog_fingerprint: str | None
    extra: dict[str, Any] | None = None
    command: str = ""


def sidecar_path(path: Path) -> Path:
    return Path(path).with_suffix(".json")


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save(path: Path, kind: str, config: dict[str, Any], model: nn.Module, provenance: Provenance) -> Checkpoint:
    """Write ``path`` and its sidecar; returns the checkpoint with its SHA-256."""
    metrics, catalog_fingerprint = provenance.metrics, provenance.catalog_fingerprint
    extra, command = provenance.extra, provenance.command
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {"format": FORMAT, "kind": kind, "config": config, "state_dict": state, "metrics": metrics,
               "catalog_fingerprint": catalog_fingerprint, "extra": extra or {}, "command": command}
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    sha = file_sha256(path)
    side: dict[str, Any] = {k: v for k, v in payload.items() if k not in ("state_dict", "extra")}
    side |= {"sha256": sha, "checkpoint": path.name, "extra_keys": sorted((extra or {}).keys())}
    sidecar_path(path).write_text(json.dumps(side, indent=2, sort_keys=True) + "\n")
    return Checkpoint(kind, config, state, metrics, catalog_fingerprint, extra or {}, command, sha, path)


def annotate_sidecar(path: Path, key: str, value: Any) -> None:
    """Add ``key: value`` to the sidecar of checkpoint ``path`` (the checkpoint itself is unchanged)."""
    side = sidecar_path(path)
    data = json.loads(side.read_text())
    data[key] = value
    side.write_text(json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def load(path: Path, kind: str | None = None) -> Checkpoint:
    """Read a checkpoint (``weights_only``), checking its format and, if given, its kind."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}: run `ccfg train` first")
    try:
        d = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types for bad files
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a {FORMAT} checkpoint")
    if kind is not None and d["kind"] != kind:
        raise CheckpointError(f"{path} holds a {d['kind']}, not a {kind}")
    return Checkpoint(d["kind"], d["config"], d["state_dict"], d.get("metrics", {}), d.get("catalog_fingerprint"),
                      d.get("extra", {}), d.get("command", ""), file_sha256(path), path)


def build(ckpt: Checkpoint) -> nn.Module:
    """The model of a checkpoint, weights loaded, in eval mode."""
    from ccfg.models.transfer.autoencoder import AEConfig, TouchAutoEncoder
    from ccfg.models.transfer.classifiers import ClassifierConfig, GroupClassifier
    from ccfg.models.transfer.gat import GATConfig, TransferGAT

    model: nn.Module
    if ckpt.kind == "autoencoder":
        model = TouchAutoEncoder(AEConfig(**ckpt.config))
    elif ckpt.kind == "gat":
        model = TransferGAT(GATConfig.from_dict(ckpt.config))
    else:
        model = GroupClassifier(ClassifierConfig(**ckpt.config))
    model.load_state_dict(ckpt.state_dict)
    return model.eval()


def register(session: Session, name: str, ckpt: Checkpoint) -> store.ModelCheckpoint:
    """Record ``ckpt`` under ``name`` in the checkpoint registry (idempotent per name and SHA-256).

    Safe when two processes register at once (two ``ccfg eval grasps`` shards starting together): the
    insert runs in a savepoint, and the one that loses the unique (name, version) race reads the winner's
    row, or takes the next version when the winner recorded another checkpoint."""
    for _ in range(3):
        row = session.scalar(sa.select(store.ModelCheckpoint).where(store.ModelCheckpoint.name == name,
                                                                    store.ModelCheckpoint.sha256 == ckpt.sha256))
        if row is not None:
            return row
        version = (session.scalar(sa.select(sa.func.max(store.ModelCheckpoint.version))
                                  .where(store.ModelCheckpoint.name == name)) or 0) + 1
        row = store.ModelCheckpoint(name=name, version=version, sha256=ckpt.sha256, metrics=_jsonable(ckpt.metrics),
                                    catalog_fingerprint=ckpt.catalog_fingerprint, path=str(ckpt.path))
        try:
            with session.begin_nested():
                session.add(row)
        except sa.exc.IntegrityError:
            continue  # another process registered this version first: look again
        return row
    raise RuntimeError(f"could not register checkpoint {name!r}: the registry kept changing under it")


def _jsonable(d: Any) -> Any:
    return json.loads(json.dumps(d, default=float))
