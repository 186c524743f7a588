"""Train the rotation prior (:mod:`ccfg.models.rotation_prior.model`) on best-candidate labels.

Input: the JSONL written by ``ccfg train rotation-labels``, one object a line::

    {"key": "hammer/0003", "category": "hammer", "grasp_type": "hammer", "best": 17,
     "energies": [24 floats or null, lower is better], "samples": "<sample cache .npz>"}

A relative ``samples`` path is resolved against the labels file's folder, then the working
directory. A key given twice keeps its last line (a resumed labelling run may repeat one).

Training: a deterministic train/val split by key hash (SHA-256 of the key; the same key always
lands on the same side, whatever the file order), Adam, minibatches of objects, early stopping on
validation (top-1, top-3, -loss) with the best epoch's weights restored. The target is either the
one-hot ``best`` ("hard") or, by default, a soft target from the energies ("soft")::

    p_k = softmax_k(-(E_k - min E) / (tau * (median E - min E)))

over the candidates whose energy is not null (nulls get 0; a line whose energies are all null, or
absent, falls back to one-hot ``best``). ``tau`` is thus relative to each object's own energy spread,
so the energy unit does not matter: with ``tau = 0.1`` a candidate at the median energy weighs
``e^-10`` of the best, and candidates nearly as good as the best (symmetric objects) share the mass.

Augmentation never rotates an object (the label lives in the object frame): each step draws the
points either as the farthest-point prefix or as a random subset of the cache, adds Gaussian jitter
(relative to the object's radius) and a small isotropic scale change.

Output: a checkpoint ``.pt`` (config, state_dict, metrics, catalog fingerprint, training settings;
see :meth:`RotationPrior.save`) and a ``.json`` sidecar next to it with the metrics, the checkpoint's
SHA-256, the fingerprint and the command.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch

from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.progress import ProgressFn
from ccfg.models.rotation_prior.model import (
    N_CANDIDATES,
    RotationPrior,
    RotationPriorConfig,
    top_k_accuracy,
    touch_bits_torch,
)
from ccfg.models.training import optimiser_step

TARGETS = ("soft", "hard")


class LabelsError(CcfgError, ValueError):
    """Raised for a missing, empty or malformed labels file (the message names the line)."""


@dataclass
class LabelRecord:
    """One line of the labels file."""

    line: int
    key: str
    grasp_type: str
    best: int
    energies: np.ndarray | None  # (24,) float64, NaN where null; None when absent
    samples: Path
    category: str | None = None
    success: np.ndarray | None = None  # (24,) bool: which candidates gave a successful grasp
    heuristic_order: list[int] | None = None  # the geometric heuristic's ranking, best first


@dataclass
class TrainConfig:
    """Optimisation settings (stored in the checkpoint and the sidecar)."""

    epochs: int = 20
    seed: int = 0
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 0.0
    val_fraction: float = 0.2
    patience: int = 8
    target: str = "soft"
    tau: float = 0.1
    jitter: float = 0.01
    scale_jitter: float = 0.1
    prefix_prob: float = 0.5
    threads: int = 0

    def check(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.patience < 1:
            raise LabelsError("epochs, batch size and patience must be >= 1")
        if not 0.0 <= self.val_fraction < 1.0:
            raise LabelsError(f"val fraction must be in [0, 1), got {self.val_fraction}")
        if self.target not in TARGETS:
            raise LabelsError(f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        if not self.tau > 0 or not self.lr > 0:
            raise LabelsError("tau and the learning rate must be > 0")


# ------------------------------------------------------------------------------- labels file


def _resolve(samples: str, base: Path) -> Path:
    p = Path(samples).expanduser()
    if p.is_absolute():
        return p
    for root in (base, Path.cwd()):
        if (root / p).is_file():
            return root / p
    return base / p


def load_labels(path: Path | str, grasp_types: tuple[str, ...] | list[str] | None = None,
                check_samples: bool = True) -> list[LabelRecord]:
    """Parse and validate a labels JSONL; raises :class:`LabelsError` naming the first bad line."""
    path = Path(path)
    if grasp_types is None:
        from ccfg.kg.ontology import default_ontology

        grasp_types = tuple(default_ontology().grasp_types)
    if not path.is_file():
        raise LabelsError(f"labels file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LabelsError(f"cannot read labels file {path}: {exc}") from None
    by_key: dict[str, LabelRecord] = {}
    for no, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue

        def bad(msg: str, no: int = no) -> LabelsError:
            return LabelsError(f"{path} line {no}: {msg}")

        try:
            d = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise bad(f"not valid JSON ({exc.msg} at column {exc.colno})") from None
        if not isinstance(d, dict):
            raise bad("expected a JSON object")
        key = d.get("key")
        if not isinstance(key, str) or not key:
            raise bad("'key' must be a non-empty string")
        g = d.get("grasp_type")
        if not isinstance(g, str) or g not in grasp_types:
            raise bad(f"unknown grasp_type {g!r} (expected one of {', '.join(grasp_types)})")
        best = d.get("best")
        if isinstance(best, bool) or not isinstance(best, int) or not 0 <= best < N_CANDIDATES:
            raise bad(f"'best' must be an integer in [0, {N_CANDIDATES - 1}], got {best!r}")
        energies = None
        if d.get("energies") is not None:
            e = d["energies"]
            if (not isinstance(e, list) or len(e) != N_CANDIDATES
                    or any(v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))) for v in e)):
                raise bad(f"'energies' must be a list of {N_CANDIDATES} numbers or nulls")
            energies = np.array([np.nan if v is None else float(v) for v in e], dtype=np.float64)
            energies[~np.isfinite(energies)] = np.nan
        s = d.get("samples")
        if not isinstance(s, str) or not s:
            raise bad("'samples' must be a path string")
        sp = _resolve(s, path.parent)
        if check_samples and not sp.is_file():
            raise bad(f"sample cache of {key} not found: {sp}")
        cat = d.get("category")
        success = None
        if d.get("success") is not None:
            ok = d["success"]
            if not isinstance(ok, list) or len(ok) != N_CANDIDATES or any(not isinstance(v, bool) for v in ok):
                raise bad(f"'success' must be a list of {N_CANDIDATES} booleans")
            success = np.array(ok, dtype=bool)
        order = d.get("heuristic_order")
        if order is not None and (not isinstance(order, list) or sorted(order) != list(range(N_CANDIDATES))):
            raise bad(f"'heuristic_order' must be a permutation of 0..{N_CANDIDATES - 1}")
        by_key.pop(key, None)
        by_key[key] = LabelRecord(no, key, g, best, energies, sp, cat if isinstance(cat, str) else None,
                                  success, order)
    if not by_key:
        raise LabelsError(f"labels file {path} has no labels")
    return list(by_key.values())


# ------------------------------------------------------------------------------ targets/split


def soft_targets(energies: np.ndarray, best: np.ndarray, tau: float) -> np.ndarray:
    """Soft targets ``(B, 24)`` from energies ``(B, 24)`` (NaN = null), see the module docstring.

    Rows without any finite energy get one-hot ``best``.
    """
    energies = np.asarray(energies, dtype=np.float64)
    out = np.zeros_like(energies)
    for i, (e, b) in enumerate(zip(energies, best)):
        ok = np.isfinite(e)
        if not ok.any():
            out[i, int(b)] = 1.0
            continue
        d = e[ok] - e[ok].min()
        spread = float(np.median(d))
        if spread <= 0:
            spread = 1e-12 * max(1.0, float(np.abs(e[ok]).max()))
        z = -d / (tau * spread)
        p = np.exp(z - z.max())
        out[i, ok] = p / p.sum()
    return out


def hard_targets(best: np.ndarray) -> np.ndarray:
    out = np.zeros((len(best), N_CANDIDATES))
    out[np.arange(len(best)), np.asarray(best, dtype=np.int64)] = 1.0
    return out


def key_hash(key: str) -> float:
    """Deterministic position of ``key`` in [0, 1) (first 8 bytes of its SHA-256)."""
    return int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:8], "big") / 2.0**64


def split_keys(keys: list[str], val_fraction: float) -> tuple[list[int], list[int]]:
    """Indices ``(train, val)``: ``key_hash(key) < val_fraction`` goes to val.

    Both sides are kept non-empty when there are two or more keys (the lowest-hash key moves to val,
    or the highest-hash key to train); a single key is used for both.
    """
    h = [key_hash(k) for k in keys]
    val = [i for i, v in enumerate(h) if v < val_fraction]
    train = [i for i, v in enumerate(h) if v >= val_fraction]
    if len(keys) == 1:
        return [0], [0]
    if not val and val_fraction > 0:
        j = min(train, key=lambda i: h[i])
        train.remove(j)
        val = [j]
    if not train:
        j = max(val, key=lambda i: h[i])
        val.remove(j)
        train = [j]
    return train, val


# ---------------------------------------------------------------------------------- data set


@dataclass
class _Data:
    xyz: torch.Tensor  # (M, P, 3)
    codes: torch.Tensor  # (M, P) int32
    normal: torch.Tensor  # (M, P, 3)
    onehot: torch.Tensor  # (M, G)
    best: torch.Tensor  # (M,) int64
    target: torch.Tensor  # (M, 24)
    energies: np.ndarray  # (M, 24) NaN where null
    radius: torch.Tensor  # (M,)
    success: np.ndarray | None = None  # (M, 24) bool, when every label has it
    heuristic_order: np.ndarray | None = None  # (M, 24), when every label has it


def _load_data(records: list[LabelRecord], model: RotationPrior, cfg: TrainConfig) -> _Data:
    xyz, codes, normal = [], [], []
    for r in records:
        try:
            s = load_samples(r.samples)
        except Exception as exc:  # noqa: BLE001 - a bad cache is a user error naming the line
            raise LabelsError(f"line {r.line}: cannot read sample cache {r.samples}: {exc}") from None
        x = np.asarray(s["xyz"], dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != 3 or len(x) == 0 or len(s["touch_code"]) != len(x):
            raise LabelsError(f"line {r.line}: sample cache {r.samples} has inconsistent arrays")
        xyz.append(x)
        codes.append(np.asarray(s["touch_code"]).astype(np.int32))
        normal.append(np.asarray(s["normal"], dtype=np.float32))
    p = min(len(x) for x in xyz)
    best = np.array([r.best for r in records], dtype=np.int64)
    energies = np.stack([r.energies if r.energies is not None else np.full(N_CANDIDATES, np.nan)
                         for r in records])
    target = soft_targets(energies, best, cfg.tau) if cfg.target == "soft" else hard_targets(best)
    xyz_t = torch.from_numpy(np.stack([x[:p] for x in xyz]))
    centre = 0.5 * (xyz_t.amax(1, keepdim=True) + xyz_t.amin(1, keepdim=True))
    return _Data(
        xyz=xyz_t,
        codes=torch.from_numpy(np.stack([c[:p] for c in codes])),
        normal=torch.from_numpy(np.stack([n[:p] for n in normal])),
        onehot=torch.from_numpy(np.stack([model.grasp_onehot(r.grasp_type) for r in records])),
        best=torch.from_numpy(best),
        target=torch.from_numpy(target).float(),
        energies=energies,
        radius=(xyz_t - centre).norm(dim=-1).amax(1),
        success=(np.stack([cast(np.ndarray, r.success) for r in records])
                 if all(r.success is not None for r in records) else None),
        heuristic_order=(np.array([r.heuristic_order for r in records])
                         if all(r.heuristic_order is not None for r in records) else None),
    )


def _batch(data: _Data, idx: torch.Tensor, n: int, cfg: TrainConfig | None,
           gen: torch.Generator | None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Inputs of objects ``idx``: the farthest-point prefix, or (training) augmented subsets."""
    p = data.xyz.shape[1]
    n = min(n, p)
    if cfg is None:
        sel = torch.arange(n).expand(len(idx), n)
    else:
        rand = torch.rand(len(idx), p, generator=gen).argsort(dim=1)[:, :n]
        use_prefix = torch.rand(len(idx), 1, generator=gen) < cfg.prefix_prob
        sel = torch.where(use_prefix, torch.arange(n).expand(len(idx), n), rand)
    rows = idx.unsqueeze(1)
    xyz = data.xyz[rows, sel]
    codes = data.codes[rows, sel]
    normal = data.normal[rows, sel]
    if cfg is not None:
        scale = 1 + cfg.scale_jitter * (2 * torch.rand(len(idx), 1, 1, generator=gen) - 1)
        noise = torch.randn(xyz.shape, generator=gen) * (cfg.jitter * data.radius[idx]).view(-1, 1, 1)
        xyz = (xyz + noise) * scale
    return xyz, touch_bits_torch(codes), normal, data.onehot[idx]


def _evaluate(model: RotationPrior, data: _Data, idx: list[int], batch: int = 128) -> dict[str, float]:
    """Top-1/top-3 against ``best``, hard and soft cross-entropy, energy regret of the top pick."""
    if not idx:
        return {"top1": math.nan, "top3": math.nan, "loss": math.nan, "soft_loss": math.nan, "n": 0}
    model.eval()
    logits = []
    with torch.inference_mode():
        for i in range(0, len(idx), batch):
            ii = torch.tensor(idx[i : i + batch])
            xyz, bits, normal, onehot = _batch(data, ii, model.config.n_points, None, None)
            logits.append(model(xyz, bits, onehot, normal))
    lg = torch.cat(logits)
    ii = torch.tensor(idx)
    best, target = data.best[ii], data.target[ii]
    logp = torch.log_softmax(lg, dim=-1)
    pick = lg.argmax(dim=-1).numpy()
    e = data.energies[idx]
    regret = [float(row[k] - np.nanmin(row)) for row, k in zip(e, pick)
              if np.isfinite(row).any() and np.isfinite(row[k])]
    return {
        "top1": top_k_accuracy(lg, best, 1),
        "top3": top_k_accuracy(lg, best, 3),
        "loss": float(-logp[torch.arange(len(ii)), best].mean()),
        "soft_loss": float(-(target * logp).sum(-1).mean()),
        "energy_regret_median": float(np.median(regret)) if regret else math.nan,
        "n": len(idx),
    }


def _first_picks_succeed(success: np.ndarray, orders: np.ndarray, ks: tuple[int, ...] = (1, 4, 8)) -> dict[str, float]:
    """Share of objects whose top-k candidates (each row of ``orders``, best first) hold a success."""
    return {f"success_at_{k}": float(np.take_along_axis(success, orders[:, :k], 1).any(1).mean()) for k in ks}


def _success_rates(model: RotationPrior, data: _Data, train: list[int], val: list[int]) -> dict[str, Any]:
    """How often the first (4, 8) candidates succeed on val: the prior's order, the geometric heuristic's
    and the training-frequency order (what synthesis cares about; exact top-1 is a hard, noisy target)."""
    if data.success is None or not val:
        return {}
    model.eval()
    with torch.inference_mode():
        xyz, bits, normal, onehot = _batch(data, torch.tensor(val), model.config.n_points, None, None)
        prior = torch.argsort(model(xyz, bits, onehot, normal), dim=-1, descending=True, stable=True).numpy()
    ok = data.success[val]
    counts = np.bincount(data.best[train].numpy(), minlength=N_CANDIDATES)
    freq = np.tile(np.argsort(-counts, kind="stable"), (len(val), 1))
    out: dict[str, Any] = {"val_any_success": float(ok.any(1).mean()),
                           "val_prior": _first_picks_succeed(ok, prior),
                           "val_frequency": _first_picks_succeed(ok, freq)}
    if data.heuristic_order is not None:
        out["val_heuristic"] = _first_picks_succeed(ok, data.heuristic_order[val])
    return out


def _baselines(data: _Data, train: list[int], val: list[int]) -> dict[str, float]:
    """Chance and train-frequency baselines on val (the model should beat both)."""
    counts = np.bincount(data.best[train].numpy(), minlength=N_CANDIDATES)
    order = np.argsort(-counts, kind="stable")
    vb = data.best[val].numpy()
    return {
        "chance_top1": 1 / N_CANDIDATES,
        "chance_top3": 3 / N_CANDIDATES,
        "frequency_top1": float(np.isin(vb, order[:1]).mean()) if len(vb) else math.nan,
        "frequency_top3": float(np.isin(vb, order[:3]).mean()) if len(vb) else math.nan,
    }


def _clean(d: Any) -> Any:
    """JSON-safe copy: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(d, dict):
        return {k: _clean(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_clean(v) for v in d]
    if isinstance(d, (np.floating, float)):
        return float(d) if math.isfinite(d) else None
    if isinstance(d, np.integer):
        return int(d)
    return d


def sidecar_path(out: Path) -> Path:
    """The ``.json`` next to checkpoint ``out`` (``prior.pt`` -> ``prior.json``)."""
    return out.with_suffix(".json")


# ------------------------------------------------------------------------------------ train


@dataclass(frozen=True)
class Origin:
    """Where a trained prior comes from, recorded in its sidecar: the catalog fingerprint and the command."""

    fingerprint: str
    command: str | None = None


def train_rotation_prior(labels: Path | str, out: Path | str, origin: Origin,
                         model_config: RotationPriorConfig | None = None,
                         train_config: TrainConfig | None = None,
                         progress: ProgressFn | None = None) -> dict[str, Any]:
    """Train on ``labels``, write checkpoint ``out`` and its sidecar; returns the sidecar dict.

    ``progress(step, total_steps, description)`` is called after every optimiser step.
    """
    fingerprint, command = origin.fingerprint, origin.command
    labels, out = Path(labels), Path(out)
    if out.suffix == ".json":
        raise LabelsError(f"--out {out} would clash with its .json sidecar; use e.g. a .pt name")
    cfg = train_config or TrainConfig()
    cfg.check()
    mcfg = model_config or RotationPriorConfig()
    records = load_labels(labels, mcfg.grasp_types)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = RotationPrior(mcfg)
    data = _load_data(records, model, cfg)
    train, val = split_keys([r.key for r in records], cfg.val_fraction)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(train) / cfg.batch_size)
    total = cfg.epochs * steps_per_epoch
    train_t = torch.tensor(train)
    best_key: tuple[float, ...] | None = None
    best_state, best_epoch, history, since, step = None, 0, [], 0, 0
    t0 = time.perf_counter()
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        perm = train_t[torch.randperm(len(train_t), generator=gen)]
        losses = []
        for i in range(0, len(perm), cfg.batch_size):
            idx = perm[i : i + cfg.batch_size]
            xyz, bits, normal, onehot = _batch(data, idx, mcfg.n_points, cfg, gen)
            logp = torch.log_softmax(model(xyz, bits, onehot, normal), dim=-1)
            losses.append(optimiser_step(opt, -(data.target[idx] * logp).sum(-1).mean()))
            step += 1
            if progress:
                progress(step, total, f"epoch {epoch}/{cfg.epochs} loss {np.mean(losses):.3f}")
        ev = _evaluate(model, data, val)
        history.append({"epoch": epoch, "train_loss": float(np.mean(losses)),
                        **{f"val_{k}": v for k, v in ev.items() if k != "n"}})
        key = (ev["top1"], ev["top3"], -ev["loss"])
        if best_key is None or key > best_key:
            best_key, best_state, best_epoch, since = key, copy.deepcopy(model.state_dict()), epoch, 0
        else:
            since += 1
        if progress:
            progress(step, total, f"epoch {epoch}/{cfg.epochs} val top1 {ev['top1']:.2f} top3 {ev['top3']:.2f}")
        if since >= cfg.patience:
            break
    assert best_state is not None
    model.load_state_dict(best_state)
    val_ev, train_ev = _evaluate(model, data, val), _evaluate(model, data, train)
    metrics = {
        "val_top1": val_ev["top1"], "val_top3": val_ev["top3"], "val_loss": val_ev["loss"],
        "val_soft_loss": val_ev["soft_loss"], "val_energy_regret_median": val_ev["energy_regret_median"],
        "train_top1": train_ev["top1"], "train_top3": train_ev["top3"],
        **_baselines(data, train, val),
        **_success_rates(model, data, train, val),
        "n_train": len(train), "n_val": len(val), "val_is_train": train == val,
        "best_epoch": best_epoch, "epochs_run": len(history), "steps": step,
        "seconds": round(time.perf_counter() - t0, 2),
    }
    labels_sha = hashlib.sha256(labels.read_bytes()).hexdigest()
    info = _clean({
        "metrics": metrics, "catalog_fingerprint": fingerprint, "train": asdict(cfg),
        "labels": str(labels), "labels_sha256": labels_sha, "command": command,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "torch": str(torch.__version__),
    })
    model.save(out, **info, history=_clean(history))
    sidecar = {"checkpoint": out.name, "sha256": hashlib.sha256(out.read_bytes()).hexdigest(),
               "config": mcfg.to_dict(), **info, "history": _clean(history)}
    side = sidecar_path(out)
    tmp = side.with_name(side.name + ".tmp")
    tmp.write_text(json.dumps(sidecar, indent=2) + "\n")
    tmp.replace(side)
    return sidecar
