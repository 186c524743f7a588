"""Stored objects whose files cannot be read: found, named by key (never by server path), skipped.

A row of ``objects`` stands for two files under ``$CCFG_HOME``: its labelled mesh (``objects.mesh_path``) and
its sample cache (``catalog/samples/<key>.npz``). A writer that crashed, a hand deletion or a full disk can leave
a row whose files are missing, empty or truncated. Whoever reads them (the predictor's training graphs and store
draws, the sample and geometry caches, a worker reading a stored mesh) skips such an object instead of failing
everyone's request, and records it in its home's :class:`SkippedObjects` (:func:`skipped_objects`): a warning is
logged once per object and process, and the service's ``/readyz`` names what was skipped. Messages name the key
and the file relative to the home (:func:`relative`), so that they may reach an answer.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from ccfg.kg.errors import CcfgError

__all__ = ["ObjectFilesError", "SkippedObjects", "files_problem", "relative", "skipped_objects"]

log = logging.getLogger(__name__)


class ObjectFilesError(CcfgError, OSError):
    """A stored object's mesh or sample file is missing or unreadable (``key``; ``reason`` names no server path)."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"object {key!r}: {reason}")
        self.key, self.reason = key, reason


def relative(home: Path, path: Path | str) -> str:
    """``path`` relative to ``home`` when it lies under it, else its file name alone (never a server path)."""
    p = Path(path)
    try:
        return p.relative_to(home).as_posix() if p.is_absolute() else p.as_posix()
    except ValueError:
        return p.name


def _file_problem(home: Path, path: Path, what: str) -> str | None:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return f"its {what} file {relative(home, path)} is missing"
    except OSError as exc:
        return f"its {what} file {relative(home, path)} cannot be read ({exc.strerror})"
    return f"its {what} file {relative(home, path)} is empty" if size == 0 else None


def files_problem(home: Path, key: str, mesh_path: str | None = None) -> str | None:
    """What is wrong with the files of stored object ``key`` (``None``: both present and not empty).

    Only ``stat`` calls: a truncated file is found by its reader (:class:`ObjectFilesError`).

    Args:
        home: ``$CCFG_HOME``.
        key: the object's key (its sample cache's name).
        mesh_path: its mesh, relative to ``home`` (``None`` or empty: not checked).
    """
    from ccfg.kg.catalog.build import samples_path  # here: the service's API process imports this module

    home = Path(home)
    if mesh_path:
        problem = _file_problem(home, home / mesh_path, "mesh")
        if problem:
            return problem
    return _file_problem(home, samples_path(home, key), "sample")


class SkippedObjects:
    """The stored objects a process skipped because their files cannot be read: ``{key: reason}`` (thread-safe).

    :meth:`add` logs a warning the first time a key is added (not on every request that meets it); an object
    whose files came back is dropped by :meth:`forget` (and warned about again only for another reason).
    """

    def __init__(self) -> None:
        self._reasons: dict[str, str] = {}
        self._ids: dict[str, int | None] = {}
        self._warned: dict[str, str] = {}
        self._lock = threading.Lock()

    def add(self, key: str, reason: str, object_id: int | None = None) -> None:
        """Record ``key`` as skipped (``object_id``: its row, excluded from later draws)."""
        with self._lock:
            self._reasons[key] = reason
            self._ids[key] = object_id
            if self._warned.get(key) == reason:
                return
            self._warned[key] = reason
        log.warning("stored object %r is skipped: %s", key, reason)

    def forget(self, key: str) -> None:
        """``key`` is readable again (or gone from the store)."""
        with self._lock:
            self._reasons.pop(key, None)
            self._ids.pop(key, None)

    def ids(self) -> set[int]:
        """Row ids of the skipped objects (those recorded with one)."""
        with self._lock:
            return {i for i in self._ids.values() if i is not None}

    def keys(self) -> set[str]:
        with self._lock:
            return set(self._reasons)

    def snapshot(self) -> dict[str, str]:
        """``{key: reason}`` in key order."""
        with self._lock:
            return dict(sorted(self._reasons.items()))

    def __contains__(self, key: object) -> bool:
        with self._lock:
            return key in self._reasons


_REGISTRIES: dict[Path, SkippedObjects] = {}
_REGISTRIES_LOCK = threading.Lock()


def skipped_objects(home: Path) -> SkippedObjects:
    """The one :class:`SkippedObjects` of this process for ``home`` (the predictor and the worker share it)."""
    resolved = Path(home).resolve()
    with _REGISTRIES_LOCK:
        return _REGISTRIES.setdefault(resolved, SkippedObjects())
