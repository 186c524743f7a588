"""Committed model checkpoints (package data, found through :mod:`importlib.resources`).

See ``README.md`` beside them for what each checkpoint is and how it was made.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def weight_path(name: str) -> Path:
    """Path of the committed checkpoint ``name`` (e.g. ``"rotation_prior.pt"``; it may not exist)."""
    return Path(str(files(__name__).joinpath(name)))
