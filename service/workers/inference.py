"""The one place the service calls the touch-code predictor (:mod:`ccfg.models.transfer`).

A worker (never a request handler) holds one :class:`TouchCodeModel`: it loads the
:class:`~ccfg.models.transfer.predictor.TouchCodePredictor` (auto-encoder, GAT and classifier
checkpoints, training graphs, cached embeddings of known objects) once, makes it follow the store when
the knowledge-graph version changes (objects, links and categories added or removed), encodes objects
an admin adds so that the next prediction can attach to them without retraining, and predicts touch
codes for a mesh or a point cloud. When the checkpoints cannot be loaded (missing, or made for another
catalog than the store's), :meth:`load` records why, and every prediction raises :class:`ModelNotReady`
(the API answers 503 "model not ready" with problem details; nothing is ever made up).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from sqlalchemy.engine import Engine

from ccfg.kg.store.db import session_scope

if TYPE_CHECKING:
    import trimesh

    from ccfg.kg.mesh.frame import ObjectFrame
    from ccfg.models.transfer.predictor import TouchCodePredictor
from ccfg.service.types import JsonObject

log = logging.getLogger(__name__)


class ModelNotReady(RuntimeError):
    """The touch-code model is not loaded (missing or stale checkpoints): the reason is the message."""


class PredictionError(ValueError):
    """The predictor refused the input (too few points, a mesh it cannot sample): a 422."""


@dataclass
class Prediction:
    """A prediction: the JSON answer (the predictor's ``TouchCodeResult``) and what grasp synthesis needs:
    points in the caller's frame and units with one code each, and the frame the predictor normalised with."""

    answer: JsonObject
    grasp_type: str
    points: np.ndarray
    normals: np.ndarray
    codes: np.ndarray
    frame: ObjectFrame
    part: np.ndarray | None = None


class TouchCodeModel:
    """The predictor as a worker holds it (thread-safe; one load per worker)."""

    def __init__(self, engine: Engine, home: Path) -> None:
        self.engine, self.home = engine, Path(home)
        self._lock = threading.RLock()
        self._predictor: TouchCodePredictor | None = None
        self.reason: str | None = "not loaded yet"

    @property
    def ready(self) -> bool:
        return self._predictor is not None

    def load(self) -> bool:
        """Load the predictor and its graph; returns whether it is ready (else :attr:`reason` says why)."""
        with self._lock:
            if self._predictor is not None:
                return True
            from ccfg.models.transfer.predictor import TouchCodePredictor

            try:
                predictor = TouchCodePredictor(self.engine, self.home)
                if predictor.method != "gat":  # the retrieval library is read now, not on the first request
                    with session_scope(self.engine) as s:
                        predictor.known_library(s)
                self._predictor = predictor
            except Exception as exc:  # noqa: BLE001 - missing or stale checkpoints: reported, not fatal
                self.reason = f"the touch-code model cannot be loaded: {exc}"
                log.warning("touch-code model not ready: %s", exc)
                return False
            self.reason = None
            return True

    def _need(self) -> TouchCodePredictor:
        if self._predictor is None and not self.load():
            raise ModelNotReady(self.reason or "model not ready")
        assert self._predictor is not None
        return self._predictor

    def refresh(self, version: int) -> None:
        """Follow the store (the predictor re-reads known objects, links and embeddings when its version changed)."""
        if self._predictor is None:
            return
        with self._lock, session_scope(self.engine) as s:
            self._predictor.refresh(s)

    def add_object(self, object_id: int) -> bool:
        """Encode a stored object and cache its embeddings, so that the next prediction can attach to it
        without encoding it then; ``False`` when the model is not ready (it is encoded when first drawn)."""
        if self._predictor is None:
            return False
        with self._lock, session_scope(self.engine) as s:
            return bool(self._predictor.add_known(s, object_id))

    def predict(self, points: np.ndarray, normals: np.ndarray | None, units: str,
                mesh: trimesh.Trimesh | None = None, method: str | None = None) -> Prediction:
        """Touch codes of a point cloud (caller frame and ``units``), or of ``mesh`` (a trimesh, sampled), made by
        ``method`` (``None``: the served one)."""
        predictor = self._need()
        from ccfg.models.transfer.predictor import PredictOptions, PredictorError

        options = PredictOptions(method=method)
        try:
            with self._lock:
                if mesh is not None:
                    result = predictor.predict(mesh=mesh, units=units, options=options)
                else:
                    result = predictor.predict(points, normals, units=units, options=options)
        except PredictorError as exc:
            raise PredictionError(str(exc)) from exc
        pts, nrm, codes, frame = result.synthesis_inputs()
        return Prediction(answer=result.to_dict(), grasp_type=str(result.grasp_type), points=pts, normals=nrm,
                          codes=codes, frame=frame, part=np.asarray(result.part_ids, dtype=np.int64))
