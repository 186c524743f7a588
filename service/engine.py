"""The store engine of the API and its workers: one that outlives a database restart.

``pool_pre_ping`` tests a pooled connection before handing it out, so connections a restarted
PostgreSQL closed are replaced instead of failing the next request; a bounded connect time-out makes a
request to a store that is down answer 503 (:data:`ccfg.service.problems.STORE_ERRORS`) within
seconds instead of hanging.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.engine import Engine

from ccfg.kg.store.db import database_url, make_engine

#: Seconds to wait for a PostgreSQL connection before the request is answered 503.
CONNECT_TIMEOUT_S = 5
#: Seconds a request waits for a free pooled connection.
POOL_TIMEOUT_S = 10


def service_engine(url: str) -> Engine:
    """An engine on ``url`` for long-running processes (pre-ping; PostgreSQL: connect and pool time-outs)."""
    kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if database_url(url).get_backend_name() == "postgresql":
        kwargs |= {"connect_args": {"connect_timeout": CONNECT_TIMEOUT_S}, "pool_timeout": POOL_TIMEOUT_S}
    return make_engine(url, **kwargs)
