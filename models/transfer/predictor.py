"""The touch-code predictor: an object nobody labelled in, per-point touch codes out.

::

    predictor = TouchCodePredictor.from_settings()
    result = predictor.predict(points=xyz_mm, units="mm")        # or mesh=path / trimesh / LabelledMesh
    result.parts, result.groups["grasp_type"], result.explanation

Steps (each timed in ``result.timings``): normalise the points exactly as grasp synthesis does (PCA
frame, centre, scale; :mod:`.geometry.normalise`), order them for the encoder (farthest-point centroids
first unless ``ordered``), encode ``z`` and per-point features with the auto-encoder, predict the shape,
layout and grasp-type groups with the PointNet++ classifier (or take given ones), attach the query to one
training graph (or an ensemble of several) and to at most ``m_per_kind`` known objects per relation kind
from the store, run the GAT for the query (:class:`~ccfg.models.transfer.engine.GraphEngine`), decode
``z'`` at the query's own points, snap to the codebook of known codes, and split into parts.

Known objects come from the store: their ``z``/``z'`` are cached per auto-encoder checkpoint
(:mod:`.embeddings`), and when the knowledge-graph version changes (an import, a relabelling) the
predictor re-reads them before the next prediction, so new knowledge is used without retraining.

A stored object whose mesh or sample file is missing or unreadable (:mod:`.files`) is left out of the training
graphs when they are (re)built and out of the store draws (another object is drawn in its place), recorded in
the home's :func:`~ccfg.models.transfer.files.skipped_objects` with one logged warning: it never fails a
prediction of another object.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import networkx as nx
import numpy as np
import sqlalchemy as sa
import torch
import trimesh
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.kg.errors import CcfgError
from ccfg.kg.graph.assemble import build_graph
from ccfg.kg.graph.attach import Neighbour, StoreDraw, attach_to_graph, store_neighbours
from ccfg.kg.graph.nodes import GraphNode, LinkSet, load_links, load_nodes
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.mesh.frame import ObjectFrame
from ccfg.kg.mesh.labelled import LabelledMesh, read_ply_bytes
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store.db import session_scope
from ccfg.models.transfer import checkpoint as ck
from ccfg.models.transfer.autoencoder import QueryPoints, TouchAutoEncoder
from ccfg.models.transfer.checkpoint import REGISTRY_PREFIX, SERVED, SERVED_GAT
from ccfg.models.transfer.classifiers import GroupClassifier, group_names
from ccfg.models.transfer.codebook import Codebook, knn_graph, segment, smooth_decode
from ccfg.models.transfer.data import label_digests, load_batch
from ccfg.models.transfer.embeddings import ensure_embeddings
from ccfg.models.transfer.engine import Embeddings, GraphEngine, Query, QueryOutput
from ccfg.models.transfer.files import ObjectFilesError, files_problem, skipped_objects
from ccfg.models.transfer.gat import EMBEDDING, TransferGAT, embedding_feature
from ccfg.models.transfer.geometry.neighbours import S1, S2, PointIndex, build_index, fps_reorder, three_nn
from ccfg.models.transfer.geometry.normalise import NormalisedCloud, normalise
from ccfg.models.transfer.result import (
    Contributor,
    Groups,
    Part,
    RetrievedObject,
    TouchCodeFallback,
    TouchCodeResult,
)
from ccfg.models.transfer.retrieval import (
    KnownLibrary,
    RetrievalConfig,
    Retrieved,
    fuse,
    in_scope,
    library_from_batch,
    nearest_by_z,
    retrieve,
)

#: Known objects drawn from the store per relation kind.
DEFAULT_M = 8
#: Most points the encoder reads (the rest get features by interpolation).
ENCODER_POINTS = 2048
MIN_POINTS = S1
#: Contributors listed in an explanation.
EXPLAIN_TOP = 8
#: Store draws tried per query when drawn objects have lost their files (each try excludes those found).
MAX_DRAWS = 4
#: How codes are made (:attr:`PredictOptions.method`): the GAT's transfer over the graph, retrieval and
#: alignment of the nearest known objects (:mod:`.retrieval`), or both fused per point.
METHODS = ("gat", "retrieval", "fused")
#: The method ``ccfg up`` serves, and the retrieval's share of a fused vote (chosen on the validation split:
#: ``reports/touch_codes.json`` ``validation``).
SERVED_METHOD = "retrieval"
FUSION_WEIGHT = 0.75
#: A predicted group below this probability also attaches the query to the graph's nodes of its kind's
#: second-likeliest group, the two weighted by probability (:func:`second_groups`); ``None``: the likeliest only.
#: Measured on the validation split (``reports/touch_codes.json`` ``validation``).
UNSURE: float | None = 0.75
#: Points the never-empty fallback touches at least (the most voted-for touching points, if decoding gave fewer).
FALLBACK_POINTS = 48
#: Objects added after training that the retrieval library holds (the newest), beside the catalog's.
LIBRARY_ADDED = 5000
#: A mesh counts as of graspable size when its longest extent is within the ``size_m`` range of the categories
#: of its predicted grasp type, widened by this factor either way.
SIZE_SLACK = 1.5


@dataclass(frozen=True, kw_only=True)
class PredictOptions:
    """What a caller of :meth:`TouchCodePredictor.predict` knows about the query, and where it attaches.

    Attributes:
        ordered: the points are in farthest-point order (skips the ordering step).
        groups: known ``{kind: group}`` (the others are predicted).
        category: a known category (its groups are used; admin category links apply).
        graphs: training graphs to attach to; several form an ensemble.
        object_id: the stored object this is, if any (never its own neighbour).
        frame: the object frame to normalise in instead of the points' PCA frame (one of its ambiguity
            candidates: :func:`~ccfg.models.transfer.geometry.normalise.frame_candidates`); ``None``: PCA.
        method: one of :data:`METHODS`; ``None``: the predictor's own (:data:`SERVED_METHOD` unless told).
    """

    ordered: bool = False
    groups: Mapping[str, str] | None = None
    category: str | None = None
    graphs: Sequence[int] = (0,)
    object_id: int | None = None
    frame: ObjectFrame | None = None
    method: str | None = None


@dataclass(frozen=True)
class _Decoded:
    """What :meth:`TouchCodePredictor.predict` worked out for one query, before it is reported."""

    codes: np.ndarray
    part: np.ndarray
    part_codes: np.ndarray
    groups: dict[str, str]
    info: dict[str, Groups]
    outs: list[QueryOutput]
    method: str = "gat"
    retrieved: tuple[Retrieved, KnownLibrary] | None = None
    fallback: TouchCodeFallback | None = None


class PredictorError(CcfgError, ValueError):
    """Bad input to the predictor."""


@dataclass
class QueryCloud:
    """A query prepared for the models.

    Attributes:
        cloud: all N points, normalised, in the caller's order.
        enc_rows: (M,) rows of the encoder's points, centroids first.
        index: neighbour index of the encoder's points.
        up: ``(up1, w1, up2, w2)`` (N, 3) interpolation of every point from the encoder's centroids.
        knn: (N, k) nearest neighbours of every point.
    """

    cloud: NormalisedCloud
    enc_rows: torch.Tensor
    index: PointIndex
    up: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
    knn: np.ndarray


def prepare_cloud(points: np.ndarray, normals: np.ndarray | None, units: str = "m", ordered: bool = False,
                  seed: int = 0, frame: ObjectFrame | None = None) -> QueryCloud:
    """Normalise and index a query (see the module docstring); ``ordered``: points already in
    farthest-point order (as the catalog's and :func:`~ccfg.kg.mesh.sampling.sample_surface`'s are);
    ``frame``: normalise in this frame instead of the PCA frame."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PredictorError(f"points must have shape (N, 3), got {pts.shape}")
    if len(pts) < MIN_POINTS:
        raise PredictorError(f"need at least {MIN_POINTS} points, got {len(pts)}")
    if normals is not None and np.shape(normals) != pts.shape:
        raise PredictorError(f"normals must have the points' shape {pts.shape}, got {np.shape(normals)}")
    cloud = normalise(pts, normals, units, frame)
    xyz = torch.from_numpy(cloud.xyz)
    n = len(pts)
    if ordered:
        rows = torch.arange(min(n, ENCODER_POINTS))
    else:
        sub = torch.arange(n) if n <= ENCODER_POINTS else torch.from_numpy(
            np.sort(np.random.default_rng(seed).choice(n, ENCODER_POINTS, replace=False)))
        rows = sub[fps_reorder(xyz[sub])]
    index = build_index(xyz[rows])
    if ordered and n == len(rows):
        up = (index.up1, index.w1, index.up2, index.w2)
    else:
        enc = xyz[rows]
        up1, w1 = three_nn(xyz, enc[:S1])
        up2, w2 = three_nn(xyz, enc[:S2])
        up = (up1, w1, up2, w2)
    return QueryCloud(cloud, rows, index, up, knn_graph(cloud.xyz))


def sample_mesh(mesh: LabelledMesh | object, n: int = 2048, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform surface samples ``(points, normals)`` of a mesh (in its own frame and units), in
    farthest-point order."""
    from ccfg.kg.mesh.sampling import sample_surface

    if isinstance(mesh, LabelledMesh):
        lm = mesh
    elif isinstance(mesh, trimesh.Trimesh):
        lm = LabelledMesh(mesh, np.zeros(len(mesh.faces), dtype=np.int64), ["object"])
    else:
        raise PredictorError("mesh must be a LabelledMesh or a trimesh.Trimesh")
    try:
        s = sample_surface(lm, [0] * len(lm.part_names), n=n, seed=seed)
    except ValueError as exc:
        raise PredictorError(f"cannot sample the mesh: {exc}") from exc
    return s["xyz"].astype(np.float64), s["normal"].astype(np.float64)


def read_mesh(path: Path, max_faces: int | None = None) -> trimesh.Trimesh:
    """A mesh file (PLY, OBJ, STL, OFF, GLB) as one triangle mesh in its own frame and units.

    Refused with :class:`PredictorError` (no file, unreadable, no faces) or
    :class:`~ccfg.kg.mesh.labelled.PlyError` (a malformed PLY; :class:`~ccfg.kg.mesh.labelled.PlyTooLarge`
    beyond ``max_faces``).
    """
    path = Path(path)
    if not path.is_file():
        raise PredictorError(f"no such mesh file: {path}")
    if path.suffix.lower() == ".ply":
        mesh = read_ply_bytes(path.read_bytes(), max_faces=max_faces).mesh
    else:
        try:
            mesh = trimesh.load(path, force="mesh", process=False)  # type: ignore[assignment]  # trimesh stub: Geometry
        except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
            raise PredictorError(f"{path.name}: cannot read mesh ({exc})") from exc
    if len(mesh.faces) == 0:
        raise PredictorError(f"{path.name}: the mesh has no faces")
    return mesh


def load_mesh(path: Path, n: int = 2048, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Sample a mesh file (:func:`read_mesh`) in its own frame and units: ``(points, normals)``."""
    return sample_mesh(read_mesh(path), n, seed)


def logit(p: torch.Tensor) -> torch.Tensor:
    p = p.clamp(1e-6, 1 - 1e-6)
    return (p / (1 - p)).log()


class TouchCodePredictor:
    """See the module docstring.

    Args:
        engine: the store.
        home: ``CCFG_HOME`` (sample and geometry caches).
        weights_dir: folder of the served checkpoints (default: the committed ``models/weights``).
        gat_path: another GAT checkpoint (a Table 1 variant) instead of the served one.
        classifier: ``"pointnet2"`` (served) or ``"pointnet"``.
        m_per_kind: known objects drawn from the store per relation kind.
        method: how codes are made when a prediction does not say (:data:`METHODS`).
        retrieval: shortlist, alignment and voting constants of the retrieval.
        register: record the checkpoints in the store's registry (not for a validation run's models).
    """

    def __init__(self, engine: Engine, home: Path, weights_dir: Path | None = None, gat_path: Path | None = None,
                 classifier: str = "pointnet2", m_per_kind: int = DEFAULT_M, method: str = SERVED_METHOD,
                 retrieval: RetrievalConfig | None = None, register: bool = True) -> None:
        from ccfg.models.weights import weight_path

        _check_method(method)
        wdir = Path(weights_dir) if weights_dir is not None else weight_path(SERVED["autoencoder"]).parent
        self.engine, self.home, self.m_per_kind = engine, Path(home), m_per_kind
        self.method, self.retrieval = method, retrieval or RetrievalConfig()
        self._library: KnownLibrary | None = None
        self._stale_library: KnownLibrary | None = None
        self.skipped = skipped_objects(self.home)
        self.ae_ck = ck.load(wdir / SERVED["autoencoder"], "autoencoder")
        self.gat_ck = ck.load(Path(gat_path) if gat_path else served_gat(wdir), "gat")
        self.cls_ck = ck.load(wdir / SERVED[classifier], "classifier")
        ae, gat, cls = ck.build(self.ae_ck), ck.build(self.gat_ck), ck.build(self.cls_ck)
        assert isinstance(ae, TouchAutoEncoder) and isinstance(gat, TransferGAT) and isinstance(cls, GroupClassifier)
        self.ae, self.gat, self.classifier = ae, gat, cls
        want = self.gat_ck.extra.get("autoencoder_sha256")
        if want and want != self.ae_ck.sha256:
            raise ck.CheckpointError(f"{self.gat_ck.path} was trained on auto-encoder {want[:12]}…, "
                                     f"not {self.ae_ck.sha256[:12]}…")
        self.classifier_name = classifier
        self.kinds: tuple[str, ...] = tuple(gat.config.kinds)
        #: Categories treated as unknown (a validation run's stand-ins): never joined by the embedding relation.
        self.unknown_categories: frozenset[str] = frozenset()
        #: A predicted group less likely than this also attaches through the second-likeliest (:data:`UNSURE`).
        self.unsure: float | None = UNSURE
        self._keys: list[str] = list(self.gat_ck.extra["graph_keys"])
        self._sets: np.ndarray = self.gat_ck.extra["graphs"].numpy()
        self._graphs: dict[int, nx.Graph] = {}
        self._engines: dict[int, GraphEngine] = {}
        self.embeddings: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}
        self.kg_version = -1
        with session_scope(engine) as s:
            if register:
                self.register(s)
            self.refresh(s)

    def register(self, session: Session) -> None:
        """Record the served checkpoints in the store's checkpoint registry (idempotent)."""
        for name, c in (("autoencoder", self.ae_ck), ("gat." + self.gat_ck.extra.get("row", "S+L+G"), self.gat_ck),
                        (f"classifier.{self.classifier_name}", self.cls_ck)):
            ck.register(session, REGISTRY_PREFIX + name, c)

    def use_gat(self, path: Path) -> None:
        """Serve another GAT checkpoint (e.g. a Table 1 variant) trained on the same auto-encoder."""
        c = ck.load(Path(path), "gat")
        want = c.extra.get("autoencoder_sha256")
        if want and want != self.ae_ck.sha256:
            raise ck.CheckpointError(f"{path} was trained on another auto-encoder ({want[:12]}…)")
        gat = ck.build(c)
        assert isinstance(gat, TransferGAT)
        self.gat_ck, self.gat, self.kinds = c, gat, tuple(gat.config.kinds)
        self._keys, self._sets = list(c.extra["graph_keys"]), c.extra["graphs"].numpy()
        self._graphs.clear()
        self._engines.clear()
        self.kg_version = -1
        with session_scope(self.engine) as s:
            self.refresh(s)

    @classmethod
    def from_settings(cls, **kwargs) -> TouchCodePredictor:
        """A predictor on the configured store and ``CCFG_HOME``."""
        from ccfg.kg.settings import get_settings
        from ccfg.kg.store.db import make_engine

        return cls(make_engine(), get_settings().home, **kwargs)

    # ------------------------------------------------------------------------------ knowledge
    @property
    def n_graphs(self) -> int:
        return len(self._sets)

    def refresh(self, session: Session) -> None:
        """(Re)read known objects, links, codebook and embeddings if the KG version changed."""
        version = store.current_version(session)
        if version == self.kg_version:
            return
        self._recheck_skipped(session)
        nodes = {n.key: n for n in load_nodes(session, split="train", keys=self._keys)}
        self.links: LinkSet = load_links(session)
        self.codebook = Codebook.from_store(session)
        known = list(nodes.values())
        others = sorted(set(self.embeddings) - {n.object_id for n in known})
        if others:  # store-drawn objects seen before: re-read too (a relabelled one is re-encoded)
            known += load_nodes(session, split="train", ids=others)
        emb = self._embed(session, known)  # objects whose files cannot be read are left out
        before = [{n.object_id for n in row} for row in getattr(self, "graph_nodes", ())]
        self.graph_nodes: list[list[GraphNode]] = [
            [nodes[self._keys[i]] for i in row if self._keys[i] in nodes and nodes[self._keys[i]].object_id in emb]
            for row in self._sets]
        for gone in set(self.embeddings) - set(emb):
            del self.embeddings[gone]
        changed = {i for i, v in emb.items() if i not in self.embeddings
                   or not torch.equal(self.embeddings[i][1], v[1]) or not torch.equal(self.embeddings[i][0], v[0])}
        self.embeddings.update(emb)
        self._graphs.clear()
        if self._library is not None:  # brought up to date on the next retrieval
            self._stale_library, self._library = self._library, None
        self._engines = {g: e for g, e in self._engines.items()  # kept while the graph's nodes are the same
                         if g < len(before) and before[g] == (ids := {n.object_id for n in self.graph_nodes[g]})
                         and not changed & ids}
        self.kg_version = version

    def forget_graph_states(self) -> None:
        """Drop the graphs' known-node states: the next query runs the GAT over its whole graph again (the
        paper's way, which ``ccfg bench pipeline`` times beside ours)."""
        self._engines.clear()

    def add_known(self, session: Session, object_id: int) -> bool:
        """Encode a stored object (its embeddings cached in the store) and follow the store, so that the next
        prediction can attach to it without encoding it then; ``False`` when there is no such object."""
        nodes = load_nodes(session, split=None, ids=[object_id])
        if not nodes:
            return False
        emb = self._embed(session, nodes)
        self.embeddings.update(emb)
        self.refresh(session)
        return object_id in emb

    def graph(self, i: int) -> nx.Graph:
        """Training graph ``i`` over the current store (built on first use)."""
        if i not in self._graphs:
            self._graphs[i] = build_graph(self.graph_nodes[i], self.kinds, self.links)
        return self._graphs[i]

    def known_library(self, session: Session) -> KnownLibrary:
        """The known objects of the store for retrieval: the catalog's training objects and the newest
        :data:`LIBRARY_ADDED` objects added after training (imports join at once; a larger store retrieves from
        its newest ones, as the GAT's store draws prefer them). Brought up to date on first use after each
        knowledge-graph version change: objects whose label digest is unchanged are kept, new and relabelled
        ones read (the whole catalog once: about 4 s on 2 cores; memory 24 KB per object)."""
        if self._library is None:
            newest = list(session.scalars(
                sa.select(store.Object.id).where(store.Object.split == "train", store.Object.source != "catalog")
                .order_by(store.Object.id.desc()).limit(LIBRARY_ADDED)))
            nodes = load_nodes(session, split="train", sources=["catalog"])
            nodes += load_nodes(session, split="train", ids=newest) if newest else []
            nodes = [n for n in nodes if self._readable(n)]
            emb = self._embed(session, nodes)
            nodes = [n for n in nodes if n.object_id in emb]
            digests = label_digests(session, [n.object_id for n in nodes])
            old = self._stale_library
            at = {} if old is None else {(o, d): i for i, (o, d) in enumerate(zip(old.object_ids, old.digests))}
            keep = [at[(n.object_id, digests[n.object_id])] for n in nodes if (n.object_id, digests[n.object_id]) in at]
            todo = [n for n in nodes if (n.object_id, digests[n.object_id]) not in at]
            parts = [old.subset(keep)] if old is not None and keep else []
            if todo:
                z = torch.stack([emb[n.object_id][0] for n in todo])
                parts.append(library_from_batch(load_batch(session, self.home, todo), z, self.codebook.codes))
            if not parts:
                raise PredictorError("no known object to retrieve from: the store has no labelled training object")
            self._library, self._stale_library = KnownLibrary.concat(parts, self.codebook.codes), None
        return self._library

    def engine_for(self, i: int) -> GraphEngine:
        if not 0 <= i < self.n_graphs:
            raise PredictorError(f"graph index must be in 0..{self.n_graphs - 1}, got {i}")
        if i not in self._engines:
            self._engines[i] = GraphEngine(self.gat, self.graph(i), self.embeddings)
        return self._engines[i]

    def neighbours(self, session: Session, graph: int, groups: Mapping[str, str | None], category: str | None = None,
                   object_id: int | None = None, m: int | None = None, z: torch.Tensor | None = None,
                   second: Mapping[str, tuple[str, float]] | None = None) -> list[Neighbour]:
        """The known objects a query with ``groups`` receives from: graph nodes sharing a group, store draws,
        with ``second`` (:func:`second_groups`) graph nodes of a kind's second-likeliest group, and with ``z`` (a
        GAT with the embedding relation) the nearest known objects by ``z``; one :class:`Neighbour` per object."""
        g = self.graph(graph)
        nbs = attach_to_graph(g, groups, self.links, category, object_id)
        if second:
            nbs = _join_second(g, nbs, second, object_id)
        extra: list[Neighbour] = []
        for _ in range(MAX_DRAWS):  # objects whose files are gone are excluded, and others drawn instead
            draw = StoreDraw(self.kinds, self.m_per_kind if m is None else m, exclude=set(g.nodes) | self.skipped.ids(),
                             seed=graph)
            drawn = store_neighbours(session, groups, draw, links=self.links, query_category=category,
                                     query_object_id=object_id)
            extra = [nb for nb in drawn if self._readable(nb.node)]
            if len(extra) == len(drawn):
                break
        nbs = nbs + extra
        if self.gat.config.embedding and z is not None:
            nbs = self._join_embedding(session, g, nbs, z, object_id)
        return nbs

    def embedding_neighbours(self, session: Session, z: torch.Tensor, object_id: int | None = None
                             ) -> list[tuple[int, float]]:
        """``[(object id, edge feature)]`` of the ``GATConfig.embedding`` known objects nearest to ``z`` (cosine)
        in the retrieval library (catalog training objects and the newest imports), the query and
        :attr:`unknown_categories` left out."""
        lib = self._library_for(session, object_id)
        if self.unknown_categories:
            lib = lib.without(categories=sorted(self.unknown_categories))
        gone = self.skipped.ids() & {int(i) for i in lib.object_ids}
        if gone:  # objects whose files went since the library was read
            lib = lib.without(object_ids=sorted(gone))
        if not len(lib.object_ids):
            return []
        rows, cos = nearest_by_z(lib, z.numpy(), self.gat.config.embedding)
        feature = embedding_feature(torch.from_numpy(cos))
        return [(int(lib.object_ids[r]), float(f)) for r, f in zip(rows.tolist(), feature)]

    def _join_embedding(self, session: Session, g: nx.Graph, nbs: list[Neighbour], z: torch.Tensor,
                        object_id: int | None) -> list[Neighbour]:
        """``nbs`` with the embedding relation's neighbours joined: a neighbour already there gains the kind and
        its similarity, another object joins (from the graph, or drawn from the store)."""
        near = self.embedding_neighbours(session, z, object_id)
        by_id = {nb.node.object_id: i for i, nb in enumerate(nbs)}
        out = list(nbs)
        outside = [oid for oid, _ in near if oid not in by_id and oid not in g]
        nodes = {n.object_id: n for n in load_nodes(session, split="train", ids=outside)
                 if self._readable(n)} if outside else {}  # one whose files are gone is skipped
        for oid, sim in near:
            if oid in by_id:
                nb = out[by_id[oid]]
                out[by_id[oid]] = replace(nb, kinds=(*nb.kinds, EMBEDDING), similarity=sim)
            elif oid in g or oid in nodes:
                node = g.nodes[oid]["node"] if oid in g else nodes[oid]
                out.append(Neighbour(node, (EMBEDDING,), False, oid in g, sim))
        return out

    def transfer(self, session: Session, graph: int, queries: Sequence[Query]) -> list[QueryOutput]:
        """Run the GAT for ``queries`` attached to graph ``graph`` (embeddings of store draws ensured; a drawn
        object whose sample file turns out unreadable is skipped, and left out of the queries' neighbours)."""
        extra = {nb.node.object_id: nb.node for q in queries for nb in q.neighbours if not nb.in_graph}
        missing = [n for i, n in extra.items() if i not in self.embeddings]
        if missing:
            self.embeddings.update(self._embed(session, missing))
            queries = [Query(q.z, [nb for nb in q.neighbours if nb.in_graph or nb.node.object_id in self.embeddings])
                       for q in queries]
        emb: Embeddings = self.embeddings
        return self.engine_for(graph).run(queries, emb)

    # ------------------------------------------------------------------------------ unreadable objects
    def _skip(self, node: GraphNode, reason: str) -> None:
        self.skipped.add(node.key, reason, node.object_id)

    def _readable(self, node: GraphNode) -> bool:
        """Whether ``node``'s mesh and sample files are there (``stat`` only); if not it is skipped."""
        problem = files_problem(self.home, node.key, node.mesh_path)
        if problem:
            self._skip(node, problem)
        return problem is None

    def _embed(self, session: Session, nodes: Sequence[GraphNode]) -> dict[int, tuple[torch.Tensor, torch.Tensor]]:
        """:func:`ensure_embeddings` of the ``nodes`` whose files can be read (the others skipped)."""
        todo = [n for n in nodes if self._readable(n)]
        while True:
            try:
                return ensure_embeddings(session, self.home, self.ae, self.ae_ck.sha256, todo)
            except ObjectFilesError as exc:  # present but unreadable (truncated): leave it out, encode the rest
                bad = {n.key for n in todo if n.key == exc.key}
                if not bad:
                    raise
                self._skip(next(n for n in todo if n.key == exc.key), exc.reason)
                todo = [n for n in todo if n.key not in bad]

    def _recheck_skipped(self, session: Session) -> None:
        """Forget skipped objects that left the store or whose files are back (when the store changed)."""
        keys = self.skipped.keys()
        if not keys:
            return
        rows: dict[str, str] = {k: m for k, m in session.execute(
            sa.select(store.Object.key, store.Object.mesh_path).where(store.Object.key.in_(sorted(keys))))}
        for key in keys:
            if key not in rows or files_problem(self.home, key, rows[key]) is None:
                self.skipped.forget(key)

    # ------------------------------------------------------------------------------ models
    @torch.no_grad()
    def encode(self, q: QueryCloud) -> tuple[torch.Tensor, torch.Tensor]:
        """``z`` (z_dim,) and per-point features (N, point_dim) of a prepared query."""
        c = q.cloud
        xyz, nrm = torch.from_numpy(c.xyz), torch.from_numpy(c.normals)
        size = torch.tensor([c.size_feature], dtype=torch.float32)
        e = q.enc_rows
        up = tuple(u.unsqueeze(0) for u in q.up)
        at = QueryPoints(xyz[None], nrm[None], up)  # type: ignore[arg-type]
        z, feats = self.ae.encode_at(xyz[e][None], nrm[e][None], size, _batched(q.index), at)
        return z[0], feats[0]

    @torch.no_grad()
    def classify(self, q: QueryCloud) -> dict[str, np.ndarray]:
        """Group probabilities per kind of a prepared query."""
        c = q.cloud
        e = q.enc_rows
        xyz, nrm = torch.from_numpy(c.xyz)[e][None], torch.from_numpy(c.normals)[e][None]
        size = torch.tensor([c.size_feature], dtype=torch.float32)
        probs = self.classifier.probabilities(xyz, nrm, size, _batched(q.index))
        return {k: v[0].numpy() for k, v in probs.items()}

    @torch.no_grad()
    def decode(self, feats: torch.Tensor, z_primes: Sequence[torch.Tensor]) -> torch.Tensor:
        """Bit logits (N, 16) at the query's points; several ``z'`` (an ensemble) average their probabilities."""
        if len(z_primes) == 1:
            return self.ae.decode(feats[None], z_primes[0][None])[0]
        p = torch.stack([self.ae.decode(feats[None], zp[None])[0].sigmoid() for zp in z_primes]).mean(0)
        return logit(p)

    # ------------------------------------------------------------------------------ the API
    def predict(self, points: np.ndarray | None = None, normals: np.ndarray | None = None, *,
                mesh: LabelledMesh | Path | str | object | None = None, units: str = "m", seed: int = 0,
                options: PredictOptions = PredictOptions()) -> TouchCodeResult:
        """Predict the touch codes of one object.

        Args:
            points: (N, 3) in the caller's frame and ``units`` (or give ``mesh``).
            normals: (N, 3) outward normals, or ``None`` (estimated).
            mesh: a mesh file path, trimesh or LabelledMesh; 2048 surface points are sampled from it.
            units: ``"m"`` or ``"mm"``.
            seed: seeds mesh sampling and point subsampling.
            options: point order, known groups or category, graphs and the stored object's id
                (:class:`PredictOptions`).
        """
        ordered, groups, category = options.ordered, options.groups, options.category
        graphs, object_id = options.graphs, options.object_id
        method = _check_method(options.method or self.method)
        t0 = time.perf_counter()
        if mesh is not None:
            points, normals = (load_mesh(Path(mesh), seed=seed) if isinstance(mesh, str | Path)
                               else sample_mesh(mesh, seed=seed))
            ordered = True
        if points is None:
            raise PredictorError("give points or a mesh")
        if not graphs:
            raise PredictorError("give at least one graph index")
        q = prepare_cloud(points, normals, units, ordered, seed, options.frame)
        t1 = time.perf_counter()
        z, feats = self.encode(q)
        t2 = time.perf_counter()
        chosen, group_info = self.resolve_groups(q, groups, category)
        t3 = time.perf_counter()
        with session_scope(self.engine) as s:
            self.refresh(s)
            second = second_groups({k: v.probabilities for k, v in group_info.items() if v.source != "given"},
                                   self.unsure)
            per_graph = [self.neighbours(s, g, chosen, category, object_id, z=z, second=second) for g in graphs]
            t4 = time.perf_counter()
            outs = [self.transfer(s, g, [Query(z, nbs)])[0] for g, nbs in zip(graphs, per_graph)]
            t5 = time.perf_counter()
            logits = self.decode(feats, [o.z_prime for o in outs])
            codes, found = self._codes(s, q, z, logits, method, object_id, group_info["grasp_type"])
            t6 = time.perf_counter()
            fallback = None
            codes, part, part_codes = segment(codes, q.knn)  # (small touched regions merge away here)
            if not codes.any() and self.graspable(q.cloud.extent_m, chosen["grasp_type"]):
                codes, r, lib, fallback = self._never_empty(s, q, z, outs, object_id)
                found = (r, lib)
                codes, part, part_codes = segment(codes, q.knn, min_points=1)
        t7 = time.perf_counter()
        timings = {"normalise": t1 - t0, "encode": t2 - t1, "classify": t3 - t2, "attach": t4 - t3,
                   "gat": t5 - t4, "retrieval": t6 - t5, "decode": t7 - t6, "total": t7 - t0}
        decoded = _Decoded(codes, part, part_codes, chosen, group_info, outs, method, found, fallback)
        return self._result(q, decoded, graphs, units, timings)

    # ------------------------------------------------------------------------------ retrieval, fallback
    def _codes(self, session: Session, q: QueryCloud, z: torch.Tensor, logits: torch.Tensor, method: str,
               object_id: int | None, grasp_type: Groups) -> tuple[np.ndarray, tuple[Retrieved, KnownLibrary] | None]:
        """Per-point codes by ``method`` from the GAT's bit logits and (but for ``gat``) the retrieval's votes,
        and what was retrieved from which library."""
        if method == "gat":
            return smooth_decode(self.codebook, logits, q.knn), None
        lib = self._library_for(session, object_id)
        found = self._retrieve(lib, q, z, allowed=self._scope(lib, grasp_type))
        weight = 1.0 if method == "retrieval" else FUSION_WEIGHT
        probs = fuse(self.code_probabilities(logits), found.votes, weight)
        return self.decode_probabilities(probs, q.knn), (found, lib)

    def _library_for(self, session: Session, object_id: int | None) -> KnownLibrary:
        """The known library without the query itself (a stored object is never its own neighbour)."""
        lib = self.known_library(session)
        return lib.without(object_ids=[object_id]) if object_id is not None and object_id in lib.object_ids else lib

    def _retrieve(self, lib: KnownLibrary, q: QueryCloud, z: torch.Tensor | None,
                  rows: Sequence[int] | None = None, allowed: np.ndarray | None = None) -> Retrieved:
        return retrieve(lib, q.cloud.xyz, None if z is None else z.numpy(), q.cloud.extent_m, self.retrieval,
                        order=q.enc_rows.numpy(), rows=rows, allowed=allowed)

    def _scope(self, lib: KnownLibrary, grasp_type: Groups) -> np.ndarray | None:
        """The library rows the retrieval's ``scope`` allows for a query with these grasp-type probabilities."""
        ranked = sorted(grasp_type.probabilities, key=lambda g: -grasp_type.probabilities[g])
        if grasp_type.source == "given":  # a given group is certain
            ranked = [grasp_type.group]
        return in_scope(lib, self.retrieval.scope, ranked)

    def code_probabilities(self, logits: torch.Tensor) -> np.ndarray:
        """Per-point codebook probabilities (N, C) from bit logits (N, 16)."""
        return torch.softmax(self.codebook.scores(logits), -1).numpy()

    def decode_probabilities(self, probs: np.ndarray, knn: np.ndarray) -> np.ndarray:
        """Codes (N,) from per-point codebook probabilities, averaged over the k-NN neighbourhoods."""
        return self.codebook.codes[probs[knn].mean(1).argmax(-1)]

    @staticmethod
    def graspable(extent_m: float, grasp_type: str) -> bool:
        """Whether an object this long is of graspable size for its grasp type (:data:`SIZE_SLACK`)."""
        sizes = [c.size_m for c in default_ontology().categories.values() if c.group("grasp_type") == grasp_type]
        if not sizes:
            return True
        return min(lo for lo, _ in sizes) / SIZE_SLACK <= extent_m <= max(hi for _, hi in sizes) * SIZE_SLACK

    def _never_empty(self, session: Session, q: QueryCloud, z: torch.Tensor, outs: Sequence[QueryOutput],
                     object_id: int | None) -> tuple[np.ndarray, Retrieved, KnownLibrary, TouchCodeFallback]:
        """Codes that touch something when decoding gave none: the GAT's most attended neighbours (else the
        nearest known objects) aligned to the query vote, code 0 left out where another code has any vote."""
        lib = self._library_for(session, object_id)
        pos = {oid: i for i, oid in enumerate(lib.object_ids)}
        top = [pos[oid] for oid in _attention(outs) if oid in pos][: self.retrieval.shortlist]
        found = self._retrieve(lib, q, z, rows=top or None)
        votes = found.votes.copy()
        zero = int(np.searchsorted(self.codebook.codes, 0))
        touch = votes.sum(1) - votes[:, zero]
        votes[touch > 0, zero] = 0.0
        codes = self.decode_probabilities(votes, q.knn)
        region = np.argsort(-touch, kind="stable")[: FALLBACK_POINTS]  # at least a graspable patch touches
        if np.count_nonzero(codes) < FALLBACK_POINTS and touch[region].max() > 0:
            nonzero = votes[region].copy()
            nonzero[:, zero] = -1.0
            codes[region] = self.codebook.codes[nonzero.argmax(1)]
        names = ", ".join(sorted({lib.categories[a.row] for a in found.alignments}))
        source = "the most attended neighbours" if top else "the nearest known objects"
        detail = (f"decoding gave no touched point; codes voted by {len(found.alignments)} of {source} "
                  f"({names}) aligned to the object")
        return codes, found, lib, TouchCodeFallback(method="aligned_neighbours", detail=detail)

    def resolve_groups(self, q: QueryCloud, groups: Mapping[str, str] | None, category: str | None
                       ) -> tuple[dict[str, str], dict[str, Groups]]:
        """The group per kind (given, from ``category``, or predicted) and what the classifier said."""
        onto = default_ontology()
        given: dict[str, str] = {}
        if category is not None:
            if category not in onto.categories:
                raise PredictorError(f"unknown category {category!r}")
            given = {k: onto.categories[category].group(k) for k in KINDS}
        for k, v in (groups or {}).items():
            if k not in KINDS or v not in group_names(k):
                raise PredictorError(f"unknown {k} group {v!r}")
            given[k] = v
        probs = self.classify(q)
        chosen, info = {}, {}
        for k in KINDS:
            names = group_names(k)
            p = probs[k]
            g = given.get(k, names[int(p.argmax())])
            chosen[k] = g
            info[k] = Groups(group=g, source="given" if k in given else self.classifier_name,
                             probability=float(p[names.index(g)]),
                             probabilities={n: float(x) for n, x in zip(names, p)})
        return chosen, info

    def _result(self, q: QueryCloud, d: _Decoded, graphs: Sequence[int], units: str,
                timings: dict[str, float]) -> TouchCodeResult:
        codes, part, part_codes, groups, info, outs = d.codes, d.part, d.part_codes, d.groups, d.info, d.outs
        c = q.cloud
        pts_n = c.points_m()
        pts = c.frame.to_original(pts_n)
        nrm = c.normals.astype(np.float64) @ c.frame.rotation
        parts = []
        for pid, code in enumerate(part_codes):
            m = part == pid
            parts.append(Part(id=pid, code=int(code), code_text=tc.to_text(int(code)),
                              hand_parts=tc.to_parts(int(code)), points=int(m.sum()),
                              centroid_m=pts[m].mean(0).tolist(), centroid_normalised_m=pts_n[m].mean(0).tolist()))
        top = list(_attention(outs).values())[:EXPLAIN_TOP]
        explanation = [Contributor(key=nb.node.key, category=nb.node.category, relation_kinds=list(nb.kinds),
                                   admin_link=nb.link, attention=w, in_training_graph=nb.in_graph,
                                   similarity=nb.similarity if EMBEDDING in nb.kinds else None) for nb, w in top]
        retrieved = []
        if d.retrieved is not None:
            r, lib = d.retrieved
            retrieved = [RetrievedObject(key=lib.keys[a.row], category=lib.categories[a.row], fit_distance=a.distance,
                                         weight=float(w)) for a, w in zip(r.alignments, r.weights)]
        return TouchCodeResult(
            units=units, n_points=len(codes), points_m=pts.tolist(), normals=nrm.tolist(),
            points_normalised_m=pts_n.tolist(), normals_normalised=c.normals.astype(np.float64).tolist(),
            codes=[int(x) for x in codes], part_ids=[int(x) for x in part], parts=parts, groups=info,
            grasp_type=groups["grasp_type"], explanation=explanation,
            self_attention=float(np.mean([o.self_attention for o in outs])), frame=c.frame.to_json(),
            timings=timings,
            model={"autoencoder": self.ae_ck.sha256, "gat": self.gat_ck.sha256, "classifier": self.cls_ck.sha256},
            graph={"kg_version": self.kg_version, "graphs": list(graphs), "relations": list(self.kinds),
                   "neighbours": int(np.mean([len(o.attention) for o in outs])), "m_per_kind": self.m_per_kind},
            method=d.method, retrieved=retrieved, fallback=d.fallback,
        )


def second_groups(probabilities: Mapping[str, Mapping[str, float]], unsure: float | None
                  ) -> dict[str, tuple[str, float]]:
    """``{kind: (second-likeliest group, the likeliest's weight)}`` for each kind of ``probabilities`` (the
    predicted ones: ``{kind: {group: p}}``) whose likeliest group has probability below ``unsure``; the two
    weigh ``p1 / (p1 + p2)`` and ``p2 / (p1 + p2)``. ``unsure`` ``None``: none."""
    out: dict[str, tuple[str, float]] = {}
    for kind, probs in probabilities.items():
        ranked = sorted(probs.items(), key=lambda t: -t[1])
        if unsure is None or len(ranked) < 2 or ranked[0][1] >= unsure:
            continue
        (_, p1), (g2, p2) = ranked[:2]
        out[kind] = (g2, p1 / max(p1 + p2, 1e-9))
    return out


def _join_second(g: nx.Graph, nbs: list[Neighbour], second: Mapping[str, tuple[str, float]],
                 object_id: int | None) -> list[Neighbour]:
    """``nbs`` (graph neighbours by the likeliest groups) with each unsure kind's edges weighted: the likeliest
    group's by its weight, and graph nodes of the second group joined by the rest (admin links keep 1)."""
    order = (*KINDS, EMBEDDING)
    out = list(nbs)
    by_id = {nb.node.object_id: i for i, nb in enumerate(out)}
    for kind, (group, top) in second.items():
        if kind not in g.graph["kinds"]:
            continue
        for i, nb in enumerate(out):
            if kind in nb.kinds and not nb.link:
                out[i] = replace(nb, weights=(*nb.weights, (kind, top)))
        for oid in g.graph["index"][kind].get(group, ()):
            if oid == object_id:
                continue
            if oid in by_id:
                nb = out[by_id[oid]]
                if kind not in nb.kinds:
                    kinds = tuple(k for k in order if k in {*nb.kinds, kind})
                    out[by_id[oid]] = replace(nb, kinds=kinds, weights=(*nb.weights, (kind, 1.0 - top)))
            else:
                by_id[oid] = len(out)
                out.append(Neighbour(g.nodes[oid]["node"], (kind,), False, True, weights=((kind, 1.0 - top),)))
    return out


def served_gat(weights_dir: Path) -> Path:
    """The served GAT checkpoint of a folder: :data:`SERVED_GAT`, or ``gat`` where the folder has no such file."""
    path = Path(weights_dir) / SERVED[SERVED_GAT]
    return path if path.is_file() else Path(weights_dir) / SERVED["gat"]


def _check_method(method: str) -> str:
    if method not in METHODS:
        raise PredictorError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return method


def _attention(outs: Sequence[QueryOutput]) -> dict[int, tuple[Neighbour, float]]:
    """``{object id: (neighbour, attention)}`` over the graphs of an ensemble (their mean), most attended first."""
    agg: dict[int, tuple[Neighbour, float]] = {}
    for o in outs:
        for nb, w in o.attention:
            prev = agg.get(nb.node.object_id)
            agg[nb.node.object_id] = (nb, (prev[1] if prev else 0.0) + w / len(outs))
    return dict(sorted(agg.items(), key=lambda t: -t[1][1]))


def _batched(index: PointIndex) -> PointIndex:
    return PointIndex(*(getattr(index, k).unsqueeze(0) for k in ("sa1", "sa2", "up1", "up2", "w1", "w2")))
