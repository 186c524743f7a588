"""Object files that concurrent writers cannot break: per-writer temporary names, an atomic publish, a key lock.

* **Temporary names** (:func:`temp_path`): ``<stem>.<pid>-<unix seconds>-<random hex>.tmp<suffix>`` beside the
  final file, so two writers of one key never share a file, and a sweep can tell whether the writer is gone
  (:func:`writer_gone`: its process is not alive, or its token is older than a time-out).
* **Atomic publish** (:func:`publish`): ``os.replace`` of a finished temporary file onto its final name;
  a reader sees the old file, the new one, or none, never a half-written one.
* **Key lock** (:func:`key_lock`): an advisory ``fcntl.flock`` on one of :data:`LOCK_BUCKETS` lock files under
  ``$CCFG_HOME/catalog/locks/`` (chosen by a hash of the key, so the folder stays bounded). A writer holds it
  across "key absent? -> write -> publish -> insert -> commit", so a second writer of the key waits, then sees
  the committed row; a sweep takes it without waiting (:func:`try_key_lock`) before it removes the files of a
  key that has no row, so it never removes those of a writer that is still at work. Locks are per open file,
  so threads of one process exclude each other as processes do, and a killed writer's lock is released by
  the kernel. Keys that share a bucket wait for each other (a short, harmless delay).
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import re
import secrets
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "LOCK_BUCKETS",
    "TempName",
    "temp_path",
    "parse_temp",
    "writer_gone",
    "older_than",
    "publish",
    "lock_path",
    "key_lock",
    "try_key_lock",
]

#: How many lock files the keys are spread over.
LOCK_BUCKETS = 256
_TEMP = re.compile(r"^(?P<stem>[^.]+)\.(?P<pid>\d+)-(?P<t>\d+)-(?P<token>[0-9a-f]+)\.tmp(?P<suffix>\.[a-z0-9]+)?$")


@dataclass(frozen=True)
class TempName:
    """What a temporary file's name says: the final stem, the writer's process id and start time (unix s)."""

    stem: str
    pid: int
    started: float
    suffix: str


def temp_path(final: Path) -> Path:
    """A temporary name for ``final`` unique to this writer (process id, time, random token)."""
    final = Path(final)
    stem = final.name.split(".", 1)[0]
    token = f"{os.getpid()}-{int(time.time())}-{secrets.token_hex(6)}"
    return final.with_name(f"{stem}.{token}.tmp{final.suffix}")


def parse_temp(path: Path) -> TempName | None:
    """The writer information of a temporary file made by :func:`temp_path` (``None``: not one of those)."""
    m = _TEMP.match(Path(path).name)
    if m is None:
        return None
    return TempName(m["stem"], int(m["pid"]), float(m["t"]), m["suffix"] or "")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def writer_gone(name: TempName, stale_s: float, now: float | None = None) -> bool:
    """Whether the writer of a temporary file is gone: its process is not alive, or it started ``stale_s`` ago
    (a process id may be reused; no write takes longer than a request may)."""
    now = time.time() if now is None else now
    return not _alive(name.pid) or now - name.started >= stale_s


def older_than(path: Path, age_s: float, now: float | None = None) -> bool:
    """Whether ``path`` was last modified at least ``age_s`` ago (``False`` when it is gone)."""
    now = time.time() if now is None else now
    try:
        return now - Path(path).stat().st_mtime >= age_s
    except FileNotFoundError:
        return False


def publish(tmp: Path, final: Path) -> None:
    """Move a finished temporary file onto its final name in one step (``os.replace``)."""
    os.replace(tmp, final)


def lock_path(home: Path, key: str) -> Path:
    """The lock file guarding object ``key`` under ``home``."""
    bucket = int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:4], "big") % LOCK_BUCKETS
    return Path(home) / "catalog" / "locks" / f"{bucket:02x}.lock"


def _open_lock(home: Path, key: str) -> int:
    path = lock_path(home, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    return os.open(path, os.O_RDWR | os.O_CREAT, 0o644)


@contextmanager
def key_lock(home: Path, key: str) -> Iterator[None]:
    """Hold the lock of ``key`` (waiting for another holder) for the block."""
    fd = _open_lock(home, key)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


@contextmanager
def try_key_lock(home: Path, key: str) -> Iterator[bool]:
    """Take the lock of ``key`` if it is free; yields whether it was taken (held for the block then)."""
    fd = _open_lock(home, key)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)
