"""The server's guard: an ASGI middleware in front of every route.

- ``Host`` must name the server itself where it listens on the loopback address
  (``127.0.0.1``, ``localhost``, ``[::1]``), so a web page elsewhere cannot reach it
  by rebinding its domain name to the loopback address.
- ``POST`` bodies must be ``application/json`` (which a page elsewhere cannot send
  without the browser asking first, and the server never agrees) and at most
  :data:`MAX_BODY_BYTES`, by ``Content-Length`` and by the bytes that arrive:
  HTTP 413 otherwise.
- A path with an encoded or backward slash, or a ``.`` or ``..`` segment, is
  refused (HTTP 400) before any route sees it.
- Every answer carries a content security policy that allows only the server's own
  scripts, styles and connections, ``nosniff`` and no framing.
- An exception no route turned into an answer becomes HTTP 500 with
  ``{"error": ...}``; input errors never get here (the routes answer 400).
"""

from __future__ import annotations

import json
from typing import Any
from urllib.parse import unquote

#: Largest request body, bytes: a spectrum request with a list of 2101 wavelengths
#: is under 40 KB, a leaf file a few hundred bytes.
MAX_BODY_BYTES = 1 << 20

SECURITY_HEADERS = [
    (
        b"content-security-policy",
        (
            b"default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' "
            b"data: blob:; connect-src 'self'; base-uri 'none'; form-action 'none'; "
            b"frame-ancestors 'none'"
        ),
    ),
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-resource-policy", b"same-origin"),
]

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


class BodyTooLarge(Exception):
    """The request body passed :data:`MAX_BODY_BYTES`."""


def _host_name(host: str) -> str:
    """``Host`` without its port: ``127.0.0.1:8765`` -> ``127.0.0.1``, ``[::1]:8765``
    -> ``[::1]``."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[: host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


async def send_json(
    send: Any, status: int, obj: Any, headers: list | None = None
) -> None:
    body = json.dumps(obj).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                *(headers or []),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class Guard:
    """The middleware; ``allowed_hosts`` ``None`` accepts any ``Host`` (a server
    bound to a non-loopback address by the user's choice)."""

    def __init__(
        self,
        app: Any,
        allowed_hosts: tuple[str, ...] | None = LOOPBACK_NAMES,
        max_body_bytes: int = MAX_BODY_BYTES,
    ) -> None:
        self.app = app
        #: The routes' state, for a look inside (set by ``create_app``).
        self.explorer: Any = None
        self.allowed_hosts = allowed_hosts
        self.max_body_bytes = max_body_bytes

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def guarded_send(message: Any) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message = {
                    **message,
                    "headers": [*message.get("headers", []), *SECURITY_HEADERS],
                }
            await send(message)

        headers = {k.lower(): v for k, v in scope.get("headers", [])}
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            status, message = refusal
            await send_json(guarded_send, status, {"error": message})
            return

        received = 0
        limit = self.max_body_bytes

        async def limited_receive() -> Any:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge
            return message

        try:
            await self.app(scope, limited_receive, guarded_send)
        except BodyTooLarge:
            if not started:
                await send_json(guarded_send, 413, {"error": self._too_large()})
        except Exception as e:
            if not started:
                msg = " ".join(f"internal error: {type(e).__name__}: {e}".split())
                await send_json(guarded_send, 500, {"error": msg})
            else:
                raise

    def _too_large(self, size: int | None = None) -> str:
        got = f"{size} bytes" if size is not None else "more bytes"
        return (
            f"invalid request body: {got} (allowed: at most {self.max_body_bytes} "
            "bytes)"
        )

    def _refusal(self, scope: Any, headers: dict) -> tuple[int, str] | None:
        raw = (scope.get("raw_path") or scope["path"].encode()).decode("latin-1")
        lowered = raw.lower()
        if "%2f" in lowered or "%5c" in lowered or "\\" in raw:
            return 400, "invalid path: refused, it has an encoded or backward slash"
        segments = unquote(lowered).split("/")
        if "." in segments or ".." in segments:
            return 400, "invalid path: refused, it has a '.' or '..' segment"
        if self.allowed_hosts is not None:
            host = headers.get(b"host", b"").decode("latin-1")
            if _host_name(host) not in self.allowed_hosts:
                shown = " ".join(host.split())[:80]
                return (
                    400,
                    (
                        f'invalid Host: "{shown}" (allowed: '
                        f"{', '.join(self.allowed_hosts)}, with the server's port)"
                    ),
                )
        if scope["method"] in ("POST", "PUT", "PATCH", "DELETE"):
            length = headers.get(b"content-length")
            if length is not None:
                try:
                    size = int(length)
                except ValueError:
                    return 400, "invalid Content-Length: not a number"
                if size > self.max_body_bytes:
                    return 413, self._too_large(size)
            ctype = headers.get(b"content-type", b"").decode("latin-1")
            if ctype.split(";")[0].strip().lower() != "application/json":
                shown = " ".join(ctype.split())[:80]
                return (
                    415,
                    f'invalid Content-Type: "{shown}" (allowed: application/json)',
                )
        return None
