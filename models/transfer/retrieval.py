"""Retrieval and alignment: touch codes voted from the nearest known objects, each aligned to the query.

A query (normalised, :mod:`.geometry.normalise`) is compared with every known object of a
:class:`KnownLibrary` by two descriptors: the auto-encoder's ``z`` (cosine) and a rotation-invariant shape
signature (:func:`shape_signature`: log extents, D2 and radial histograms). The union of both shortlists is
aligned to the query: each known object is tried in the 24 axis orders and flips of its PCA frame
(:func:`~.geometry.normalise.signed_permutations`) with its extents fitted to the query's per axis, scored by
a coarse symmetric chamfer distance on a few points in one batched ``torch.cdist``; the best candidates are
refined by ICP (rotation by Kabsch, per-axis scale, translation; after Besl & McKay 1992, with the
anisotropic scale of DexGraspNet-style object-to-template fitting), and the ``k`` best aligned objects vote
each query point's code from their nearest aligned point, weighted by how well they fit.

This is the retrieval-plus-correspondence route of Robo-ABC (RA-L 2024) and RAM (2024) in its simplest form
(nearest-point correspondence after a global alignment, no learned features): it needs no group
classifier, so an object of a category nobody labelled takes its codes from whatever known shapes fit it best,
and a frame PCA got "wrong" is found by the alignment. Everything is in the query's normalised frame.

Measured (``reports/touch_codes.md``, 2-core AMD EPYC): served as the predictor's ``retrieval`` method it scores
88.3 / 40.5 % mIoU on seen / unseen test categories where the paper's GAT transfer scores 66.9 / 28.1 %, and
58.4 % on the YCB scans (32.1 %); it costs about 80 ms of a 130 ms prediction (shortlist of up to 24 objects,
24 candidates each, 12 ICP refinements of 8 steps on 256 points, batched in torch).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from ccfg.models.transfer.data import ObjectBatch
from ccfg.models.transfer.geometry.normalise import signed_permutations

#: Bins of the D2 (pairwise distance) and radial histograms of :func:`shape_signature`.
D2_BINS, RADIAL_BINS = 16, 8
#: Point pairs drawn for the D2 histogram.
D2_PAIRS = 2048
#: Per-axis scale fitted in an alignment, at most this factor either way.
MAX_AXIS_SCALE = 1.6
#: The 24 candidate rotations every known object is tried in (:func:`signed_permutations`), built once.
_CANDIDATES = torch.from_numpy(signed_permutations()).float()
#: How many of the query's likeliest grasp types a :attr:`RetrievalConfig.scope` admits (0: every object).
SCOPES = {"all": 0, "gt1": 1, "gt2": 2}


@dataclass(frozen=True)
class RetrievalConfig:
    """How :func:`retrieve` chooses and aligns known objects.

    Attributes:
        k: aligned objects that vote.
        shortlist: objects per descriptor (``z`` and shape) aligned.
        coarse_points: points per object in the coarse candidate search.
        icp_points: query points in the ICP refinement and the fit score.
        refine: (object, candidate) pairs refined by ICP.
        icp_iterations: ICP steps.
        temperature: fit weights ``exp(-(d - d_best) / temperature)`` (chamfer, normalised units).
        scope: which known objects may be retrieved: ``"all"``, or those of the query's predicted grasp type
            (``"gt1"``) or of its two most likely grasp types (``"gt2"``), whose codes share its fingers' roles.
    """

    k: int = 3
    shortlist: int = 12
    coarse_points: int = 96
    icp_points: int = 256
    refine: int = 12
    icp_iterations: int = 8
    temperature: float = 0.01
    scope: str = "all"


@dataclass
class KnownLibrary:
    """Known (labelled) objects, normalised, held in memory for retrieval.

    Attributes:
        object_ids, keys, categories: per object.
        groups: per object, ``{kind: group}`` of its category.
        xyz: (M, P, 3) float32 normalised points in farthest-point order.
        codes: (M, P) int64 touch code per point.
        z: (M, D) float32 auto-encoder geometry features.
        signature: (M, S) float32 :func:`shape_signature`.
        codebook: (C,) the codes votes are counted over (sorted).
        digests: per object, the label digest its codes were read under (:func:`~.data.label_digests`).
    """

    object_ids: list[int]
    keys: list[str]
    categories: list[str]
    groups: list[dict[str, str]]
    xyz: np.ndarray
    codes: np.ndarray
    z: np.ndarray
    signature: np.ndarray
    codebook: np.ndarray
    digests: list[str]

    def __len__(self) -> int:
        return len(self.keys)

    def subset(self, rows: Sequence[int] | np.ndarray) -> KnownLibrary:
        r = np.asarray(rows, dtype=np.int64)
        return KnownLibrary([self.object_ids[i] for i in r], [self.keys[i] for i in r],
                            [self.categories[i] for i in r], [self.groups[i] for i in r], self.xyz[r], self.codes[r],
                            self.z[r], self.signature[r], self.codebook, [self.digests[i] for i in r])

    @staticmethod
    def concat(parts: Sequence[KnownLibrary], codebook: np.ndarray) -> KnownLibrary:
        """The objects of several libraries (same point count) in order, counted over ``codebook``."""
        def cat(attr: str) -> list:
            return [x for p in parts for x in getattr(p, attr)]

        return KnownLibrary(cat("object_ids"), cat("keys"), cat("categories"), cat("groups"),
                            np.concatenate([p.xyz for p in parts]), np.concatenate([p.codes for p in parts]),
                            np.concatenate([p.z for p in parts]), np.concatenate([p.signature for p in parts]),
                            np.asarray(codebook, dtype=np.int64), cat("digests"))

    def in_groups(self, kind: str, groups: Sequence[str]) -> np.ndarray:
        """(M,) mask of the objects whose group of ``kind`` is one of ``groups``."""
        want = set(groups)
        return np.array([g.get(kind) in want for g in self.groups], dtype=bool)

    def without(self, object_ids: Sequence[int] = (), categories: Sequence[str] = ()) -> KnownLibrary:
        """The library without some objects or whole categories (validation, leave-one-out)."""
        drop_o, drop_c = set(object_ids), set(categories)
        return self.subset([i for i, (o, c) in enumerate(zip(self.object_ids, self.categories))
                            if o not in drop_o and c not in drop_c])


def shape_signature(xyz: np.ndarray, extent_m: float, seed: int = 0) -> np.ndarray:
    """A rotation-invariant shape descriptor of normalised points: the log metric extents along the PCA
    axes (sorted), the D2 histogram of pairwise distances (Osada et al. 2002) and the histogram of
    distances from the centroid; each histogram is a distribution (sums to 1), weighted 4 and 2 against the
    log extents in the Euclidean distance :func:`shortlist` uses."""
    p = np.asarray(xyz, dtype=np.float64)
    ext = np.sort(p.max(0) - p.min(0))
    ext = ext / max(ext[-1], 1e-9) * extent_m
    rng = np.random.default_rng(seed)
    a, b = rng.integers(0, len(p), D2_PAIRS), rng.integers(0, len(p), D2_PAIRS)
    d2 = np.histogram(np.linalg.norm(p[a] - p[b], axis=1), bins=D2_BINS, range=(0.0, 2.0))[0] / D2_PAIRS
    r = np.linalg.norm(p - p.mean(0), axis=1)
    rad = np.histogram(r / max(r.max(), 1e-9), bins=RADIAL_BINS, range=(0.0, 1.0))[0] / len(p)
    return np.concatenate([np.log(np.maximum(ext, 1e-4)), d2 * 4.0, rad * 2.0]).astype(np.float32)


@dataclass
class Alignment:
    """One known object fitted to the query: ``x_query ≈ (x_known @ rotation.T) * scale + offset``."""

    row: int
    rotation: np.ndarray
    scale: np.ndarray
    offset: np.ndarray
    distance: float


@dataclass
class Retrieved:
    """What :func:`retrieve` found for one query.

    Attributes:
        votes: (N, C) vote share of every codebook code at every query point (rows sum to 1).
        alignments: the voting objects, best fit first.
        weights: their vote weights (sum 1).
    """

    votes: np.ndarray
    alignments: list[Alignment]
    weights: np.ndarray


def _chamfer(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Symmetric mean nearest-point distance of point sets ``a`` (..., n, 3) and ``b`` (..., m, 3)."""
    d = torch.cdist(a, b)
    return 0.5 * (d.min(-1).values.mean(-1) + d.min(-2).values.mean(-1))


def _extent(p: torch.Tensor) -> torch.Tensor:
    return p.max(-2).values - p.min(-2).values


def _coarse(query: torch.Tensor, known: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Chamfer distance (J, 24) and per-axis scales (J, 24, 3) of each known object (J, P, 3) in each of the
    24 signed axis permutations, extents fitted to the query's (P', 3)."""
    cand = torch.einsum("cij,mpj->mcpi", _CANDIDATES, known)  # (J, 24, P, 3)
    scale = (_extent(query) / _extent(cand).clamp_min(1e-6)).clamp(1 / MAX_AXIS_SCALE, MAX_AXIS_SCALE)
    cand = cand * scale[:, :, None, :]
    cand = cand - (cand.max(-2).values + cand.min(-2).values)[:, :, None, :] / 2
    return _chamfer(query.expand(cand.shape[0], cand.shape[1], *query.shape), cand), scale


def _icp(query: torch.Tensor, known: torch.Tensor, rotation: torch.Tensor, scale: torch.Tensor, iterations: int
         ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Refine ``x ↦ (x @ R.T) * s + t`` of each known point set onto the query, all at once.

    Args:
        query: (n, 3) query points.
        known: (B, m, 3) known objects' points.
        rotation, scale: (B, 3, 3) and (B, 3) the starting candidates.
        iterations: ICP steps (nearest points both ways; rotation by Kabsch, then per-axis scale and offset by
            least squares).

    Returns:
        ``R`` (B, 3, 3), ``s`` (B, 3), ``t`` (B, 3) and the final symmetric chamfer distance (B,).
    """
    r, s = rotation, scale
    b = known.shape[0]
    q = query.expand(b, *query.shape)
    src = _moved(known, r, s, torch.zeros(b, 3, dtype=known.dtype))
    t = -(src.max(1).values + src.min(1).values) / 2
    for _ in range(iterations):
        d = torch.cdist(_moved(known, r, s, t), q)  # (B, m, n)
        to_q, to_k = d.argmin(2), d.argmin(1)
        a_pts = torch.cat([known, torch.gather(known, 1, to_k[..., None].expand(-1, -1, 3))], 1)
        b_pts = torch.cat([torch.gather(q, 1, to_q[..., None].expand(-1, -1, 3)), q], 1)
        a_c, b_c = a_pts - a_pts.mean(1, keepdim=True), b_pts - b_pts.mean(1, keepdim=True)
        u, _, vt = torch.linalg.svd((b_c / s[:, None]).transpose(1, 2) @ a_c)
        det = torch.linalg.det(u @ vt)
        fix = torch.ones(b, 3, dtype=known.dtype)
        fix[:, 2] = torch.sign(det)
        r = u @ torch.diag_embed(fix) @ vt
        ra = torch.einsum("bij,bmj->bmi", r, a_c)
        s = ((ra * b_c).sum(1) / (ra * ra).sum(1).clamp_min(1e-12)).clamp(1 / MAX_AXIS_SCALE, MAX_AXIS_SCALE)
        t = b_pts.mean(1) - torch.einsum("bij,bj->bi", r, a_pts.mean(1)) * s
    return r, s, t, _chamfer(_moved(known, r, s, t), q)


def _moved(known: torch.Tensor, r: torch.Tensor, s: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """``(x @ R.T) * s + t`` of every point set: ``known`` (B, m, 3), ``r`` (B, 3, 3), ``s`` and ``t`` (B, 3)."""
    return torch.einsum("bij,bmj->bmi", r, known) * s[:, None] + t[:, None]


def nearest_by_z(library: KnownLibrary, z: np.ndarray, n: int, allowed: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, cosines)`` of the ``n`` known objects nearest to ``z`` by cosine, nearest first, among the rows
    where ``allowed`` (M,) is true (the shortlist's first half, and the GAT's embedding relation)."""
    ok = np.ones(len(library), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    zn = library.z / np.maximum(np.linalg.norm(library.z, axis=1, keepdims=True), 1e-9)
    cos = np.where(ok, zn @ (z / max(float(np.linalg.norm(z)), 1e-9)), -np.inf)
    rows = np.argsort(-cos, kind="stable")[: min(n, int(ok.sum()))]
    return rows, cos[rows]


def shortlist(library: KnownLibrary, z: np.ndarray | None, signature: np.ndarray, n: int,
              allowed: np.ndarray | None = None) -> list[int]:
    """Rows of the ``n`` nearest known objects by ``z`` (cosine) and the ``n`` nearest by shape signature
    (Euclidean), in that order, without repeats; only rows where ``allowed`` (M,) is true, when given."""
    rows: list[int] = []
    ok = np.ones(len(library), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    if not ok.any():
        return rows
    if z is not None and len(library):
        rows += nearest_by_z(library, z, n, ok)[0].tolist()
    d = np.where(ok, np.linalg.norm(library.signature - signature[None], axis=1), np.inf)
    rows += np.argsort(d, kind="stable")[: min(n, int(ok.sum()))].tolist()
    return list(dict.fromkeys(rows))


def align(library: KnownLibrary, rows: Sequence[int], query: np.ndarray, config: RetrievalConfig
          ) -> list[Alignment]:
    """Fit the known objects ``rows`` to the normalised query points (farthest-point order first), best first."""
    if not rows:
        return []
    qc = torch.from_numpy(np.ascontiguousarray(query[: config.coarse_points], dtype=np.float32))
    kc = torch.from_numpy(np.ascontiguousarray(library.xyz[list(rows), : config.coarse_points], dtype=np.float32))
    dist, scale = _coarse(qc, kc)
    flat = torch.argsort(dist.reshape(-1))[: config.refine]
    j, c = flat // dist.shape[1], flat % dist.shape[1]
    rows_t = torch.as_tensor(list(rows), dtype=torch.long)[j]
    q_icp = torch.from_numpy(np.ascontiguousarray(query[: config.icp_points], dtype=np.float32))
    known = torch.from_numpy(np.ascontiguousarray(library.xyz[rows_t.numpy(), : config.icp_points]))
    r, s, t, d = _icp(q_icp, known, _CANDIDATES[c], scale[j, c], config.icp_iterations)
    fits: dict[int, Alignment] = {}
    for i, row in enumerate(rows_t.tolist()):
        if row not in fits or float(d[i]) < fits[row].distance:
            fits[row] = Alignment(row, r[i].double().numpy(), s[i].double().numpy(), t[i].double().numpy(),
                                  float(d[i]))
    return sorted(fits.values(), key=lambda a: a.distance)


def vote(library: KnownLibrary, alignments: Sequence[Alignment], points: np.ndarray, config: RetrievalConfig
         ) -> tuple[np.ndarray, np.ndarray]:
    """Per-point vote shares (N, C) of the codebook codes from the aligned objects, and the objects' weights."""
    votes = np.zeros((len(points), len(library.codebook)))
    if not alignments:
        return votes, np.zeros(0)
    d = np.array([a.distance for a in alignments])
    w = np.exp(-(d - d.min()) / config.temperature)
    w = w / w.sum()
    for a, wj in zip(alignments, w):
        moved = library.xyz[a.row].astype(np.float64) @ a.rotation.T * a.scale + a.offset
        _, nn = cKDTree(moved).query(points)
        np.add.at(votes, (np.arange(len(points)), _columns(library, library.codes[a.row])[nn]), wj)
    return votes, w


def _columns(library: KnownLibrary, codes: np.ndarray) -> np.ndarray:
    """The codebook column of every code (a code the codebook lacks counts as column 0)."""
    book = library.codebook
    at = np.clip(np.searchsorted(book, codes), 0, len(book) - 1)
    return np.where(book[at] == codes, at, 0)


def in_scope(library: KnownLibrary, scope: str, ranked_grasp_types: Sequence[str]) -> np.ndarray | None:
    """The library rows a :attr:`RetrievalConfig.scope` admits for a query whose grasp types, likeliest first, are
    ``ranked_grasp_types`` (``None``: every row)."""
    n = SCOPES[scope]
    return library.in_groups("grasp_type", list(ranked_grasp_types)[:n]) if n else None


def retrieve(library: KnownLibrary, points: np.ndarray, z: np.ndarray | None, extent_m: float,
             config: RetrievalConfig = RetrievalConfig(), order: np.ndarray | None = None,
             rows: Sequence[int] | None = None, allowed: np.ndarray | None = None) -> Retrieved:
    """Codes for a query from its ``k`` best-fitting known objects (see the module docstring).

    Args:
        library: the known objects.
        points: (N, 3) the query's normalised points (votes are given at all of them).
        z: the query's auto-encoder ``z`` (``None``: the shape signature alone shortlists).
        extent_m: the query's longest extent in metres.
        config: shortlist sizes, alignment and voting constants.
        order: rows of ``points`` in farthest-point order (the alignment uses the first ones); ``None``: the
            points are in that order.
        rows: align these library rows instead of a shortlist (e.g. the GAT's most attended neighbours).
        allowed: (M,) mask of the library rows the shortlist may take (e.g. :meth:`KnownLibrary.in_groups`);
            when none is allowed, the whole library.
    """
    pts = np.asarray(points, dtype=np.float64)
    ordered = pts if order is None else pts[np.asarray(order)]
    if rows is None:
        sig = shape_signature(ordered, extent_m)
        rows = shortlist(library, z, sig, config.shortlist, allowed if allowed is not None and allowed.any() else None)
    fits = align(library, rows, ordered, config)[: config.k]
    votes, w = vote(library, fits, pts, config)
    return Retrieved(votes, fits, w)


def vocabulary(library: KnownLibrary, grasp_type: str) -> np.ndarray:
    """The codes known objects of ``grasp_type`` carry (sorted, 0 included): the touch patterns that grasp type
    uses. Empty when no known object has it."""
    rows = np.nonzero(library.in_groups("grasp_type", [grasp_type]))[0]
    if not len(rows):
        return np.zeros(0, dtype=np.int64)
    return np.union1d(np.unique(library.codes[rows]), [0])


def translation(codebook: np.ndarray, vocab: np.ndarray) -> np.ndarray:
    """(C, C) 0/1 matrix sending each codebook code to its nearest code of ``vocab`` by Hamming distance over
    the 16 hand-part bits, a touching code always to a touching one (0 to 0); ties to the lower code."""
    cb = np.asarray(codebook, dtype=np.int64)
    col = {int(c): i for i, c in enumerate(cb)}
    touch = [int(v) for v in vocab if v != 0 and int(v) in col]
    t = np.zeros((len(cb), len(cb)))
    for i, c in enumerate(cb.tolist()):
        if c == 0 or not touch:
            t[i, col[0] if c == 0 and 0 in col else i] = 1.0
            continue
        dist = [bin(c ^ v).count("1") for v in touch]
        t[i, col[touch[int(np.argmin(dist))]]] = 1.0
    return t


def translate(votes: np.ndarray, library: KnownLibrary, grasp_types: dict[str, float]) -> np.ndarray:
    """Votes (N, C) re-expressed in the touch patterns of the query's likely grasp types: for each grasp type
    (weight ``p``), every vote moves to the nearest code that grasp type uses (:func:`translation`); a known
    object of another grasp type tells where to touch, the query's grasp type which fingers. Grasp types no
    known object has keep the votes as they are."""
    total = sum(grasp_types.values())
    if not total:
        return votes
    out = np.zeros_like(votes)
    for g, p in grasp_types.items():
        vocab = vocabulary(library, g)
        out += (p / total) * (votes @ translation(library.codebook, vocab) if len(vocab) else votes)
    return out


def fuse(probabilities: np.ndarray, votes: np.ndarray, weight: float) -> np.ndarray:
    """Per-point code probabilities (N, C): ``(1 - weight)`` the model's, ``weight`` the retrieval's votes."""
    if not len(votes) or not votes.any():
        return probabilities
    return (1.0 - weight) * probabilities + weight * votes


def library_from_batch(batch: ObjectBatch, z: torch.Tensor, codebook: np.ndarray) -> KnownLibrary:
    """A library of loaded objects (:func:`~.data.load_batch`) with their ``z`` rows."""
    xyz = batch.xyz.numpy().astype(np.float32)
    extents = [g.cloud.extent_m for g in batch.geometry]
    nodes = batch.nodes
    return KnownLibrary([n.object_id for n in nodes], [n.key for n in nodes], [n.category for n in nodes],
                        [dict(n.groups) for n in nodes], xyz, batch.codes.numpy(), z.numpy().astype(np.float32),
                        np.stack([shape_signature(p, e) for p, e in zip(xyz, extents)]),
                        np.asarray(codebook, dtype=np.int64), list(batch.digests))
