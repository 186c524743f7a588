"""How a worker task says it cannot be done: :class:`TaskError`, an HTTP status and an RFC 9457 problem."""

from __future__ import annotations

from http import HTTPStatus
from typing import Any

from ccfg.service.types import JsonObject


class TaskError(Exception):
    """A task that cannot be done: an HTTP status and an RFC 9457 problem (type, detail, extensions)."""

    def __init__(self, status: int, detail: str, type_: str = "about:blank", **extra: Any) -> None:
        super().__init__(detail)
        self.status, self.detail, self.type, self.extra = status, detail, type_, extra

    def problem(self) -> JsonObject:
        """The problem document (JSON data)."""
        return {"type": self.type, "title": HTTPStatus(self.status).phrase, "status": self.status,
                "detail": self.detail, **self.extra}

    @classmethod
    def from_problem(cls, doc: JsonObject) -> TaskError:
        """The error a problem document describes (a Celery worker's answer, a job item's)."""
        extra = {k: v for k, v in doc.items() if k not in ("type", "title", "status", "detail", "instance")}
        return cls(int(doc.get("status", 500)), str(doc.get("detail", "")), str(doc.get("type", "about:blank")),
                   **extra)


def not_ready(reason: str) -> TaskError:
    """503: the touch-code model is not loaded, and why."""
    return TaskError(503, f"model not ready: {reason}", "/problems/model-not-ready")
