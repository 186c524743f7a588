"""``ccfg bench pipeline``: per-stage latency of the full pipeline, ours and the paper's configuration side by side.

Every object is a mesh file a user would send (a catalog test object's PLY, its labels ignored, or a YCB
scan), and runs through the stages the service runs for an unlabelled mesh:

* **data** — mesh file → 2048 surface points and normals in farthest-point order
  (:func:`~ccfg.models.transfer.predictor.read_mesh` + :func:`~ccfg.models.transfer.predictor.sample_mesh`);
* **transfer** — points → per-point touch codes and grasp type
  (:meth:`~ccfg.models.transfer.predictor.TouchCodePredictor.predict`: normalise, encode, classify, attach,
  GAT, decode);
* **grasp** — codes → ``K`` ranked grasps (:func:`~ccfg.synthesis.synthesize.synthesize` on the point set,
  the default rotation prior, the optimiser steps the service serves: ``CCFG_SYNTHESIS_STEPS``, else the
  optimiser's own);
* **end to end** — ``POST /v1/grasps`` with the mesh file, over loopback HTTP, to a service in a child
  process (upload parse, data, transfer, grasp, storing the answer), measured at the client.

In the same run, on the same objects, **the paper's configuration**: transfer over one 360-node training
graph with no store neighbours and the whole graph's GAT forward pass per query (the known nodes' states
are not kept between queries), and grasps from 100 + 200 optimiser steps. ``paper_config_ratio`` is ours /
the paper configuration per stage (below 1: ours is faster); its ``end_to_end`` is that of the in-process sum
data + transfer + grasp, as the paper configuration is not a setting of the service.

Headline figures are for ``K = 1`` (one candidate per request); ``k8`` holds the same with ``K = 8``. The
paper's published per-stage times (RTX 2080 Ti) are in :data:`PAPER_S`. Every HTTP row above is sent with
``verify`` false (when the service has the option), so that they stay the figures without physics.

**verify off and on, side by side** (``verify``): the same mesh uploads, ``K = 8``, end to end, each object
posted with ``verify`` false and then true in the same pass (:func:`verify_rows`); each pass uses its own
seed (``seed + pass``), so that its candidates are new and the physics cache's verdicts cold (the rows
count the cached ones). Goals (issue 20): verify off, the grasp stage p50 <= 0.5 s; verify on, end to end
p50 <= 2.0 s and p90 <= 4 s on two cores (:data:`VERIFY_GOALS_S`). Without the option (a service before
``GraspOptions.verify``) the block says so and holds no figures.

Measured (AMD EPYC, 2 cores shared with other jobs, default objects, 3 passes): ``--no-http`` at load
2.4, grasp stage p50 0.504 s catalog / 0.531 s YCB (object model 0.110 / 0.135 s, stage 2 0.300 /
0.296 s), against 0.628 / 0.688 s (object model 0.167 / 0.236 s, stage 2 0.341 / 0.388 s) in the
run before issue 20 (``reports/bench_pipeline.json`` of commit fc025d7); the full run at load 6-9 (2.7
at its end): verify off / on end to end, ``K = 8``, p50 1.15 / 1.72 s, p90 2.66 / 3.83 s, 29 of 48
best candidates held on all six axes, 15 of 197 verdicts from the (shared) physics cache.

Where a request's predicted codes touch nothing, the synthesiser grasps by its fallback
(:mod:`ccfg.synthesis.fallback`); ``fallback`` counts those rows (they used to be ``not_graspable``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccfg.kg.machine import describe
from ccfg.kg.progress import ProgressFn
from ccfg.service.types import JsonObject

#: The paper's per-stage times (s) on an RTX 2080 Ti: data processing, touch-code transfer, grasp
#: generation, whole pipeline (Wu et al. 2024, Sec. V).
PAPER_S = {"data": 0.05, "transfer": 0.16, "grasp": 0.65, "end_to_end": 0.81}
#: The paper's optimiser steps (stage 1, stage 2).
PAPER_STEPS = (100, 200)
#: Objects of the default run: the first test object of each Table 2 category.
DEFAULT_CATEGORIES = ("bottle", "knife", "mouse", "gun", "drill", "electric_teapot", "trigger_sprayer", "flashlight")
DEFAULT_SCANS = ("035_power_drill", "048_hammer", "042_adjustable_wrench", "025_mug", "021_bleach_cleanser",
                 "044_flat_screwdriver", "019_pitcher_base", "033_spatula")
STAGES = ("data", "transfer", "grasp", "end_to_end")
#: Issue 20's goals: verify off, the grasp stage p50; verify on, end to end (``K = 8``) p50 and p90 (s).
VERIFY_GOALS_S = {"grasp_verify_off_p50": 0.5, "end_to_end_verify_on_p50": 2.0, "end_to_end_verify_on_p90": 4.0}


def has_verify() -> bool:
    """Whether the synthesiser has the ``verify`` option (:class:`~ccfg.synthesis.options.GraspOptions`)."""
    import dataclasses

    from ccfg.synthesis.options import GraspOptions

    return any(f.name == "verify" for f in dataclasses.fields(GraspOptions))


@dataclass(frozen=True)
class BenchObject:
    """A mesh file to run through the pipeline (metres)."""

    name: str
    path: Path
    group: str  # "catalog" or "ycb"


def catalog_objects(home: Path, categories: Sequence[str] = DEFAULT_CATEGORIES, per_category: int = 1
                    ) -> list[BenchObject]:
    """The stored PLY files of the first ``per_category`` test objects of ``categories``."""
    import sqlalchemy as sa

    from ccfg.kg import store
    from ccfg.kg.catalog.build import first_objects
    from ccfg.kg.store.db import make_engine, session_scope

    keys = [k for k, _, _ in first_objects("test", per_category, list(categories))]
    engine = make_engine()
    try:
        with session_scope(engine) as s:
            paths = dict(s.execute(sa.select(store.Object.key, store.Object.mesh_path)
                                   .where(store.Object.key.in_(keys))).all())
    finally:
        engine.dispose()
    return [BenchObject(k, Path(home) / paths[k], "catalog") for k in keys]


def scan_objects(names: Sequence[str] = DEFAULT_SCANS) -> list[BenchObject]:
    """YCB scans by file stem (those present in the scan folder)."""
    from ccfg.kg.scans.ycb import scan_folder

    folder = scan_folder()
    return [BenchObject(n, folder / f"{n}.ply", "ycb") for n in names if (folder / f"{n}.ply").is_file()]


def quantiles(values: Sequence[float]) -> dict[str, float]:
    """``{"p50", "p90", "n"}`` of a list of seconds."""
    a = np.asarray(values, dtype=np.float64)
    return {"p50": float(np.percentile(a, 50)), "p90": float(np.percentile(a, 90)), "n": int(len(a))}


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _timed_grasp(fn: Callable[[], Any]) -> tuple[float | None, dict[str, float]]:
    """Seconds of a synthesis and its own stage timings (object model, candidate ranking, the two optimiser
    stages, evaluation; ``fallback`` 1.0 when the grasp came from the fallback), or ``(None, {})`` when the
    object cannot be grasped."""
    from ccfg.synthesis.object_model import ObjectModelError
    from ccfg.synthesis.synthesize import SynthesisError

    try:
        grasps, dt = _timed(fn)
    except (ObjectModelError, SynthesisError):
        return None, {}
    parts = {k: float(v) for k, v in grasps[0].timings.items() if k != "total"}
    if getattr(grasps[0], "fallback", None) is not None:
        parts["fallback"] = 1.0
    return dt, parts


class PipelineRunner:
    """The in-process stages, ours and the paper configuration (see the module docstring)."""

    def __init__(self, seed: int = 0) -> None:
        from ccfg.models.transfer.predictor import TouchCodePredictor
        from ccfg.service.settings import get_settings
        from ccfg.synthesis.synthesize import default_hand

        self.seed = seed
        self.steps = get_settings().synthesis_steps  # ours: what the service serves (CCFG_SYNTHESIS_STEPS)
        self.ours = TouchCodePredictor.from_settings()
        self.paper = TouchCodePredictor.from_settings(m_per_kind=0)
        default_hand()

    def data(self, obj: BenchObject) -> tuple[np.ndarray, np.ndarray]:
        from ccfg.models.transfer.predictor import read_mesh, sample_mesh

        return sample_mesh(read_mesh(obj.path), seed=self.seed)

    def transfer(self, points: np.ndarray, normals: np.ndarray, paper: bool = False) -> Any:
        p = self.paper if paper else self.ours
        if paper:
            p.forget_graph_states()  # the whole graph's forward pass for every query, as the paper runs it
        from ccfg.models.transfer.predictor import PredictOptions

        return p.predict(points, normals, units="m", seed=self.seed, options=PredictOptions(ordered=True))

    def grasp(self, result: Any, k: int, paper: bool = False) -> list[Any]:
        from ccfg.synthesis.options import GraspOptions
        from ccfg.synthesis.synthesize import GraspTarget, PointSet, synthesize

        pts, nrm, codes, frame = result.synthesis_inputs()
        target = GraspTarget(obj=PointSet(pts, nrm, codes, np.asarray(result.part_ids, dtype=np.int64)),
                             grasp_type=str(result.grasp_type), frame=frame, units="m")
        return synthesize(target, GraspOptions(k=k, seed=self.seed, rotation_prior="default",
                                               steps=PAPER_STEPS if paper else self.steps))

    def run(self, obj: BenchObject, k_beside: int) -> dict[str, float | None]:
        """One pass of every in-process stage and variant on ``obj`` (seconds; a grasp stage is ``None``
        when the predicted codes leave nothing to grasp)."""
        (pts, nrm), data_s = _timed(lambda: self.data(obj))
        res, transfer_s = _timed(lambda: self.transfer(pts, nrm))
        grasp_s, grasp_parts = _timed_grasp(lambda: self.grasp(res, 1))
        grasp_k_s, _ = _timed_grasp(lambda: self.grasp(res, k_beside))
        res_p, transfer_p = _timed(lambda: self.transfer(pts, nrm, paper=True))
        grasp_p, _ = _timed_grasp(lambda: self.grasp(res_p, 1, paper=True))
        parts = {f"transfer.{k}": float(v) for k, v in res.timings.items() if k != "total"}
        fallback = {"fallback": True} if grasp_parts.pop("fallback", None) else {}
        return {"data": data_s, "transfer": transfer_s, "grasp": grasp_s, "grasp_k": grasp_k_s,
                "paper_transfer": transfer_p, "paper_grasp": grasp_p} | parts | {
                    f"grasp.{k}": v for k, v in grasp_parts.items()} | fallback


def post_grasp(client: Any, url: str, obj: BenchObject, k: int, seed: int = 0,
               parts: dict[str, float] | None = None, verify: bool | None = None,
               answer: dict[str, Any] | None = None) -> float | None:
    """Seconds of one ``POST /v1/grasps`` of ``obj``'s mesh file (no category: codes predicted); ``None``
    when the service answers 422. ``parts`` receives the answer's own timings (``http.queue``,
    ``http.synthesis``, ``http.worker_total``, ``http.request_total``); ``verify`` is sent when given;
    ``answer`` receives the answer document."""
    data = {"k": str(k), "seed": str(seed), "units": "m"}
    if verify is not None:
        data["verify"] = "true" if verify else "false"
    t0 = time.perf_counter()
    with open(obj.path, "rb") as f:
        r = client.post(f"{url}/v1/grasps", files={"mesh": (obj.path.name, f, "application/octet-stream")},
                        data=data, timeout=300.0)
    dt = time.perf_counter() - t0
    if r.status_code == 422:
        return None
    if r.status_code != 201:
        raise RuntimeError(f"POST /v1/grasps {obj.name}: {r.status_code} {r.text[:300]}")
    doc = r.json()
    if parts is not None:
        parts.update({f"http.{k}": float(v) for k, v in (doc.get("timings") or {}).items()})
    if answer is not None:
        answer.update(doc)
    return dt


def verdicts(doc: dict[str, Any]) -> JsonObject:
    """What an answer's candidates say about verify: ``verified`` (candidates simulated), ``cached`` (of
    those, verdicts from the physics cache), ``held_best`` (rank 0 held on every axis), ``fallback``."""
    cands = doc.get("grasps") or doc.get("candidates") or []
    rec = [g.get("verified") for g in cands if g.get("verified")]
    best = cands[0].get("verified") if cands else None
    return {"verified": len(rec), "cached": sum(bool(v.get("cached")) for v in rec),
            "held_best": bool(best and best.get("held")),
            "fallback": bool(cands and cands[0].get("fallback"))}


def verify_rows(client: Any, url: str, objects: Sequence[BenchObject], repeats: int, k: int, seed: int = 0,
                progress: Callable[[str], None] | None = None) -> list[JsonObject]:
    """Each object posted with ``verify`` false, then true, ``K = k``, one seed per pass (see the module
    docstring): a row per object and pass with ``off`` / ``on`` seconds and :func:`verdicts` of the answer."""
    rows: list[JsonObject] = []
    for r in range(repeats):
        for obj in objects:
            row: JsonObject = {"object": obj.name, "group": obj.group, "seed": seed + r}
            for key, flag in (("off", False), ("on", True)):
                doc: dict[str, Any] = {}
                try:
                    row[key] = post_grasp(client, url, obj, k, seed + r, verify=flag, answer=doc)
                except RuntimeError as exc:  # a 5xx or an unexpected status: kept in the row, the run goes on
                    row[key], row[f"{key}_error"] = None, str(exc)[:300]
                row[f"{key}_answer"] = verdicts(doc) if doc else None
            rows.append(row)
            if progress:
                progress(obj.name)
    return rows


def verify_block(rows: list[JsonObject], k: int, grasp_s: JsonObject | None) -> JsonObject:
    """The verify-off / verify-on figures of :func:`verify_rows` (all groups together and per group)."""
    def one(sub: list[JsonObject]) -> JsonObject:
        on = [r["on_answer"] for r in sub if r.get("on_answer")]
        return {"end_to_end_verify_off_s": _q(sub, "off"), "end_to_end_verify_on_s": _q(sub, "on"),
                "verify_on_held_best": sum(a["held_best"] for a in on), "verify_on_answers": len(on),
                "verify_on_candidates_verified": sum(a["verified"] for a in on),
                "verify_on_cached_verdicts": sum(a["cached"] for a in on),
                "fallback": sum(bool(a["fallback"]) for a in on),
                "errors": sum(bool(r.get("off_error")) + bool(r.get("on_error")) for r in sub)}

    out = one(rows) | {"k": k}
    on = out["end_to_end_verify_on_s"]
    out["goals_s"] = dict(VERIFY_GOALS_S)
    def met(q: JsonObject | None, pct: str, goal: str) -> bool | None:
        return None if not q or q.get(pct) is None else bool(q[pct] <= VERIFY_GOALS_S[goal])

    out["goals_met"] = {"grasp_verify_off_p50": met(grasp_s, "p50", "grasp_verify_off_p50"),
                        "end_to_end_verify_on_p50": met(on, "p50", "end_to_end_verify_on_p50"),
                        "end_to_end_verify_on_p90": met(on, "p90", "end_to_end_verify_on_p90")}
    out["groups"] = {g: one([r for r in rows if r["group"] == g]) for g in sorted({r["group"] for r in rows})}
    out["rows"] = rows
    return out


def _q(rows: list[JsonObject], *keys: str) -> JsonObject:
    """Quantiles of the sum of ``keys`` over the rows where each is measured, with the count left out."""
    vals = [sum(r[k] for k in keys) for r in rows if all(r.get(k) is not None for k in keys)]
    out = quantiles(vals) if vals else {"p50": None, "p90": None, "n": 0}
    return out | {"not_graspable": len(rows) - len(vals)}


def _block(rows: list[JsonObject]) -> JsonObject:
    out: JsonObject = {f"{s}_s": _q(rows, s) for s in STAGES if any(s in r for r in rows)}
    paper = {"transfer_s": _q(rows, "paper_transfer"), "grasp_s": _q(rows, "paper_grasp"),
             "end_to_end_s": _q(rows, "data", "paper_transfer", "paper_grasp")}
    ours_sum = _q(rows, "data", "transfer", "grasp")
    out["in_process_sum_s"] = ours_sum
    out["paper_config"] = paper
    pairs = (("transfer", out["transfer_s"], paper["transfer_s"]), ("grasp", out["grasp_s"], paper["grasp_s"]),
             ("end_to_end", ours_sum, paper["end_to_end_s"]))
    out["paper_config_ratio"] = {k: a["p50"] / b["p50"] if a["p50"] and b["p50"] else None for k, a, b in pairs}
    sub = sorted({k for r in rows for k in r if k.startswith(("transfer.", "grasp.", "http."))})
    out["stage_parts_p50_s"] = {k: _q(rows, k)["p50"] for k in sub}  # where each stage's time goes
    out["fallback"] = sum(bool(r.get("fallback")) for r in rows)
    out["http_errors"] = sum(bool(r.get("end_to_end_error")) + bool(r.get("end_to_end_k_error")) for r in rows)
    out["k8"] = {"grasp_s": _q(rows, "grasp_k")}
    if any("end_to_end_k" in r for r in rows):
        out["k8"]["end_to_end_s"] = _q(rows, "end_to_end_k")
    return out


def bench_pipeline(objects: Sequence[BenchObject], repeats: int = 3, k_beside: int = 8, http: bool = True,
                   seed: int = 0, progress: ProgressFn | None = None, verify: bool = True) -> JsonObject:
    """Per-stage p50/p90 over ``objects`` × ``repeats`` (one warm-up pass first, not counted), and, with
    ``http`` and ``verify``, the verify-off / verify-on block (``K = k_beside``; see the module docstring).

    The top-level stage figures are the worse (higher p50) of the catalog and YCB groups.
    """
    import httpx

    from ccfg.service.bench.server import running_service

    runner = PipelineRunner(seed)
    rows: list[JsonObject] = []
    runner.run(objects[0], k_beside)  # warm-up: caches of the graph, the hand, the rotation prior
    with_verify = http and verify and has_verify()
    total = len(objects) * repeats
    steps = (3 if with_verify else 2) * total if http else total
    for r in range(repeats):
        for i, obj in enumerate(objects):
            rows.append({"object": obj.name, "group": obj.group} | runner.run(obj, k_beside))
            if progress:
                progress(r * len(objects) + i + 1, steps, f"in process: {obj.name}")
    off = False if has_verify() else None  # the rows without physics say so
    verify_out: list[JsonObject] = []
    if http:
        with running_service() as url, httpx.Client() as client:
            post_grasp(client, url, objects[0], 1, seed, verify=off)  # warm-up
            n = 0
            for _ in range(repeats):
                for obj in objects:
                    row = next(x for x in rows if x["object"] == obj.name and "end_to_end" not in x)
                    server: dict[str, float] = {}
                    for key, k in (("end_to_end", 1), ("end_to_end_k", k_beside)):
                        try:
                            row[key] = post_grasp(client, url, obj, k, seed, server if k == 1 else None, verify=off)
                        except RuntimeError as exc:  # a 5xx: kept in the row and counted, the run goes on
                            row[key], row[f"{key}_error"] = None, str(exc)[:300]
                    row.update(server)
                    n += 1
                    if progress:
                        progress(total + n, steps, f"HTTP: {obj.name}")
            if with_verify:
                post_grasp(client, url, objects[0], k_beside, seed + repeats, verify=True)  # warm-up: the simulator
                done = [2 * total]

                def step(name: str) -> None:
                    done[0] += 1
                    if progress:
                        progress(done[0], steps, f"HTTP verify off / on: {name}")

                verify_out = verify_rows(client, url, objects, repeats, k_beside, seed, step)
    groups = {g: _block([x for x in rows if x["group"] == g]) for g in ("catalog", "ycb")
              if any(x["group"] == g for x in rows)}
    out: JsonObject = {}
    for s in STAGES:
        have = [groups[g][f"{s}_s"] for g in groups if groups[g].get(f"{s}_s", {}).get("p50") is not None]
        if have:
            out[f"{s}_s"] = max(have, key=lambda q: q["p50"])
    out["paper_config_ratio"] = {k: max((v for g in groups if (v := groups[g]["paper_config_ratio"][k]) is not None),
                                        default=None) for k in ("transfer", "grasp", "end_to_end")}
    out |= groups
    if with_verify:
        out["verify"] = verify_block(verify_out, k_beside, out.get("grasp_s"))
    else:
        out["verify"] = {"skipped": "no HTTP run" if not http else "verify not asked" if not verify else
                         "the synthesiser has no verify option (GraspOptions.verify)"}
    out["paper_s"] = dict(PAPER_S)
    out["goals_s"] = {"data": 0.05, "transfer": 0.03, "grasp": 0.3, "end_to_end": 0.5}
    out["k"] = 1
    out["k_beside"] = k_beside
    out["repeats"] = repeats
    out["objects"] = {g: [o.name for o in objects if o.group == g] for g in groups}
    out["rows"] = rows
    out["machine"] = describe()
    return out
