"""Check and repair the store against its files: rows without readable files, files without rows, leftovers.

:func:`check_store` reads every object row and the files under ``$CCFG_HOME/catalog/{meshes,samples}``:

* a row whose mesh is missing, or whose bytes are not those stored (``mesh_sha256``), or whose sample cache
  is missing or cannot be read (:class:`RowFault`);
* a mesh or samples file that no row names (an orphan, :class:`StrayFile`);
* a temporary file whose writer is gone (:func:`ccfg.kg.store.files.writer_gone`); those of a writer at work
  are only counted (``writing``).

:func:`repair_store` removes the leftovers and the orphans (an orphan whose key's lock is held is a write in
progress and stays), regenerates the sample cache of a row whose mesh is sound, and deletes a row whose mesh
is missing or unreadable, with a change-log entry (its files go with it). ``ccfg db check`` and
``ccfg db repair`` print these reports.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sqlalchemy as sa
from sqlalchemy.engine import Engine
from sqlalchemy.orm import selectinload

from ccfg.kg import store
from ccfg.kg.store import edits, files

__all__ = ["RowFault", "StrayFile", "CheckReport", "RepairReport", "check_store", "repair_store"]

SAMPLE_KEYS = ("xyz", "normal", "part", "touch_code")


@dataclass(frozen=True)
class RowFault:
    """A stored object whose ``file`` (``mesh`` or ``samples``) is ``missing`` or ``unreadable``."""

    key: str
    source: str
    file: str
    state: str


@dataclass(frozen=True)
class StrayFile:
    """A file under ``catalog/`` no row needs: an ``orphan`` (final name, no row) or a ``temp`` leftover."""

    key: str
    path: str  # relative to CCFG_HOME
    kind: str


@dataclass(frozen=True)
class CheckReport:
    """What :func:`check_store` found."""

    objects: int
    faults: tuple[RowFault, ...] = ()
    orphans: tuple[StrayFile, ...] = ()
    temps: tuple[StrayFile, ...] = ()
    writing: int = 0  # temporary files of writers at work (left alone)

    @property
    def ok(self) -> bool:
        """Nothing wrong: every row has readable files, and no file lacks a row."""
        return not (self.faults or self.orphans or self.temps)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self) | {"ok": self.ok}


@dataclass(frozen=True)
class RepairReport:
    """What :func:`repair_store` did: files removed (relative paths), samples regenerated and rows deleted
    (keys), orphans kept because a writer holds their key, and the check after it."""

    removed: tuple[str, ...]
    regenerated: tuple[str, ...]
    deleted: tuple[str, ...]
    busy: tuple[str, ...]
    after: CheckReport = field(default_factory=lambda: CheckReport(0))

    def as_dict(self) -> dict[str, Any]:
        return asdict(self) | {"after": self.after.as_dict()}


def _mesh_state(path: Path, sha256: str) -> str | None:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return "missing"
    except OSError:
        return "unreadable"
    return None if hashlib.sha256(data).hexdigest() == sha256 else "unreadable"


def _samples_state(path: Path) -> str | None:
    if not path.is_file():
        return "missing"
    try:
        with np.load(path) as z:
            n = {len(z[k]) for k in SAMPLE_KEYS}
    except Exception:  # noqa: BLE001 - a broken zip, a missing array or a bad header: all unreadable
        return "unreadable"
    return None if len(n) == 1 and n != {0} else "unreadable"


def _row_faults(home: Path, key: str, source: str, mesh_path: str, sha256: str) -> list[RowFault]:
    from ccfg.kg.catalog.build import samples_path

    out = []
    for what, state in (("mesh", _mesh_state(Path(home) / mesh_path, sha256)),
                        ("samples", _samples_state(samples_path(home, key)))):
        if state is not None:
            out.append(RowFault(key, source, what, state))
    return out


def _is_temp(path: Path) -> bool:
    return files.parse_temp(path) is not None or path.name.endswith((".tmp", ".tmp.npz"))


def _stray(home: Path, keys: set[str], stale_s: float) -> tuple[list[StrayFile], list[StrayFile], int]:
    """Orphans, temp leftovers and the count of temp files of live writers."""
    orphans, temps, writing, now = [], [], 0, time.time()
    for path in edits.object_files(home):
        key, rel = edits.file_key(path), path.relative_to(home).as_posix()
        if _is_temp(path):
            name = files.parse_temp(path)
            if name is not None and not files.writer_gone(name, stale_s, now):
                writing += 1
            else:
                temps.append(StrayFile(key, rel, "temp"))
        elif key not in keys:
            orphans.append(StrayFile(key, rel, "orphan"))
    return orphans, temps, writing


def check_store(engine: Engine, home: Path, stale_s: float = 600.0) -> CheckReport:
    """Check every object row against its files and every file against the rows (see the module docstring);
    a temporary file counts as a leftover when its writer is gone or started ``stale_s`` ago."""
    with engine.connect() as conn:
        rows = conn.execute(sa.select(store.Object.key, store.Object.source, store.Object.mesh_path,
                                      store.Object.mesh_sha256).order_by(store.Object.key)).all()
    faults = [f for r in rows for f in _row_faults(home, *r)]
    orphans, temps, writing = _stray(Path(home), {r[0] for r in rows}, stale_s)
    return CheckReport(len(rows), tuple(faults), tuple(orphans), tuple(temps), writing)


def _regenerate_samples(engine: Engine, home: Path, key: str) -> bool:
    """Write ``key``'s sample cache again from its mesh (under the key's lock); ``False`` when the row is gone."""
    from ccfg.kg.catalog.build import samples_path, write_samples
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.kg.mesh.sampling import sample_surface
    from ccfg.kg.store.db import session_scope

    with files.key_lock(home, key), session_scope(engine) as s:
        obj = s.scalar(sa.select(store.Object).where(store.Object.key == key)
                       .options(selectinload(store.Object.category)))
        if obj is None:
            return False
        parts = obj.category.part_templates
        lm = read_ply(Path(home) / obj.mesh_path, [p.name for p in parts])
        seed = int((obj.generator_params or {}).get("seed", 0))
        final = samples_path(home, key)
        tmp = files.temp_path(final)
        try:
            write_samples(tmp, sample_surface(lm, [p.touch_code for p in parts], seed=seed))
            files.publish(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)
    return True


def _delete_row(engine: Engine, home: Path, fault: RowFault) -> bool:
    try:
        edits.remove_object(engine, home, fault.key, f"repair: delete object {fault.key} (mesh {fault.state})")
    except edits.NotFoundError:
        return False
    return True


def _fix_rows(engine: Engine, home: Path, faults: Iterable[RowFault]) -> tuple[list[str], list[str]]:
    """Delete the rows whose mesh is bad, regenerate the samples of the others; (deleted, regenerated) keys."""
    by_key: dict[str, list[RowFault]] = {}
    for f in faults:
        by_key.setdefault(f.key, []).append(f)
    deleted, regenerated = [], []
    for key, found in by_key.items():
        mesh = next((f for f in found if f.file == "mesh"), None)
        if mesh is not None:
            if _delete_row(engine, home, mesh):
                deleted.append(key)
        elif _regenerate_samples(engine, home, key):
            regenerated.append(key)
    return deleted, regenerated


def repair_store(engine: Engine, home: Path, stale_s: float = 600.0) -> RepairReport:
    """Repair what :func:`check_store` finds (see the module docstring); returns what was done."""
    home = Path(home)
    found = check_store(engine, home, stale_s)
    removed, busy = [], []
    for t in found.temps:
        (home / t.path).unlink(missing_ok=True)
        removed.append(t.path)
    for key in sorted({o.key for o in found.orphans}):
        paths = [o.path for o in found.orphans if o.key == key]
        if edits.remove_unstored_files(engine, home, key):
            removed.extend(paths)
        else:
            busy.append(key)
    deleted, regenerated = _fix_rows(engine, home, found.faults)
    return RepairReport(tuple(removed), tuple(regenerated), tuple(deleted), tuple(busy),
                        check_store(engine, home, stale_s))
