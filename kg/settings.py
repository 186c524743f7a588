"""The knowledge graph's settings (environment variables prefixed ``CCFG_``): where its data lives and what
a mesh may be. The service's settings (:class:`ccfg.service.settings.Settings`) extend these: one object, one
set of ``CCFG_*`` names, to the user."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Where the knowledge graph lives and what it reads.

    Attributes:
        home: runtime data (meshes, caches, the SQLite file); ``CCFG_HOME``, default ``./var``.
        database_url: SQLAlchemy URL; ``CCFG_DATABASE_URL``, default SQLite under ``home``.
        max_faces: most faces of a mesh read from outside (an upload, ``ccfg grasp MESH``; 413 beyond).
    """

    model_config = SettingsConfigDict(env_prefix="CCFG_", extra="ignore")

    home: Path = Path("./var")
    database_url: str = ""
    max_faces: int = Field(default=400_000, ge=1)

    @model_validator(mode="after")
    def _default_database(self) -> Settings:
        if not self.database_url:
            self.database_url = f"sqlite:///{(self.home / 'ccfg.sqlite').resolve()}"
        return self


@lru_cache
def get_settings() -> Settings:
    """Settings read once from the environment (call ``get_settings.cache_clear()`` to re-read)."""
    return Settings()
