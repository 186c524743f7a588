"""The SQL store: the ORM schema (:mod:`.schema`, re-exported here) and engines, sessions and
Alembic migrations (:mod:`.db`)."""

from ccfg.kg.store.schema import *  # noqa: F403
from ccfg.kg.store.schema import __all__ as __all__
