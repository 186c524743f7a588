"""Rotation-prior labels from synthesis: the best of the 24 candidate rotations per training object.

For each selected training object of the store, the optimiser runs once from every one of the 24
axis-aligned candidate palm rotations (one batch); the candidate of the best grasp (successes
first, then lowest energy) is the label. Each object becomes one JSON line::

    {"key", "category", "grasp_type", "best", "energies": [24, null where a run failed while another
     succeeded], "success": [24 bools], "heuristic_order": [the 24 candidates best first by the
     geometric heuristic synthesize() uses without a prior], "samples": "<sample cache .npz>", "seconds"}

The file is appended to object by object, so an interrupted run resumes where it stopped; the
trainer (``ccfg train rotation-prior``) reads it, so models/ never imports synthesis/.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

from ccfg.kg.catalog.build import first_objects, samples_path
from ccfg.kg.settings import get_settings
from ccfg.synthesis.inputs import from_store
from ccfg.synthesis.options import GraspOptions
from ccfg.synthesis.synthesize import heuristic_order, synthesize

N_CANDIDATES = 24


def drop_partial_line(path: Path) -> None:
    """Cut a last line that an interrupt left without its newline, so appending stays valid JSONL."""
    if path.exists():
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):
            path.write_bytes(data[: data.rfind(b"\n") + 1])


def done_keys(path: Path) -> set[str]:
    """Keys already labelled in ``path`` (a truncated last line, from an interrupt, is ignored)."""
    if not path.exists():
        return set()
    keys = set()
    for line in path.read_text().splitlines():
        try:
            keys.add(json.loads(line)["key"])
        except (json.JSONDecodeError, KeyError, TypeError):
            continue
    return keys


def label_object(key: str, seed: int = 0, steps: int | None = None) -> dict:
    """Run all 24 candidates on one stored object; returns its label line (a dict)."""
    gi = from_store(key)
    t0 = time.perf_counter()
    every = GraspOptions(k=N_CANDIDATES, seed=seed, candidates=tuple(range(N_CANDIDATES)), steps=steps)
    grasps = synthesize(gi.target(), every)
    energies: list[float | None] = [None] * N_CANDIDATES
    success = [False] * N_CANDIDATES
    for g in grasps:
        k = g.rotation_candidate.index
        energies[k], success[k] = g.energy["total"], g.success
    if any(success):
        energies = [e if ok else None for e, ok in zip(energies, success)]
    heuristic = heuristic_order(gi.target(), seed=seed)
    return {
        "key": key, "category": gi.category, "grasp_type": gi.grasp_type,
        "best": grasps[0].rotation_candidate.index, "energies": energies, "success": success,
        "heuristic_order": heuristic,
        "samples": str(samples_path(get_settings().home, key).resolve()),
        "seconds": round(time.perf_counter() - t0, 3),
    }


def label_rotations(out: Path, per_category: int = 4, seed: int = 0, steps: int | None = None,
                    progress: Callable[[int, int, str], None] | None = None) -> int:
    """Label the selected training objects into ``out`` (resuming); returns how many were added."""
    keys = [key for key, _, _ in first_objects("train", per_category)]
    drop_partial_line(out)
    have = done_keys(out)
    todo = [k for k in keys if k not in have]
    out.parent.mkdir(parents=True, exist_ok=True)
    n = len(keys) - len(todo)
    if progress:
        progress(n, len(keys), "")
    with out.open("a") as f:
        for key in todo:
            f.write(json.dumps(label_object(key, seed, steps)) + "\n")
            f.flush()
            n += 1
            if progress:
                progress(n, len(keys), key)
    return len(todo)
