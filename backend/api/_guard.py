"""ASGI middleware in front of every route: the access token, the body-size cap, and a
body that is not UTF-8 JSON at all (answered 422 here, as every other parse error)."""

from __future__ import annotations

import hmac
import json
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any
from urllib.parse import parse_qs

TOKEN_HEADER = "x-morpho-token"
"""Header carrying the access token (``Authorization: Bearer …`` and ``?token=`` work too)."""

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def token_of(scope: Scope) -> str | None:
    """The token a request presents (header, bearer or ``?token=``), or None."""
    headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
    if TOKEN_HEADER in headers:
        return headers[TOKEN_HEADER]
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    q = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    return q["token"][0] if "token" in q else None


def body_problem(body: bytes) -> str | None:
    """Why ``body`` cannot be JSON before any schema is applied (not UTF-8, nested past
    the parser's recursion limit), or None; other JSON errors are the validator's."""
    if not body:
        return None
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        return f"request body is not valid UTF-8 (byte {exc.start})"
    try:
        json.loads(text)
    except RecursionError:
        return "request body is not valid JSON: nested too deeply"
    except ValueError:
        return None  # the validator names the position of the syntax error
    return None


class Guard:
    """The access token on every ``/api`` call, the body-size cap and the body's encoding.

    The body is read here, at most ``max_body + 1`` bytes of it, so that an oversize
    upload is refused without being buffered whole (whatever its Content-Length says).
    """

    def __init__(self, app: ASGIApp, *, token: str | None, max_body: int) -> None:
        self.app = app
        self.token = token
        self.max_body = max_body

    async def _reply(self, send: Send, status: int, detail: str) -> None:
        body = json.dumps({"detail": detail}).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if self.token is not None and scope["path"].startswith("/api"):
            given = token_of(scope)
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                what = "missing" if given is None else "wrong"
                await self._reply(send, 401, f"access token {what}: send it as the {TOKEN_HEADER} header")
                return
        length = dict(scope.get("headers", [])).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_body:
            await self._reply(
                send, 413, f"request body is {int(length)} bytes, at most {self.max_body} allowed"
            )
            return
        if scope.get("method") in ("GET", "HEAD"):
            await self.app(scope, receive, send)  # no body; streams (SSE) keep their receive
            return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            chunk = msg.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                await self._reply(send, 413, f"request body is over {self.max_body} bytes")
                return
            chunks.append(chunk)
            more = msg.get("more_body", False)
        body = b"".join(chunks)
        problem = body_problem(body) if scope["path"].startswith("/api") else None
        if problem is not None:
            await self._reply(send, 422, problem)
            return
        sent = False

        async def replay() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)
