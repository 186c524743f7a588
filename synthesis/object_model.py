"""The object as the grasp optimiser sees it: oriented surface samples with per-point touch masks.

An :class:`ObjectModel` lives in the *normalised* object frame (metres; see
:mod:`ccfg.kg.mesh.frame`) and keeps the :class:`~ccfg.kg.mesh.frame.ObjectFrame`
that maps it back to the caller's frame. It holds

* ``points [N, 3]``, ``normals [N, 3]`` (outward unit), float32, in farthest-point order (any prefix
  is an even subsample; a mesh gives :data:`N_MODEL_POINTS` = 2048);
* ``codes [N]`` the 16-bit touch code of each point (int32) and ``part [N]`` the part index;
* per part: ``part_names``, ``part_codes``, ``part_centroids [P, 3]``;
* per touch link ``l`` (bit order, :data:`ccfg.kg.touch_code.HAND_PARTS`): ``required [16]`` (some
  point carries bit ``l``), ``region_centroid [16, 3]`` and the masks of :meth:`ObjectModel.masks`;
* :meth:`ObjectModel.field`: the :class:`NearestField`, a grid of precomputed nearest-sample
  indices (one channel for all samples, one per distinct attraction region and repulsion set), so
  that the optimiser finds the nearest sample of any subset in O(1) per query point and never forms
  a hand-by-object distance matrix. The grid covers the bounding box plus 3 cm; its cell is the
  thinnest touched wall / 1.5, clamped to 2-6 mm, and coarsened to at most 40 000 nodes. Built once
  per object with scipy's KD-tree and cached: one query of every node against all samples, then, per
  channel, only the nodes whose nearest sample of all lies outside the channel's subset (where it lies
  inside it is the subset's nearest too: the same table, entry for entry). Side by side in one run
  (the build of commit fc025d7 vs this one, min of 3 builds each, 2048 samples, predicted codes; AMD
  EPYC, 2 cores shared with other jobs, load 3-6): train objects hammer, glue_gun, key, pan, ladle,
  knife ``/0000`` median 132.6 -> 91.0 ms (glue_gun, 11 channels, 467 -> 259 ms), the YCB drill
  142 -> 83 ms; tables identical on all of them;
* :class:`FieldStack`: the fields of several objects as one look-up (flat buffers, per-object grid
  origins, cells, strides and offsets), for an optimiser batch whose rows belong to different objects.

Build one with :meth:`ObjectModel.from_mesh` (a :class:`~ccfg.kg.mesh.labelled.LabelledMesh` and one
code per part), :meth:`ObjectModel.from_samples` (a sample cache of :mod:`ccfg.kg.mesh.sampling`) or
:meth:`ObjectModel.from_points` (points, normals and per-point codes, any order; optionally their
:class:`PartLabels`).

Repulsion sets (:meth:`ObjectModel.masks`): link ``l`` is kept away from the points whose bit ``l``
is 0 *and* that lie farther than :data:`REPEL_EXCLUSION_M` (1 cm) from every point of the link's
own required region. The exclusion band lets a link that must touch part A next to part B sit at the
seam; a link with no required region is repelled from the whole object.

Over 500 lines because the object model's nearest-sample grid, its stacked multi-object form
(FieldStack) and their queries share one data layout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import torch
from torch import Tensor

from ccfg.kg import touch_code as tc
from ccfg.kg.mesh.frame import ObjectFrame, ObjectFrameError, check_extent
from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.mesh.sampling import farthest_point_order, sample_surface

#: Surface samples drawn from a mesh.
N_MODEL_POINTS = 2048
#: Points within this distance (m) of a link's required region are not repelled from that link.
REPEL_EXCLUSION_M = 0.01
#: Nearest-sample grid: padding around the bounding box (m), cell size bounds (m), most cells.
GRID_PAD_M, GRID_CELL_MIN_M, GRID_CELL_MAX_M, GRID_MAX_CELLS = 0.03, 0.002, 0.006, 40_000
N_LINKS = tc.N_BITS


class ObjectModelError(ObjectFrameError):
    """Bad input for an object model (shapes, codes, empty surface)."""


def _bits(codes: np.ndarray) -> np.ndarray:
    return ((codes.astype(np.int64)[:, None] >> np.arange(N_LINKS)) & 1).astype(bool)


@dataclass(frozen=True, eq=False)
class PartLabels:
    """The parts of points given one by one (:meth:`ObjectModel.from_points`).

    Attributes:
        index: ``(N,)`` part index of each point into ``names``.
        names: the part names.
        codes: one touch code per part (``names`` order) or ``{part name: code}``; default: each
            part takes the code of its first point (0 for a part without points).
    """

    index: np.ndarray | Sequence[int]
    names: Sequence[str]
    codes: Sequence[int] | dict[str, int] | None = None


@dataclass(eq=False)
class ObjectModel:
    """Oriented, labelled surface samples of one object in the normalised frame (see module docs).

    Attributes:
        points, normals: ``[N, 3]`` float32 tensors, metres, farthest-point order.
        codes: ``[N]`` int32 touch codes.
        part: ``[N]`` int64 part index into ``part_names`` (``-1`` when unknown).
        part_names, part_codes: the parts (when built from points without parts: one pseudo-part per
            distinct code, named ``code_<text>``).
        frame: caller frame -> normalised frame.
        mesh: the labelled mesh in the normalised frame, when built from one (used for exact
            penetration checks in evaluation only).
        fallback: ``{level, method, detail}`` when the codes are not the caller's but a fallback's
            (:func:`ccfg.synthesis.fallback.apply_fallback`: the caller's touched nothing), else ``None``.

    A model whose codes touch nothing (:attr:`touches_nothing`) can be built; grasping one goes through
    the fallback (:func:`~ccfg.synthesis.synthesize.prepare`).
    """

    points: Tensor
    normals: Tensor
    codes: Tensor
    part: Tensor
    part_names: tuple[str, ...]
    part_codes: tuple[int, ...]
    frame: ObjectFrame = field(default_factory=ObjectFrame.identity)
    mesh: LabelledMesh | None = None
    fallback: dict[str, str] | None = None

    def __post_init__(self) -> None:
        n = self.points.shape[0]
        if self.points.shape != (n, 3) or self.normals.shape != (n, 3) or self.codes.shape != (n,):
            raise ObjectModelError(
                f"points {tuple(self.points.shape)}, normals {tuple(self.normals.shape)} and codes "
                f"{tuple(self.codes.shape)} must be (N, 3), (N, 3), (N,)")
        if n < 16:
            raise ObjectModelError(f"need at least 16 surface points, got {n}")
        if len(self.part_names) != len(self.part_codes):
            raise ObjectModelError("one touch code per part is needed")

    @property
    def touches_nothing(self) -> bool:
        """No point carries a touch bit (every touch code is 0): the codes give the hand nothing to touch."""
        return not int(self.codes.max())

    # ------------------------------------------------------------------------------ builders
    @classmethod
    def from_mesh(cls, lm: LabelledMesh, part_codes, n_points: int = N_MODEL_POINTS, seed: int = 0,
                  frame: ObjectFrame | None = None) -> ObjectModel:
        """Sample ``n_points`` labelled surface points of a mesh (farthest-point order).

        Args:
            lm: the labelled mesh in the caller's frame and units.
            part_codes: one touch code per part (``lm.part_names`` order), or ``{part name: code}``
                (missing parts get 0).
            n_points: samples kept.
            seed: sampling seed.
            frame: caller frame -> normalised frame (default: identity, i.e. already normalised).
        """
        codes = _part_codes(lm.part_names, part_codes)
        frame = ObjectFrame.identity() if frame is None else frame
        if not (frame.scale == 1.0 and np.allclose(frame.rotation, np.eye(3)) and not frame.centre.any()):
            import trimesh

            verts = frame.to_normalised(lm.mesh.vertices)
            lm = LabelledMesh(trimesh.Trimesh(verts, lm.mesh.faces, process=False), lm.face_part, list(lm.part_names))
        check_extent(np.asarray(lm.mesh.vertices), "m")
        samples = sample_surface(lm, codes, n_points, seed)
        return cls._build(samples["xyz"], samples["normal"], samples["touch_code"],
                          PartLabels(samples["part"], tuple(lm.part_names), tuple(codes)), frame, lm)

    @classmethod
    def from_samples(cls, samples: dict[str, np.ndarray], part_names=None, part_codes=None,
                     n_points: int | None = None, frame: ObjectFrame | None = None) -> ObjectModel:
        """A sample cache (``xyz``, ``normal``, ``touch_code``, optional ``part``), already normalised.

        ``n_points`` keeps a prefix (caches are in farthest-point order). Without ``part_names`` /
        ``part_codes`` the parts are recovered from the distinct codes.
        """
        sl = slice(None, n_points)
        part = samples.get("part")
        xyz = samples["xyz"][sl]
        parts = None if part is None or part_names is None else PartLabels(part[sl], part_names, part_codes)
        codes, labels = _labels(xyz, samples["touch_code"][sl], parts)
        return cls._build(xyz, samples["normal"][sl], codes, labels,
                          ObjectFrame.identity() if frame is None else frame, None)

    @classmethod
    def from_points(cls, points, normals, codes, parts: PartLabels | None = None, frame: ObjectFrame | None = None,
                    n_points: int | None = N_MODEL_POINTS) -> ObjectModel:
        """Points ``(N, 3)`` and outward normals in the caller's frame and units, per-point codes ``(N,)``.

        ``parts`` names the parts (default: one pseudo-part per distinct code). ``frame`` maps the
        caller's frame to the normalised one (default identity: points already in metres,
        normalised). The points are put in farthest-point order and at most ``n_points`` kept.
        """
        frame = ObjectFrame.identity() if frame is None else frame
        pts = np.asarray(points, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or nrm.shape != pts.shape:
            raise ObjectModelError(f"points {pts.shape} and normals {nrm.shape} must both be (N, 3)")
        pts = frame.to_normalised(pts)
        nrm = nrm @ frame.rotation.T
        length = np.linalg.norm(nrm, axis=1, keepdims=True)
        if not np.all(length > 1e-9):
            raise ObjectModelError("every normal must be non-zero")
        xyz, normal = pts, nrm / length
        codes, labels = _labels(xyz, codes, parts)
        n = len(xyz) if n_points is None else min(n_points, len(xyz))
        order = farthest_point_order(np.asarray(xyz), n)
        labels = replace(labels, index=np.asarray(labels.index)[order])
        return cls._build(xyz[order], normal[order], codes[order], labels, frame, None)

    @classmethod
    def _build(cls, xyz, normal, codes, labels: PartLabels, frame, mesh) -> ObjectModel:
        f32 = lambda a: torch.as_tensor(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
        return cls(f32(xyz), f32(normal), torch.as_tensor(np.asarray(codes, dtype=np.int32)),
                   torch.as_tensor(np.asarray(labels.index, dtype=np.int64)), tuple(labels.names),
                   tuple(int(c) for c in labels.codes or ()), frame, mesh)

    # ------------------------------------------------------------------------------ derived
    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @cached_property
    def bits(self) -> Tensor:
        """``[N, 16]`` bool: point carries bit ``l``."""
        return torch.as_tensor(_bits(self.codes.numpy()))

    @cached_property
    def required(self) -> Tensor:
        """``[16]`` bool: touch link ``l`` must touch the object (some point carries its bit)."""
        return self.bits.any(0)

    @cached_property
    def region_centroid(self) -> Tensor:
        """``[16, 3]`` centroid of each link's required region (zeros where none)."""
        b = self.bits.float()
        return (b.t() @ self.points) / b.sum(0).clamp_min(1.0)[:, None]

    @cached_property
    def part_centroids(self) -> Tensor:
        """``[P, 3]`` centroid of each part's samples (the mesh centroid for parts without samples)."""
        out = torch.zeros(len(self.part_names), 3)
        for i in range(len(self.part_names)):
            sel = self.part == i
            out[i] = self.points[sel].mean(0) if sel.any() else self.points.mean(0)
        return out

    @cached_property
    def touched_centroid(self) -> Tensor:
        """``[3]`` centroid of every point carrying some bit (of every point when none does)."""
        return self.points.mean(0) if self.touches_nothing else self.points[self.codes != 0].mean(0)

    @property
    def extent(self) -> float:
        """Longest bounding-box side (m)."""
        return float((self.points.max(0).values - self.points.min(0).values).max())

    @cached_property
    def spacing(self) -> float:
        """Median distance (m) from a sample to its nearest neighbour: the sampling resolution."""
        d, _ = self._tree.query(self.points.numpy(), k=2)
        return float(np.median(d[:, 1]))

    @cached_property
    def _tree(self):
        from scipy.spatial import cKDTree

        return cKDTree(self.points.numpy().astype(np.float64))

    def subset_tree(self, mask: Tensor | np.ndarray):
        """A (cached) ``scipy.spatial.cKDTree`` of the samples selected by the bool ``mask [N]``."""
        from scipy.spatial import cKDTree

        mask = np.asarray(mask, dtype=bool)
        cache = self.__dict__.setdefault("_tree_cache", {})
        key = mask.tobytes()
        if key not in cache:
            cache[key] = cKDTree(self.points.numpy().astype(np.float64)[mask])
        return cache[key]

    def region_distance(self) -> Tensor:
        """``[16, N]`` distance (m) from every sample to link ``l``'s required region (``inf`` where the
        link has none)."""
        from scipy.spatial import cKDTree

        pts = self.points.numpy().astype(np.float64)
        out = np.full((N_LINKS, len(pts)), np.inf)
        bits = self.bits.numpy()
        done: dict[bytes, np.ndarray] = {}
        for link in np.flatnonzero(bits.any(0)):
            key = bits[:, link].tobytes()
            if key not in done:
                done[key] = cKDTree(pts[bits[:, link]]).query(pts)[0]
            out[link] = done[key]
        return torch.as_tensor(out, dtype=torch.float32)

    def masks(self, exclusion: float = REPEL_EXCLUSION_M) -> tuple[Tensor, Tensor]:
        """``(attract [16, N], repel [16, N])`` bool over the samples.

        ``attract[l]``: the point carries bit ``l``. ``repel[l]``: it does not and lies farther than
        ``exclusion`` from link ``l``'s required region (every point when the link has none).
        """
        cache = self.__dict__.setdefault("_mask_cache", {})
        if exclusion not in cache:
            attract = self.bits.t().contiguous()
            repel = ~attract & (self.region_distance() > exclusion)
            cache[exclusion] = (attract, repel)
        return cache[exclusion]

    @cached_property
    def thickness(self) -> float:
        """Estimated thinnest wall (m) of the touched parts: the 10th percentile, over touched samples,
        of the distance to a nearby sample whose normal faces the other way (``inf`` if none is found)."""
        touched = (self.codes != 0).numpy()
        pts, nrm = self.points.numpy(), self.normals.numpy()
        k = min(16, self.n_points)
        d, i = self._tree.query(pts[touched], k=k)
        opposite = np.einsum("mj,mkj->mk", nrm[touched], nrm[i]) < -0.5
        wall = np.where(opposite, d, np.inf).min(1)
        wall = wall[np.isfinite(wall)]
        return float(np.percentile(wall, 10)) if len(wall) >= 8 else float("inf")

    def field(self, cell: float | None = None, pad: float = GRID_PAD_M,
              exclusion: float = REPEL_EXCLUSION_M) -> NearestField:
        """The :class:`NearestField` of this object (cached per arguments)."""
        cache = self.__dict__.setdefault("_field_cache", {})
        key = (cell, pad, exclusion)
        if key not in cache:
            cache[key] = NearestField.build(self, cell, pad, exclusion)
        return cache[key]

    def to_original(self, points_m: np.ndarray) -> np.ndarray:
        """Normalised points (m) -> the caller's frame (m)."""
        return self.frame.to_original(points_m)


def _labels(xyz, codes, parts: PartLabels | None) -> tuple[np.ndarray, PartLabels]:
    """The checked ``int64`` touch codes of the points ``xyz`` and their parts: ``parts`` with its codes
    filled in, or one pseudo-part per distinct code (named ``code_<text>``)."""
    codes = np.asarray(codes).astype(np.int64)
    if codes.ndim != 1 or len(codes) != len(xyz):
        raise ObjectModelError(f"{codes.shape} codes for {len(xyz)} points: need one per point")
    if codes.size and (codes.min() < 0 or codes.max() > tc.MAX_CODE):
        raise ObjectModelError(f"touch codes must be in [0, {tc.MAX_CODE}]")
    check_extent(np.asarray(xyz, dtype=np.float64), "m")
    if parts is None:
        distinct = sorted(set(codes.tolist()))
        names = tuple(f"code_{tc.to_text(c).replace(',', '_')}" for c in distinct)
        return codes, PartLabels(np.searchsorted(np.asarray(distinct), codes), names, tuple(distinct))
    part = np.asarray(parts.index).astype(np.int64)
    part_codes = tuple(_part_codes(parts.names, parts.codes)) if parts.codes is not None else tuple(
        int(codes[part == i][0]) if (part == i).any() else 0 for i in range(len(parts.names)))
    return codes, PartLabels(part, tuple(parts.names), part_codes)


def _part_codes(part_names, part_codes) -> list[int]:
    names = list(part_names)
    if isinstance(part_codes, dict):
        unknown = set(part_codes) - set(names)
        if unknown:
            raise ObjectModelError(f"touch codes for unknown parts {sorted(unknown)}; parts are {names}")
        codes = [int(part_codes.get(n, 0)) for n in names]
    else:
        codes = [int(c) for c in part_codes]
        if len(codes) != len(names):
            raise ObjectModelError(f"{len(codes)} touch codes for {len(names)} parts ({names})")
    for c in codes:
        tc.validate(c)
    return codes


@dataclass(eq=False)
class NearestField:
    """A grid of nearest-sample indices: constant-time approximate nearest neighbours.

    For every node of a regular grid over the bounding box (padded by ``pad``) and for every
    *channel* (a subset of the samples: all of them, each distinct attraction region, each distinct
    repulsion set), ``table`` holds the sample nearest to the node. A query point takes the entry of
    its nearest node (clamped to the grid), i.e. a sample within about a cell of its true nearest
    one; distances are then computed exactly, and differentiably, to that sample.

    Attributes:
        lo: ``[3]`` first node (m); ``cell``: spacing (m); ``dims``: nodes per axis.
        table: ``[C * G]`` int64 sample indices, channel-major.
        points, normals: the samples ``[N, 3]``; ``spacing``: their resolution (m).
        attract_channel, repel_channel: ``[16]`` channel of each touch link (``-1``: none).
    """

    lo: Tensor
    cell: float
    dims: tuple[int, int, int]
    table: Tensor
    points: Tensor
    normals: Tensor
    spacing: float
    attract_channel: Tensor
    repel_channel: Tensor
    channel_names: tuple[str, ...]

    @property
    def n_nodes(self) -> int:
        return self.dims[0] * self.dims[1] * self.dims[2]

    @classmethod
    def build(cls, obj: ObjectModel, cell: float | None, pad: float, exclusion: float) -> NearestField:
        from scipy.spatial import cKDTree

        pts = obj.points.numpy().astype(np.float64)
        lo, hi = pts.min(0) - pad, pts.max(0) + pad
        size = hi - lo
        if cell is None:
            cell = float(np.clip(obj.thickness / 1.5, GRID_CELL_MIN_M, GRID_CELL_MAX_M))
            cell = max(cell, float((np.prod(size) / GRID_MAX_CELLS) ** (1 / 3)))
        nx, ny, nz = (int(np.ceil(s / cell)) + 1 for s in size)
        dims = (nx, ny, nz)
        axes = [lo[k] + cell * np.arange(dims[k]) for k in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        attract_t, repel_t = obj.masks(exclusion)
        attract, repel = attract_t.numpy(), repel_t.numpy()
        subsets, names = [np.ones(len(pts), bool)], ["all"]
        channel_of: dict[bytes, int] = {subsets[0].tobytes(): 0}
        a_ch, r_ch = np.full(N_LINKS, -1), np.full(N_LINKS, -1)
        for out, masks, kind in ((a_ch, attract, "attract"), (r_ch, repel, "repel")):
            for link in range(N_LINKS):
                m = masks[link]
                if not m.any():
                    continue
                key = m.tobytes()
                if key not in channel_of:
                    channel_of[key] = len(subsets)
                    subsets.append(m)
                    names.append(f"{kind}:{tc.HAND_PARTS[link]}")
                out[link] = channel_of[key]
        table = np.empty((len(subsets), len(nodes)), dtype=np.int64)
        d_all, table[0] = obj._tree.query(nodes)
        # a repulsion set only matters within its margin: beyond ``exclusion + 2 cells`` of every
        # sample the all-samples neighbour (farther still from the set) gives the same zero penalty
        near = d_all <= exclusion + 2.0 * cell
        for c, m in enumerate(subsets[1:], start=1):
            # where a node's nearest sample of all is in the subset it is the subset's nearest too: only
            # the other nodes need the subset's own tree (exact, and 20-95 % fewer queries per channel)
            table[c] = table[0]
            todo = ~m[table[0]]
            if names[c].startswith("repel"):
                todo &= near
            if todo.any():
                idx = np.flatnonzero(m)
                table[c, todo] = idx[cKDTree(pts[idx]).query(nodes[todo])[1]]
        return cls(torch.as_tensor(lo, dtype=torch.float32), float(cell), dims, torch.as_tensor(table.reshape(-1)),
                   obj.points, obj.normals, obj.spacing, torch.as_tensor(a_ch), torch.as_tensor(r_ch), tuple(names))

    def __post_init__(self) -> None:
        dx, dy, dz = self.dims
        self._last = torch.tensor([dx - 1, dy - 1, dz - 1])
        self._first = torch.zeros(3, dtype=torch.long)
        self._strides = torch.tensor([dy * dz, dz, 1])

    def node(self, x: Tensor) -> Tensor:
        """Linear index of the grid node nearest to each point ``[..., 3]`` (clamped to the grid)."""
        with torch.no_grad():
            i = ((x - self.lo) * (1.0 / self.cell)).round_().long()
            return (torch.clamp(i, self._first, self._last) * self._strides).sum(-1)

    def nearest(self, x: Tensor, channel: int | Tensor = 0, node: Tensor | None = None) -> Tensor:
        """Index ``[...]`` of the (approximately) nearest sample of ``channel`` (an int or a tensor
        broadcasting against ``x[..., 0]``; use a valid channel) to each point of ``x [..., 3]``."""
        node = self.node(x) if node is None else node
        return self.table[node + channel * self.n_nodes]


@dataclass(frozen=True)
class GridRows:
    """The grid of each row's object, shaped to broadcast against a batch of points ``[B, M, 3]``
    (``B`` may be 1 for a batch of one object).

    Attributes:
        lo: ``[B, 1, 3]`` first node (m); inv_cell: ``[B, 1, 1]`` 1 / cell (1/m).
        first, last: ``[B, 1, 3]`` int64 first (0) and last node index per axis; strides: ``[B, 1, 3]``
            int64.
    """

    lo: Tensor
    inv_cell: Tensor
    first: Tensor
    last: Tensor
    strides: Tensor

    def node(self, x: Tensor) -> Tensor:
        """``[B, M]`` linear index, within its object's grid, of the node nearest to each point of
        ``x [B, M, 3]`` (clamped to the grid); the same arithmetic as :meth:`NearestField.node`."""
        with torch.no_grad():
            i = ((x - self.lo) * self.inv_cell).round_().long()
            return (torch.clamp(i, self.first, self.last) * self.strides).sum(-1)


@dataclass(eq=False)
class FieldStack:
    """The :class:`NearestField` of ``O`` objects as one look-up structure, for a batch whose rows
    belong to different objects.

    Grids differ in origin, cell and size, so they are not stacked as a tensor: every distinct
    field's table and samples are concatenated into one flat buffer, the table entries shifted to
    index the concatenated samples, and the per-object geometry is kept stacked ``[O, ...]``; a
    row's look-up gathers its object's geometry and adds its object's table offset. A field given
    more than once (several requests for one object) is stored once. One field gives its own
    buffers, uncopied.

    Attributes:
        fields: the ``O`` fields, in object order.
        table: ``[sum C G]`` int64 indices into ``points``.
        points, normals: ``[sum N, 3]`` the distinct fields' samples.
        lo: ``[O, 3]``; inv_cell: ``[O]``; last, strides: ``[O, 3]`` int64 (see :class:`GridRows`).
        base: ``[O]`` int64 offset of each object's table in ``table``; n_nodes: ``[O]`` int64.
        spacing: ``[O]`` the samples' resolution (m).
        attract_channel, repel_channel: ``[O, 16]`` channel of each touch link (``-1``: none).
    """

    fields: tuple[NearestField, ...]
    table: Tensor
    points: Tensor
    normals: Tensor
    lo: Tensor
    inv_cell: Tensor
    last: Tensor
    strides: Tensor
    base: Tensor
    n_nodes: Tensor
    spacing: Tensor
    attract_channel: Tensor
    repel_channel: Tensor

    @classmethod
    def of(cls, fields: NearestField | Sequence[NearestField]) -> FieldStack:
        """Stack ``fields`` (one field: a stack of one)."""
        fields = (fields,) if isinstance(fields, NearestField) else tuple(fields)
        if not fields:
            raise ValueError("a FieldStack needs at least one field")
        tables, points, normals = [], [], []
        where: dict[int, tuple[int, int]] = {}  # id(field) -> (table offset, point offset)
        n_table = n_points = 0
        for f in fields:
            if id(f) not in where:
                where[id(f)] = (n_table, n_points)
                tables.append(f.table if n_points == 0 else f.table + n_points)
                points.append(f.points)
                normals.append(f.normals)
                n_table += int(f.table.shape[0])
                n_points += int(f.points.shape[0])
        one = len(tables) == 1
        return cls(
            fields,
            tables[0] if one else torch.cat(tables),
            points[0] if one else torch.cat(points),
            normals[0] if one else torch.cat(normals),
            torch.stack([f.lo for f in fields]),
            torch.tensor([1.0 / f.cell for f in fields], dtype=fields[0].lo.dtype),
            torch.stack([f._last for f in fields]),
            torch.stack([f._strides for f in fields]),
            torch.tensor([where[id(f)][0] for f in fields]),
            torch.tensor([f.n_nodes for f in fields]),
            torch.tensor([f.spacing for f in fields], dtype=fields[0].points.dtype),
            torch.stack([f.attract_channel for f in fields]),
            torch.stack([f.repel_channel for f in fields]),
        )

    @property
    def n_objects(self) -> int:
        return len(self.fields)

    def grid_rows(self, obj: Tensor | None = None) -> GridRows:
        """The grids of rows whose objects are ``obj [B]`` (``None``: every row is object 0, shaped
        ``[1, ...]`` to broadcast)."""
        if obj is None:
            sel = lambda t: t[:1]  # noqa: E731
        else:
            sel = lambda t: t.index_select(0, obj)  # noqa: E731
        last = sel(self.last)[:, None, :]
        return GridRows(sel(self.lo)[:, None, :], sel(self.inv_cell)[:, None, None], torch.zeros_like(last), last,
                        sel(self.strides)[:, None, :])

    def nearest(self, x: Tensor, obj: Tensor, channel: int | Tensor = 0) -> Tensor:
        """Index ``[B, M]`` into ``points`` of the (approximately) nearest sample of ``channel`` (an int
        or a tensor broadcasting against ``[B, M]``; use a valid one) to each point of ``x [B, M, 3]``,
        row ``b`` looking in object ``obj[b]``'s field."""
        node = self.grid_rows(obj).node(x)
        off = self.base.index_select(0, obj)[:, None] + channel * self.n_nodes.index_select(0, obj)[:, None]
        return self.table[node + off]
