"""The one settings object of ccfg (environment variables prefixed ``CCFG_``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Runtime configuration.

    Attributes:
        home: runtime data (meshes, caches, the SQLite file); ``CCFG_HOME``, default ``./var``.
        database_url: SQLAlchemy URL; ``CCFG_DATABASE_URL``, default SQLite under ``home``.
    """

    model_config = SettingsConfigDict(env_prefix="CCFG_", extra="ignore")

    home: Path = Path("./var")
    database_url: str = ""

    @model_validator(mode="after")
    def _default_database(self) -> Settings:
        if not self.database_url:
            self.database_url = f"sqlite:///{(self.home / 'ccfg.sqlite').resolve()}"
        return self


@lru_cache
def get_settings() -> Settings:
    """Settings read once from the environment (call ``get_settings.cache_clear()`` to re-read)."""
    return Settings()
