"""Speed of one prediction: 2048 points in, codes, parts, groups and explanation out.

Each run takes the 2048 sample points of a stored test object, turned by a random rotation, shifted and
given in millimetres, and runs the whole predictor on them: normalise (PCA frame), order for the encoder
(farthest-point centroids; skipped with ``ordered``), encode, classify, attach (graph + store look-ups),
GAT, decode, smooth and segment. The first runs warm the caches (the graph's known-node states) and are
not counted.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ccfg.kg.catalog.build import samples_path
from ccfg.kg.machine import describe
from ccfg.kg.mesh.sampling import load_samples
from ccfg.models.transfer.predictor import METHODS, PredictOptions, TouchCodePredictor


def _random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q, rng.normal(size=3) * 0.3


def bench_predictor(predictor: TouchCodePredictor, keys: list[str], runs: int = 30, warmup: int = 3,
                    ordered: bool = False, seed: int = 0, method: str | None = None) -> dict[str, Any]:
    """p50/p90 of :meth:`TouchCodePredictor.predict` over ``runs`` runs (objects ``keys`` in turn, their samples
    under the predictor's home), codes made by ``method`` (``None``: the served one)."""
    rng = np.random.default_rng(seed)
    inputs = []
    for key in keys:
        s = load_samples(samples_path(predictor.home, key))
        rot, shift = _random_pose(rng)
        inputs.append(((s["xyz"] @ rot.T + shift) * 1000.0, s["normal"] @ rot.T))
    totals, stages = [], []
    for i in range(warmup + runs):
        pts, nrm = inputs[i % len(inputs)]
        r = predictor.predict(points=pts, normals=nrm, units="mm", seed=i,
                              options=PredictOptions(ordered=ordered, method=method))
        if i >= warmup:
            totals.append(r.timings["total"])
            stages.append(r.timings)
    arr = np.asarray(totals)
    return {"p50_s": float(np.percentile(arr, 50)), "p90_s": float(np.percentile(arr, 90)),
            "mean_s": float(arr.mean()), "runs": runs, "points": 2048, "ordered": ordered,
            "method": method or predictor.method,
            "stages_p50_s": {k: float(np.median([s[k] for s in stages])) for k in stages[0]}}


def bench(predictor: TouchCodePredictor, keys: list[str], runs: int = 30, seed: int = 0) -> dict[str, Any]:
    """The bench JSON: raw points (the headline ``p50_s``/``p90_s``, the served method), points in sample order,
    and ``by_method``: raw points with each method, measured in the same run."""
    raw = bench_predictor(predictor, keys, runs, ordered=False, seed=seed)
    fps = bench_predictor(predictor, keys, runs, ordered=True, seed=seed)
    by_method = {m: bench_predictor(predictor, keys, runs, ordered=False, seed=seed, method=m)["p50_s"]
                 for m in METHODS}
    return {"p50_s": raw["p50_s"], "p90_s": raw["p90_s"], "method": predictor.method, "raw_points": raw,
            "sample_order": fps, "by_method_p50_s": by_method, "objects": keys, "machine": describe()}
