"""The SQLite file under a write loop of grasp answers, with and without the answer cap (issue 19).

Writes ``N`` answers of about 127 kB of JSON each (the size the issue measured) into a fresh migrated SQLite
store, one transaction each as ``finish_grasps`` does, and runs :func:`ccfg.service.workers.sweep.sweep_answers`
every ``--sweep-every`` answers (the API's periodic sweep), once with the cap and once with a cap no store
reaches. Prints JSON: the file size after each sweep, the kept answers and their counted size, the sweeps' time.

    .venv/bin/python reports/answer_storage/measure.py --n 1000 --cap-mb 16 > reports/answer_storage.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import tempfile
import time
import uuid
from pathlib import Path

from ccfg.kg import store
from ccfg.kg.store import db
from ccfg.service.workers.sweep import AnswerLimits, stored_answers, sweep_answers


def candidate(rng: random.Random) -> dict:
    """A candidate record of about 8 kB (16 of them: about 127 kB of JSON)."""
    return {"q": [rng.uniform(-1, 1) for _ in range(24)], "contacts": [[rng.uniform(-0.1, 0.1) for _ in range(3)]
                                                                       for _ in range(120)],
            "success": rng.random() < 0.8, "reason": "", "energy": rng.random()}


def run(n: int, cap_mb: float, sweep_every: int, folder: Path, seed: int = 0) -> dict:
    """One write loop; returns its measurements."""
    path = folder / "ccfg.sqlite"
    url = f"sqlite:///{path}"
    db.upgrade(url)
    engine = db.make_engine(url)
    rng = random.Random(seed)
    pool = [candidate(rng) for _ in range(64)]
    limits = AnswerLimits(ttl_s=86_400, max_bytes=int(cap_mb * 1e6), tombstone_s=7 * 86_400, tombstones_max=100_000)
    points, sweep_s, insert_s = [], [], 0.0
    try:
        for i in range(1, n + 1):
            t0 = time.perf_counter()
            with db.session_scope(engine) as s:
                s.add(store.GraspAnswer(id=uuid.uuid4().hex, kg_version=0, subject={"name": f"upload-{i}"},
                                        grasps=rng.sample(pool, 16), timings={"synthesis": 1.0}))
            insert_s += time.perf_counter() - t0
            if i % sweep_every == 0:
                t0 = time.perf_counter()
                sweep_answers(engine, folder, limits)
                sweep_s.append(time.perf_counter() - t0)
                kept, counted = stored_answers(engine)
                points.append({"written": i, "file_mb": round(path.stat().st_size / 1e6, 2), "kept": kept,
                               "counted_mb": round(counted / 1e6, 2)})
    finally:
        engine.dispose()
    return {"cap_mb": cap_mb, "points": points, "final_file_mb": points[-1]["file_mb"],
            "insert_ms_mean": round(1e3 * insert_s / n, 2),
            "sweep_ms_mean": round(1e3 * sum(sweep_s) / len(sweep_s), 1),
            "sweep_ms_max": round(1e3 * max(sweep_s), 1)}


def machine() -> str:
    """The CPU's model name and the cores this process may use."""
    names = [line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
             if line.startswith("model name")] if Path("/proc/cpuinfo").exists() else []
    return f"{names[0] if names else platform.machine()}, {len(os.sched_getaffinity(0))} cores"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--cap-mb", type=float, default=16.0)
    p.add_argument("--sweep-every", type=int, default=50)
    a = p.parse_args()
    out = {"n": a.n, "sweep_every": a.sweep_every, "machine": machine(), "runs": []}
    for cap in (a.cap_mb, 1e9):
        with tempfile.TemporaryDirectory() as tmp:
            out["runs"].append(run(a.n, cap, a.sweep_every, Path(tmp)))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
