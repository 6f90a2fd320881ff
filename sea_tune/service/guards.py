"""The service's guards, one ASGI layer in front of the app: the bearer token, the body limit, same-origin writes.

- With a token, every request needs ``Authorization: Bearer TOKEN`` (401
  otherwise), except the page's own static files, which hold no data; the
  page sends the token it is given in its address's ``#token=`` fragment.
- A body longer than ``max_body`` bytes is a 413, by its ``Content-Length`` or
  as it streams in.
- A state-changing request (POST, PUT, PATCH, DELETE) whose ``Origin`` (or
  ``Sec-Fetch-Site``) says another site sent it is a 403.
- Without a token the server listens on loopback only, and a request whose
  ``Host`` is not a loopback name is a 403: a page of another site whose name
  was made to resolve to 127.0.0.1 (DNS rebinding) would otherwise be this
  server's own origin.
"""

from __future__ import annotations

import hmac
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from fastapi.responses import JSONResponse

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
#: paths served without the token: the page's shell and scripts, which carry no data
PUBLIC = ("/", "/static/app.js", "/static/style.css", "/static/plotly.min.js")
_WRITES = ("POST", "PUT", "PATCH", "DELETE")


def error(code: int, message: str) -> JSONResponse:
    """The one error shape: ``{"status": "error", "message": ...}``."""
    return JSONResponse({"status": "error", "message": " ".join(message.splitlines())}, status_code=code)


class Guards:
    """Wrap an ASGI ``app`` with the guards (see the module's docstring)."""

    def __init__(self, app: Any, *, token: str | None, max_body: int) -> None:
        self.app, self.token, self.max_body = app, token, max_body

    def __getattr__(self, name: str) -> Any:  # app.state, app.openapi(), ... of the wrapped app
        return getattr(self.app, name)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            await refusal(scope, receive, send)
            return
        await self._limited(scope, receive, send)

    def _refusal(self, scope: Scope, headers: dict[str, str]) -> JSONResponse | None:
        if self.token is None and not _loopback_host(headers.get("host", "")):
            return error(403, "refused: the Host header does not name this loopback server (localhost, 127.0.0.1 or [::1])")
        if self.token is not None and scope["path"] not in PUBLIC:
            given = headers.get("authorization", "")
            ok = given.startswith("Bearer ") and hmac.compare_digest(given[7:].strip().encode(), self.token.encode())
            if not ok:
                r = error(401, "missing or wrong bearer token: send 'Authorization: Bearer TOKEN' (the --token-file's)")
                r.headers["WWW-Authenticate"] = "Bearer"
                return r
        if scope["method"] in _WRITES and not _same_origin(headers):
            return error(403, "refused: a state-changing request from another origin")
        length = headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > self.max_body):
            return error(413, f"the request body is larger than the limit of {self.max_body} bytes")
        return None

    async def _limited(self, scope: Scope, receive: Receive, send: Send) -> None:
        """A body of unknown length (chunked) is read here first, up to the limit, then handed on."""
        headers = dict(scope.get("headers", []))
        if b"content-length" in headers or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        messages, seen = [], 0
        while True:
            msg = await receive()
            messages.append(msg)
            if msg["type"] != "http.request":
                break
            seen += len(msg.get("body", b""))
            if seen > self.max_body:
                await error(413, f"the request body is larger than the limit of {self.max_body} bytes")(scope, receive, send)
                return
            if not msg.get("more_body", False):
                break

        async def replay() -> Message:
            return messages.pop(0) if messages else await receive()

        await self.app(scope, replay, send)


def _loopback_host(host: str) -> bool:
    """``host`` (a Host header: name, optional port) names the loopback interface."""
    name = host.rsplit(":", 1)[0] if not host.startswith("[") else host[: host.find("]") + 1]
    return name.lower() in ("localhost", "[::1]") or name.startswith("127.") and name.replace(".", "").isdigit()


def _same_origin(headers: dict[str, str]) -> bool:
    """No ``Origin`` (a non-browser client) or this server's own; and no browser's word that another site sent it."""
    if headers.get("sec-fetch-site", "same-origin") not in ("same-origin", "none"):
        return False
    origin = headers.get("origin")
    if origin is None:
        return True
    host = headers.get("host", "")
    return origin in (f"http://{host}", f"https://{host}")


