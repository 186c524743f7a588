"""Live import: labelled objects of an unseen category added to the store raise its mIoU, without training.

The measurement runs on a scratch copy of a SQLite store (the real one is not touched): some test objects
of the category are exported (mesh + face labels, as ``ccfg catalog export`` writes them) and imported
again as known objects (``ccfg catalog import``: split ``train``, source ``import``); the category's
*other* test objects are predicted before and after, as the predictor serves them (its method, through
``predict``) and with the GAT alone (PointNet++ groups). The imported objects join the retrieval library at
once (it is rebuilt on the knowledge-graph version change) and the inference graphs through the store draws
(objects added after training come first); their ``z``/``z'`` are encoded on first use.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import sqlalchemy as sa
from sqlalchemy.engine import Engine

from ccfg.kg.catalog.io import export_dir, import_dir
from ccfg.kg.errors import CcfgError
from ccfg.kg.store.db import make_engine, session_scope
from ccfg.models.transfer.evaluate.served import predict_objects
from ccfg.models.transfer.evaluate.table1 import load_classifiers, test_nodes
from ccfg.models.transfer.evaluate.testset import QueryPlan, encode_test_set, predict_rows
from ccfg.models.transfer.predictor import TouchCodePredictor


def _scratch_store(engine: Engine, home: Path, category: str, tmp: Path) -> tuple[Engine, Path]:
    """A copy of a SQLite store in ``tmp``, with the category's sample and mesh files (the others' linked, so
    that imports write into the copy only)."""
    url = engine.url
    if url.get_backend_name() != "sqlite" or not url.database:
        raise CcfgError("the live-import measurement copies the store and needs a SQLite file store")
    tmp.mkdir(parents=True, exist_ok=True)
    db = tmp / "ccfg.sqlite"
    with engine.connect() as conn:  # a consistent copy even while others read
        raw = conn.connection.dbapi_connection
        import sqlite3

        dst = sqlite3.connect(db)
        raw.backup(dst)  # type: ignore[union-attr]
        dst.close()
    for what in ("samples", "meshes"):
        src = Path(home) / "catalog" / what
        out = tmp / "catalog" / what
        out.mkdir(parents=True)
        for d in src.iterdir():
            if d.name == category:
                shutil.copytree(d, out / d.name)
            elif d.is_dir():
                (out / d.name).symlink_to(d.resolve(), target_is_directory=True)
    return make_engine(f"sqlite:///{db}"), tmp


#: Test objects are attached to one of the first this many training graphs (drawn at random).
LIVE_GRAPHS = 90


def live_import(engine: Engine, home: Path, weights_dir: Path, category: str, n_import: int = 5,
                seed: int = 0) -> dict[str, Any]:
    """``{"category", "before", "after", "imported", "evaluated"}`` (mIoU as fractions)."""
    nodes = [n for n in test_nodes(engine) if n.category == category]
    if len(nodes) <= n_import:
        raise CcfgError(f"{category} has {len(nodes)} test objects: need more than {n_import}")
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="ccfg-live-import-") as tmpdir:
        tmp = Path(tmpdir)
        eng, scratch_home = _scratch_store(engine, home, category, tmp / "home")
        try:
            keys = [n.key for n in nodes[:n_import]]
            export_dir(eng, home, tmp / "export", keys=keys)
            rest = nodes[n_import:]
            predictor = TouchCodePredictor(eng, scratch_home, weights_dir)
            with session_scope(eng) as s:
                test = encode_test_set(predictor, s, rest, load_classifiers(weights_dir))
            graph_of = rng.integers(0, min(LIVE_GRAPHS, predictor.n_graphs), size=len(rest))
            rows = list(range(len(rest)))
            with session_scope(eng) as s:
                before = predict_rows(predictor, s, test, rows, QueryPlan("pointnet2", graph_of))
            served_before = predict_objects(predictor, test, rows, graph_of, predictor.method)
            imported = import_dir(eng, scratch_home, tmp / "export", split="train", source="import")
            with session_scope(eng) as s:
                after = predict_rows(predictor, s, test, rows, QueryPlan("pointnet2", graph_of))
                n_known = s.scalar(sa.text("SELECT count(*) FROM object_embeddings"))
            served_after = predict_objects(predictor, test, rows, graph_of, predictor.method)
        finally:
            eng.dispose()
    def mean(scores: Any) -> float:
        return float(np.mean([v[1] if isinstance(v, tuple) else v.miou for v in scores.values()]))

    return {"category": category, "before": mean(served_before), "after": mean(served_after),
            "method": predictor.method, "gat_before": mean(before), "gat_after": mean(after),
            "imported": imported, "evaluated": len(rest), "groups": "PointNet++", "embeddings_in_store": n_known}
