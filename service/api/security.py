"""Admin API keys: where they come from, how ``ccfg up`` makes one, and the constant-time check.

The accepted keys are those of ``CCFG_ADMIN_KEYS`` (comma-separated) plus the one ``ccfg up`` keeps in
``$CCFG_HOME/admin_key`` (mode 0600). There is no built-in default: with neither, every admin call is
refused. A request gives its key as ``X-API-Key: KEY`` or ``Authorization: Bearer KEY``; keys are
compared with :func:`hmac.compare_digest` over SHA-256 digests, so the time taken says nothing about how
much of a key matched, nor about its length.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from pathlib import Path

from ccfg.service.settings import Settings

#: Bytes of randomness in a generated key (URL-safe base64 text of 43 characters).
KEY_BYTES = 32


def _digest(key: str) -> bytes:
    return hashlib.sha256(key.encode()).digest()


def read_key_file(path: Path) -> str | None:
    """The key kept in ``path``, or ``None`` when there is none."""
    try:
        text = path.read_text().strip()
    except (FileNotFoundError, NotADirectoryError):
        return None
    return text or None


def write_key_file(path: Path, key: str | None = None) -> str:
    """Write a key (a new random one by default) to ``path`` with mode 0600; returns it."""
    key = key or secrets.token_urlsafe(KEY_BYTES)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key + "\n")
    os.chmod(tmp, 0o600)
    tmp.replace(path)
    return key


def configured_keys(settings: Settings) -> list[str]:
    """Every accepted admin key: ``CCFG_ADMIN_KEYS`` and the key file (read at each call, so a rotation acts)."""
    keys = [k.strip() for k in settings.admin_keys.split(",") if k.strip()]
    kept = read_key_file(settings.admin_key_file)
    return keys + ([kept] if kept else [])


def ensure_admin_key(settings: Settings) -> str | None:
    """For ``ccfg up``: a new key written to the key file when no key is configured at all; else ``None``."""
    if configured_keys(settings):
        return None
    return write_key_file(settings.admin_key_file)


def key_matches(given: str, keys: list[str]) -> bool:
    """Whether ``given`` is one of ``keys``, in constant time (every key is compared)."""
    digest = _digest(given)
    found = False
    for key in keys:
        found |= hmac.compare_digest(digest, _digest(key))
    return found


def key_from_headers(x_api_key: str | None, authorization: str | None) -> str | None:
    """The key of a request: ``X-API-Key``, else an ``Authorization: Bearer`` token."""
    if x_api_key:
        return x_api_key.strip()
    if authorization:
        scheme, _, token = authorization.partition(" ")
        if scheme.lower() == "bearer" and token.strip():
            return token.strip()
    return None
