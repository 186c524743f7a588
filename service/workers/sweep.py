"""What a process killed mid-request leaves under ``$CCFG_HOME``, removed when the service starts.

Three kinds of file are written before the row that names them is committed: an admin object's mesh
and samples (``catalog/``), a grasp answer's labelled mesh (``answers/``) and upload arrays for a
worker (``uploads/``). The code that writes them removes them when the commit fails; a ``kill -9``
between the two leaves them, and this sweep takes them: files older than ``min_age_s`` (so an insert
another process is committing now keeps its files) that no object, answer or queued or running job
names.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.engine import Engine

from ccfg.kg import store
from ccfg.kg.store.edits import sweep_orphan_files

log = logging.getLogger(__name__)


def _old(path: Path, now: float, min_age_s: float) -> bool:
    try:
        return now - path.stat().st_mtime >= min_age_s
    except FileNotFoundError:
        return False


def sweep(engine: Engine, home: Path, min_age_s: float = 600.0) -> dict[str, int]:
    """Remove orphaned files under ``home``; returns how many of each kind went."""
    home, now = Path(home), time.time()
    out = {"objects": len(sweep_orphan_files(engine, home, min_age_s))}
    answers = [p for p in (home / "answers").glob("*.ply") if _old(p, now, min_age_s)]
    uploads = [p for p in (home / "uploads").glob("*.npz") if _old(p, now, min_age_s)]
    with engine.connect() as conn:
        ids = [p.stem for p in answers]
        known = set(conn.execute(sa.select(store.GraspAnswer.id).where(store.GraspAnswer.id.in_(ids))).scalars()) \
            if ids else set()
        needed: set[str] = set()
        if uploads:
            for request in conn.execute(sa.select(store.Job.request)
                                        .where(store.Job.state.in_(("queued", "running")))).scalars():
                needed |= {item.get("arrays") for item in (request or {}).get("items", []) if item.get("arrays")}
    gone_answers = [p for p in answers if p.stem not in known]
    gone_uploads = [p for p in uploads if f"uploads/{p.name}" not in needed]
    for p in gone_answers + gone_uploads:
        p.unlink(missing_ok=True)
    out |= {"answers": len(gone_answers), "uploads": len(gone_uploads)}
    if any(out.values()):
        log.info("removed files left by a stopped process: %s", out)
    return out
