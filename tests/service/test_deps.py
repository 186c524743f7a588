"""The request session's teardown survives a store that went away under the request."""

from __future__ import annotations

import pytest
import sqlalchemy as sa
from sqlalchemy.orm import Session

from ccfg.service.api.deps import get_session


def test_a_failed_rollback_at_teardown_drops_the_connection_quietly(monkeypatch, tmp_path):
    """PostgreSQL stopped mid-request: the session's closing ROLLBACK raises (AdminShutdown); the request's
    answer is already sent, so the dependency must not raise but invalidate the connection."""
    engine = sa.create_engine(f"sqlite:///{tmp_path / 'x.sqlite'}")
    invalidated = []

    def broken_close(self):
        raise sa.exc.OperationalError("ROLLBACK", {}, Exception("terminating connection due to administrator command"))

    monkeypatch.setattr(Session, "close", broken_close)
    monkeypatch.setattr(Session, "invalidate", lambda self: invalidated.append(self))
    gen = get_session(engine)
    session = next(gen)
    assert session.execute(sa.text("SELECT 1")).scalar() == 1
    with pytest.raises(StopIteration):
        next(gen)  # the teardown: no exception escapes
    assert invalidated == [session]
    engine.dispose()
