"""Pure-ASGI middleware of the API: request body cap and last-resort error catching.

Both answer with problem+json themselves, so their answers look like every other
error. They are listed in ``app.main.MIDDLEWARE`` (outermost first).
"""

from __future__ import annotations

import logging

from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.core.errors import problem_response

log = logging.getLogger("hydm.api")


class BodyTooLarge(StarletteHTTPException):
    """Raised while reading a body past the cap.

    A subclass of HTTPException on purpose: FastAPI turns any other exception raised
    while reading the body into a 400 "error parsing the body".
    """

    def __init__(self, max_bytes: int) -> None:
        super().__init__(413, f"Request body exceeds the limit of {max_bytes} bytes")


class BodyCapMiddleware:
    """413 problem for bodies over ``max_bytes``: by Content-Length up front, and by
    counting the bytes of streamed (chunked) bodies.

    Used instead of ``FastAPI(max_body_size=...)``, which answers an oversized
    Content-Length with a text/plain 413.
    """

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for key, value in scope.get("headers") or ():
            if key == b"content-length":
                try:
                    too_big = int(value) > self.max_bytes
                except ValueError:
                    too_big = False
                if too_big:
                    await self._reject(scope, receive, send)
                    return
        seen = 0
        started = False

        async def counting_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise BodyTooLarge(self.max_bytes)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except BodyTooLarge:
            if started:
                raise
            await self._reject(scope, receive, send)

    async def _reject(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = problem_response(413, f"Request body exceeds the limit of {self.max_bytes} bytes")
        await response(scope, receive, send)


class CatchAllMiddleware:
    """Any exception that escapes the app becomes a bare 500 problem (logged, never shown).

    FastAPI's ``exception_handler(Exception)`` also answers, but then re-raises; this
    keeps the answer and the log in one place.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception:
            log.exception("unhandled error")
            if started:
                raise
            await problem_response(500, "An unexpected error occurred")(scope, receive, send)
