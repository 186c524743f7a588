"""Request-size limit: a body over ``max_upload_bytes`` gets 413 (problem details) before it is read whole.

A declared ``Content-Length`` over the limit is refused at once; a streamed body (chunked, no
``Content-Length``) is counted as it arrives and refused when it passes the limit: reading it raises
:class:`TooLarge`, a 413 :class:`~ccfg.service.problems.Problem` that the route's reader lets through (a
multipart or JSON body alike) and the app answers; should it reach this middleware before anything was
answered, the middleware answers it.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ccfg.service.api.edge import send_problem
from ccfg.service.problems import Problem


class TooLarge(Problem):
    """413: the request body passed ``limit`` bytes."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"the request body is larger than the limit of {limit} bytes", "/problems/too-large",
                         limit=limit)


class BodyLimit:
    """ASGI middleware enforcing ``limit`` bytes per request body."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def _refuse(self, scope: Scope, send: Send, exc: TooLarge) -> None:
        await send_problem(send, scope, exc.status, exc.detail, exc.type, **exc.extra)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope.get("headers") or []).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            await self._refuse(scope, send, TooLarge(self.limit))
            return
        seen = 0
        started = False

        async def counted_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise TooLarge(self.limit)
            return message

        async def tracked_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted_receive, tracked_send)
        except TooLarge as exc:
            if not started:
                await self._refuse(scope, send, exc)
