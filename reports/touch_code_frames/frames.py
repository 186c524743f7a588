"""Where the YCB scans lose touch-code mIoU: the frame or the shape (issue 21, Build 1, first step).

Every labelled YCB scan (``ccfg.kg.scans``, 2048 area-uniform samples in the scan's own frame, metres, as
``ccfg eval touch-codes`` samples it) is predicted by the served model with PointNet++ groups, exactly as
``ccfg touch-code`` predicts a mesh from elsewhere, once in each of the 24 ambiguity candidates of its PCA
frame (:func:`~ccfg.models.transfer.geometry.normalise.frame_candidates`: the axes permuted and flipped as
proper rotations; candidate 0 is the PCA frame the pipeline uses, 1-3 its sign flips, which training
augments with, 4-23 the axis orders PCA did not choose). The same is done for one catalog test object of each
scan's category, for the spread a catalog object shows. A scan whose best candidate scores far above
candidate 0 loses to the frame; one whose best candidate is low loses to the shape.

This is a diagnosis with the labels (it picks the best candidate by mIoU): it says where the loss is, it is not
a method. Run: ``CCFG_HOME=/work/home .venv/bin/python reports/touch_code_frames/frames.py`` (writes
``frames.json`` and ``frames.md`` beside it; about 3 min on 2 cores). It also asks whether the group
classifiers' confidence could choose the frame, on training objects (one per seen category): where a rule would
be chosen, never on the scans.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ccfg.kg.machine import describe_text
from ccfg.kg.mesh.sampling import sample_surface
from ccfg.models.transfer.evaluate.metrics import object_miou
from ccfg.models.transfer.geometry.normalise import frame_candidates
from ccfg.models.transfer.predictor import PredictOptions, TouchCodePredictor

HERE = Path(__file__).resolve().parent
#: A candidate this much (mIoU, absolute) above the PCA frame's counts as "the frame" being the loss.
FRAME_GAIN = 0.2
#: A best candidate below this mIoU counts as "the shape" being the loss.
SHAPE_FLOOR = 0.4


def scores(predictor: TouchCodePredictor, xyz: np.ndarray, normal: np.ndarray, labels: np.ndarray,
           seed: int = 0) -> dict[str, Any]:
    """mIoU and predicted groups under each of the 24 candidates of the points' PCA frame."""
    per, groups, conf, codes = [], [], [], []
    for fr in frame_candidates(xyz):
        r = predictor.predict(points=xyz, normals=normal, units="m", seed=seed,
                              options=PredictOptions(ordered=True, frame=fr))
        codes.append(np.asarray(r.codes))
        per.append(object_miou(labels, codes[-1]))
        groups.append({k: g.group for k, g in r.groups.items()})
        conf.append(float(np.prod([g.probability for g in r.groups.values()])))
    best = int(np.argmax(per))
    by_conf, by_conf4 = int(np.argmax(conf)), int(np.argmax(conf[:4]))
    return {"miou": per, "group_confidence": conf, "pca": per[0], "pca_sign_flips_best": max(per[:4]),
            "best": per[best], "best_candidate": best, "groups_pca": groups[0], "groups_best": groups[best],
            "by_confidence": per[by_conf], "by_confidence_candidate": by_conf,
            "by_confidence_sign_flips": per[by_conf4],
            "vote_sign_flips": object_miou(labels, _vote(codes[:4])), "vote_24": object_miou(labels, _vote(codes))}


def _vote(codes: list[np.ndarray]) -> np.ndarray:
    """Per point, the code most candidates gave (ties: the earliest candidate's, so the PCA frame's)."""
    stack = np.stack(codes)  # (C, N)
    out = stack[0].copy()
    best = np.zeros(stack.shape[1], dtype=np.int64)
    for c in stack:
        n = (stack == c).sum(0)
        better = n > best
        out[better], best[better] = c[better], n[better]
    return out


def _selection(rows: dict[str, Any]) -> dict[str, Any]:
    """On training objects: the PCA frame, the best candidate (with labels) and the candidate the group
    classifiers are surest of (the product of the three groups' probabilities; among all 24 and among the
    4 sign flips), mean mIoU, and how often confidence picks a candidate other than the PCA frame."""
    if not rows:
        return {}
    v = list(rows.values())
    return {"objects": len(v), "avg_pca": float(np.mean([r["pca"] for r in v])),
            "avg_best_of_24": float(np.mean([r["best"] for r in v])),
            "avg_by_confidence_24": float(np.mean([r["by_confidence"] for r in v])),
            "avg_by_confidence_sign_flips": float(np.mean([r["by_confidence_sign_flips"] for r in v])),
            "confidence_leaves_pca": sum(r["by_confidence_candidate"] != 0 for r in v),
            "avg_vote_sign_flips": float(np.mean([r["vote_sign_flips"] for r in v])),
            "avg_vote_24": float(np.mean([r["vote_24"] for r in v]))}


def verdict(s: dict[str, Any]) -> str:
    """``frame``, ``shape`` or ``neither`` (see :data:`FRAME_GAIN`, :data:`SHAPE_FLOOR`)."""
    if s["best"] - s["pca"] >= FRAME_GAIN:
        return "frame"
    if s["best"] < SHAPE_FLOOR:
        return "shape"
    return "neither"


def main() -> None:
    from ccfg.kg.catalog.build import first_objects
    from ccfg.kg.ontology import default_ontology
    from ccfg.kg.scans import labelled_scans
    from ccfg.synthesis.inputs import from_store

    t0 = time.perf_counter()
    predictor = TouchCodePredictor.from_settings()
    scans: dict[str, Any] = {}
    catalog: dict[str, Any] = {}
    for scan in labelled_scans():
        s = sample_surface(scan.mesh, scan.touch_codes, n=2048, seed=0)
        rec = scores(predictor, s["xyz"].astype(np.float64), s["normal"].astype(np.float64),
                     s["touch_code"].astype(np.int64))
        rec |= {"category": scan.category, "verdict": verdict(rec)}
        scans[scan.name] = rec
        if scan.category not in catalog:
            found = first_objects("test", 1, [scan.category]) or first_objects("train", 1, [scan.category])
            key, _, split = found[0]
            gi = from_store(key)
            lm = gi.mesh_in_metres()
            c = sample_surface(lm, list(gi.touch_codes), n=2048, seed=0)
            crec = scores(predictor, c["xyz"].astype(np.float64), c["normal"].astype(np.float64),
                          c["touch_code"].astype(np.int64))
            catalog[scan.category] = crec | {"key": key, "split": split, "verdict": verdict(crec)}
        print(f"{scan.name}: pca {rec['pca']:.3f} best {rec['best']:.3f} (candidate {rec['best_candidate']}) "
              f"-> {rec['verdict']}", flush=True)
    validation: dict[str, Any] = {}
    seen = sorted(c.name for c in default_ontology().categories.values() if c.split == "seen")
    for key, cat, _split in first_objects("train", 1, seen):
        gi = from_store(key)
        c = sample_surface(gi.mesh_in_metres(), list(gi.touch_codes), n=2048, seed=0)
        validation[key] = scores(predictor, c["xyz"].astype(np.float64), c["normal"].astype(np.float64),
                                 c["touch_code"].astype(np.int64)) | {"category": cat}
    n = len(scans)
    summary = {
        "scans": n,
        "avg_pca": float(np.mean([s["pca"] for s in scans.values()])),
        "avg_pca_sign_flips_best": float(np.mean([s["pca_sign_flips_best"] for s in scans.values()])),
        "avg_best_of_24": float(np.mean([s["best"] for s in scans.values()])),
        "verdicts": {v: sorted(k for k, s in scans.items() if s["verdict"] == v) for v in ("frame", "shape",
                                                                                          "neither")},
        "catalog_avg_pca": float(np.mean([c["pca"] for c in catalog.values()])),
        "catalog_avg_best_of_24": float(np.mean([c["best"] for c in catalog.values()])),
        "validation": _selection(validation),
        # the one rule that beat the PCA frame on the training objects, measured once on the scans
        "scans_vote_sign_flips": float(np.mean([s["vote_sign_flips"] for s in scans.values()])),
    }
    report = {"command": "CCFG_HOME=... .venv/bin/python reports/touch_code_frames/frames.py",
              "machine": describe_text(), "seconds": round(time.perf_counter() - t0, 1),
              "thresholds": {"frame_gain": FRAME_GAIN, "shape_floor": SHAPE_FLOOR}, "summary": summary,
              "scans": scans, "catalog": catalog, "validation": validation}
    (HERE / "frames.json").write_text(json.dumps(report, indent=1) + "\n")
    (HERE / "frames.md").write_text(markdown(report))
    print(json.dumps(summary, indent=1))


def markdown(rep: dict[str, Any]) -> str:
    """The report as a table: per scan, the PCA frame's mIoU beside its best candidate's and the catalog's."""
    s = rep["summary"]
    lines = ["# Touch codes of the YCB scans under the PCA frame's 24 ambiguity candidates", "",
             f"`{rep['command']}` on {rep['machine']}; {rep['seconds']} s. Served model, PointNet++ groups, 2048 "
             "samples per object, seed 0. Candidate 0 is the PCA frame the pipeline uses; 1-3 its sign flips "
             "(trained with); 4-23 other axis orders. The best candidate is picked *with the labels*: a "
             "diagnosis, not a method.", "",
             f"Mean over {s['scans']} scans: PCA frame {100 * s['avg_pca']:.1f} %, best sign flip "
             f"{100 * s['avg_pca_sign_flips_best']:.1f} %, best of 24 {100 * s['avg_best_of_24']:.1f} %; one catalog "
             f"object per category: PCA {100 * s['catalog_avg_pca']:.1f} %, best of 24 "
             f"{100 * s['catalog_avg_best_of_24']:.1f} %.", "",
             _validation_line(s["validation"]), "",
             f"The one rule that beat the PCA frame there, the vote of the 4 sign flips, measured once on the scans: "
             f"{100 * s['scans_vote_sign_flips']:.1f} % (PCA frame {100 * s['avg_pca']:.1f} %).", "",
             f"Verdict (frame: best − PCA ≥ {rep['thresholds']['frame_gain']}; shape: best < "
             f"{rep['thresholds']['shape_floor']}): " + "; ".join(f"{v} {len(k)} ({', '.join(k) or '-'})"
                                                                  for v, k in s["verdicts"].items()), "",
             "| scan | category | PCA | best sign flip | best of 24 (candidate) | verdict | catalog PCA / best | "
             "groups (PCA frame) | groups (best) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, r in rep["scans"].items():
        c = rep["catalog"][r["category"]]
        lines.append(f"| {name} | {r['category']} | {100 * r['pca']:.1f} % | {100 * r['pca_sign_flips_best']:.1f} % | "
                     f"{100 * r['best']:.1f} % ({r['best_candidate']}) | {r['verdict']} | {100 * c['pca']:.1f} / "
                     f"{100 * c['best']:.1f} % | {' / '.join(r['groups_pca'].values())} | "
                     f"{' / '.join(r['groups_best'].values())} |")
    return "\n".join(lines) + "\n"


def _validation_line(v: dict[str, Any]) -> str:
    if not v:
        return ""
    return (f"Can the models' confidence choose the frame? On {v['objects']} training objects (one per seen "
            f"category; the place to choose a rule, never the scans): PCA frame {100 * v['avg_pca']:.1f} %, best of "
            f"24 {100 * v['avg_best_of_24']:.1f} %, the candidate the group classifiers are surest of "
            f"{100 * v['avg_by_confidence_24']:.1f} % (of 24) / {100 * v['avg_by_confidence_sign_flips']:.1f} % (of "
            f"the 4 sign flips); confidence leaves the PCA frame on {v['confidence_leaves_pca']} objects. A per-point "
            f"vote instead of a choice: of the 4 sign flips {100 * v['avg_vote_sign_flips']:.1f} %, of all 24 "
            f"{100 * v['avg_vote_24']:.1f} %.")


if __name__ == "__main__":
    main()
