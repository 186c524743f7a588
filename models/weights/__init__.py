"""Committed model checkpoints (package data, found through :mod:`importlib.resources`).

See ``README.md`` beside them for what each checkpoint is and how it was made.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def weight_path(name: str) -> Path:
    """Path of the committed checkpoint ``name`` (e.g. ``"rotation_prior.pt"``; it may not exist)."""
    return Path(str(files(__name__).joinpath(name)))


def sidecars() -> dict[str, dict]:
    """The JSON sidecar of every committed checkpoint, by checkpoint file name."""
    import json

    out = {}
    for entry in files(__name__).iterdir():
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text())
            out[str(data.get("checkpoint", entry.name.removesuffix(".json") + ".pt"))] = data
    return out


def fingerprint_warnings(catalog_fingerprint: str | None) -> list[str]:
    """One line per committed checkpoint trained on another catalog than ``catalog_fingerprint``.

    A checkpoint is only valid for the catalog it was trained on (its sidecar's
    ``catalog_fingerprint``). A mismatch is reported, not fatal: the service stays ready and the CLI
    still answers, but the user is told that the model may not fit the data.
    """
    if not catalog_fingerprint:
        return []
    lines = []
    for name, side in sorted(sidecars().items()):
        cited = side.get("catalog_fingerprint")
        if cited and cited != catalog_fingerprint:
            lines.append(f"checkpoint {name} was trained on catalog {cited[:12]}…, the store holds "
                         f"{catalog_fingerprint[:12]}…: rebuild the catalog with the seed and generator "
                         "version it cites, or retrain")
    return lines
