"""The rotation prior R0 (paper Sec. III-D): an implicit-PDF style MLP over 24 candidate palm rotations.

Grasp synthesis starts the Shadow-hand optimiser from a coarse palm rotation ``R0`` picked among 24
axis-aligned candidates ("discretized along the main axes (x, y, z, -x, -y, -z)"). Following
implicit-PDF (Murphy et al. 2021), an MLP scores each (object feature, candidate rotation) pair; a
softmax over the 24 scores is the probability of each candidate being the best start.

Candidate rotations (:func:`candidate_rotations`)
-------------------------------------------------
Candidate ``k`` (0..23) is ``(a, r) = (k // 4, k % 4)``: approach axis ``A[a]`` with
``A = (+x, +y, +z, -x, -y, -z)`` and roll ``r`` (0, 90, 180, 270 degrees). ``R_k`` maps palm-frame
vectors into the object frame (``v_obj = R_k @ v_palm``). The palm frame is the ``robot0:palm`` body
frame of :mod:`ccfg.synthesis.hand.shadow_hand`: fingers along +z, palm normal -y, thumb side +x. So:

* column 1 (palm +y, the back of the hand) is ``A[a]``: the palm normal (palm -y) points along
  ``-A[a]``, i.e. the hand sits on the ``A[a]`` side of the object and faces it;
* column 2 (the finger direction, palm +z) is ``D_r``: for ``A[a] = ±e_i`` the roll-0 finger
  direction is ``D_0 = e_(i+1 mod 3)`` (+x -> +y, +y -> +z, +z -> +x, same for the negative axes),
  and ``D_r`` is ``D_0`` turned by ``r * 90`` degrees about ``A[a]`` (right-hand rule), i.e.
  ``R_(a,r) = Rot(A[a], r * 90deg) @ R_(a,0)``. For ``+x`` the fingers go +y, +z, -y, -z; for
  ``-x`` they go +y, -z, -y, +z;
* column 0 (thumb side, palm +x) is ``col1 x col2``, so every ``R_k`` is a proper rotation.

The 24 matrices are exactly the rotation group of the cube (signed permutation matrices with
determinant +1), each once.

Model
-----
A tiny PointNet encodes ``N`` points (default 512, a farthest-point prefix of the sample cache):
per point ``[xyz centred on its bounding-box centre and divided by the max radius, the 16 touch-code
bits, (optionally) the normal]`` -> shared MLP -> max + mean pool -> 128-d; concatenated with
``log(radius / 0.1 m)`` (the scale removed by the normalisation) and the grasp-type one-hot (9 types
in :func:`ccfg.kg.ontology.default_ontology` order). The rotation is encoded as its flattened 3x3
matrix (9-d, as in implicit-PDF; the entries are in {-1, 0, 1}, where a Fourier encoding adds nothing).
The score MLP on ``[object feature, rotation]`` is evaluated for all 24 candidates at once (its first
layer is split into an object part computed once and a rotation part added per candidate, which is
the same function as an MLP on the concatenation).

The objects are never rotated for augmentation: a label (the best candidate) is only meaningful in
the object's own frame.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ccfg.kg import touch_code as tc
from ccfg.kg.errors import CcfgError

N_CANDIDATES = 24
#: Approach axes in candidate order: ``k // 4`` indexes this.
APPROACH_AXES: tuple[str, ...] = ("+x", "+y", "+z", "-x", "-y", "-z")
ROLLS_DEG: tuple[int, ...] = (0, 90, 180, 270)
CHECKPOINT_FORMAT = "ccfg.rotation_prior/1"
SCALE_REF_M = 0.1


class RotationPriorError(CcfgError, ValueError):
    """Raised for a bad checkpoint or bad input to the rotation prior."""


# ------------------------------------------------------------------------ candidate rotations


def _axis(a: int) -> np.ndarray:
    v = np.zeros(3)
    v[a % 3] = 1.0 if a < 3 else -1.0
    return v


def _rot_about(axis: np.ndarray, quarter_turns: int) -> np.ndarray:
    """Rotation by ``quarter_turns * 90`` degrees about a unit ``axis`` (Rodrigues, exact for quarters)."""
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quarter_turns % 4]
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def candidate_index(approach: int, roll: int) -> int:
    """Candidate ``k`` of approach-axis index ``approach`` (0..5) and roll index ``roll`` (0..3)."""
    if not (0 <= approach < 6 and 0 <= roll < 4):
        raise ValueError(f"approach must be in 0..5 and roll in 0..3, got {approach}, {roll}")
    return 4 * approach + roll


def describe_candidate(k: int) -> str:
    """Human-readable name, e.g. ``"approach -y, fingers +z (roll 90)"``."""
    r = candidate_rotations()[k]
    d = r[:, 2]
    i = int(np.argmax(np.abs(d)))
    finger = ("+" if d[i] > 0 else "-") + "xyz"[i]
    return f"approach {APPROACH_AXES[k // 4]}, fingers {finger} (roll {ROLLS_DEG[k % 4]})"


def candidate_rotations(dtype: Any = np.float64) -> np.ndarray:
    """The 24 candidate palm rotations ``(24, 3, 3)`` (palm frame -> object frame), see module docs.

    ``R[k][:, 1]`` is approach axis ``k // 4`` (palm normal ``R[k] @ (0, -1, 0)`` points at the
    object from that side), ``R[k][:, 2]`` the finger direction, ``R[k][:, 0]`` the thumb side.
    """
    out = np.empty((N_CANDIDATES, 3, 3))
    for a in range(6):
        app = _axis(a)
        i = a % 3
        finger0 = np.zeros(3)
        finger0[(i + 1) % 3] = 1.0
        base = np.stack([np.cross(app, finger0), app, finger0], axis=1)
        for r in range(4):
            out[4 * a + r] = _rot_about(app, r) @ base
    return np.rint(out).astype(dtype)


# --------------------------------------------------------------------------------- the model


@dataclass
class RotationPriorConfig:
    """Architecture and input settings, stored in every checkpoint."""

    n_points: int = 512
    use_normals: bool = False
    point_hidden: tuple[int, ...] = (64, 128)
    feature_dim: int = 128
    head_hidden: tuple[int, ...] = (256, 256)
    dropout: float = 0.1
    grasp_types: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        self.point_hidden = tuple(int(v) for v in self.point_hidden)
        self.head_hidden = tuple(int(v) for v in self.head_hidden)
        if not self.grasp_types:
            from ccfg.kg.ontology import default_ontology

            self.grasp_types = tuple(default_ontology().grasp_types)
        self.grasp_types = tuple(str(g) for g in self.grasp_types)
        if self.n_points < 1 or not self.head_hidden or not self.point_hidden:
            raise RotationPriorError("n_points must be >= 1 and the hidden-layer lists non-empty")

    @property
    def point_channels(self) -> int:
        return 3 + tc.N_BITS + (3 if self.use_normals else 0)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RotationPriorConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise RotationPriorError(f"unknown rotation-prior config keys {sorted(unknown)}")
        return cls(**d)


def touch_bits(touch: np.ndarray) -> np.ndarray:
    """Per-point touch codes ``(N,)`` (ints < 2**16) or bits ``(N, 16)`` -> float32 bits ``(N, 16)``."""
    t = np.asarray(touch)
    if t.ndim == 2 and t.shape[1] == tc.N_BITS:
        return (t != 0).astype(np.float32)
    if t.ndim == 1:
        if t.size and (t.min() < 0 or t.max() > tc.MAX_CODE):
            raise RotationPriorError(f"touch codes must be in [0, {tc.MAX_CODE}]")
        codes = t.astype(np.int64)
        return ((codes[:, None] >> np.arange(tc.N_BITS)) & 1).astype(np.float32)
    raise RotationPriorError(f"touch codes must have shape (N,) or (N, {tc.N_BITS}), got {t.shape}")


def touch_bits_torch(codes: torch.Tensor) -> torch.Tensor:
    """Batched :func:`touch_bits` for integer code tensors ``(..., N)`` -> float ``(..., N, 16)``."""
    shifts = torch.arange(tc.N_BITS, device=codes.device)
    return ((codes.long().unsqueeze(-1) >> shifts) & 1).float()


def normalise_points(xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Centre ``(B, N, 3)`` points on their bounding-box centre, divide by the max radius.

    Returns ``(unit_xyz (B, N, 3), log_scale (B, 1))`` with ``log_scale = log(radius / 0.1 m)``.
    """
    centre = 0.5 * (xyz.amax(dim=1, keepdim=True) + xyz.amin(dim=1, keepdim=True))
    centred = xyz - centre
    radius = centred.norm(dim=-1).amax(dim=1, keepdim=True).clamp_min(1e-6)  # (B, 1)
    return centred / radius.unsqueeze(-1), torch.log(radius / SCALE_REF_M)


def _mlp(sizes: list[int], dropout: float = 0.0, last_act: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_act:
            layers.append(nn.ReLU())
            if dropout > 0:
                layers.append(nn.Dropout(dropout))
    return nn.Sequential(*layers)


class RotationPrior(nn.Module):
    """Scores the 24 candidate rotations of one or more objects.

    ``forward(xyz (B, N, 3) metres, bits (B, N, 16), grasp_onehot (B, G), normal (B, N, 3) | None)``
    returns logits ``(B, 24)``; ``softmax`` over the last axis is the candidate distribution.
    """

    rotations: torch.Tensor  # buffer, registered in __init__ (declared here for the type checker)

    def __init__(self, config: RotationPriorConfig | None = None) -> None:
        super().__init__()
        self.config = config or RotationPriorConfig()
        c = self.config
        self.point_mlp = _mlp([c.point_channels, *c.point_hidden])
        self.pool_proj = _mlp([2 * c.point_hidden[-1], c.feature_dim])
        obj_dim = c.feature_dim + 1 + len(c.grasp_types)
        h0 = c.head_hidden[0]
        self.head_obj = nn.Linear(obj_dim, h0)
        self.head_rot = nn.Linear(9, h0, bias=False)
        self.head = nn.Sequential(nn.ReLU(), nn.Dropout(c.dropout) if c.dropout > 0 else nn.Identity(),
                                  _mlp([*c.head_hidden, 1], dropout=c.dropout, last_act=False))
        self.register_buffer("rotations", torch.as_tensor(candidate_rotations(np.float32)), persistent=False)
        #: Set by :meth:`load`: the checkpoint's dict (metrics, fingerprint, ...), without weights.
        self.info: dict[str, Any] = {}

    # ----------------------------------------------------------------------------- forward

    def object_features(self, xyz: torch.Tensor, bits: torch.Tensor, grasp_onehot: torch.Tensor,
                        normal: torch.Tensor | None = None) -> torch.Tensor:
        """Object embedding ``(B, feature_dim + 1 + G)``."""
        unit, log_scale = normalise_points(xyz)
        parts = [unit, bits]
        if self.config.use_normals:
            if normal is None:
                raise RotationPriorError("this rotation prior was trained with normals; pass normal=")
            parts.append(normal)
        h = self.point_mlp(torch.cat(parts, dim=-1))  # (B, N, H)
        pooled = torch.cat([h.amax(dim=1), h.mean(dim=1)], dim=-1)
        return torch.cat([self.pool_proj(pooled), log_scale, grasp_onehot], dim=-1)

    def forward(self, xyz: torch.Tensor, bits: torch.Tensor, grasp_onehot: torch.Tensor,
                normal: torch.Tensor | None = None) -> torch.Tensor:
        feat = self.object_features(xyz, bits, grasp_onehot, normal)
        rot = self.rotations.reshape(N_CANDIDATES, 9)
        h = self.head_obj(feat).unsqueeze(1) + self.head_rot(rot).unsqueeze(0)  # (B, 24, H)
        return self.head(h).squeeze(-1)

    # --------------------------------------------------------------------------- inference

    def grasp_onehot(self, grasp_type: str | None) -> np.ndarray:
        """One-hot ``(G,)`` of ``grasp_type`` (all zeros for ``None``)."""
        v = np.zeros(len(self.config.grasp_types), dtype=np.float32)
        if grasp_type is not None:
            try:
                v[self.config.grasp_types.index(grasp_type)] = 1.0
            except ValueError:
                raise RotationPriorError(f"unknown grasp type {grasp_type!r}; expected one of "
                                         f"{', '.join(self.config.grasp_types)}") from None
        return v

    def rank(self, xyz: np.ndarray, touch: np.ndarray, grasp_type: str | None,
             normal: np.ndarray | None = None) -> tuple[list[int], np.ndarray]:
        """Rank the 24 candidates for one object.

        Args:
            xyz: ``(N, 3)`` points in metres in the object frame, farthest-point ordered (the sample
                cache order) or otherwise an even subsample; the first ``config.n_points`` are used.
            touch: per-point touch codes ``(N,)`` or their bits ``(N, 16)``.
            grasp_type: the object's grasp type (a name in ``config.grasp_types``).
            normal: ``(N, 3)`` normals, needed only if the prior was trained with normals.

        Returns:
            ``(order, probs)``: candidate indices best first, and their probabilities ``(24,)``
            (float64, indexed by candidate, summing to 1).
        """
        xyz = np.asarray(xyz, dtype=np.float32)
        if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) == 0:
            raise RotationPriorError(f"xyz must have shape (N, 3) with N >= 1, got {xyz.shape}")
        bits = touch_bits(touch)
        if len(bits) != len(xyz):
            raise RotationPriorError(f"{len(bits)} touch codes for {len(xyz)} points")
        n = self.config.n_points
        nrm = None
        if self.config.use_normals:
            if normal is None:
                raise RotationPriorError("this rotation prior was trained with normals; pass normal=")
            nrm = torch.from_numpy(np.asarray(normal, dtype=np.float32)[:n]).unsqueeze(0)
        onehot = torch.from_numpy(self.grasp_onehot(grasp_type)).unsqueeze(0)
        was_training = self.training
        self.eval()
        with torch.inference_mode():
            logits = self(torch.from_numpy(xyz[:n]).unsqueeze(0), torch.from_numpy(bits[:n]).unsqueeze(0),
                          onehot, nrm)[0]
        self.train(was_training)
        z = logits.double().numpy()
        probs = np.exp(z - z.max())
        probs /= probs.sum()
        order = [int(i) for i in np.argsort(-z, kind="stable")]
        return order, probs

    # ------------------------------------------------------------------------ checkpoints

    def save(self, path: Path | str, **info: Any) -> None:
        """Write a checkpoint: format, config, state_dict, candidate matrices and ``info`` (metrics,
        ``catalog_fingerprint``, training settings; plain JSON-like values only)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        ckpt = {
            "format": CHECKPOINT_FORMAT,
            "config": self.config.to_dict(),
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.state_dict().items()},
            "candidates": candidate_rotations().tolist(),
            **info,
        }
        tmp = path.with_name(path.name + ".tmp")
        torch.save(ckpt, tmp)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path | str, map_location: str | torch.device = "cpu") -> RotationPrior:
        """Load a checkpoint written by :meth:`save` (safe ``weights_only`` unpickling), in eval mode."""
        path = Path(path)
        if not path.is_file():
            raise RotationPriorError(f"rotation-prior checkpoint not found: {path}")
        try:
            ckpt = torch.load(path, map_location=map_location, weights_only=True)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is one user error
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise RotationPriorError(f"cannot read rotation-prior checkpoint {path}: {first}") from None
        if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
            raise RotationPriorError(f"{path} is not a rotation-prior checkpoint ({CHECKPOINT_FORMAT})")
        if not np.array_equal(np.asarray(ckpt.get("candidates")), candidate_rotations()):
            raise RotationPriorError(f"{path} was trained with a different candidate-rotation convention")
        model = cls(RotationPriorConfig.from_dict(ckpt["config"]))
        model.load_state_dict(ckpt["state_dict"])
        model.info = {k: v for k, v in ckpt.items() if k not in ("state_dict", "candidates")}
        return model.eval()

    @property
    def catalog_fingerprint(self) -> str | None:
        return self.info.get("catalog_fingerprint")


def top_k_accuracy(logits: torch.Tensor, target: torch.Tensor, k: int) -> float:
    """Fraction of rows whose ``target`` index is among the ``k`` highest logits."""
    if len(target) == 0:
        return math.nan
    top = logits.topk(k, dim=-1).indices
    return float((top == target.unsqueeze(-1)).any(dim=-1).double().mean())
